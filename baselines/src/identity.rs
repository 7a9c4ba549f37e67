//! A method's identity (DESIGN §9): code hash + config hash + weights hash, each the hash of
//! what actually ran.
//!
//! - code: BLAKE3 of "rb2-baselines", the crate version, the hash of this crate's sources
//!   (computed by build.rs), the method and the preset name; for a TorchScript module, the
//!   BLAKE3 of the file (its code and weights are one artefact).
//! - config: BLAKE3 of the canonical JSON of the training configuration plus method and
//!   task; for TorchScript, of the I/O contract version it was run under.
//! - weights: BLAKE3 of the checkpoint's `weights.safetensors`; for TorchScript, of the file.
//!
//! A verifying lab's re-run matches code and config; its weights may be its own.

use std::path::Path;

use rb2_protocol::task::Task;
use serde::Serialize;

use crate::checkpoint::Checkpoint;
use crate::config::TrainConfig;
use crate::error::{BaselineError, io};
use crate::method::Method;

/// Version of the baselines' training and inference code, bumped by hand on behavioural
/// changes the source hash would also catch.
pub const IMPLEMENTATION_VERSION: &str = "1";
/// This build's source hash.
pub const SOURCE_HASH: &str = env!("RB2_BASELINES_SOURCE_HASH");

/// The three hashes, hex.
#[derive(Debug, Clone, PartialEq, Eq, Serialize)]
pub struct MethodIdentity {
    pub code_hash: String,
    pub config_hash: String,
    pub weights_hash: String,
}

fn hex(parts: &[&[u8]]) -> String {
    let mut h = blake3::Hasher::new();
    for p in parts {
        h.update(&(p.len() as u64).to_le_bytes());
        h.update(p);
    }
    h.finalize().to_hex().to_string()
}

/// Code hash of `method` trained with `preset` by this build.
pub fn code_hash(method: Method, preset: &str) -> String {
    hex(&[
        b"rb2-baselines code",
        env!("CARGO_PKG_VERSION").as_bytes(),
        IMPLEMENTATION_VERSION.as_bytes(),
        SOURCE_HASH.as_bytes(),
        method.name().as_bytes(),
        preset.as_bytes(),
    ])
}

/// Config hash of a training run.
pub fn config_hash(method: Method, task: Task, config: &TrainConfig) -> String {
    hex(&[
        b"rb2-baselines config",
        method.name().as_bytes(),
        task.name().as_bytes(),
        config.canonical_json().as_bytes(),
    ])
}

/// The identity of a checkpoint (the code and config it was trained with, its weights).
pub fn checkpoint_identity(dir: &Path) -> Result<MethodIdentity, BaselineError> {
    let c = Checkpoint::open(dir)?;
    Ok(MethodIdentity {
        code_hash: c.meta.code_hash,
        config_hash: c.meta.config_hash,
        weights_hash: c.weights_hash,
    })
}

/// The identity of a TorchScript policy file.
pub fn torchscript_identity(file: &Path) -> Result<MethodIdentity, BaselineError> {
    let bytes = std::fs::read(file).map_err(io(file))?;
    let h = blake3::hash(&bytes).to_hex().to_string();
    Ok(MethodIdentity {
        code_hash: h.clone(),
        config_hash: hex(&[
            b"rb2-baselines torchscript contract",
            crate::torchscript::CONTRACT_VERSION.as_bytes(),
        ]),
        weights_hash: h,
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn hashes_separate_methods_presets_and_configs() {
        assert_ne!(code_hash(Method::Ndp, "cpu"), code_hash(Method::Ndp, "rb2"));
        assert_ne!(
            code_hash(Method::Ndp, "cpu"),
            code_hash(Method::BcOpen, "cpu")
        );
        let c = TrainConfig::tiny();
        let mut d = c.clone();
        d.bc_closed.lr *= 2.0;
        assert_ne!(
            config_hash(Method::BcClosed, Task::Zipping, &c),
            config_hash(Method::BcClosed, Task::Zipping, &d)
        );
        assert_eq!(
            config_hash(Method::BcClosed, Task::Zipping, &c),
            config_hash(Method::BcClosed, Task::Zipping, &c.clone())
        );
        assert_eq!(SOURCE_HASH.len(), 32);
    }
}
