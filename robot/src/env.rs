//! The environment recipe every RB2 policy runs against (DESIGN §9).
//!
//! Observation = an RGB image (120×160 by default; CI uses tiny ones) plus joint positions and
//! velocities; action = 7 joint-position targets at 30 Hz, tracked by the backend's high-rate
//! PD controller; horizon H from the task protocol (RB2: 299 actions); the task metric at the
//! end. [`RecipeEnv`] implements these rules once on top of any [`RobotBackend`], so the
//! simulator and a real Franka differ only below the seam and a policy cannot tell which one
//! it is driving except through the physics.

use rb2_protocol::task::TaskInstance;

use crate::backend::RobotBackend;
use crate::error::RobotError;
use crate::franka::DOF;
use crate::profile::LabProfile;
use crate::render::{DEFAULT_HEIGHT, DEFAULT_WIDTH, Image, check_size};
use crate::scene::PrivilegedState;
use crate::sim::backend::{SceneSource, SimBackend};

/// One action: joint-position targets for the next control period (rad).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Action {
    pub joint_targets: [f64; DOF],
}

/// What a policy sees after a reset or a step.
#[derive(Debug, Clone, PartialEq)]
pub struct Observation {
    pub image: Image,
    pub joint_positions: [f64; DOF],
    pub joint_velocities: [f64; DOF],
    /// Actions taken so far in this episode (0 after a reset).
    pub step: u32,
}

/// The result of one step.
#[derive(Debug, Clone, PartialEq)]
pub struct StepOutcome {
    pub observation: Observation,
    /// True once the horizon is reached; further steps are errors.
    pub done: bool,
}

/// Environment settings that are not part of a lab profile.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct EnvConfig {
    pub width: u32,
    pub height: u32,
    /// Overrides the protocol horizon (CI runs short episodes); None = the protocol's H.
    pub horizon: Option<u32>,
}

impl Default for EnvConfig {
    fn default() -> Self {
        EnvConfig {
            width: DEFAULT_WIDTH,
            height: DEFAULT_HEIGHT,
            horizon: None,
        }
    }
}

/// The environment recipe as a trait: what baselines, `rb2 collect` and `rb2 sim eval` call.
pub trait Env {
    /// Starts an episode of `instance`; deterministic in `seed` on a simulator.
    fn reset(&mut self, instance: &TaskInstance, seed: u64) -> Result<Observation, RobotError>;
    /// Applies one action for one control period.
    fn step(&mut self, action: &Action) -> Result<StepOutcome, RobotError>;
    /// The task metric in [0, 1] of the current state (0 before the first reset).
    fn metric(&self) -> f64;
    /// Actions per episode.
    fn horizon(&self) -> u32;
    /// Actions taken in the current episode.
    fn steps_taken(&self) -> u32;
    /// Ground truth for scripted experts (simulator only).
    fn privileged(&self) -> Option<PrivilegedState>;
}

/// [`Env`] on top of any [`RobotBackend`].
pub struct RecipeEnv<B: RobotBackend> {
    backend: B,
    config: EnvConfig,
    horizon: u32,
    step: u32,
    running: bool,
}

impl<B: RobotBackend> RecipeEnv<B> {
    pub fn new(backend: B, config: EnvConfig) -> Result<RecipeEnv<B>, RobotError> {
        check_size(config.width, config.height)?;
        Ok(RecipeEnv {
            backend,
            config,
            horizon: config.horizon.unwrap_or(0),
            step: 0,
            running: false,
        })
    }

    pub fn backend(&self) -> &B {
        &self.backend
    }

    pub fn backend_mut(&mut self) -> &mut B {
        &mut self.backend
    }

    pub fn config(&self) -> &EnvConfig {
        &self.config
    }

    fn observe(&mut self) -> Result<Observation, RobotError> {
        let js = self.backend.joint_state()?;
        let image = self.backend.capture()?;
        Ok(Observation {
            image,
            joint_positions: js.positions,
            joint_velocities: js.velocities,
            step: self.step,
        })
    }
}

impl<B: RobotBackend> Env for RecipeEnv<B> {
    fn reset(&mut self, instance: &TaskInstance, seed: u64) -> Result<Observation, RobotError> {
        self.running = false;
        self.step = 0;
        self.horizon = self
            .config
            .horizon
            .unwrap_or(instance.task.protocol().horizon);
        self.backend.reset(instance, seed)?;
        self.running = true;
        self.observe()
    }

    fn step(&mut self, action: &Action) -> Result<StepOutcome, RobotError> {
        if !self.running {
            return Err(RobotError::EpisodeNotRunning("call reset before step"));
        }
        if self.step >= self.horizon {
            return Err(RobotError::EpisodeNotRunning("the horizon was reached"));
        }
        self.backend.apply(&action.joint_targets)?;
        self.step += 1;
        let observation = self.observe()?;
        Ok(StepOutcome {
            observation,
            done: self.step >= self.horizon,
        })
    }

    fn metric(&self) -> f64 {
        if !self.running {
            return 0.0;
        }
        self.backend.metric().unwrap_or(0.0)
    }

    fn horizon(&self) -> u32 {
        self.horizon
    }

    fn steps_taken(&self) -> u32 {
        self.step
    }

    fn privileged(&self) -> Option<PrivilegedState> {
        self.backend.privileged()
    }
}

/// The environment on the rapier simulator.
pub type SimEnv = RecipeEnv<SimBackend>;

