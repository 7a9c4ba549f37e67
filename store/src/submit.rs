//! Turning a results file into signed records: `rb2 submit` and `POST /api/submit`.
//!
//! A results file (`rb2_protocol::results::EvalResults`, what `rb2 sim eval` writes) becomes
//! one `EvalRun`, preceded by a `MethodRegister` when nobody has registered the method yet
//! (the submitting lab becomes its proposer). Metrics become parts per million here, so no
//! float is ever signed.
//!
//! Which method a file is a run of follows from the hashes it carries, not from its name
//! alone (SPEC § Results file): a genesis baseline's name counts only with the baseline's
//! code and config; a registered method's name and version only with that method's code and
//! config, so a verifier's re-run (its own weights) lands on the proposer's method and a
//! different implementation under the same label is refused.

use rb2_protocol::body::{Body, EvalRun, MethodDescriptor, MethodRegister, Param, Trial};
use rb2_protocol::ids::Digest;
use rb2_protocol::results::{EvalResults, MethodIdentity};

use crate::ledger::Ledger;

/// The `EvalRun` param that records the weights that ran (hex).
pub const WEIGHTS_PARAM: &str = "weights_hash";

/// What ran against what the method it names is (both as code and config hashes).
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct Mismatch {
    pub name: String,
    pub version: String,
    pub code: Digest,
    pub config: Digest,
    pub want_code: Digest,
    pub want_config: Digest,
}

/// Why a results file cannot be counted as the method it names.
#[derive(Debug, Clone, PartialEq, Eq, thiserror::Error)]
pub enum IdentityError {
    #[error(
        "the results name the genesis baseline {}, but what ran is not it: code hash {} and \
         config hash {}, where this federation's {} ({}) has code {} and config {}; train it \
         with the federation's recipe (rb2 train --preset …), or give the method another name \
         to submit it as a new method",
        .0.name, .0.code, .0.config, .0.name, .0.version, .0.want_code, .0.want_config
    )]
    NotTheBaseline(Box<Mismatch>),
    #[error(
        "method {} version {} is registered with code hash {} and config hash {}, but these \
         results ran code {} with config {}; a re-run must use the same code and recipe, and \
         changed code needs a new version",
        .0.name, .0.version, .0.want_code, .0.want_config, .0.code, .0.config
    )]
    OtherCode(Box<Mismatch>),
}

/// Whether `ran`, called `name`, is one of the genesis's baselines: `Ok(Some)` when the name
/// and the code and config hashes are the baseline's, `Ok(None)` when `name` is no
/// baseline's, and [`IdentityError::NotTheBaseline`] when the name is a baseline's but what
/// ran is not (never counted as the baseline). `rb2 campaign plan` asks this before a
/// campaign starts, `rb2 submit` again when it signs.
pub fn genesis_baseline<'a>(
    genesis: &'a rb2_protocol::body::Genesis,
    name: &str,
    ran: &MethodIdentity,
) -> Result<Option<&'a MethodDescriptor>, IdentityError> {
    let Some(b) = genesis.baselines.iter().find(|b| b.name == name) else {
        return Ok(None);
    };
    if b.code_hash == ran.code_hash && b.config_hash == ran.config_hash {
        Ok(Some(b))
    } else {
        Err(IdentityError::NotTheBaseline(mismatch(b, ran)))
    }
}

fn mismatch(d: &MethodDescriptor, ran: &MethodIdentity) -> Box<Mismatch> {
    Box::new(Mismatch {
        name: d.name.clone(),
        version: d.version.clone(),
        code: ran.code_hash,
        config: ran.config_hash,
        want_code: d.code_hash,
        want_config: d.config_hash,
    })
}

