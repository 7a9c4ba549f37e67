//! External methods as TorchScript modules (`--policy torchscript:FILE`).
//!
//! The I/O contract (version [`CONTRACT_VERSION`], documented in `baselines/README.md`):
//! `forward(image, joints)` with `image` float32 `[1, 3, H, W]` RGB in [0, 1] at the
//! environment's resolution (not normalised, not resized: the module does its own
//! preprocessing) and `joints` float32 `[1, 7]` joint positions (rad). It returns float32
//! (or float64) joint-position targets (rad): `[1, 7]` for a closed-loop policy, called every
//! step; `[1, T, 7]` for an open-loop one, called once on the first observation and played
//! (the last target held past T). A module that keeps recurrent state in its attributes
//! exports a no-argument `reset()` method, called at every episode start.
//!
//! The module is probed when it is loaded (zeros at the probe size); a module that cannot
//! take the two inputs, returns another shape or kind, or non-finite numbers is refused with
//! [`BaselineError::TorchScriptSignature`].

use std::path::{Path, PathBuf};

use rb2_robot::env::{Action, Observation};
use rb2_robot::franka;
use rb2_robot::policy::{EpisodeContext, PlanPlayer, Policy, PolicyError};
use tch::{CModule, Device, Kind, Tensor};

use crate::device::DeviceChoice;
use crate::error::BaselineError;
use crate::identity::MethodIdentity;

pub const CONTRACT_VERSION: &str = "1";
/// Probe image size (rows, columns): RB2's 120×160.
pub const PROBE_SIZE: (i64, i64) = (120, 160);

/// A TorchScript module following the contract.
pub struct TorchScriptPolicy {
    module: CModule,
    path: PathBuf,
    device: Device,
    open_loop: bool,
    recurrent: bool,
    plan: Option<PlanPlayer>,
    name: String,
    identity: MethodIdentity,
}

fn signature(path: &Path, reason: impl Into<String>) -> BaselineError {
    BaselineError::TorchScriptSignature {
        path: path.to_path_buf(),
        reason: reason.into(),
    }
}

impl TorchScriptPolicy {
    /// Loads and probes `path` at RB2's image size.
    pub fn load(path: &Path, device: DeviceChoice) -> Result<TorchScriptPolicy, BaselineError> {
        Self::load_probed(path, device, PROBE_SIZE)
    }

    /// Loads and probes `path` with `(height, width)` zero images.
    pub fn load_probed(
        path: &Path,
        device: DeviceChoice,
        (h, w): (i64, i64),
    ) -> Result<TorchScriptPolicy, BaselineError> {
        let device = device.resolve()?;
        if !path.is_file() {
            return Err(BaselineError::Io {
                path: path.to_path_buf(),
                source: std::io::Error::new(std::io::ErrorKind::NotFound, "no such file"),
            });
        }
        // Read once: the bytes hashed into the identity are the bytes loaded, even if the
        // file is replaced while this runs.
        let bytes = std::fs::read(path).map_err(crate::error::io(path))?;
        let identity = crate::identity::torchscript_bytes_identity(&bytes);
        let mut module = CModule::load_data_on_device(&mut bytes.as_slice(), device)
            .map_err(|e| signature(path, format!("not a loadable TorchScript module: {e}")))?;
        module.set_eval();
        let img = Tensor::zeros([1, 3, h, w], (Kind::Float, device));
        let q = Tensor::zeros([1, 7], (Kind::Float, device));
        let out = tch::no_grad(|| module.forward_ts(&[&img, &q])).map_err(|e| {
            signature(
                path,
                format!("forward(image f32[1,3,{h},{w}], joints f32[1,7]) failed: {e}"),
            )
        })?;
        let open_loop = check_output(path, &out)?;
        let recurrent = tch::no_grad(|| module.method_is::<tch::IValue>("reset", &[])).is_ok();
        let name = path
            .file_stem()
            .map(|s| s.to_string_lossy().into_owned())
            .unwrap_or_else(|| "torchscript".into());
        Ok(TorchScriptPolicy {
            module,
            path: path.to_path_buf(),
            device,
            open_loop,
            recurrent,
            plan: None,
            name,
            identity,
        })
    }

    pub fn is_open_loop(&self) -> bool {
        self.open_loop
    }

    pub fn is_recurrent(&self) -> bool {
        self.recurrent
    }

    fn forward(&self, obs: &Observation) -> Result<Vec<[f64; 7]>, BaselineError> {
        let (h, w) = (i64::from(obs.image.height), i64::from(obs.image.width));
        let img = crate::data::image::to_unit(
            &crate::data::image::frames_u8(&obs.image.rgb, 1, h, w),
            self.device,
        );
        let q = Tensor::from_slice(&obs.joint_positions.map(|v| v as f32))
            .to_device(self.device)
            .reshape([1, 7]);
        let out = tch::no_grad(|| self.module.forward_ts(&[&img, &q]))
            .map_err(|e| signature(&self.path, format!("forward failed: {e}")))?;
        let open = check_output(&self.path, &out)?;
        if open != self.open_loop {
            return Err(signature(
                &self.path,
                "output switched between [1,7] and [1,T,7]",
            ));
        }
        let flat: Vec<f64> = Vec::try_from(
            out.to_device(Device::Cpu)
                .to_kind(Kind::Double)
                .reshape([-1]),
        )
        .map_err(BaselineError::from)?;
        Ok(flat
            .chunks_exact(7)
            .map(|r| franka::clamp_to_limits(&std::array::from_fn(|j| r[j])))
            .collect())
    }
}

/// Checks an output's kind, shape and values; true for an open-loop plan.
fn check_output(path: &Path, out: &Tensor) -> Result<bool, BaselineError> {
    if !matches!(out.kind(), Kind::Float | Kind::Double) {
        return Err(signature(
            path,
            format!("output kind {:?}, expected float32", out.kind()),
        ));
    }
    let s = out.size();
    let open = match s.as_slice() {
        [1, 7] => false,
        [1, t, 7] if *t >= 1 => true,
        _ => {
            return Err(signature(
                path,
                format!("output shape {s:?}, expected [1, 7] or [1, T, 7]"),
            ));
        }
    };
    let finite = out.isfinite().all().int64_value(&[]) == 1;
    if !finite {
        return Err(signature(path, "output has non-finite values"));
    }
    Ok(open)
}

impl Policy for TorchScriptPolicy {
    fn name(&self) -> &str {
        &self.name
    }

    fn identity(&self) -> MethodIdentity {
        self.identity
    }

    fn reset(&mut self, _ctx: &EpisodeContext<'_>) -> Result<(), PolicyError> {
        self.plan = None;
        if self.recurrent {
            tch::no_grad(|| self.module.method_is::<tch::IValue>("reset", &[]))
                .map_err(|e| PolicyError::failed(self.name.clone(), BaselineError::Torch(e)))?;
        }
        Ok(())
    }

    fn act(&mut self, obs: &Observation) -> Result<Action, PolicyError> {
        let wrap = |e: BaselineError| PolicyError::failed(self.name.clone(), e);
        if self.open_loop {
            if self.plan.is_none() {
                let plan = self.forward(obs).map_err(wrap)?;
                self.plan = Some(PlanPlayer::new(plan, obs.joint_positions));
            }
            let q = self
                .plan
                .as_ref()
                .map_or(obs.joint_positions, |p| p.at(obs.step));
            return Ok(Action { joint_targets: q });
        }
        let q = self
            .forward(obs)
            .map_err(wrap)?
            .first()
            .copied()
            .unwrap_or(obs.joint_positions);
        Ok(Action { joint_targets: q })
    }
}
