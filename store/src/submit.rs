//! Turning a results file into signed records: `rb2 submit` and `POST /api/submit`.
//!
//! A results file (`rb2_protocol::results::EvalResults`, what `rb2 sim eval` writes) becomes
//! one `EvalRun`, preceded by a `MethodRegister` when nobody has registered the method yet
//! (the submitting lab becomes its proposer). Metrics become parts per million here, so no
//! float is ever signed.

use rb2_protocol::body::{Body, EvalRun, MethodDescriptor, MethodRegister, Param, Trial};
use rb2_protocol::ids::Digest;
use rb2_protocol::results::EvalResults;

use crate::ledger::Ledger;

/// The descriptor a results file names: a genesis baseline by name, otherwise a method
/// whose identity hashes are derived from its name and version.
pub fn descriptor_for(results: &EvalResults, ledger: &Ledger) -> MethodDescriptor {
    if let Some(b) = ledger
        .genesis()
        .baselines
        .iter()
        .find(|b| b.name == results.method.name)
    {
        return b.clone();
    }
    let d = |what: &str| {
        Digest(
            *blake3::hash(
                format!(
                    "rb2-submitted/{what}/{}/{}",
                    results.method.name, results.method.version
                )
                .as_bytes(),
            )
            .as_bytes(),
        )
    };
    MethodDescriptor {
        name: results.method.name.clone(),
        version: results.method.version.clone(),
        code_hash: d("code"),
        config_hash: d("config"),
        weights_hash: d("weights"),
    }
}

/// The bodies to append for `results`: maybe a MethodRegister, then the EvalRun.
pub fn bodies_for(results: &EvalResults, ledger: &Ledger) -> Vec<Body> {
    let method = descriptor_for(results, ledger);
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
    bodies.push(Body::EvalRun(EvalRun {
        task: results.task,
        protocol_version: results.protocol_version,
        method: method.id(),
        campaign: results.campaign.clone(),
        setup_hash: Digest(
            *blake3::hash(format!("rb2-profile/{}", results.profile).as_bytes()).as_bytes(),
        ),
        params: vec![Param {
            key: "profile".into(),
            value: results.profile.clone(),
        }],
        seed: results.seed,
        trials,
    }));
    bodies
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
