//! The pure validator of one lab's feed (DESIGN §3, "Ingest").
//!
//! A feed is a hash chain `(lab, seq, prev)`. The validator decides, for a record that has
//! already been strictly decoded, what ingest must do with it — append, ignore as a
//! duplicate, buffer behind a gap, or record an equivocation — and it tracks the key in
//! force (first key from the lab's certificate, then rotations) and root revocations.
//!
//! It is split into `check` (pure: `&self`) and `apply` (`&mut self`), so the store can
//! commit a record *before* the validator's state moves past it: a crash in between only
//! repeats work, it never skips a record.

// Parses input a peer, a web page or a file controls: no index or slice may panic.
#![deny(clippy::indexing_slicing, clippy::string_slice)]

use crate::body::{Body, CertError, Equivocation, EquivocationProof, Genesis, LabCert};
use crate::ids::{FederationId, LabId, RecordId};
use crate::keys::PublicKey;
use crate::record::SignedRecord;
use crate::schedule::KeySchedule;

/// Why a record is refused outright.
#[derive(Debug, Clone, PartialEq, Eq, thiserror::Error)]
pub enum FeedError {
    #[error("record belongs to federation {got}, this feed to {expected}")]
    WrongFederation {
        got: FederationId,
        expected: FederationId,
    },
    #[error("record is for lab {got}, this feed is lab {expected}")]
    WrongLab { got: LabId, expected: LabId },
    #[error("signature does not verify under the key in force at seq {seq}")]
    BadSignature { seq: u64 },
    #[error("seq {seq}: prev is {got}, the chain has {expected}")]
    BrokenChain {
        seq: u64,
        expected: RecordId,
        got: RecordId,
    },
    #[error("a lab feed must start with its LabCert; seq 0 is a {0:?}")]
    FirstNotCert(crate::body::Kind),
    #[error("the certificate's key does not derive this lab id")]
    CertNotForLab,
    #[error("certificate not approved: {0}")]
    Cert(#[from] CertError),
    #[error("seq {seq}: time {time_ms} ms is before the previous record's {previous_ms} ms")]
    TimeWentBackwards {
        seq: u64,
        time_ms: u64,
        previous_ms: u64,
    },
    #[error("seq {seq}: time {time_ms} ms is outside the certificate's validity")]
    OutsideValidity { seq: u64, time_ms: u64 },
    #[error("seq {seq}: signed with a key revoked from seq {effective_seq}")]
    Revoked { seq: u64, effective_seq: u64 },
    #[error("the lab is frozen after equivocating at seq {seq}")]
    Frozen { seq: u64 },
    #[error("a {0:?} record is not allowed in a lab feed")]
    KindNotAllowed(crate::body::Kind),
}

/// What ingest should do with a record the validator did not refuse.
#[derive(Debug, Clone, PartialEq, Eq)]
pub enum Verdict {
    /// The next record of the chain: store it, then `apply` it.
    Append,
    /// Already have exactly this record (a replay or a second delivery): ignore.
    Duplicate,
    /// From the future: buffer it and fetch `next..seq` first.
    Gap { next: u64, seq: u64 },
    /// A second, validly signed record at a sequence number we already hold: keep both,
    /// publish the proof (built from the stored `existing` envelope), freeze the lab.
    Equivocation {
        seq: u64,
        existing: RecordId,
        key: Box<PublicKey>,
    },
}

/// Whether the caller already verified the signature (e.g. in a batch) with `key_for(seq)`.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Signature {
    Unchecked,
    Verified,
}

/// Validator state for one lab's feed.
#[derive(Debug, Clone)]
pub struct FeedValidator {
    federation: FederationId,
    genesis: Genesis,
    lab: LabId,
    cert: Option<LabCert>,
    /// Which key signs which seqs, and root revocations (the one shared implementation).
    keys: KeySchedule,
    /// `ids[seq]` for every appended record.
    ids: Vec<RecordId>,
    last_time_ms: u64,
    frozen: Option<Equivocation>,
}

impl FeedValidator {
    /// An empty lab feed; its first record must be the lab's certificate.
    pub fn new(federation: FederationId, genesis: Genesis, lab: LabId) -> Self {
        FeedValidator {
            federation,
            genesis,
            lab,
            cert: None,
            keys: KeySchedule::new(),
            ids: Vec::new(),
            last_time_ms: 0,
            frozen: None,
        }
    }

