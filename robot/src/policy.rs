//! The policy seam: what every method — scripted expert, dataset replay, learned baseline,
//! external TorchScript module — implements so that `rb2 collect` and `rb2 sim eval` can run
//! it without knowing what it is.
//!
//! A policy is reset once per episode with an [`EpisodeContext`]: the task instance (which
//! object, which placement), the simulator seed, the horizon and the control rate — facts an
//! operator hands a real robot too. Ground truth ([`PrivilegedState`]) is in the context only
//! for a policy that declares itself privileged ([`Policy::privileged`]); the scripted expert
//! is the one such policy, and a results file of a privileged policy is a demonstrator's, not
//! a method's. After the reset the policy maps each [`Observation`] to an [`Action`] (seven
//! joint-position targets). Open-loop policies plan once, at the reset or on the first
//! observation, and then play their plan; closed-loop ones read every observation; recurrent
//! ones keep their state between calls and drop it at the next reset.
//!
//! Learned policies must not read the instance's position (it is there for replay, which
//! looks up the recorded episode nearest to it, and for bookkeeping); the baselines only look
//! at the task to refuse a checkpoint of another task.
//!
//! Every policy also says what it *is* ([`Policy::identity`]: code, config and weights
//! hashes), so a results file records what ran rather than what someone called it; there is
//! deliberately no default, so a new policy cannot forget.

use rb2_protocol::ids::Digest;
use rb2_protocol::results::MethodIdentity;
use rb2_protocol::task::TaskInstance;

use crate::env::{Action, Observation};
use crate::error::RobotError;
use crate::franka::DOF;
use crate::scene::PrivilegedState;

/// What a policy may know when an episode starts.
#[derive(Debug, Clone, Copy)]
pub struct EpisodeContext<'a> {
    pub instance: &'a TaskInstance,
    /// The simulator seed of this episode (a real robot passes the trial's seed).
    pub seed: u64,
    /// Actions the episode will take.
    pub horizon: u32,
    /// Control rate (Hz).
    pub control_hz: u32,
    /// The arm's configuration at reset (the first observation's joints, noise included).
    pub start_joints: [f64; DOF],
    /// Ground truth right after the reset: `Some` only for a policy that declares itself
    /// privileged and an environment that has it (a simulator).
    pub privileged: Option<&'a PrivilegedState>,
}

/// Why a policy could not act.
#[derive(Debug, thiserror::Error)]
pub enum PolicyError {
    #[error(transparent)]
    Robot(#[from] RobotError),
    #[error("policy {0}: act called before reset")]
    NotReset(String),
    #[error("policy {policy} needs privileged state, which this environment does not provide")]
    NeedsPrivileged { policy: String },
    #[error("policy {policy} produced a non-finite action at step {step}")]
    NonFinite { policy: String, step: u32 },
    /// A failure inside the policy's own machinery (inference, I/O of its data).
    #[error("policy {policy}: {source}")]
    Failed {
        policy: String,
        #[source]
        source: Box<dyn std::error::Error + Send + Sync>,
    },
}

impl PolicyError {
    /// Wraps an error of a policy implementation.
    pub fn failed(
        policy: impl Into<String>,
        source: impl Into<Box<dyn std::error::Error + Send + Sync>>,
    ) -> PolicyError {
        PolicyError::Failed {
            policy: policy.into(),
            source: source.into(),
        }
    }
}

/// A method that drives the robot, one episode at a time.
pub trait Policy {
    /// A short name for results and episode metadata (`expert`, `replay`, `bc-closed`, …).
    fn name(&self) -> &str;

    /// True only for policies that read ground truth (the scripted expert).
    fn privileged(&self) -> bool {
        false
    }

    /// Starts an episode: forget recurrent state, plan if open-loop.
    fn reset(&mut self, ctx: &EpisodeContext<'_>) -> Result<(), PolicyError>;

    /// The action for observation `obs` (`obs.step` actions have been taken so far).
    fn act(&mut self, obs: &Observation) -> Result<Action, PolicyError>;

    /// The hashes of what runs: the results file carries them and `rb2 submit` signs them.
    fn identity(&self) -> MethodIdentity;
}

/// The identity of a policy built into rb2-robot (no trained weights unless `weights` says
/// otherwise): code = the crate version and the policy's kind, config = its parameters.
pub fn builtin_identity(kind: &str, params: &str, weights: Option<Digest>) -> MethodIdentity {
    let hash = |parts: &[&str]| {
        let mut h = blake3::Hasher::new();
        for p in parts {
            h.update(&(p.len() as u64).to_le_bytes());
            h.update(p.as_bytes());
        }
        Digest(*h.finalize().as_bytes())
    };
    MethodIdentity {
        code_hash: hash(&["rb2-robot policy", env!("CARGO_PKG_VERSION"), kind]),
        config_hash: hash(&["rb2-robot policy config", kind, params]),
        weights_hash: weights.unwrap_or_else(MethodIdentity::no_weights),
    }
}

impl<P: Policy + ?Sized> Policy for Box<P> {
    fn name(&self) -> &str {
        (**self).name()
    }
    fn privileged(&self) -> bool {
        (**self).privileged()
    }
    fn reset(&mut self, ctx: &EpisodeContext<'_>) -> Result<(), PolicyError> {
        (**self).reset(ctx)
    }
    fn act(&mut self, obs: &Observation) -> Result<Action, PolicyError> {
        (**self).act(obs)
    }
    fn identity(&self) -> MethodIdentity {
        (**self).identity()
    }
}

/// Plays a fixed joint trajectory chosen at reset: the shape of every open-loop policy.
/// Past the end of the plan it holds the last target (or the start pose if the plan is
/// empty).
#[derive(Debug, Clone, Default)]
pub struct PlanPlayer {
    plan: Vec<[f64; DOF]>,
    hold: [f64; DOF],
}

impl PlanPlayer {
    pub fn new(plan: Vec<[f64; DOF]>, hold: [f64; DOF]) -> PlanPlayer {
        PlanPlayer { plan, hold }
    }

