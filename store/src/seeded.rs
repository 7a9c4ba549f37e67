//! A federation signed offline with keys derived from a seed, at fixed times: results files
//! of several labs turned into the signed log a real federation would hold, for studies
//! (`rb2 study validity`) whose board must be the same bytes on every run of one seed.
//!
//! What is real: the genesis (the five baselines at one recipe, optionally reduced test
//! sets), each lab's certificate cosigned by two of three roots, its feed of `MethodRegister`
//! and `EvalRun` records made from the results files by [`crate::submit::parse`] and
//! [`crate::submit::bodies_for`] — the code `rb2 submit` runs — and every record replayed strictly into a [`Ledger`], so a file
//! the federation would refuse is refused here too. What is not: the keys (derived from the
//! seed, so anyone who knows the seed can sign as these labs: never use them for a real
//! federation) and the clock (fixed times from [`START_MS`]). Labs sign in the order given,
//! each seeing the records of the labs before it (as a node that had synced would), so the
//! first lab to run a new method registers it and the others' runs re-run it.
//!
//! The export's digest is the board [`crate::export::reproduce`] derives from it, so
//! `rb2 reproduce`, `rb2 plan` and `rb2 plot` read it like any export.

use ed25519_dalek::SigningKey;
use rb2_protocol::author::{Author, BaselinePreset, CertRequest, genesis_body};
use rb2_protocol::body::{Body, Genesis, ReducedTestSet};
use rb2_protocol::export::Export;
use rb2_protocol::keys::PublicKey;
use rb2_protocol::record::SignedRecord;
use rb2_protocol::results::EvalResults;
use thiserror::Error;

use crate::ledger::Ledger;

/// The genesis's author time (2026-01-01T00:00:00Z); every later record is a fixed offset.
pub const START_MS: u64 = 1_767_225_600_000;
/// Most labs a seeded federation holds.
pub const MAX_LABS: usize = 64;

/// One lab of the federation and the results it signs, in order.
#[derive(Debug, Clone, PartialEq)]
pub struct SeededLab {
    pub name: String,
    pub org: String,
    pub results: Vec<EvalResults>,
}

/// What the federation is made of.
#[derive(Debug, Clone, PartialEq)]
pub struct SeededSpec {
    /// Federation name in the genesis.
    pub name: String,
    pub seed: u64,
    /// The genesis baselines' recipe.
    pub preset: BaselinePreset,
    /// Reduced test sets (demo-style federations); empty for RB2's full protocol.
    pub reduced: Vec<ReducedTestSet>,
    pub labs: Vec<SeededLab>,
}

/// Why the log could not be made.
#[derive(Debug, Clone, PartialEq, Error)]
pub enum SeededError {
    #[error("a seeded federation needs 1 to {MAX_LABS} labs, got {0}")]
    Labs(usize),
    #[error("two labs are named {0:?}")]
    DuplicateLab(String),
    #[error("the genesis is not valid: {0}")]
    Genesis(String),
    #[error("lab {lab}: {why}")]
    Lab { lab: String, why: String },
    #[error("lab {lab}, results of {method} on {task}: {why}")]
    Results {
        lab: String,
        method: String,
        task: String,
        why: String,
    },
}

/// The secret key of `role` number `index`, derived from `seed`.
fn key(seed: u64, role: &str, index: usize) -> SigningKey {
    let mut h = blake3::Hasher::new();
    h.update(b"RB2-SEEDED-FEDERATION-KEY\0");
    h.update(&seed.to_le_bytes());
    h.update(role.as_bytes());
    h.update(&[0]);
    h.update(&(index as u64).to_le_bytes());
    SigningKey::from_bytes(h.finalize().as_bytes())
}

fn root_keys(seed: u64) -> Vec<SigningKey> {
    (0..3).map(|i| key(seed, "root", i)).collect()
}

