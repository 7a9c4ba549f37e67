//! A deterministic sample federation from fixed seeds: the golden test vectors in SPEC.md,
//! the benchmarks and many tests are built from it, so they all describe the same bytes.

use ed25519_dalek::SigningKey;

use crate::author::{Author, BaselinePreset, CertRequest, genesis_body, key_from_seed};
use crate::body::{Body, EvalRun, Genesis, MethodDescriptor, MethodRegister, Param, Trial};
use crate::ids::{Digest, FederationId};
use crate::keys::PublicKey;
use crate::record::SignedRecord;
use crate::task::{Split, Task};

/// 2023-11-14T22:13:20Z: the sample federation's genesis time.
pub const T0: u64 = 1_700_000_000_000;
/// One year of certificate validity.
pub const YEAR_MS: u64 = 365 * 24 * 3600 * 1000;

/// Three root keys (seeds 1, 2, 3) with threshold 2, and labs admitted on demand.
pub struct SampleFederation {
    pub roots: Vec<SigningKey>,
    pub genesis_record: SignedRecord,
    pub genesis: Genesis,
    pub federation: FederationId,
}

impl SampleFederation {
    pub fn new() -> SampleFederation {
        SampleFederation::with_genesis(|_| {})
    }

    /// The sample federation with its genesis changed by `edit` (a reduced protocol, …).
    pub fn with_genesis(edit: impl FnOnce(&mut Genesis)) -> SampleFederation {
        let roots: Vec<SigningKey> = (1..=3).map(key_from_seed).collect();
        let pubs: Vec<PublicKey> = roots.iter().map(PublicKey::from).collect();
        let mut genesis = genesis_body("rb2-sample", &pubs, 2, BaselinePreset::Cpu);
        // The sample is a federation made before ranking version 2: its bytes are the golden
        // vectors (SPEC.md) and it keeps version 1, so it also pins version 1's boards
        // (`edit` may set another version).
        genesis.ranking_version = 1;
        edit(&mut genesis);
        let genesis_record =
            SignedRecord::genesis(genesis.clone(), &roots[0], T0).expect("sample genesis is valid");
        let federation = genesis_record.federation();
        SampleFederation {
            roots,
            genesis_record,
            genesis,
            federation,
        }
    }

    /// Admits a lab with key seed `seed` in `org` (signed by roots 1 and 2), returning its
    /// author with the certificate already appended as record 0.
    pub fn lab(&self, seed: u8, org: &str) -> (Author, SignedRecord) {
        let key = key_from_seed(seed);
        let req = CertRequest {
            lab_key: PublicKey::from(&key),
            lab_name: format!("lab-{seed}"),
            org: org.to_owned(),
            robot: "Franka Emika Panda, RealSense D435 (sample)".to_owned(),
            valid_from_ms: T0,
            valid_until_ms: T0 + YEAR_MS,
        };
        let cert = req.admit(
            &self.federation,
            &self.genesis,
            &[&self.roots[0], &self.roots[1]],
        );
        let mut author = Author::new(self.federation, key);
        let rec = author
            .append(Body::LabCert(cert), T0 + 1000)
            .expect("sample cert is valid");
        (author, rec)
    }
}

impl Default for SampleFederation {
    fn default() -> Self {
        Self::new()
    }
}

/// A method registration with hashes derived from `name`.
pub fn method(name: &str) -> MethodRegister {
    let d = |w: &str| Digest(*blake3::hash(format!("{name}/{w}").as_bytes()).as_bytes());
    MethodRegister {
        method: MethodDescriptor {
            name: name.to_owned(),
            version: "1.0.0".to_owned(),
            code_hash: d("code"),
            config_hash: d("config"),
            weights_hash: d("weights"),
        },
    }
}

/// A realistic EvalRun: the full pouring test set (8 positions × 15 cups = 120 trials)
/// plus 16 training trials, 136 in all, with metrics from a fixed pattern.
pub fn eval_run(method: &MethodDescriptor, seed: u64) -> EvalRun {
    let protocol = Task::Pouring.protocol();
    let mut trials: Vec<Trial> = protocol
        .instances(Split::Test, seed)
        .iter()
        .map(|inst| (inst.object.id, inst.position.id, Split::Test))
        .chain(
            protocol
                .instances(Split::Train, seed)
                .iter()
                .take(16)
                .map(|i| (i.object.id, i.position.id, Split::Train)),
        )
        .enumerate()
        .map(|(i, (object, position, split))| {
            let metric_ppm = ((i as u64 * 7_919 + seed * 104_729) % 1_000_001) as u32;
            Trial {
                object,
                position,
                split,
                metric_ppm,
                success: metric_ppm >= 500_000,
            }
        })
        .collect();
    trials.truncate(136);
    EvalRun {
        task: Task::Pouring,
        protocol_version: protocol.version,
        method: method.id(),
        campaign: "2023-11-campaign-1".to_owned(),
        setup_hash: Digest(*blake3::hash(b"sample lab setup").as_bytes()),
        params: vec![
            Param {
                key: "camera".into(),
                value: "front, 1.1 m, 35 deg".into(),
            },
            Param {
                key: "lighting".into(),
                value: "overhead LED 4000K".into(),
            },
        ],
        seed,
        trials,
    }
}

/// The golden vectors' records (SPEC.md § Golden vectors): lab 10 of "University A" with its
/// certificate (seq 0), a MethodRegister of "DiffusionPolicy" (seq 1) and an insertion
/// EvalRun of four trials (seq 2), and the lab's author after them.
pub fn golden_lab_records(fed: &SampleFederation) -> (Author, [SignedRecord; 3]) {
    let (mut lab, cert) = fed.lab(10, "University A");
    let reg = lab
        .append(Body::MethodRegister(method("DiffusionPolicy")), T0 + 2000)
        .expect("the golden registration is valid");
    let run = EvalRun {
        task: Task::Insertion,
        protocol_version: 1,
        method: method("DiffusionPolicy").method.id(),
        campaign: "c1".into(),
        setup_hash: Digest([0xab; 32]),
        params: vec![Param {
            key: "profile".into(),
            value: "lab-a".into(),
        }],
        seed: 7,
        trials: vec![
            Trial {
                object: 9,
                position: 0,
                split: Split::Test,
                metric_ppm: 1_000_000,
                success: true,
            },
            Trial {
                object: 9,
                position: 1,
                split: Split::Test,
                metric_ppm: 0,
                success: false,
            },
            Trial {
                object: 0,
                position: 2,
                split: Split::Test,
                metric_ppm: 1_000_000,
                success: true,
            },
            Trial {
                object: 3,
                position: 4,
                split: Split::Train,
                metric_ppm: 1_000_000,
                success: true,
            },
        ],
    };
    let eval = lab
        .append(Body::EvalRun(run), T0 + 3000)
        .expect("the golden run is valid");
    (lab, [cert, reg, eval])
}
