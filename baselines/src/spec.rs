//! Every `--policy` form in one place: `expert`, `replay:DIR` (rb2-robot's built-ins),
//! `ckpt:DIR` (a trained baseline) and `torchscript:FILE` (an external method).

use std::path::Path;

use rb2_protocol::task::Task;
use rb2_robot::campaign::PolicySpec;
use rb2_robot::policy::Policy;

use crate::device::DeviceChoice;
use crate::error::BaselineError;
use crate::policy::CheckpointPolicy;
use crate::torchscript::TorchScriptPolicy;

/// Builds the policy `spec` names for episodes of `task` on `device`; a TorchScript module
/// is probed at the evaluation's image size `(height, width)`.
pub fn parse_policy(
    spec: &str,
    task: Task,
    device: DeviceChoice,
    (height, width): (u32, u32),
) -> Result<Box<dyn Policy>, BaselineError> {
    if let Some(dir) = spec.strip_prefix("ckpt:").filter(|d| !d.is_empty()) {
        let p = CheckpointPolicy::load(Path::new(dir), device)?;
        if p.task() != task {
            return Err(BaselineError::CheckpointTask {
                path: dir.into(),
                found: p.task(),
                expected: task,
            });
        }
        return Ok(Box::new(p));
    }
    if let Some(file) = spec.strip_prefix("torchscript:").filter(|d| !d.is_empty()) {
        let p = TorchScriptPolicy::load_probed(
            Path::new(file),
            device,
            (i64::from(height), i64::from(width)),
        )?;
        return Ok(Box::new(p));
    }
    let builtin = PolicySpec::parse(spec).ok_or_else(|| {
        BaselineError::Config(format!(
            "unknown policy {spec:?}: expected expert, replay:DIR, ckpt:DIR or torchscript:FILE"
        ))
    })?;
    builtin
        .build(task)
        .map_err(|e| BaselineError::Config(e.to_string()))
}
