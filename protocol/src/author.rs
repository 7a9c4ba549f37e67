//! Making records: founding a federation, admitting labs, and appending to a lab's feed.
//!
//! These are the writer-side counterparts of the validator in `feed`: everything they make
//! passes it. The node uses `Author` for its own feed; tests and `rb2 dev-federation` use the
//! rest to build whole federations from fixed seeds.

use ed25519_dalek::SigningKey;

use crate::body::{Body, Cosignature, Genesis, KeyRotate, LabCert, MethodDescriptor, Revoke};
use crate::ids::{Digest, FederationId, LabId, RecordId};
use crate::keys::PublicKey;
use crate::record::{BuildError, Header, SignedRecord};

/// The five RB2 baselines, registered by every genesis (DESIGN §9).
pub const BASELINES: [&str; 5] = ["BC-Open", "NDP", "BC-Closed", "BC-LSTM", "MOReL"];

/// Which rb2-baselines recipe a federation's genesis names as "the baselines": the paper's
/// (`rb2`, meant for a GPU) or the two-core one (`cpu`). Every lab of the federation runs
/// the same recipe, so the baselines' rows compare like with like.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum BaselinePreset {
    Rb2,
    Cpu,
    /// Tiny images and nets, few epochs: tests and the demo federation only.
    Tiny,
}

impl BaselinePreset {
    pub fn name(self) -> &'static str {
        match self {
            BaselinePreset::Rb2 => "rb2",
            BaselinePreset::Cpu => "cpu",
            BaselinePreset::Tiny => "tiny",
        }
    }
}

impl std::str::FromStr for BaselinePreset {
    type Err = String;
    fn from_str(s: &str) -> Result<Self, String> {
        match s {
            "rb2" => Ok(BaselinePreset::Rb2),
            "cpu" => Ok(BaselinePreset::Cpu),
            "tiny" => Ok(BaselinePreset::Tiny),
            _ => Err(format!("a baseline preset is rb2, cpu or tiny, not {s:?}")),
        }
    }
}

/// The rb2-baselines implementation version the constants below were computed with.
pub const BASELINE_IMPLEMENTATION: &str = "1";

