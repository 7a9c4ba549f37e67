//! The signed record envelope (DESIGN §3, byte layout in SPEC.md):
//!
//! `magic "RB2REC\0" | version u16 | federation_id [32] | lab_id [32] | seq u64 | prev [32] |
//! time_ms u64 | kind u8 | body_len u32 | body | signature [64]`
//!
//! The signature is ed25519 over everything before it; the magic and the federation id
//! domain-separate it. A record's id is BLAKE3 of the whole envelope, signature included.
//! Decoding is strict and ingest-grade: it also re-encodes and requires the same bytes.

// Parses input a peer, a web page or a file controls: no index or slice may panic.
#![deny(clippy::indexing_slicing, clippy::string_slice)]

use ed25519_dalek::{Signature, Signer, SigningKey};
use serde::Serialize;

use crate::body::{Body, Genesis, Kind};
use crate::codec::{DecodeError, Problem, Reader, Writer};
use crate::ids::{FederationId, LabId, RecordId, domain};
use crate::keys::{PublicKey, SignatureInvalid, sig_hex};

/// The only envelope version this implementation reads and writes.
pub const VERSION: u16 = 1;
/// Bytes before the body.
pub const HEADER_LEN: usize = 7 + 2 + 32 + 32 + 8 + 32 + 8 + 1 + 4;
pub const SIGNATURE_LEN: usize = 64;
/// Largest body accepted: 4 MiB (an EvalRun of 65,536 trials is under 1 MiB).
pub const MAX_BODY: usize = 4 << 20;

/// The envelope fields other than kind and body.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize)]
pub struct Header {
    /// All zero in the genesis record, whose own id becomes the federation id.
    pub federation: FederationId,
    pub lab: LabId,
    pub seq: u64,
    /// Id of the record at `seq - 1` in the same feed; all zero at seq 0.
    pub prev: RecordId,
    /// Author's wall clock, milliseconds since the Unix epoch. Non-decreasing along a feed.
    pub time_ms: u64,
}

/// A decoded envelope.
#[derive(Debug, Clone, PartialEq, Eq, Serialize)]
pub struct Record {
    pub header: Header,
    #[serde(flatten)]
    pub body: Body,
    #[serde(with = "sig_hex")]
    pub signature: Signature,
}

impl Record {
    pub fn kind(&self) -> Kind {
        self.body.kind()
    }
}

/// A record together with its exact bytes and id: what travels, is stored and is verified.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct SignedRecord {
    bytes: Vec<u8>,
    id: RecordId,
    record: Record,
}

fn encode_unsigned(header: &Header, body: &Body) -> Vec<u8> {
    let mut w = Writer::with_capacity(HEADER_LEN + 2048 + SIGNATURE_LEN);
    w.raw(domain::RECORD_MAGIC);
    w.u16(VERSION);
    w.raw(header.federation.as_bytes());
    w.raw(header.lab.as_bytes());
    w.u64(header.seq);
    w.raw(header.prev.as_bytes());
    w.u64(header.time_ms);
    w.u8(body.kind() as u8);
    w.u32(0); // body_len, patched below once the body is written
    body.encode(&mut w);
    let mut bytes = w.into_bytes();
    let body_len = u32::try_from(bytes.len().saturating_sub(HEADER_LEN)).unwrap_or(u32::MAX);
    if let Some(slot) = bytes.get_mut(HEADER_LEN - 4..HEADER_LEN) {
        slot.copy_from_slice(&body_len.to_le_bytes());
    }
    bytes
}

/// Why a record could not be made.
#[derive(Debug, Clone, PartialEq, Eq, thiserror::Error)]
pub enum BuildError {
    /// The values do not survive their own strict decoder (an unsorted set, an empty name,
    /// a metric above 1...): they have no canonical encoding.
    #[error("the record has no canonical encoding: {0}")]
    NotCanonical(#[from] DecodeError),
    #[error("invalid genesis: {0}")]
    Genesis(String),
}

impl SignedRecord {
    /// Signs `body` under `header` with `key`, and checks the result decodes strictly to the
    /// same value (so nothing non-canonical is ever signed).
    pub fn sign(header: Header, body: Body, key: &SigningKey) -> Result<SignedRecord, BuildError> {
        let mut bytes = encode_unsigned(&header, &body);
        let signature = key.sign(&bytes);
        bytes.extend_from_slice(&signature.to_bytes());
        Ok(SignedRecord::decode(&bytes)?)
    }

    /// The genesis record of a new federation, signed by one of its root keys; that key's
    /// feed (the root feed) carries later federation-level records such as revocations.
    pub fn genesis(
        genesis: Genesis,
        signer: &SigningKey,
        time_ms: u64,
    ) -> Result<SignedRecord, BuildError> {
        genesis.validate().map_err(BuildError::Genesis)?;
        let signer_pub = PublicKey::from(signer);
        if !genesis.root_keys.contains(&signer_pub) {
            return Err(BuildError::Genesis(
                "the genesis must be signed by one of its root keys".into(),
            ));
        }
        let header = Header {
            federation: FederationId::ZERO,
            lab: signer_pub.lab_id(),
            seq: 0,
            prev: RecordId::ZERO,
            time_ms,
        };
        SignedRecord::sign(header, Body::Genesis(genesis), signer)
    }