/// The genesis body of `spec`'s federation (its labs aside): the seed's three root keys
/// (two make a certificate), the baselines at `spec.preset` and the reduced test sets. What
/// a campaign plans against before anything is signed.
pub fn genesis(spec: &SeededSpec) -> Result<Genesis, SeededError> {
    let pubs: Vec<PublicKey> = root_keys(spec.seed).iter().map(PublicKey::from).collect();
    let mut genesis = genesis_body(&spec.name, &pubs, 2, spec.preset);
    let mut reduced = spec.reduced.clone();
    reduced.sort_by_key(|r| r.task);
    if let Some(w) = reduced.windows(2).find(|w| w[0].task == w[1].task) {
        return Err(SeededError::Genesis(format!(
            "two reduced test sets for {}",
            w[0].task
        )));
    }
    genesis.reduced_protocol = reduced;
    genesis.validate().map_err(SeededError::Genesis)?;
    Ok(genesis)
}

/// Signs `spec` into an export (its digest that of the board it derives).
pub fn federation(spec: &SeededSpec) -> Result<Export, SeededError> {
    if spec.labs.is_empty() || spec.labs.len() > MAX_LABS {
        return Err(SeededError::Labs(spec.labs.len()));
    }
    let mut names = std::collections::BTreeSet::new();
    for l in &spec.labs {
        if !names.insert(l.name.as_str()) {
            return Err(SeededError::DuplicateLab(l.name.clone()));
        }
    }
    let roots = root_keys(spec.seed);
    let genesis = genesis(spec)?;
    let genesis_rec = SignedRecord::genesis(genesis.clone(), &roots[0], START_MS)
        .map_err(|e| SeededError::Genesis(e.to_string()))?;
    let federation = genesis_rec.federation();
    let mut ledger = Ledger::new(&genesis_rec).map_err(|e| SeededError::Genesis(e.to_string()))?;
    let admitting: Vec<&SigningKey> = roots.iter().take(2).collect();

    let mut records = Vec::new();
    for (i, lab) in spec.labs.iter().enumerate() {
        let lab_err = |why: String| SeededError::Lab {
            lab: lab.name.clone(),
            why,
        };
        let sk = key(spec.seed, "lab", i);
        let cert = CertRequest {
            lab_key: PublicKey::from(&sk),
            lab_name: lab.name.clone(),
            org: lab.org.clone(),
            robot: "simulated Franka Panda (rb2-robot, rapier3d)".into(),
            valid_from_ms: START_MS,
            valid_until_ms: START_MS + 10 * 365 * 24 * 3600 * 1000,
        }
        .admit(&federation, &genesis, &admitting);
        let mut author = Author::new(federation, sk);
        // Every certificate predates every method registration (verification needs it).
        let cert_rec = author
            .append(Body::LabCert(cert), START_MS + 1000 + i as u64)
            .map_err(|e| lab_err(e.to_string()))?;
        let cert_rec = ledger
            .replay_strict(cert_rec.bytes())
            .map_err(|e| lab_err(format!("its certificate is refused: {e}")))?;
        records.push(cert_rec);
        // Lab i signs in its own minute, after every certificate.
        let mut time = START_MS + 60_000 * (i as u64 + 1);
        for r in &lab.results {
            let res_err = |why: String| SeededError::Results {
                lab: lab.name.clone(),
                method: r.method.name.clone(),
                task: r.task.name().to_string(),
                why,
            };
            // The file as `rb2 submit` reads it: parsed and validated against the protocol.
            let r =
                crate::submit::parse(r.to_json().as_bytes()).map_err(|e| res_err(e.to_string()))?;
            let bodies =
                crate::submit::bodies_for(&r, &ledger).map_err(|e| res_err(e.to_string()))?;
            for body in bodies {
                time += 1;
                let rec = author
                    .append(body, time)
                    .map_err(|e| res_err(e.to_string()))?;
                let rec = ledger
                    .replay_strict(rec.bytes())
                    .map_err(|e| res_err(format!("the federation refuses it: {e}")))?;
                records.push(rec);
            }
        }
    }
    let mut export = Export {
        genesis: genesis_rec,
        records,
        proofs: Vec::new(),
        digest: String::new(),
    };
    export.digest = crate::board::derive_from(&ledger, &export.records).digest;
    Ok(export)
}