/// The registered method a results file is a run of, or the descriptor to register.
///
/// - A genesis baseline's name: the genesis descriptor, if the code and config hashes are
///   the baseline's (else [`IdentityError::NotTheBaseline`]: never counted as the baseline).
/// - A registered name and version: that method, if code and config match (a verifying
///   lab's re-run with weights it trained itself); else [`IdentityError::OtherCode`].
/// - Otherwise a new descriptor with the file's hashes, weights included.
pub fn descriptor_for(
    results: &EvalResults,
    ledger: &Ledger,
) -> Result<MethodDescriptor, IdentityError> {
    let ran = results.method.identity();
    if let Some(b) = genesis_baseline(ledger.genesis(), &results.method.name, &ran)? {
        return Ok(b.clone());
    }
    let same_recipe =
        |d: &MethodDescriptor| d.code_hash == ran.code_hash && d.config_hash == ran.config_hash;
    let mut registered = ledger
        .methods_named(&results.method.name, &results.method.version)
        .peekable();
    let first = registered.peek().copied();
    if let Some(d) = registered.find(|d| same_recipe(d)) {
        return Ok(d.clone());
    }
    if let Some(d) = first {
        return Err(IdentityError::OtherCode(mismatch(d, &ran)));
    }
    Ok(MethodDescriptor {
        name: results.method.name.clone(),
        version: results.method.version.clone(),
        code_hash: ran.code_hash,
        config_hash: ran.config_hash,
        weights_hash: ran.weights_hash,
    })
}

/// The bodies to append for `results`: maybe a MethodRegister, then the EvalRun (which
/// records the weights that ran as the param [`WEIGHTS_PARAM`]).
pub fn bodies_for(results: &EvalResults, ledger: &Ledger) -> Result<Vec<Body>, IdentityError> {
    let method = descriptor_for(results, ledger)?;
    let mut bodies = Vec::new();
    if !ledger.knows_method(&method.id()) {
        bodies.push(Body::MethodRegister(MethodRegister {
            method: method.clone(),
        }));
    }
    let trials = results
        .trials
        .iter()
        .map(|t| Trial {
            object: t.object,
            position: t.position,
            split: t.split,
            metric_ppm: t.metric_ppm(),
            success: t.success,
        })
        .collect();
    let MethodIdentity { weights_hash, .. } = results.method.identity();
    bodies.push(Body::EvalRun(EvalRun {
        task: results.task,
        protocol_version: results.protocol_version,
        method: method.id(),
        campaign: results.campaign.clone(),
        setup_hash: Digest(
            *blake3::hash(format!("rb2-profile/{}", results.profile).as_bytes()).as_bytes(),
        ),
        params: vec![
            Param {
                key: "profile".into(),
                value: results.profile.clone(),
            },
            Param {
                key: WEIGHTS_PARAM.into(),
                value: weights_hash.to_hex(),
            },
        ],
        seed: results.seed,
        trials,
    }));
    Ok(bodies)
}

/// Parses and validates a results file; errors name the field or trial at fault.
pub fn parse(bytes: &[u8]) -> Result<EvalResults, crate::error::LabError> {
    let results = EvalResults::from_json(bytes)?;
    for (what, s) in [
        ("method.name", &results.method.name),
        ("method.version", &results.method.version),
        ("campaign", &results.campaign),
        ("profile", &results.profile),
    ] {
        rb2_protocol::body::check_name(s)
            .map_err(|why| crate::error::LabError::Results { field: what, why })?;
    }
    Ok(results)
}

#[cfg(test)]
#[allow(clippy::unwrap_used, clippy::expect_used, clippy::indexing_slicing)]
mod tests {
    use super::*;
    use crate::db::Store;
    use rb2_protocol::author::{BaselinePreset, baseline_descriptor};
    use rb2_protocol::results::{MethodInfo, TrialResult};
    use rb2_protocol::sample::{SampleFederation, T0};
    use rb2_protocol::task::{Split, Task};

    fn identity(code: u8, config: u8, weights: u8) -> MethodIdentity {
        MethodIdentity {
            code_hash: Digest([code; 32]),
            config_hash: Digest([config; 32]),
            weights_hash: Digest([weights; 32]),
        }
    }

    fn results(name: &str, version: &str, id: MethodIdentity) -> EvalResults {
        EvalResults {
            task: Task::Zipping,
            protocol_version: 1,
            method: MethodInfo::new(name, version, id),
            campaign: "c1".into(),
            profile: "lab-a".into(),
            seed: 1,
            trials: vec![TrialResult {
                object: 0,
                position: 0,
                split: Split::Test,
                metric: 1.0,
                success: true,
            }],
        }
    }

    fn eval_run(bodies: &[Body]) -> &EvalRun {
        match bodies.last() {
            Some(Body::EvalRun(e)) => e,
            other => panic!("expected an EvalRun last, got {other:?}"),
        }
    }

