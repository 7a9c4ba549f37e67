//! `rb2-robot`: the environment every RB2 baseline runs against (DESIGN §8, §9).
//!
//! Layers, bottom up: [`franka`] (the Panda as numbers: kinematics, limits, inertials, IK),
//! [`sim`] (rapier world and the torque-controlled simulated arm), [`scene`] (the seam the
//! task scenes implement), [`profile`] (a lab's system parameters), [`render`] (deterministic
//! CPU ray-cast camera), [`interp`] and [`backend`] (the robot-backend seam a real Franka
//! plugs into), [`env`] (the environment recipe policies see) and [`policy`] (what a policy
//! implements). [`campaign`] runs policies for `rb2 collect` and `rb2 sim eval`; [`collect`]
//! has the extra data sets the baselines need (pose pairs, noisy demos, random interaction).

pub mod backend;
pub mod campaign;
pub mod collect;
pub mod env;
pub mod episode;
pub mod error;
pub mod expert;
pub mod franka;
pub mod interp;
pub mod lab_campaign;
pub mod lerobot;
pub mod policy;
pub mod profile;
pub mod render;
pub mod ros2;
pub mod scene;
pub mod sim;
pub mod tasks;

pub use env::{Action, Env, EnvConfig, Observation, SimEnv, StepOutcome};
pub use error::RobotError;
pub use policy::{EpisodeContext, Policy, PolicyError};
pub use profile::LabProfile;
/// The results file lives in `rb2-protocol` (the node signs it without linking the simulator).
pub use rb2_protocol::results;
pub use scene::{PrivilegedState, SceneFactory, TaskScene};
pub use sim::{SimArm, World};
