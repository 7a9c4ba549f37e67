//! Every `--policy` form in one place: `expert`, `replay:DIR` (rb2-robot's built-ins),
//! `ckpt:DIR` (a trained baseline) and `torchscript:FILE` (an external method).

use std::path::Path;

use rb2_protocol::task::Task;
use rb2_robot::campaign::PolicySpec;
use rb2_robot::policy::Policy;

use crate::device::DeviceChoice;
use crate::error::BaselineError;
use crate::identity::{MethodIdentity, checkpoint_identity, torchscript_identity};
use crate::policy::CheckpointPolicy;
use crate::torchscript::TorchScriptPolicy;

/// A policy ready to run, with the identity of what runs (None for the built-ins).
pub struct LoadedPolicy {
    pub policy: Box<dyn Policy>,
    pub identity: Option<MethodIdentity>,
}

/// Builds the policy `spec` names for episodes of `task` on `device`; a TorchScript module
/// is probed at the evaluation's image size `(height, width)`.
pub fn parse_policy(
    spec: &str,
    task: Task,
    device: DeviceChoice,
    (height, width): (u32, u32),
) -> Result<LoadedPolicy, BaselineError> {
    if let Some(dir) = spec.strip_prefix("ckpt:").filter(|d| !d.is_empty()) {
        let p = CheckpointPolicy::load(Path::new(dir), device)?;
        if p.task() != task {
            return Err(BaselineError::CheckpointTask {
                path: dir.into(),
                found: p.task(),
                expected: task,
            });
        }
        return Ok(LoadedPolicy {
            identity: Some(checkpoint_identity(Path::new(dir))?),
            policy: Box::new(p),
        });
    }
    if let Some(file) = spec.strip_prefix("torchscript:").filter(|d| !d.is_empty()) {
        let p = TorchScriptPolicy::load_probed(
            Path::new(file),
            device,
            (i64::from(height), i64::from(width)),
        )?;
        return Ok(LoadedPolicy {
            identity: Some(torchscript_identity(Path::new(file))?),
            policy: Box::new(p),
        });
    }
    let builtin = PolicySpec::parse(spec).ok_or_else(|| {
        BaselineError::Config(format!(
            "unknown policy {spec:?}: expected expert, replay:DIR, ckpt:DIR or torchscript:FILE"
        ))
    })?;
    let policy = builtin
        .build(task)
        .map_err(|e| BaselineError::Config(e.to_string()))?;
    Ok(LoadedPolicy {
        policy,
        identity: None,
    })
}
