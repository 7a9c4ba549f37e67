//! The networks of every method, built from a [`ModelSpec`], and the forward passes training
//! and inference share.
//!
//! One [`Model`] holds the vision stack, a pose head (used by the pose pre-training, and kept
//! in every checkpoint so a policy's encoder provenance is visible), the method's head, and
//! for MOReL the dynamics ensemble and reward model in VarStores of their own (so each
//! training stage's optimiser sees only its own parameters).
//!
//! Heads (BASELINES.md):
//! - BC-Closed / BC-Open: Linear(F, hidden) (orthogonal, gain 1, zero bias) → Tanh →
//!   Linear(hidden, 7·H); H = 1 closed-loop, H = horizon open-loop. Outputs are normalised
//!   joint targets (per-joint mean/std of the training actions).
//! - NDP: Linear(F, (N+1)·7) (orthogonal, gain 5): goal g and forcing weights w in radians,
//!   integrated by the DMP from y₀ = the current joints.
//! - BC-LSTM: features → LSTM(F, hidden) → Linear(hidden, 7).
//! - MOReL: BC-Closed as the planner's seed; M residual MLPs (hidden, hidden) on the state
//!   `s = [normalised joints (7), encoder features (F)]` and normalised action; a reward MLP
//!   on s (logit of "the task is solved").

use rb2_protocol::task::Task;
use serde::{Deserialize, Serialize};
use tch::nn::{self, RNN};
use tch::{Device, Kind, Tensor};

use crate::config::TrainConfig;
use crate::method::Method;
use crate::nn::dmp::Dmp;
use crate::nn::encoder::Encoder;
use crate::nn::layers::{linear, orthogonal};

/// Joints of the arm.
pub const DOF: i64 = 7;

/// What a checkpoint's network is: enough to rebuild it before loading weights.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct ModelSpec {
    pub method: Method,
    pub task: Task,
    /// Actions per episode of the training data (BC-Open's and NDP's output length).
    pub horizon: usize,
    pub config: TrainConfig,
}

impl ModelSpec {
    /// MOReL's state width.
    pub fn state_dim(&self) -> i64 {
        DOF + self.config.encoder.features()
    }
}

/// Pose head: Linear(F, 16) → ReLU → Linear(16, 3, no bias) + a learnable bias.
#[derive(Debug)]
pub struct PoseHead {
    l1: nn::Linear,
    l2: nn::Linear,
    pub bias: Tensor,
}

impl PoseHead {
    fn new(p: nn::Path, f: i64) -> PoseHead {
        PoseHead {
            l1: linear(&p / "l1", f, 16, true),
            l2: linear(&p / "l2", 16, 3, false),
            bias: p.zeros("bias", &[3]),
        }
    }

    pub fn forward(&self, feat: &Tensor) -> Tensor {
        feat.apply(&self.l1).relu().apply(&self.l2) + &self.bias
    }
}

/// A two-hidden-layer ReLU MLP.
#[derive(Debug)]
pub struct Mlp {
    pub(crate) l1: nn::Linear,
    pub(crate) l2: nn::Linear,
    pub(crate) l3: nn::Linear,
}

impl Mlp {
    fn new(p: nn::Path, i: i64, h: i64, o: i64) -> Mlp {
        Mlp {
            l1: linear(&p / "l1", i, h, true),
            l2: linear(&p / "l2", h, h, true),
            l3: linear(&p / "l3", h, o, true),
        }
    }

    pub fn forward(&self, x: &Tensor) -> Tensor {
        x.apply(&self.l1)
            .relu()
            .apply(&self.l2)
            .relu()
            .apply(&self.l3)
    }
}

/// A method's head.
#[derive(Debug)]
pub enum Head {
    Bc {
        l1: nn::Linear,
        l2: nn::Linear,
        chunk: i64,
    },
    Ndp {
        l: nn::Linear,
        dmp: Dmp,
        basis: i64,
    },
    Lstm {
        lstm: nn::LSTM,
        out: nn::Linear,
    },
}

/// MOReL's learned model.
#[derive(Debug)]
pub struct MorelParts {
    pub vs_dyn: nn::VarStore,
    pub models: Vec<Mlp>,
    pub vs_rew: nn::VarStore,
    pub reward: Mlp,
}

/// The network of one method.
#[derive(Debug)]
pub struct Model {
    pub spec: ModelSpec,
    pub device: Device,
    pub vs: nn::VarStore,
    pub encoder: Encoder,
    pub pose: PoseHead,
    pub head: Option<Head>,
    pub morel: Option<MorelParts>,
}

