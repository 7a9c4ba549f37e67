//! A method's identity (DESIGN §9, SPEC § Results file): code hash + config hash + weights
//! hash, each the hash of what actually ran.
//!
//! - code: BLAKE3 of "rb2-baselines code", [`IMPLEMENTATION_VERSION`], the method and the
//!   preset name; for a TorchScript module, the BLAKE3 of the file (its code and weights are
//!   one artefact).
//! - config: BLAKE3 of the training *recipe*: the canonical JSON of the configuration without
//!   its execution details (thread count, checkpoint interval). The task is not part of it:
//!   one method is one recipe on all four tasks, so the overall board ranks it once. For
//!   TorchScript, the I/O contract version it was run under.
//! - weights: BLAKE3 of the checkpoint's `weights.safetensors`; for TorchScript, of the file.
//!
//! A verifying lab's re-run matches code and config; its weights may be its own. The genesis
//! names the five baselines by their code and config hashes at one preset; those are shipped
//! as constants in `rb2_protocol::author` (the federation-only build has no libtorch to
//! compute them) and a test here checks they are what this code computes.

use std::path::Path;

use rb2_protocol::ids::Digest;
pub use rb2_protocol::results::MethodIdentity;

use crate::checkpoint::Checkpoint;
use crate::config::TrainConfig;
use crate::error::{BaselineError, io};
use crate::method::Method;

/// Version of the baselines' training and inference code. Bump it with every change that
/// changes what a trained policy does: it is the implementation part of the code hash, so
/// federations then treat the new code as a new method (and ship new genesis constants).
pub const IMPLEMENTATION_VERSION: &str = "1";

fn digest(parts: &[&[u8]]) -> Digest {
    let mut h = blake3::Hasher::new();
    for p in parts {
        h.update(&(p.len() as u64).to_le_bytes());
        h.update(p);
    }
    Digest(*h.finalize().as_bytes())
}

/// Code hash of `method` trained with `preset` by this implementation.
pub fn code_hash(method: Method, preset: &str) -> Digest {
    digest(&[
        b"rb2-baselines code",
        IMPLEMENTATION_VERSION.as_bytes(),
        method.name().as_bytes(),
        preset.as_bytes(),
    ])
}

/// Config hash of a training recipe (what is trained, not how fast: threads and the
/// checkpoint interval are left out).
pub fn config_hash(config: &TrainConfig) -> Digest {
    let mut recipe = config.clone();
    recipe.threads = 0;
    recipe.checkpoint_every = 0;
    digest(&[b"rb2-baselines config", recipe.canonical_json().as_bytes()])
}

/// The identity of a checkpoint (the code and config it was trained with, its weights).
pub fn checkpoint_identity(dir: &Path) -> Result<MethodIdentity, BaselineError> {
    Ok(Checkpoint::open(dir)?.identity())
}

/// The identity of a TorchScript policy file.
pub fn torchscript_identity(file: &Path) -> Result<MethodIdentity, BaselineError> {
    Ok(torchscript_bytes_identity(
        &std::fs::read(file).map_err(io(file))?,
    ))
}

/// The identity of a TorchScript module's bytes.
pub fn torchscript_bytes_identity(bytes: &[u8]) -> MethodIdentity {
    let h = Digest(*blake3::hash(bytes).as_bytes());
    MethodIdentity {
        code_hash: h,
        config_hash: digest(&[
            b"rb2-baselines torchscript contract",
            crate::torchscript::CONTRACT_VERSION.as_bytes(),
        ]),
        weights_hash: h,
    }
}

/// The genesis name of a baseline (`BC-Closed` for `bc-closed`); None for the pose
/// pre-training, which is not a method.
pub fn genesis_name(method: Method) -> Option<&'static str> {
    match method {
        Method::Pose => None,
        Method::BcOpen => Some("BC-Open"),
        Method::Ndp => Some("NDP"),
        Method::BcClosed => Some("BC-Closed"),
        Method::BcLstm => Some("BC-LSTM"),
        Method::Morel => Some("MOReL"),
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::config::Preset;
    use rb2_protocol::author::{
        BASELINE_IMPLEMENTATION, BASELINES, BaselinePreset, baseline_descriptor,
    };

    #[test]
    fn hashes_separate_methods_presets_and_recipes_but_not_threads() {
        assert_ne!(code_hash(Method::Ndp, "cpu"), code_hash(Method::Ndp, "rb2"));
        assert_ne!(
            code_hash(Method::Ndp, "cpu"),
            code_hash(Method::BcOpen, "cpu")
        );
        let c = TrainConfig::tiny();
        let mut d = c.clone();
        d.bc_closed.lr *= 2.0;
        assert_ne!(config_hash(&c), config_hash(&d));
        let mut e = c.clone();
        e.threads = 7;
        e.checkpoint_every = 3;
        assert_eq!(config_hash(&c), config_hash(&e));
    }

    /// The genesis constants in rb2-protocol are what this implementation computes. When
    /// this fails after a deliberate change, bump `IMPLEMENTATION_VERSION`, paste the printed
    /// table into `rb2_protocol::author::BASELINE_HASHES`, and say so in the changelog: new
    /// federations will name the new code as their baselines.
    #[test]
    fn the_genesis_baselines_are_this_implementation() {
        let mut table = String::new();
        let mut mismatches = 0;
        for (preset, bp) in [
            (Preset::Rb2, BaselinePreset::Rb2),
            (Preset::Cpu, BaselinePreset::Cpu),
            (Preset::Tiny, BaselinePreset::Tiny),
        ] {
            assert_eq!(preset.name(), bp.name());
            assert_eq!(BASELINE_IMPLEMENTATION, IMPLEMENTATION_VERSION);
            let config = config_hash(&preset.config());
            for method in Method::ALL.into_iter().filter(|m| m.is_policy()) {
                let name = genesis_name(method).unwrap();
                assert!(BASELINES.contains(&name));
                let code = code_hash(method, preset.name());
                table.push_str(&format!(
                    "    (\"{name}\", \"{}\", \"{}\", \"{}\"),\n",
                    preset.name(),
                    code,
                    config
                ));
                match baseline_descriptor(name, bp) {
                    Some(d) if d.code_hash == code && d.config_hash == config => assert_eq!(
                        d.version,
                        format!("rb2-baselines-{IMPLEMENTATION_VERSION}/{}", preset.name())
                    ),
                    _ => mismatches += 1,
                }
            }
        }
        assert_eq!(
            mismatches, 0,
            "genesis constants are stale; the table is:\n{table}"
        );
    }
}
