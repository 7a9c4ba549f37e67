//! Making records: founding a federation, admitting labs, and appending to a lab's feed.
//!
//! These are the writer-side counterparts of the validator in `feed`: everything they make
//! passes it. The node uses `Author` for its own feed; tests and `rb2 dev-federation` use the
//! rest to build whole federations from fixed seeds.

use ed25519_dalek::SigningKey;

use crate::body::{Body, Cosignature, Genesis, KeyRotate, LabCert, MethodDescriptor, Revoke};
use crate::ids::{FederationId, LabId, RecordId};
use crate::keys::PublicKey;
use crate::record::{BuildError, Header, SignedRecord};

/// The five RB2 baselines, registered by every genesis (DESIGN §9).
pub const BASELINES: [&str; 5] = ["BC-Open", "NDP", "BC-Closed", "BC-LSTM", "MOReL"];

/// Version string of the built-in baselines' descriptors.
pub const BASELINE_VERSION: &str = "rb2-1";

/// Descriptors of the five baselines, sorted by method id (the genesis order).
pub fn baseline_descriptors() -> Vec<MethodDescriptor> {
    let mut v: Vec<MethodDescriptor> = BASELINES
        .iter()
        .map(|n| MethodDescriptor::builtin(n, BASELINE_VERSION))
        .collect();
    v.sort_by_key(|m| m.id());
    v
}

/// A new federation's genesis body with the RB2 defaults (alpha 0.05, ranking version 1).
pub fn genesis_body(name: &str, root_keys: &[PublicKey], threshold: u8) -> Genesis {
    let mut keys = root_keys.to_vec();
    keys.sort();
    keys.dedup();
    Genesis {
        name: name.to_owned(),
        root_keys: keys,
        threshold,
        alpha_ppm: 50_000,
        ranking_version: 1,
        baselines: baseline_descriptors(),
    }
}

/// Index of `key` among the genesis's (sorted) root keys.
pub fn root_index(genesis: &Genesis, key: &PublicKey) -> Option<u8> {
    genesis
        .root_keys
        .iter()
        .position(|k| k == key)
        .and_then(|i| u8::try_from(i).ok())
}

/// Cosigns `message` with each of `roots` (their index looked up in the genesis).
pub fn cosign(genesis: &Genesis, roots: &[&SigningKey], message: &[u8]) -> Vec<Cosignature> {
    let mut sigs: Vec<Cosignature> = roots
        .iter()
        .filter_map(|sk| {
            root_index(genesis, &PublicKey::from(*sk)).map(|i| Cosignature::sign(i, sk, message))
        })
        .collect();
    sigs.sort_by_key(|c| c.root_index);
    sigs.dedup_by_key(|c| c.root_index);
    sigs
}

/// What a lab asks the root to certify.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct CertRequest {
    pub lab_key: PublicKey,
    pub lab_name: String,
    pub org: String,
    pub robot: String,
    pub valid_from_ms: u64,
    pub valid_until_ms: u64,
}

impl CertRequest {
    /// The certificate without cosignatures (what the roots sign).
    pub fn unsigned(&self) -> LabCert {
        LabCert {
            lab_key: self.lab_key,
            lab_name: self.lab_name.clone(),
            org: self.org.clone(),
            robot: self.robot.clone(),
            valid_from_ms: self.valid_from_ms,
            valid_until_ms: self.valid_until_ms,
            cosignatures: Vec::new(),
        }
    }

    /// Root side: each of `roots` signs the request (k of them make it valid).
    pub fn admit(
        &self,
        federation: &FederationId,
        genesis: &Genesis,
        roots: &[&SigningKey],
    ) -> LabCert {
        let mut cert = self.unsigned();
        cert.cosignatures = cosign(genesis, roots, &cert.signing_message(federation));
        cert
    }
}