impl Model {
    /// Builds the (randomly initialised) network of `spec` on `device`.
    pub fn new(spec: ModelSpec, device: Device) -> Model {
        let vs = nn::VarStore::new(device);
        let cfg = &spec.config;
        let root = vs.root();
        let encoder = Encoder::new(&(&root / "encoder"), &cfg.encoder);
        let f = encoder.features();
        let pose = PoseHead::new(&root / "pose", f);
        let bc = |chunk: i64| Head::Bc {
            l1: orthogonal(&root / "bc" / "l1", f, cfg.bc_hidden, 1.0),
            l2: orthogonal(&root / "bc" / "l2", cfg.bc_hidden, DOF * chunk, 1.0),
            chunk,
        };
        let head = match spec.method {
            Method::Pose => None,
            Method::BcClosed | Method::Morel => Some(bc(1)),
            Method::BcOpen => Some(bc(spec.horizon as i64)),
            Method::Ndp => Some(Head::Ndp {
                l: orthogonal(&root / "ndp", f, (cfg.dmp.basis + 1) * DOF, cfg.dmp.gain),
                dmp: Dmp::new(&cfg.dmp, spec.horizon as i64, Kind::Float, device),
                basis: cfg.dmp.basis,
            }),
            Method::BcLstm => Some(Head::Lstm {
                lstm: nn::lstm(
                    &root / "lstm",
                    f,
                    cfg.lstm_hidden,
                    nn::RNNConfig {
                        batch_first: true,
                        ..Default::default()
                    },
                ),
                out: linear(&root / "lstm_out", cfg.lstm_hidden, DOF, true),
            }),
        };
        let morel = (spec.method == Method::Morel).then(|| {
            let s = spec.state_dim();
            let h = cfg.morel.hidden;
            let vs_dyn = nn::VarStore::new(device);
            let models = (0..cfg.morel.models)
                .map(|i| Mlp::new(vs_dyn.root() / format!("m{i}"), s + DOF, h, s))
                .collect();
            let vs_rew = nn::VarStore::new(device);
            let reward = Mlp::new(vs_rew.root() / "r", s, h, 1);
            MorelParts {
                vs_dyn,
                models,
                vs_rew,
                reward,
            }
        });
        Model {
            spec,
            device,
            vs,
            encoder,
            pose,
            head,
            morel,
        }
    }

    /// Every (prefixed name, tensor) of the model, in a fixed order.
    pub fn named_tensors(&self) -> Vec<(String, Tensor)> {
        let mut out = Vec::new();
        let mut push = |prefix: &str, vs: &nn::VarStore| {
            let mut v: Vec<(String, Tensor)> = vs.variables().into_iter().collect();
            v.sort_by(|a, b| a.0.cmp(&b.0));
            out.extend(v.into_iter().map(|(n, t)| (format!("{prefix}.{n}"), t)));
        };
        push("net", &self.vs);
        if let Some(m) = &self.morel {
            push("dyn", &m.vs_dyn);
            push("rew", &m.vs_rew);
        }
        out
    }

    /// Features of normalised images.
    pub fn features(&self, x: &Tensor) -> Tensor {
        self.encoder.forward(x)
    }

    /// The BC head: `[B, F]` → `[B, chunk·7]` normalised targets.
    pub fn bc(&self, feat: &Tensor) -> Option<Tensor> {
        match &self.head {
            Some(Head::Bc { l1, l2, .. }) => Some(feat.apply(l1).tanh().apply(l2)),
            _ => None,
        }
    }

    /// NDP: features and the current joints (rad) `[B, 7]` → trajectory `[B, T, 7]` (rad).
    pub fn ndp(&self, feat: &Tensor, q0: &Tensor) -> Option<Tensor> {
        match &self.head {
            Some(Head::Ndp { l, dmp, basis }) => {
                let out = feat.apply(l);
                let b = out.size()[0];
                let g = out.narrow(1, 0, DOF);
                let w = out.narrow(1, DOF, basis * DOF).reshape([b, DOF, *basis]);
                Some(dmp.rollout(q0, &g, &w))
            }
            _ => None,
        }
    }

    /// BC-LSTM over a sequence of features `[B, L, F]` from `state` (zero if None):
    /// normalised targets `[B, L, 7]` and the state after the last step.
    pub fn lstm(
        &self,
        feat: &Tensor,
        state: Option<&nn::LSTMState>,
    ) -> Option<(Tensor, nn::LSTMState)> {
        match &self.head {
            Some(Head::Lstm { lstm, out }) => {
                let b = feat.size()[0];
                let zero;
                let st = match state {
                    Some(s) => s,
                    None => {
                        zero = lstm.zero_state(b);
                        &zero
                    }
                };
                let (y, s) = lstm.seq_init(feat, st);
                Some((y.apply(out), s))
            }
            _ => None,
        }
    }
}
