//! `EquivocationProof`: two validly signed envelopes at the same `(lab, seq)` with different
//! ids. Anyone holding the signer's key can check it alone, with no other record: both
//! envelopes decode strictly, share federation, lab and sequence number, differ, and verify
//! under `key`. The key is bound to the lab by the checker: directly when
//! `lab == key.lab_id()` (the lab's first key), otherwise through the lab's rotation records.

use serde::Serialize;

use super::{Canonical, get_key, hex_bytes, put_key};
use crate::codec::{DecodeError, Problem, Reader, Writer};
use crate::ids::{FederationId, LabId, RecordId};
use crate::keys::PublicKey;
use crate::record::{HEADER_LEN, MAX_BODY, Record, SIGNATURE_LEN, decode_nested};

#[derive(Debug, Clone, PartialEq, Eq, Serialize)]
pub struct EquivocationProof {
    /// The key both envelopes are signed with.
    pub key: PublicKey,
    /// The envelope with the smaller record id.
    #[serde(with = "hex_bytes")]
    pub first: Vec<u8>,
    #[serde(with = "hex_bytes")]
    pub second: Vec<u8>,
}

/// Why a proof proves nothing.
#[derive(Debug, Clone, PartialEq, Eq, thiserror::Error)]
pub enum ProofError {
    #[error("the two envelopes are not at the same (federation, lab, seq)")]
    NotSameSlot,
    #[error("the two envelopes are the same record")]
    SameRecord,
    #[error("envelope {0} does not verify under the proof's key")]
    BadSignature(u8),
    #[error("the proof is for federation {got}, not {expected}")]
    WrongFederation {
        got: FederationId,
        expected: FederationId,
    },
    #[error("malformed envelope in the proof: {0}")]
    Malformed(#[from] DecodeError),
}

/// What a valid proof establishes.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct Equivocation {
    pub federation: FederationId,
    pub lab: LabId,
    pub seq: u64,
    pub ids: [RecordId; 2],
}

impl EquivocationProof {
    /// Builds a proof from two conflicting envelopes (in either order).
    pub fn new(key: PublicKey, a: Vec<u8>, b: Vec<u8>) -> EquivocationProof {
        let (ia, ib) = (blake3::hash(&a), blake3::hash(&b));
        if ia.as_bytes() <= ib.as_bytes() {
            EquivocationProof {
                key,
                first: a,
                second: b,
            }
        } else {
            EquivocationProof {
                key,
                first: b,
                second: a,
            }
        }
    }

    /// Standalone check: both envelopes decode, conflict, and verify under `self.key`.
    /// The (lab, seq) of the slot the proof is about, read from its first envelope without
    /// verifying anything (for choosing between proofs already verified once).
    pub fn slot(&self) -> Option<(crate::ids::LabId, u64)> {
        let rec = crate::record::SignedRecord::decode(&self.first).ok()?;
        Some((rec.header().lab, rec.header().seq))
    }

    pub fn verify(&self, federation: &FederationId) -> Result<Equivocation, ProofError> {
        let a = decode_nested(&self.first, 0)?;
        let b = decode_nested(&self.second, 0)?;
        let (ha, hb) = (a.header, b.header);
        if ha.federation != hb.federation || ha.lab != hb.lab || ha.seq != hb.seq {
            return Err(ProofError::NotSameSlot);
        }
        if &ha.federation != federation {
            return Err(ProofError::WrongFederation {
                got: ha.federation,
                expected: *federation,
            });
        }
        let ids = [
            RecordId(*blake3::hash(&self.first).as_bytes()),
            RecordId(*blake3::hash(&self.second).as_bytes()),
        ];
        if ids[0] == ids[1] {
            return Err(ProofError::SameRecord);
        }
        for (i, (bytes, rec)) in [(&self.first, &a), (&self.second, &b)]
            .into_iter()
            .enumerate()
        {
            check_sig(&self.key, bytes, rec).map_err(|_| ProofError::BadSignature(i as u8))?;
        }
        Ok(Equivocation {
            federation: ha.federation,
            lab: ha.lab,
            seq: ha.seq,
            ids,
        })
    }
}

fn check_sig(
    key: &PublicKey,
    bytes: &[u8],
    rec: &Record,
) -> Result<(), crate::keys::SignatureInvalid> {
    key.verify_strict(&bytes[..bytes.len() - SIGNATURE_LEN], &rec.signature)
}

impl Canonical for EquivocationProof {
    fn encode(&self, w: &mut Writer) {
        put_key(w, &self.key);
        w.bytes(&self.first);
        w.bytes(&self.second);
    }
    fn decode(r: &mut Reader<'_>) -> Result<Self, DecodeError> {
        let key = get_key(r, "the equivocating key")?;
        let limit = HEADER_LEN + MAX_BODY + SIGNATURE_LEN;
        let envelope = |r: &mut Reader<'_>, what: &'static str| -> Result<Vec<u8>, DecodeError> {
            let start = r.offset() + 4;
            let bytes = r.bytes(limit, what)?;
            decode_nested(bytes, start)?;
            Ok(bytes.to_vec())
        };
        let at = r.offset();
        let first = envelope(r, "the first envelope")?;
        let second = envelope(r, "the second envelope")?;
        if blake3::hash(&first).as_bytes() >= blake3::hash(&second).as_bytes() {
            return Err(r.error_at(
                at,
                "two envelopes",
                Problem::NotCanonical("the first envelope must have the smaller record id".into()),
            ));
        }
        Ok(EquivocationProof { key, first, second })
    }
}