impl RecipeEnv<SimBackend> {
    /// The simulated environment with the four RB2 task scenes.
    pub fn sim(profile: LabProfile, config: EnvConfig) -> Result<SimEnv, RobotError> {
        Self::sim_with(profile, config, task_scenes())
    }

    /// The simulated environment with scenes from `source` (tests, custom scenes).
    pub fn sim_with(
        profile: LabProfile,
        config: EnvConfig,
        source: SceneSource,
    ) -> Result<SimEnv, RobotError> {
        let backend = SimBackend::new(profile, source, config.width, config.height)?;
        RecipeEnv::new(backend, config)
    }
}

/// The four RB2 task scenes and their start poses.
pub fn task_scenes() -> SceneSource {
    SceneSource {
        build: crate::tasks::build_scene,
        start: crate::tasks::start_configuration,
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::franka;
    use crate::scene::empty_table;
    use rb2_protocol::task::{Split, Task};

    fn table_env(config: EnvConfig) -> SimEnv {
        let source = SceneSource {
            build: empty_table,
            start: |_| franka::HOME,
        };
        RecipeEnv::sim_with(LabProfile::lab_b(), config, source).unwrap()
    }

    fn tiny(horizon: u32) -> EnvConfig {
        EnvConfig {
            width: 16,
            height: 12,
            horizon: Some(horizon),
        }
    }

    fn instance() -> TaskInstance {
        Task::Pouring.protocol().instances(Split::Train, 0)[0].clone()
    }

    #[test]
    fn the_horizon_comes_from_the_protocol_and_is_enforced() {
        let mut env = table_env(EnvConfig {
            width: 8,
            height: 6,
            horizon: None,
        });
        let obs = env.reset(&instance(), 1).unwrap();
        assert_eq!(env.horizon(), 299);
        assert_eq!(obs.step, 0);
        assert_eq!((obs.image.width, obs.image.height), (8, 6));

        let mut env = table_env(tiny(3));
        let a = Action {
            joint_targets: franka::HOME,
        };
        assert!(matches!(
            env.step(&a),
            Err(RobotError::EpisodeNotRunning(_))
        ));
        env.reset(&instance(), 1).unwrap();
        assert!(!env.step(&a).unwrap().done);
        assert!(!env.step(&a).unwrap().done);
        let last = env.step(&a).unwrap();
        assert!(last.done);
        assert_eq!(last.observation.step, 3);
        assert!(env.step(&a).is_err());
        // A reset starts over.
        env.reset(&instance(), 1).unwrap();
        assert_eq!(env.steps_taken(), 0);
        assert!(env.step(&a).is_ok());
    }

    #[test]
    fn the_same_seed_gives_a_bit_identical_episode() {
        let run = |seed: u64| {
            let mut env = table_env(tiny(12));
            let mut frames = vec![env.reset(&instance(), seed).unwrap()];
            for k in 0..12 {
                let mut q = franka::HOME;
                q[0] += 0.02 * f64::from(k);
                q[3] += 0.01 * f64::from(k);
                frames.push(env.step(&Action { joint_targets: q }).unwrap().observation);
            }
            frames
        };
        let a = run(5);
        assert_eq!(a, run(5));
        // Sensor noise depends on the seed.
        assert_ne!(a, run(6));
    }

    #[test]
    fn actions_move_the_arm_with_the_profiles_latency() {
        // lab-b has one control step of latency: the first action only takes effect after
        // the second step.
        let mut env = table_env(tiny(10));
        let q0 = env.reset(&instance(), 2).unwrap().joint_positions;
        let mut target = franka::HOME;
        target[0] += 0.3;
        let a = Action {
            joint_targets: target,
        };
        let o1 = env.step(&a).unwrap().observation;
        assert!((o1.joint_positions[0] - q0[0]).abs() < 0.005);
        let mut last = o1;
        for _ in 0..9 {
            last = env.step(&a).unwrap().observation;
        }
        assert!(
            (last.joint_positions[0] - target[0]).abs() < 0.05,
            "{:?}",
            last.joint_positions
        );
    }

    #[test]
    fn every_task_scene_runs_in_the_environment() {
        for task in Task::ALL {
            let inst = task.protocol().instances(Split::Test, 0)[0].clone();
            let mut env = RecipeEnv::sim(LabProfile::lab_a(), tiny(2)).unwrap();
            let obs = env.reset(&inst, 0).unwrap();
            assert_eq!(obs.image.rgb.len(), 16 * 12 * 3);
            assert!(env.privileged().is_some());
            let a = Action {
                joint_targets: obs.joint_positions,
            };
            env.step(&a).unwrap();
            assert!(env.step(&a).unwrap().done);
            let m = env.metric();
            assert!((0.0..=1.0).contains(&m), "{task}: {m}");
        }
    }

    #[test]
    fn bad_actions_and_configs_are_errors() {
        let mut env = table_env(tiny(5));
        env.reset(&instance(), 0).unwrap();
        let mut q = franka::HOME;
        q[4] = f64::INFINITY;
        assert!(matches!(
            env.step(&Action { joint_targets: q }),
            Err(RobotError::NonFinite { .. })
        ));
        let source = SceneSource {
            build: empty_table,
            start: |_| franka::HOME,
        };
        let zero = EnvConfig {
            width: 0,
            height: 10,
            horizon: None,
        };
        assert!(RecipeEnv::sim_with(LabProfile::lab_a(), zero, source).is_err());
        assert_eq!(table_env(tiny(1)).metric(), 0.0);
    }
}
