//! Synthetic trial results: a seeded per-method skill model, for tests and benchmarks that
//! need many results files quickly. It is test data, not a benchmark: nothing in `rb2 demo`
//! or on a real board comes from it. A method's skill plus noise gives each trial's metric.

use rand::{Rng, SeedableRng};
use rb2_protocol::author::{BaselinePreset, baseline_descriptor};
use rb2_protocol::ids::Digest;
use rb2_protocol::results::{EvalResults, MethodIdentity, MethodInfo, TrialResult};
use rb2_protocol::task::{MetricKind, Split, Task};

/// Trial results of `method` at one lab: the protocol's full test set, each trial's metric
/// drawn around `skill` with a deterministic pseudo-random wobble from `seed`.
pub fn synthetic_results(
    task: Task,
    method: &str,
    skill: f64,
    seed: u64,
    campaign: &str,
) -> EvalResults {
    let protocol = task.protocol();
    let threshold = f64::from(protocol.metric.success_threshold_ppm) / 1e6;
    let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(seed);
    let mut uniform = move || rng.r#gen::<f64>();
    let trials = protocol
        .instances(Split::Test, seed)
        .iter()
        .map(|inst| {
            let raw = (skill + (uniform() - 0.5) * 0.4).clamp(0.0, 1.0);
            let metric = match protocol.metric.kind {
                MetricKind::Binary => f64::from(u8::from(uniform() < raw)),
                MetricKind::Fraction => (raw * 1e4).round() / 1e4,
            };
            TrialResult {
                object: inst.object.id,
                position: inst.position.id,
                split: Split::Test,
                metric,
                success: metric >= threshold,
            }
        })
        .collect();
    EvalResults {
        task,
        protocol_version: protocol.version,
        method: MethodInfo::new(method, "1.0.0", synthetic_identity(method)),
        campaign: campaign.into(),
        profile: "lab-a".into(),
        seed,
        trials,
    }
}

/// The identity the model's results claim: for a baseline's name, the dev federation's
/// genesis baseline (the `cpu` recipe), so tests can post results the board counts as the
/// baselines'; otherwise hashes derived from the name.
fn synthetic_identity(method: &str) -> MethodIdentity {
    if let Some(b) = baseline_descriptor(method, BaselinePreset::Cpu) {
        return MethodIdentity {
            code_hash: b.code_hash,
            config_hash: b.config_hash,
            weights_hash: Digest(*blake3::hash(format!("rb2-demo/{method}").as_bytes()).as_bytes()),
        };
    }
    let d = |what: &str| {
        Digest(*blake3::hash(format!("rb2-demo/{what}/{method}").as_bytes()).as_bytes())
    };
    MethodIdentity {
        code_hash: d("code"),
        config_hash: d("config"),
        weights_hash: d("weights"),
    }
}