/// (name, preset, code hash, config hash) of each baseline as rb2-baselines computes them
/// (`rb2_baselines::identity`). Constants, because the federation-only build has no libtorch;
/// `rb2-baselines`' test `the_genesis_baselines_are_this_implementation` checks every one.
pub const BASELINE_HASHES: [(&str, &str, &str, &str); 15] = [
    (
        "BC-Open",
        "rb2",
        "a56721b0c8217ed874008447fd3287a861e24e43071cb167a3a8d9cfa397cf1b",
        "8358bb7f0296645e4e84de69a9261405bb21c8cc714b3885f3b5d79500ffd5e7",
    ),
    (
        "NDP",
        "rb2",
        "15eaed74e004d0840253e0da9de47d4a9272cb195aa6e68895b3543afa915bed",
        "8358bb7f0296645e4e84de69a9261405bb21c8cc714b3885f3b5d79500ffd5e7",
    ),
    (
        "BC-Closed",
        "rb2",
        "1606675afaa5654dfd9a48c8ae3809833e72b11e636eaaf0aea51cb79c773f3c",
        "8358bb7f0296645e4e84de69a9261405bb21c8cc714b3885f3b5d79500ffd5e7",
    ),
    (
        "BC-LSTM",
        "rb2",
        "cbf7d70f065281741e39982e2a25ab62b2f681d275ebdaea3ae1389ba0b74fc4",
        "8358bb7f0296645e4e84de69a9261405bb21c8cc714b3885f3b5d79500ffd5e7",
    ),
    (
        "MOReL",
        "rb2",
        "ab7ad228dcb8ed0c6b35208f16125546fdf8bce1030ae85d7b2f4af2660da959",
        "8358bb7f0296645e4e84de69a9261405bb21c8cc714b3885f3b5d79500ffd5e7",
    ),
    (
        "BC-Open",
        "cpu",
        "0784eba2a501d0c17c42e9113871747d0ff0fe94372a4e80d606d57092fc5679",
        "396e40be4c46ee92c0738407ec69175dc696feddb3a88f330285329f852cd6ad",
    ),
    (
        "NDP",
        "cpu",
        "f577a230fea29629c7a626b95d88d892794fde1e9c0a806ddb6a2f8ec28ad188",
        "396e40be4c46ee92c0738407ec69175dc696feddb3a88f330285329f852cd6ad",
    ),
    (
        "BC-Closed",
        "cpu",
        "871fa5c798293b6ff6d0503c3fe1343f24e1da32a0aaeeb83f181d8f546d2b61",
        "396e40be4c46ee92c0738407ec69175dc696feddb3a88f330285329f852cd6ad",
    ),
    (
        "BC-LSTM",
        "cpu",
        "0abfc0cfaf3ad596866fbd4e6450d8ab91bdc25d5949070331b29f89844aa837",
        "396e40be4c46ee92c0738407ec69175dc696feddb3a88f330285329f852cd6ad",
    ),
    (
        "MOReL",
        "cpu",
        "e2a096d80f7d7a88e0804e6fbff643494728ba1f1622e262d89323921ce5395a",
        "396e40be4c46ee92c0738407ec69175dc696feddb3a88f330285329f852cd6ad",
    ),
    (
        "BC-Open",
        "tiny",
        "db7b20bf3872b781234b51fe4aec54700b4cb333769cc1fbe37c4bb2d959d53e",
        "2a5f2e15e774d06fd2e561193ff1f0a0fb4eec1a200a46d448ad8c163a107e8d",
    ),
    (
        "NDP",
        "tiny",
        "9882aa39472b2e00908c8beca337f7e089ddd391ededd5fd9ce013b076d1f810",
        "2a5f2e15e774d06fd2e561193ff1f0a0fb4eec1a200a46d448ad8c163a107e8d",
    ),
    (
        "BC-Closed",
        "tiny",
        "bae3dd320544bcff87c0eb2928485fc836e037825e917d24d79314d7e25ac276",
        "2a5f2e15e774d06fd2e561193ff1f0a0fb4eec1a200a46d448ad8c163a107e8d",
    ),
    (
        "BC-LSTM",
        "tiny",
        "d59ededba0cc95a9223032b5c4e20bbbeb67511c408d8be13aab85890dbd2387",
        "2a5f2e15e774d06fd2e561193ff1f0a0fb4eec1a200a46d448ad8c163a107e8d",
    ),
    (
        "MOReL",
        "tiny",
        "58988ab13c60c03307c4a3c8ea91ff67a4471c61db71947ea313ef8f698671ef",
        "2a5f2e15e774d06fd2e561193ff1f0a0fb4eec1a200a46d448ad8c163a107e8d",
    ),
];

/// The genesis descriptor of baseline `name` at `preset`: the implementation's code and
/// config hashes, and no canonical weights (every lab trains its own: the zero digest).
pub fn baseline_descriptor(name: &str, preset: BaselinePreset) -> Option<MethodDescriptor> {
    let (_, _, code, config) = BASELINE_HASHES
        .iter()
        .find(|(n, p, _, _)| *n == name && *p == preset.name())?;
    Some(MethodDescriptor {
        name: name.to_owned(),
        version: format!("rb2-baselines-{BASELINE_IMPLEMENTATION}/{}", preset.name()),
        code_hash: code.parse().ok()?,
        config_hash: config.parse().ok()?,
        weights_hash: Digest::ZERO,
    })
}

/// The ranking version a new federation's genesis names: the latest `rb2-ranker` derives
/// (its `board::LATEST_VERSION`, which a test there checks against this). A federation keeps
/// the version of its genesis for ever; every version stays derivable.
pub const RANKING_VERSION: u16 = 3;

/// Descriptors of the five baselines at `preset`, sorted by method id (the genesis order).
pub fn baseline_descriptors(preset: BaselinePreset) -> Vec<MethodDescriptor> {
    let mut v: Vec<MethodDescriptor> = BASELINES
        .iter()
        .filter_map(|n| baseline_descriptor(n, preset))
        .collect();
    v.sort_by_key(|m| m.id());
    v
}

/// A new federation's genesis body with the RB2 defaults (alpha 0.05, the latest ranking
/// version, [`RANKING_VERSION`]) and the five baselines at `preset`.
pub fn genesis_body(
    name: &str,
    root_keys: &[PublicKey],
    threshold: u8,
    preset: BaselinePreset,
) -> Genesis {
    let mut keys = root_keys.to_vec();
    keys.sort();
    keys.dedup();
    Genesis {
        name: name.to_owned(),
        root_keys: keys,
        threshold,
        alpha_ppm: 50_000,
        ranking_version: RANKING_VERSION,
        baselines: baseline_descriptors(preset),
        reduced_protocol: Vec::new(),
        registration_cap: None,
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