    /// The root feed, seeded with the genesis record (seq 0) and its signer's key.
    pub fn root(genesis_record: &SignedRecord) -> Option<Self> {
        let Body::Genesis(genesis) = genesis_record.body() else {
            return None;
        };
        let signer = genesis
            .root_keys
            .iter()
            .find(|k| k.lab_id() == genesis_record.header().lab)?;
        let mut v = FeedValidator::new(
            genesis_record.federation(),
            genesis.clone(),
            genesis_record.header().lab,
        );
        v.keys.set_first(*signer);
        v.ids.push(genesis_record.id());
        v.last_time_ms = genesis_record.header().time_ms;
        Some(v)
    }

    pub fn lab(&self) -> LabId {
        self.lab
    }
    pub fn cert(&self) -> Option<&LabCert> {
        self.cert.as_ref()
    }
    /// Sequence number the next appended record must have.
    pub fn next_seq(&self) -> u64 {
        self.ids.len() as u64
    }
    pub fn head(&self) -> Option<(u64, RecordId)> {
        self.ids.last().map(|id| (self.ids.len() as u64 - 1, *id))
    }
    pub fn id_at(&self, seq: u64) -> Option<RecordId> {
        usize::try_from(seq)
            .ok()
            .and_then(|i| self.ids.get(i))
            .copied()
    }
    pub fn frozen(&self) -> Option<&Equivocation> {
        self.frozen.as_ref()
    }
    pub fn revocations(&self) -> &[(PublicKey, u64)] {
        self.keys.revocations()
    }

    /// The last record that counts: the head, or the record before the first one signed
    /// with a key revoked at or before it, or the record before a proven fork, whichever
    /// comes first. What follows that record is evidence, kept by a node that stored it
    /// before the revocation or the proof arrived but no part of the log: not in heads, the
    /// board's cut or its counts (SPEC.md § Feed rules), so a node that refused it, or that
    /// holds the other side of the fork, shows the same log. `None` when not even record 0
    /// counts.
    pub fn counted_head(&self) -> Option<(u64, RecordId)> {
        let from = self.keys.revocations().iter().map(|(_, s)| *s).min();
        let first_revoked = from.and_then(|s| (s..self.next_seq()).find(|&q| self.revoked_at(q)));
        let fork = self.frozen.as_ref().map(|e| e.seq);
        let end = match (first_revoked, fork) {
            (Some(r), Some(f)) => Some(r.min(f)),
            (r, f) => r.or(f),
        };
        match end {
            None => self.head(),
            // A fork past what this node holds: everything held counts.
            Some(e) if e >= self.next_seq() => self.head(),
            Some(0) => None,
            Some(e) => self.id_at(e - 1).map(|id| (e - 1, id)),
        }
    }

    /// The key that must have signed the record at `seq`, as far as this feed knows.
    /// `None` at seq 0 of a lab feed (the key comes from the record itself).
    pub fn key_for(&self, seq: u64) -> Option<PublicKey> {
        self.keys.key_for(seq)
    }

    /// Decides what to do with `rec`; pure.
    pub fn check(&self, rec: &SignedRecord, sig: Signature) -> Result<Verdict, FeedError> {
        let h = rec.header();
        if h.federation != self.federation {
            return Err(FeedError::WrongFederation {
                got: h.federation,
                expected: self.federation,
            });
        }
        if h.lab != self.lab {
            return Err(FeedError::WrongLab {
                got: h.lab,
                expected: self.lab,
            });
        }
        let next = self.next_seq();
        if h.seq < next {
            if self.id_at(h.seq) == Some(rec.id()) {
                return Ok(Verdict::Duplicate);
            }
            let key = self.signing_key(rec)?;
            self.verify(rec, &key, sig)?;
            return Ok(Verdict::Equivocation {
                seq: h.seq,
                existing: self.id_at(h.seq).unwrap_or(RecordId::ZERO),
                key: Box::new(key),
            });
        }
        // A frozen feed still takes the records before its fork (a node that learnt of the
        // fork from a proof before it held them needs them for the same log as its peers).
        if let Some(eq) = &self.frozen
            && h.seq >= eq.seq
        {
            return Err(FeedError::Frozen { seq: eq.seq });
        }
        if h.seq > next {
            return Ok(Verdict::Gap { next, seq: h.seq });
        }
        // The next record of the chain.
        let expected_prev = match next.checked_sub(1) {
            None => RecordId::ZERO,
            Some(prev) => self.id_at(prev).unwrap_or(RecordId::ZERO),
        };
        if h.prev != expected_prev {
            return Err(FeedError::BrokenChain {
                seq: h.seq,
                expected: expected_prev,
                got: h.prev,
            });
        }
        let key = self.signing_key(rec)?;
        if let Some(&(_, effective_seq)) = self
            .keys
            .revocations()
            .iter()
            .find(|(k, from)| *k == key && h.seq >= *from)
        {
            return Err(FeedError::Revoked {
                seq: h.seq,
                effective_seq,
            });
        }
        self.verify(rec, &key, sig)?;
        if h.time_ms < self.last_time_ms {
            return Err(FeedError::TimeWentBackwards {
                seq: h.seq,
                time_ms: h.time_ms,
                previous_ms: self.last_time_ms,
            });
        }
        match rec.body() {
            Body::Genesis(_) => return Err(FeedError::KindNotAllowed(rec.kind())),
            Body::LabCert(cert) => self.check_cert(cert, &key)?,
            Body::KeyRotate(rot) => rot.verify(&self.federation, &self.genesis, &self.lab)?,
            _ if h.seq == 0 && !self.is_root() => return Err(FeedError::FirstNotCert(rec.kind())),
            _ => {}
        }
        let cert = match rec.body() {
            Body::LabCert(c) => Some(c),
            _ => self.cert.as_ref(),
        };
        if let Some(cert) = cert
            && !cert.valid_at(h.time_ms)
        {
            return Err(FeedError::OutsideValidity {
                seq: h.seq,
                time_ms: h.time_ms,
            });
        }
        Ok(Verdict::Append)
    }