    /// The target for step `k`.
    pub fn at(&self, k: u32) -> [f64; DOF] {
        self.plan
            .get(k as usize)
            .or(self.plan.last())
            .copied()
            .unwrap_or(self.hold)
    }

    pub fn len(&self) -> usize {
        self.plan.len()
    }

    pub fn is_empty(&self) -> bool {
        self.plan.is_empty()
    }
}

/// The scripted expert as a policy: plans from privileged state at the reset, then plays the
/// joint trajectory (`expert::plan`). Privileged by construction.
#[derive(Debug, Clone, Default)]
pub struct ExpertPolicy {
    plan: Option<PlanPlayer>,
}

impl ExpertPolicy {
    pub fn new() -> ExpertPolicy {
        ExpertPolicy::default()
    }
}

impl Policy for ExpertPolicy {
    fn name(&self) -> &str {
        "expert"
    }

    fn privileged(&self) -> bool {
        true
    }

    fn reset(&mut self, ctx: &EpisodeContext<'_>) -> Result<(), PolicyError> {
        self.plan = None;
        let privileged = ctx.privileged.ok_or_else(|| PolicyError::NeedsPrivileged {
            policy: "expert".into(),
        })?;
        // The expert plans from the nominal start pose (the one the scene was built at), not
        // the noisy first reading, so its demonstrations are independent of sensor noise.
        let q0 = crate::tasks::start_configuration(ctx.instance.task);
        let trajectory = crate::expert::plan(ctx.instance, privileged, &q0)?;
        self.plan = Some(PlanPlayer::new(trajectory, q0));
        Ok(())
    }

    fn act(&mut self, obs: &Observation) -> Result<Action, PolicyError> {
        let plan = self
            .plan
            .as_ref()
            .ok_or_else(|| PolicyError::NotReset("expert".into()))?;
        Ok(Action {
            joint_targets: plan.at(obs.step),
        })
    }

    fn identity(&self) -> MethodIdentity {
        builtin_identity("expert", "", None)
    }
}

/// Checks an action before it is sent: a NaN target from a learned policy is the policy's
/// fault and is named as such, not reported as a robot error.
pub fn check_action(policy: &dyn Policy, step: u32, action: &Action) -> Result<(), PolicyError> {
    if action.joint_targets.iter().all(|v| v.is_finite()) {
        Ok(())
    } else {
        Err(PolicyError::NonFinite {
            policy: policy.name().to_owned(),
            step,
        })
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::franka;
    use crate::render::Image;
    use rb2_protocol::task::{Split, Task};

    fn obs(step: u32) -> Observation {
        Observation {
            image: Image {
                width: 1,
                height: 1,
                rgb: vec![0; 3],
            },
            joint_positions: franka::HOME,
            joint_velocities: [0.0; DOF],
            step,
        }
    }

    #[test]
    fn plan_player_holds_the_last_target() {
        let mut a = franka::HOME;
        a[0] = 0.1;
        let p = PlanPlayer::new(vec![franka::HOME, a], [9.0; DOF]);
        assert_eq!(p.at(0), franka::HOME);
        assert_eq!(p.at(7), a);
        assert_eq!(PlanPlayer::new(vec![], [9.0; DOF]).at(3), [9.0; DOF]);
    }

    #[test]
    fn the_expert_refuses_to_run_without_privileged_state_or_reset() {
        let inst = Task::Zipping.protocol().instances(Split::Train, 0)[0].clone();
        let mut e = ExpertPolicy::new();
        assert!(matches!(e.act(&obs(0)), Err(PolicyError::NotReset(_))));
        let ctx = EpisodeContext {
            instance: &inst,
            seed: 0,
            horizon: 299,
            control_hz: 30,
            start_joints: franka::HOME,
            privileged: None,
        };
        assert!(matches!(
            e.reset(&ctx),
            Err(PolicyError::NeedsPrivileged { .. })
        ));
        let mut bad = Action {
            joint_targets: franka::HOME,
        };
        assert!(check_action(&e, 0, &bad).is_ok());
        bad.joint_targets[2] = f64::NAN;
        assert!(matches!(
            check_action(&e, 4, &bad),
            Err(PolicyError::NonFinite { step: 4, .. })
        ));
    }
}