/// A revocation signed by `roots`.
pub fn revoke(
    federation: &FederationId,
    genesis: &Genesis,
    roots: &[&SigningKey],
    lab: LabId,
    key: PublicKey,
    effective_seq: u64,
    reason: &str,
) -> Revoke {
    let mut r = Revoke {
        lab,
        key,
        effective_seq,
        reason: reason.to_owned(),
        cosignatures: Vec::new(),
    };
    r.cosignatures = cosign(genesis, roots, &r.signing_message(federation));
    r
}

/// The writing end of one feed: the key in force and where the chain stands.
#[derive(Debug, Clone)]
pub struct Author {
    federation: FederationId,
    lab: LabId,
    key: SigningKey,
    next_seq: u64,
    prev: RecordId,
}

impl Author {
    /// A feed that has not written anything yet (its first record must be its LabCert).
    pub fn new(federation: FederationId, key: SigningKey) -> Author {
        let lab = PublicKey::from(&key).lab_id();
        Author {
            federation,
            lab,
            key,
            next_seq: 0,
            prev: RecordId::ZERO,
        }
    }

    /// Resumes a feed whose head is `(seq, id)`, signing with `key` (the key in force).
    pub fn resume(
        federation: FederationId,
        lab: LabId,
        key: SigningKey,
        head: Option<(u64, RecordId)>,
    ) -> Author {
        let (next_seq, prev) = head.map_or((0, RecordId::ZERO), |(s, id)| (s + 1, id));
        Author {
            federation,
            lab,
            key,
            next_seq,
            prev,
        }
    }

    pub fn lab(&self) -> LabId {
        self.lab
    }
    pub fn federation(&self) -> FederationId {
        self.federation
    }
    pub fn next_seq(&self) -> u64 {
        self.next_seq
    }
    pub fn public_key(&self) -> PublicKey {
        PublicKey::from(&self.key)
    }

    /// Signs the next record of the feed. `time_ms` must not go backwards.
    pub fn append(&mut self, body: Body, time_ms: u64) -> Result<SignedRecord, BuildError> {
        let header = Header {
            federation: self.federation,
            lab: self.lab,
            seq: self.next_seq,
            prev: self.prev,
            time_ms,
        };
        let rec = SignedRecord::sign(header, body, &self.key)?;
        self.next_seq += 1;
        self.prev = rec.id();
        Ok(rec)
    }

    /// Signs a record at an arbitrary position without moving the feed (for building
    /// adversarial inputs in tests: equivocations, forks, replays into other slots).
    pub fn sign_at(
        &self,
        seq: u64,
        prev: RecordId,
        body: Body,
        time_ms: u64,
    ) -> Result<SignedRecord, BuildError> {
        let header = Header {
            federation: self.federation,
            lab: self.lab,
            seq,
            prev,
            time_ms,
        };
        SignedRecord::sign(header, body, &self.key)
    }

    /// Rotates to `new_key`: appends the `KeyRotate` (signed by the old key, approved by
    /// `roots`) and signs everything after it with the new key.
    pub fn rotate(
        &mut self,
        genesis: &Genesis,
        roots: &[&SigningKey],
        new_key: SigningKey,
        time_ms: u64,
    ) -> Result<SignedRecord, BuildError> {
        use ed25519_dalek::Signer;
        let new_pub = PublicKey::from(&new_key);
        let m = KeyRotate::signing_message(&self.federation, &self.lab, &new_pub);
        let body = KeyRotate {
            new_key: new_pub,
            new_key_signature: new_key.sign(&m),
            cosignatures: cosign(genesis, roots, &m),
        };
        let rec = self.append(Body::KeyRotate(body), time_ms)?;
        self.key = new_key;
        Ok(rec)
    }
}

/// A signing key from a 32-byte seed (deterministic; for tests and golden vectors).
#[cfg(any(test, feature = "test-support"))]
pub fn key_from_seed(seed: u8) -> SigningKey {
    SigningKey::from_bytes(&[seed; 32])
}
