//! The FCI backend: straight to the robot's controller over the Franka Control Interface,
//! no ROS, through the pure-Rust `franka-rs` client (FR3 over FCI v10, Panda over FCI v5;
//! the version is negotiated and picks the arm's limits).
//!
//! The 30 Hz policy targets go to `franka-rs`'s joint target control: its own 1 kHz loop
//! (on its thread) streams joint positions to the robot's internal joint impedance
//! controller, through an online trajectory generator under the robot's rate limits, so a
//! target at any rate is tracked smoothly. Collision thresholds are set at connect. The
//! control discipline around it (safety checks, pacing, stops, the slow home move) is
//! [`crate::driver`]'s; a control loop that ends under it (a reflex, a lost connection, a
//! stop from the robot's side) makes every reading an error, so the driver stops, and the
//! next `reset` runs the robot's automatic error recovery and starts a new loop.

use std::sync::Arc;
use std::time::Instant;

use franka::{
    FciVersion, JointTargetControl, JointTargetControlOptions, RealtimeConfig, Robot, RobotOptions,
    RobotState, VersionPolicy,
};
use rb2_robot::backend::JointState as Reading;
use rb2_robot::franka::DOF;

use crate::driver::{Driver, Link, Motion};
use crate::error::BackendError;
use crate::safety::Arm;

/// Where the robot is and how to drive it.
#[derive(Debug, Clone)]
pub struct FciConfig {
    /// The robot's address, `HOST` or `HOST:PORT` (FCI's command port is 1337).
    pub address: String,
    /// Require a realtime kernel, as libfranka does (a real robot: yes; a simulator on a
    /// desktop: no).
    pub realtime: bool,
    /// Connect as this FCI version only (`None`: v10, falling back to v5).
    pub version: Option<FciVersion>,
    /// Collision thresholds (N·m per joint, N and N·m of the end effector's wrench) above
    /// which the robot stops itself; the same for the acceleration and nominal phases.
    pub torque_thresholds: [f64; DOF],
    pub force_thresholds: [f64; 6],
    /// Control rate, timeouts and safety limits; the arm is set from the negotiated version.
    pub motion: Motion,
}

impl FciConfig {
    /// A robot at `address` with libfranka's example thresholds (20–12 N·m, 20–25 N).
    pub fn new(address: impl Into<String>) -> FciConfig {
        FciConfig {
            address: address.into(),
            realtime: true,
            version: None,
            torque_thresholds: [20.0, 20.0, 18.0, 18.0, 16.0, 14.0, 12.0],
            force_thresholds: [20.0, 20.0, 20.0, 25.0, 25.0, 25.0],
            motion: Motion::default(),
        }
    }
}

/// The FCI backend: the shared control discipline over an [`FciLink`].
pub type FciBackend = Driver<FciLink>;

/// The robot connection and, while targets flow, its joint target control loop.
pub struct FciLink {
    robot: Arc<Robot>,
    control: Option<JointTargetControl>,
    address: String,
}

fn fci_err(what: &'static str) -> impl FnOnce(franka::FrankaError) -> BackendError {
    move |e| BackendError::Fci {
        what,
        why: e.to_string(),
    }
}

fn reading_of(state: &RobotState) -> Reading {
    Reading {
        positions: state.q,
        velocities: state.dq,
    }
}

impl Driver<FciLink> {
    /// Connects, negotiates the FCI version and sets the collision thresholds.
    pub fn connect(cfg: FciConfig) -> Result<FciBackend, BackendError> {
        cfg.motion.validate()?;
        let realtime = match cfg.realtime {
            true => RealtimeConfig::Enforce,
            false => RealtimeConfig::Ignore,
        };
        let policy = cfg
            .version
            .map_or(VersionPolicy::Auto, VersionPolicy::Exact);
        let robot = Robot::with_options(
            &cfg.address,
            RobotOptions::new(realtime).with_version(policy),
        )
        .map_err(fci_err("cannot connect to the robot"))?;
        let mut motion = cfg.motion;
        motion.safety.arm = match robot.fci_version() {
            FciVersion::V5 => Arm::Panda,
            FciVersion::V10 => Arm::Fr3,
        };
        let (t, f) = (cfg.torque_thresholds, cfg.force_thresholds);
        robot
            .set_collision_behavior_simple(t, t, f, f)
            .map_err(fci_err("setting the collision thresholds"))?;
        Driver::new(
            FciLink {
                robot: Arc::new(robot),
                control: None,
                address: cfg.address,
            },
            motion,
        )
    }

    /// The negotiated FCI version (v10: FR3, v5: Panda).
    pub fn version(&self) -> FciVersion {
        self.link().robot.fci_version()
    }
}

impl FciLink {
    fn start(&mut self) -> Result<&JointTargetControl, BackendError> {
        if let Some(old) = self.control.take() {
            // A loop that ended with an error (a reflex) leaves the robot to be recovered.
            if old.stop().is_err() {
                self.robot
                    .automatic_error_recovery()
                    .map_err(fci_err("automatic error recovery"))?;
            }
        }
        let options = JointTargetControlOptions::default()
            .with_backend(franka::Backend::RobotController)
            // The driver checks every target; the loop's own guard stays as a backstop for
            // a whole episode's travel from where the loop started.
            .with_max_deviation(3.0);
        let control = self
            .robot
            .start_joint_target_control(options)
            .map_err(fci_err("starting joint target control"))?;
        Ok(self.control.insert(control))
    }
}

impl Link for FciLink {
    fn source_name(&self) -> String {
        format!("FCI robot state ({})", self.address)
    }

    fn reading(&self) -> Result<Option<(Instant, Reading)>, BackendError> {
        match &self.control {
            Some(c) if c.is_running() => Ok(Some((Instant::now(), reading_of(&c.state())))),
            Some(_) => Err(BackendError::Fci {
                what: "the 1 kHz control loop ended",
                why: "a reflex, a lost connection or a stop on the robot's side; reset recovers"
                    .into(),
            }),
            None => {
                let state = self
                    .robot
                    .read_once()
                    .map_err(fci_err("reading the state"))?;
                Ok(Some((Instant::now(), reading_of(&state))))
            }
        }
    }

    fn send(&mut self, target: &[f64; DOF]) -> Result<(), BackendError> {
        let control = match &self.control {
            Some(c) => c,
            None => self.start()?,
        };
        control
            .set_joints(*target)
            .map_err(fci_err("sending the target"))
    }

    fn begin(&mut self) -> Result<(), BackendError> {
        self.start().map(|_| ())
    }
}