    fn weights_param(run: &EvalRun) -> &str {
        &run.params
            .iter()
            .find(|p| p.key == WEIGHTS_PARAM)
            .expect("the weights that ran are recorded")
            .value
    }

    #[test]
    fn a_genesis_baseline_counts_only_with_its_code_and_config() {
        let fed = SampleFederation::new();
        let ledger = Ledger::new(&fed.genesis_record).unwrap();
        let b = baseline_descriptor("BC-Closed", BaselinePreset::Cpu).unwrap();
        // The federation's recipe, weights of this lab's own training: the baseline itself.
        let ran = MethodIdentity {
            code_hash: b.code_hash,
            config_hash: b.config_hash,
            weights_hash: Digest([9; 32]),
        };
        let bodies = bodies_for(&results("BC-Closed", "anything", ran), &ledger).unwrap();
        assert_eq!(bodies.len(), 1, "no MethodRegister for a genesis baseline");
        let run = eval_run(&bodies);
        assert_eq!(run.method, b.id());
        assert_eq!(weights_param(run), Digest([9; 32]).to_hex());

        // The same name with the paper's recipe (another preset), or other code: refused.
        let rb2 = baseline_descriptor("BC-Closed", BaselinePreset::Rb2).unwrap();
        for other in [
            MethodIdentity {
                code_hash: rb2.code_hash,
                config_hash: rb2.config_hash,
                weights_hash: Digest([9; 32]),
            },
            MethodIdentity {
                code_hash: b.code_hash,
                ..identity(0, 1, 9)
            },
            identity(1, 2, 3),
        ] {
            let err = bodies_for(&results("BC-Closed", "1", other), &ledger).unwrap_err();
            assert!(
                matches!(&err, IdentityError::NotTheBaseline(m) if m.name == "BC-Closed"),
                "{err}"
            );
            assert!(err.to_string().contains(&b.code_hash.to_hex()), "{err}");
        }
    }

    #[test]
    fn a_verifiers_rerun_with_its_own_weights_is_the_proposers_method() {
        let fed = SampleFederation::new();
        let dir = tempfile::tempdir().unwrap();
        let store = Store::open(&dir.path().join("s.redb")).unwrap();
        let mut ledger = Ledger::new(&fed.genesis_record).unwrap();
        let (mut a, cert) = fed.lab(10, "org-a");

        // Lab A proposes a new method: registered with A's hashes, weights included.
        let proposed = results("DiffusionPolicy", "2.0", identity(1, 2, 3));
        let bodies = bodies_for(&proposed, &ledger).unwrap();
        let Some(Body::MethodRegister(reg)) = bodies.first().cloned() else {
            panic!("a new method is registered first: {bodies:?}");
        };
        assert_eq!(reg.method.identity(), proposed.method.identity());
        let mut raw = vec![cert.bytes().to_vec()];
        for (i, body) in bodies.into_iter().enumerate() {
            raw.push(
                a.append(body, T0 + 2_000 + i as u64)
                    .unwrap()
                    .bytes()
                    .to_vec(),
            );
        }
        let report = ledger.ingest(&store, raw).unwrap();
        assert!(report.rejected.is_empty(), "{:?}", report.rejected);
        let method = reg.method.id();

        // Lab B re-runs the same code and recipe with weights it trained itself.
        let rerun = results("DiffusionPolicy", "2.0", identity(1, 2, 4));
        let bodies = bodies_for(&rerun, &ledger).unwrap();
        assert_eq!(bodies.len(), 1, "no second registration");
        let run = eval_run(&bodies);
        assert_eq!(run.method, method);
        assert_eq!(weights_param(run), Digest([4; 32]).to_hex());

        // Other code or another recipe under the same label is refused, not merged.
        for other in [identity(7, 2, 3), identity(1, 7, 3)] {
            let err = bodies_for(&results("DiffusionPolicy", "2.0", other), &ledger).unwrap_err();
            assert!(matches!(err, IdentityError::OtherCode(_)), "{err}");
        }
        // A new version of it is a new method.
        let bodies = bodies_for(
            &results("DiffusionPolicy", "2.1", identity(7, 2, 3)),
            &ledger,
        )
        .unwrap();
        assert!(matches!(bodies[0], Body::MethodRegister(_)));
    }
}