    /// Strict decode of one envelope that must fill `bytes` exactly.
    pub fn decode(bytes: &[u8]) -> Result<SignedRecord, DecodeError> {
        let mut r = Reader::new(bytes);
        let record = decode_envelope(&mut r, true)?;
        r.finish("the end of the record")?;
        let out = SignedRecord {
            id: RecordId(*blake3::hash(bytes).as_bytes()),
            bytes: bytes.to_vec(),
            record,
        };
        // Defence in depth: the decoder above admits only canonical input; the re-encoding
        // check makes "encode(decode(b)) == b" an enforced invariant, not an argument.
        let again = encode_unsigned(&out.record.header, &out.record.body);
        if again != out.signed_bytes() {
            let at = again
                .iter()
                .zip(out.signed_bytes())
                .position(|(a, b)| a != b)
                .unwrap_or(again.len());
            return Err(DecodeError {
                offset: at,
                expected: "canonical bytes",
                problem: Problem::NotCanonical(
                    "re-encoding the decoded record gives different bytes".into(),
                ),
            });
        }
        Ok(out)
    }

    pub fn bytes(&self) -> &[u8] {
        &self.bytes
    }
    pub fn into_bytes(self) -> Vec<u8> {
        self.bytes
    }
    pub fn id(&self) -> RecordId {
        self.id
    }
    pub fn record(&self) -> &Record {
        &self.record
    }
    pub fn header(&self) -> &Header {
        &self.record.header
    }
    pub fn body(&self) -> &Body {
        &self.record.body
    }
    pub fn kind(&self) -> Kind {
        self.record.body.kind()
    }
    pub fn signature(&self) -> &Signature {
        &self.record.signature
    }
    /// The body's canonical encoding as it sits in the record (`Canonical::to_bytes` of the
    /// body, read in place rather than encoded again).
    pub fn body_bytes(&self) -> &[u8] {
        let end = self.bytes.len().saturating_sub(SIGNATURE_LEN);
        self.bytes.get(HEADER_LEN..end).unwrap_or_default()
    }
    /// The bytes the signature covers.
    pub fn signed_bytes(&self) -> &[u8] {
        // A decoded or built record always ends with its signature.
        let end = self.bytes.len().saturating_sub(SIGNATURE_LEN);
        self.bytes.get(..end).unwrap_or_default()
    }
    /// The federation this record belongs to (for the genesis: its own id).
    pub fn federation(&self) -> FederationId {
        match self.record.body {
            Body::Genesis(_) => FederationId(self.id.0),
            _ => self.record.header.federation,
        }
    }
    /// Strict ed25519 verification under `key`.
    pub fn verify_strict(&self, key: &PublicKey) -> Result<(), SignatureInvalid> {
        key.verify_strict(self.signed_bytes(), &self.record.signature)
    }
}

/// Decodes an envelope; `allow_proof = false` refuses an `EquivocationProof` body (proofs
/// do not nest, which bounds recursion on hostile input).
pub(crate) fn decode_envelope(
    r: &mut Reader<'_>,
    allow_proof: bool,
) -> Result<Record, DecodeError> {
    let at = r.offset();
    let magic = r.array::<7>("the magic \"RB2REC\\0\"")?;
    if &magic != domain::RECORD_MAGIC {
        return Err(r.error_at(
            at,
            "the magic \"RB2REC\\0\"",
            Problem::Invalid(format!("bytes {}", hex::encode(magic))),
        ));
    }
    let at = r.offset();
    let version = r.u16("the envelope version")?;
    if version != VERSION {
        return Err(r.error_at(
            at,
            "the envelope version",
            Problem::Invalid(format!(
                "unknown version {version} (this build reads {VERSION})"
            )),
        ));
    }
    let fed_at = r.offset();
    let federation = FederationId(r.array("the federation id")?);
    let lab = LabId(r.array("the lab id")?);
    let seq = r.u64("the sequence number")?;
    let prev_at = r.offset();
    let prev = RecordId(r.array("the previous record id")?);
    let time_ms = r.u64("the timestamp (ms)")?;
    let at = r.offset();
    let code = r.u8("the record kind")?;
    let kind = Kind::from_code(code).ok_or_else(|| {
        r.error_at(
            at,
            "the record kind",
            Problem::Invalid(format!("unknown kind {code} (1..=9)")),
        )
    })?;
    if kind == Kind::EquivocationProof && !allow_proof {
        return Err(r.error_at(
            at,
            "the record kind",
            Problem::Invalid("an equivocation proof inside a proof".into()),
        ));
    }
    let at = r.offset();
    let body_len = r.u32("the body length")? as usize;
    if body_len > MAX_BODY {
        return Err(r.error_at(
            at,
            "the body length",
            Problem::TooLong {
                len: body_len as u64,
                limit: MAX_BODY as u64,
            },
        ));
    }
    let body_start = r.offset();
    let body_bytes = r.take(body_len, "the record body")?;
    let body = Body::decode(kind, &mut Reader::nested(body_bytes, body_start))?;
    let header = Header {
        federation,
        lab,
        seq,
        prev,
        time_ms,
    };
    if matches!(body, Body::Genesis(_)) != (federation == FederationId::ZERO) {
        return Err(r.error_at(
            fed_at,
            "the federation id",
            Problem::Invalid(
                "a zero federation id outside the genesis, or a genesis with one".into(),
            ),
        ));
    }
    if seq == 0 && prev != RecordId::ZERO {
        return Err(r.error_at(
            prev_at,
            "the previous record id",
            Problem::Invalid("a non-zero prev at seq 0".into()),
        ));
    }
    let signature = Signature::from_bytes(&r.array::<SIGNATURE_LEN>("the signature (64 bytes)")?);
    Ok(Record {
        header,
        body,
        signature,
    })
}

/// Strict decode of a nested envelope occupying exactly `bytes` (offsets relative to `base`).
pub(crate) fn decode_nested(bytes: &[u8], base: usize) -> Result<Record, DecodeError> {
    let mut r = Reader::nested(bytes, base);
    let rec = decode_envelope(&mut r, false)?;
    r.finish("the end of the envelope")?;
    Ok(rec)
}
