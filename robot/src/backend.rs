//! The robot-backend seam: what an environment needs from "a robot", simulated or real.
//!
//! Policies talk to [`crate::env::Env`]; the environment talks to a [`RobotBackend`]. The
//! rapier simulator ([`crate::sim::backend::SimBackend`]) is one backend; a real Franka
//! backend (libfranka's 1 kHz torque or joint-position loop fed through
//! [`crate::interp::TargetInterpolator`], a camera driver, an operator who places objects and
//! reads off the metric) is another, and plugs in without touching any policy.

use rb2_protocol::task::TaskInstance;

use crate::error::RobotError;
use crate::franka::DOF;
use crate::render::Image;
use crate::scene::PrivilegedState;

/// One proprioceptive reading.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct JointState {
    /// Joint positions (rad).
    pub positions: [f64; DOF],
    /// Joint velocities (rad/s).
    pub velocities: [f64; DOF],
}

/// A robot an environment can run episodes on.
pub trait RobotBackend {
    /// The rate (Hz) at which [`Self::apply`] is called: one control period per call.
    fn control_hz(&self) -> u32;

    /// Prepares an episode of `instance`: the simulator builds the scene from `seed`; a real
    /// robot moves to its start pose and waits for the operator to place the object.
    fn reset(&mut self, instance: &TaskInstance, seed: u64) -> Result<(), RobotError>;

    /// Tracks the joint-position `targets` for one control period, then returns.
    fn apply(&mut self, targets: &[f64; DOF]) -> Result<(), RobotError>;

    /// The current joint reading (with the backend's sensor noise).
    fn joint_state(&mut self) -> Result<JointState, RobotError>;

    /// The current camera frame.
    fn capture(&mut self) -> Result<Image, RobotError>;

    /// The task metric in [0, 1] for the current state (a real robot asks the operator).
    fn metric(&self) -> Result<f64, RobotError>;

    /// Ground-truth state for scripted experts; only a simulator has it.
    fn privileged(&self) -> Option<PrivilegedState> {
        None
    }
}
