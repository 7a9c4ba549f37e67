//! The simulator as a [`RobotBackend`]: world, arm, task scene and camera for one episode.
//!
//! An episode is fully determined by (instance, lab profile, seed): the scene is built from a
//! ChaCha8 stream seeded with `seed` (the same stream the headless expert rollouts use, so
//! their metrics agree), sensor noise comes from a second, independent stream of the same
//! seed, and actions reach the controller `latency_steps` control periods late, as the
//! profile says. Each control period runs `PHYSICS_HZ / control_hz` physics steps, calling
//! the scene's `pre_step` before each.

use std::collections::VecDeque;

use rand_chacha::ChaCha8Rng;
use rand_core::SeedableRng;
use rb2_protocol::task::{Task, TaskInstance};

use super::{ArmConfig, SimArm, World};
use crate::backend::{JointState, RobotBackend};
use crate::error::{RobotError, check_finite};
use crate::franka::DOF;
use crate::profile::{LabProfile, unit};
use crate::render::{Image, Renderer, StaticLayer};
use crate::scene::{PrivilegedState, SceneFactory, TaskScene};

/// Where the simulator gets a task's scene and the arm's start pose from.
#[derive(Clone, Copy)]
pub struct SceneSource {
    pub build: SceneFactory,
    pub start: fn(Task) -> [f64; DOF],
}

/// The live state of one simulated episode.
pub struct SimEpisode {
    pub world: World,
    pub arm: SimArm,
    pub scene: Box<dyn TaskScene>,
    noise: ChaCha8Rng,
    /// The fixed bodies as the camera sees them, cast at the first frame.
    layer: StaticLayer,
    pending: VecDeque<[f64; DOF]>,
}

/// The rapier simulator behind the environment recipe.
pub struct SimBackend {
    profile: LabProfile,
    source: SceneSource,
    renderer: Renderer,
    control_hz: u32,
    episode: Option<SimEpisode>,
}

impl SimBackend {
    /// A simulator for `profile` rendering `width × height` frames, scenes from `source`.
    pub fn new(
        profile: LabProfile,
        source: SceneSource,
        width: u32,
        height: u32,
    ) -> Result<SimBackend, RobotError> {
        profile.validate()?;
        let renderer = Renderer::new(&profile, width, height)?;
        Ok(SimBackend {
            profile,
            source,
            renderer,
            control_hz: 30,
            episode: None,
        })
    }

    pub fn profile(&self) -> &LabProfile {
        &self.profile
    }

    /// The running episode's world, arm and scene (None before the first reset).
    pub fn episode(&self) -> Option<&SimEpisode> {
        self.episode.as_ref()
    }

    /// Mutable access to the running episode (for tests and tools that poke the state).
    pub fn episode_mut(&mut self) -> Option<&mut SimEpisode> {
        self.episode.as_mut()
    }

    fn running(&self) -> Result<&SimEpisode, RobotError> {
        self.episode
            .as_ref()
            .ok_or(RobotError::EpisodeNotRunning("reset the simulator first"))
    }
}

/// Approximately Gaussian N(0, std²) from the sum of four uniforms.
fn gaussian(rng: &mut ChaCha8Rng, std: f64) -> f64 {
    let s: f64 = (0..4).map(|_| unit(rng) - 0.5).sum();
    s * std * 3.0f64.sqrt()
}

impl RobotBackend for SimBackend {
    fn control_hz(&self) -> u32 {
        self.control_hz
    }

    fn reset(&mut self, instance: &TaskInstance, seed: u64) -> Result<(), RobotError> {
        self.episode = None;
        self.control_hz = instance.task.protocol().control_hz;
        let mut world = World::new();
        let q0 = (self.source.start)(instance.task);
        let config = ArmConfig {
            gain_scale: self.profile.gain_scale,
            control_hz: self.control_hz,
            ..ArmConfig::default()
        };
        let arm = SimArm::build(&mut world, &q0, &config)?;
        let mut rng = ChaCha8Rng::seed_from_u64(seed);
        let scene = (self.source.build)(&mut world, &arm, instance, &self.profile, &mut rng)?;
        world.refresh_queries();
        let mut noise = ChaCha8Rng::seed_from_u64(seed);
        noise.set_stream(1);
        self.episode = Some(SimEpisode {
            world,
            arm,
            scene,
            noise,
            layer: StaticLayer::default(),
            pending: VecDeque::new(),
        });
        Ok(())
    }

    fn apply(&mut self, targets: &[f64; DOF]) -> Result<(), RobotError> {
        check_finite("joint targets", targets)?;
        let latency = self.profile.latency_steps as usize;
        let ep = self
            .episode
            .as_mut()
            .ok_or(RobotError::EpisodeNotRunning("reset the simulator first"))?;
        ep.pending.push_back(*targets);
        if ep.pending.len() > latency
            && let Some(t) = ep.pending.pop_front()
        {
            ep.arm.set_joint_targets(t)?;
        }
        for _ in 0..ep.arm.steps_per_action() {
            ep.scene.pre_step(&mut ep.world, &ep.arm);
            ep.arm.step(&mut ep.world)?;
        }
        let q = ep.arm.joint_positions(&ep.world);
        if q.iter().any(|v| !v.is_finite()) {
            return Err(RobotError::Diverged(
                "arm joint state became non-finite".into(),
            ));
        }
        Ok(())
    }

    fn joint_state(&mut self) -> Result<JointState, RobotError> {
        let std = self.profile.joint_noise_std;
        let ep = self
            .episode
            .as_mut()
            .ok_or(RobotError::EpisodeNotRunning("reset the simulator first"))?;
        let mut positions = ep.arm.joint_positions(&ep.world);
        if std > 0.0 {
            for p in positions.iter_mut() {
                *p += gaussian(&mut ep.noise, std);
            }
        }
        Ok(JointState {
            positions,
            velocities: ep.arm.joint_velocities(&ep.world),
        })
    }

    fn capture(&mut self) -> Result<Image, RobotError> {
        let ep = self
            .episode
            .as_mut()
            .ok_or(RobotError::EpisodeNotRunning("reset the simulator first"))?;
        Ok(self
            .renderer
            .render_layered_noisy(&ep.world, &mut ep.layer, &mut ep.noise))
    }

    fn metric(&self) -> Result<f64, RobotError> {
        let ep = self.running()?;
        Ok(ep.scene.metric(&ep.world).clamp(0.0, 1.0))
    }

    fn privileged(&self) -> Option<PrivilegedState> {
        let ep = self.episode.as_ref()?;
        Some(ep.scene.privileged(&ep.world))
    }
}
