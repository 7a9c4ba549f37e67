//! Trained checkpoints as [`rb2_robot::policy::Policy`]s.
//!
//! Every policy sees only the camera frame (and, for NDP, the joints it starts the DMP from)
//! — never privileged state. Frames are resized to the preset's input size and normalised as
//! in training, without augmentation; outputs are de-normalised with the checkpoint's
//! statistics. BC-Open and NDP plan once, at the first observation, and play the plan;
//! BC-Closed acts per step; BC-LSTM carries (h, c) through the episode and drops it at reset;
//! MOReL plans with MPPI every step (see `planner`), its noise seeded by the episode seed.

use std::path::Path;

use rand_chacha::ChaCha8Rng;
use rand_core::SeedableRng;
use rb2_protocol::task::Task;
use rb2_robot::env::{Action, Observation};
use rb2_robot::franka;
use rb2_robot::policy::{EpisodeContext, PlanPlayer, Policy, PolicyError};
use tch::nn::LSTMState;
use tch::{Device, Kind, Tensor};

use crate::checkpoint::Checkpoint;
use crate::data::image;
use crate::data::norm::NormStats;
use crate::device::DeviceChoice;
use crate::error::BaselineError;
use crate::identity::MethodIdentity;
use crate::method::Method;
use crate::model::{DOF, Model};

/// Loads the checkpoint `dir` (a checkpoint directory or a training output directory) as a
/// policy on the best device (`--policy ckpt:DIR`).
pub fn load_checkpoint_policy(dir: &Path) -> Result<Box<dyn Policy>, BaselineError> {
    Ok(Box::new(CheckpointPolicy::load(dir, DeviceChoice::Auto)?))
}

enum Run {
    Idle,
    Planned(PlanPlayer),
    Closed,
    Lstm(Option<LSTMState>),
    Morel {
        plan: Option<Tensor>,
        rng: Box<ChaCha8Rng>,
    },
}

/// A trained baseline.
pub struct CheckpointPolicy {
    dir: std::path::PathBuf,
    model: Model,
    norm: NormStats,
    identity: MethodIdentity,
    run: Run,
    /// MOReL's planner tensors, built once at load.
    planner: Option<crate::planner::Planner>,
}

impl CheckpointPolicy {
    /// Opens, verifies and loads `dir` on `device`.
    pub fn load(dir: &Path, device: DeviceChoice) -> Result<CheckpointPolicy, BaselineError> {
        let device = device.resolve()?;
        let ck = Checkpoint::open(dir)?;
        if !ck.spec.method.is_policy() {
            return Err(BaselineError::CheckpointMethod {
                path: ck.dir.clone(),
                found: ck.spec.method,
                expected: "a policy (bc-open, ndp, bc-closed, bc-lstm or morel)".into(),
            });
        }
        if ck.spec.method == Method::Morel && ck.norm.morel.is_none() {
            return Err(BaselineError::CheckpointCorrupt {
                path: ck.dir.clone(),
                reason: "a MOReL checkpoint without its model statistics".into(),
            });
        }
        // Deliberately the training preset's thread count (one at `cpu`/`tiny`): libtorch's
        // default of every core made a BC-Closed evaluation 20× slower beside other work.
        if ck.spec.config.threads > 0 {
            tch::set_num_threads(ck.spec.config.threads);
        }
        let model = ck.load_model(device)?;
        let planner = match (&model.morel, &ck.norm.morel) {
            (Some(parts), Some(st)) => Some(crate::planner::Planner::new(parts, st, device)),
            _ => None,
        };
        Ok(CheckpointPolicy {
            planner,
            dir: ck.dir.clone(),
            model,
            identity: ck.identity(),
            norm: ck.norm,
            run: Run::Idle,
        })
    }

    pub fn method(&self) -> Method {
        self.model.spec.method
    }

    pub fn task(&self) -> Task {
        self.model.spec.task
    }

    pub fn device(&self) -> Device {
        self.model.device
    }

    fn features(&self, obs: &Observation) -> Tensor {
        let e = &self.model.spec.config.encoder;
        let x = image::observation(
            &obs.image.rgb,
            obs.image.height,
            obs.image.width,
            e.height,
            e.width,
            self.model.device,
        );
        self.model.features(&x)
    }

    /// Normalised `[N, 7]` → joint targets (rad), clamped to the joint limits.
    fn denorm(&self, t: &Tensor) -> Vec<[f64; 7]> {
        let flat: Vec<f64> =
            Vec::try_from(t.to_device(Device::Cpu).to_kind(Kind::Double).reshape([-1]))
                .unwrap_or_default();
        flat.chunks_exact(7)
            .map(|r| {
                let v = self.norm.action.invert(r);
                franka::clamp_to_limits(&std::array::from_fn(|j| v[j]))
            })
            .collect()
    }

    fn fail(&self, msg: impl Into<String>) -> PolicyError {
        PolicyError::failed(self.method().name(), BaselineError::Config(msg.into()))
    }