    /// Moves the feed past `rec`, which `check` said to `Append` (and which is now stored).
    pub fn apply(&mut self, rec: &SignedRecord) {
        let h = rec.header();
        debug_assert_eq!(h.seq, self.next_seq());
        match rec.body() {
            Body::LabCert(cert) => {
                if self.keys.is_empty() {
                    self.keys.set_first(cert.lab_key);
                }
                self.cert = Some(cert.clone());
            }
            Body::KeyRotate(rot) => self.keys.rotate(h.seq, rot.new_key),
            _ => {}
        }
        self.ids.push(rec.id());
        self.last_time_ms = h.time_ms;
    }

    /// Freezes the feed after a verified equivocation: nothing more is appended.
    pub fn freeze(&mut self, proof: &EquivocationProof) -> Result<(), crate::body::ProofError> {
        let eq = proof.verify(&self.federation)?;
        // The lowest equivocating seq wins, whichever proof arrived first: every node that
        // holds the same proofs then freezes the lab at the same seq.
        if self.frozen.as_ref().is_none_or(|f| eq.seq < f.seq) {
            self.frozen = Some(eq);
        }
        Ok(())
    }

    /// Honors a root revocation (the caller verified it with `Revoke::verify`).
    pub fn revoke(&mut self, key: PublicKey, effective_seq: u64) {
        self.keys.revoke(key, effective_seq);
    }

    /// True when the record at `seq` (already appended) was signed by a key revoked at or
    /// before it: such records stay stored but no longer count.
    pub fn revoked_at(&self, seq: u64) -> bool {
        self.keys.revoked_at(seq)
    }

    fn is_root(&self) -> bool {
        self.genesis
            .root_keys
            .iter()
            .any(|k| k.lab_id() == self.lab)
    }

    fn signing_key(&self, rec: &SignedRecord) -> Result<PublicKey, FeedError> {
        if let Some(k) = self.key_for(rec.header().seq) {
            return Ok(k);
        }
        match rec.body() {
            Body::LabCert(cert) if rec.header().seq == 0 => {
                if cert.lab_id() != self.lab {
                    return Err(FeedError::CertNotForLab);
                }
                Ok(cert.lab_key)
            }
            _ => Err(FeedError::FirstNotCert(rec.kind())),
        }
    }

    fn check_cert(&self, cert: &LabCert, signer: &PublicKey) -> Result<(), FeedError> {
        // A renewed certificate must be for the key in force; the first one for the lab's key.
        if &cert.lab_key != signer {
            return Err(FeedError::CertNotForLab);
        }
        cert.verify(&self.federation, &self.genesis)?;
        Ok(())
    }

    fn verify(&self, rec: &SignedRecord, key: &PublicKey, sig: Signature) -> Result<(), FeedError> {
        match sig {
            Signature::Verified => Ok(()),
            Signature::Unchecked => rec.verify_strict(key).map_err(|_| FeedError::BadSignature {
                seq: rec.header().seq,
            }),
        }
    }
}