    fn step(&mut self, obs: &Observation) -> Result<[f64; 7], PolicyError> {
        let method = self.method();
        match &self.run {
            Run::Idle => Err(PolicyError::NotReset(method.name().into())),
            Run::Planned(p) => Ok(p.at(obs.step)),
            Run::Closed => {
                let f = self.features(obs);
                let out = self.model.bc(&f).ok_or_else(|| self.fail("no BC head"))?;
                self.denorm(&out)
                    .first()
                    .copied()
                    .ok_or_else(|| self.fail("empty output"))
            }
            Run::Lstm(_) => {
                let f = self.features(obs).unsqueeze(1);
                let prev = match &mut self.run {
                    Run::Lstm(s) => s.take(),
                    _ => None,
                };
                let (y, s) = self
                    .model
                    .lstm(&f, prev.as_ref())
                    .ok_or_else(|| self.fail("no LSTM head"))?;
                self.run = Run::Lstm(Some(s));
                let out = self.denorm(&y.reshape([-1, DOF]));
                out.first()
                    .copied()
                    .ok_or_else(|| self.fail("empty output"))
            }
            Run::Morel { .. } => self.morel_step(obs),
        }
    }

    fn morel_step(&mut self, obs: &Observation) -> Result<[f64; 7], PolicyError> {
        let f = self.features(obs);
        let bc = self.model.bc(&f).ok_or_else(|| self.fail("no BC head"))?;
        let dev = self.model.device;
        let q = self.norm.joints.apply(&obs.joint_positions);
        let qt =
            Tensor::from_slice(&q.iter().map(|v| *v as f32).collect::<Vec<_>>()).to_device(dev);
        let s0 = Tensor::cat(&[qt, f.squeeze_dim(0)], 0);
        let cfg = self.model.spec.config.morel.clone();
        let (parts, planner) = match (&self.model.morel, &self.planner) {
            (Some(p), Some(s)) => (p, s),
            _ => return Err(self.fail("MOReL parts missing")),
        };
        let Run::Morel { plan, rng } = &mut self.run else {
            return Err(PolicyError::NotReset("morel".into()));
        };
        let h = cfg.horizon as i64;
        let nominal = match plan.take() {
            None => bc.reshape([1, DOF]).repeat([h, 1]),
            Some(p) => {
                let shifted = Tensor::cat(&[p.narrow(0, 1, h - 1), p.narrow(0, h - 1, 1)], 0);
                Tensor::cat(&[bc.reshape([1, DOF]), shifted.narrow(0, 1, h - 1)], 0)
            }
        };
        let new = planner.plan(parts, &cfg, &s0, &nominal, rng);
        let first = new.narrow(0, 0, 1);
        *plan = Some(new);
        let out = self.denorm(&first);
        out.first()
            .copied()
            .ok_or_else(|| self.fail("empty output"))
    }
}

impl Policy for CheckpointPolicy {
    fn name(&self) -> &str {
        self.method().name()
    }

    fn identity(&self) -> MethodIdentity {
        self.identity
    }

    fn reset(&mut self, ctx: &EpisodeContext<'_>) -> Result<(), PolicyError> {
        if ctx.instance.task != self.task() {
            return Err(PolicyError::failed(
                self.name(),
                BaselineError::CheckpointTask {
                    path: self.dir.clone(),
                    found: self.task(),
                    expected: ctx.instance.task,
                },
            ));
        }
        self.run = match self.method() {
            Method::BcOpen | Method::Ndp => Run::Planned(PlanPlayer::default()),
            Method::BcClosed | Method::Pose => Run::Closed,
            Method::BcLstm => Run::Lstm(None),
            Method::Morel => Run::Morel {
                plan: None,
                rng: Box::new(ChaCha8Rng::seed_from_u64(ctx.seed)),
            },
        };
        Ok(())
    }

    fn act(&mut self, obs: &Observation) -> Result<Action, PolicyError> {
        let open = matches!(self.run, Run::Planned(ref p) if p.is_empty());
        if open {
            // Open loop: plan once, from the first observation.
            let plan = tch::no_grad(|| -> Result<Vec<[f64; 7]>, PolicyError> {
                let f = self.features(obs);
                if self.method() == Method::Ndp {
                    let q0 = Tensor::from_slice(&obs.joint_positions.map(|v| v as f32))
                        .to_device(self.model.device)
                        .reshape([1, DOF]);
                    let traj = self
                        .model
                        .ndp(&f, &q0)
                        .ok_or_else(|| self.fail("no NDP head"))?;
                    let flat: Vec<f64> = Vec::try_from(
                        traj.to_device(Device::Cpu)
                            .to_kind(Kind::Double)
                            .reshape([-1]),
                    )
                    .unwrap_or_default();
                    Ok(flat
                        .chunks_exact(7)
                        .map(|r| franka::clamp_to_limits(&std::array::from_fn(|j| r[j])))
                        .collect())
                } else {
                    let out = self.model.bc(&f).ok_or_else(|| self.fail("no BC head"))?;
                    Ok(self.denorm(&out.reshape([-1, DOF])))
                }
            })?;
            self.run = Run::Planned(PlanPlayer::new(plan, obs.joint_positions));
        }
        let q = tch::no_grad(|| self.step(obs))?;
        Ok(Action { joint_targets: q })
    }
}
