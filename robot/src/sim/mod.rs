//! The rapier3d simulator backend: the physics world and the simulated Franka Panda.
//!
//! `world` owns rapier's state and the physical conventions (units, frame, step); `arm` builds
//! the Panda as a torque-controlled multibody; `backend` runs episodes of a task scene behind
//! the [`crate::backend::RobotBackend`] seam; `convert` is the single f64↔f32 boundary.

pub mod arm;
pub mod backend;
pub mod convert;
pub mod world;

pub use arm::{ArmConfig, SimArm};
pub use backend::{SceneSource, SimBackend};
pub use world::{Colour, PHYSICS_HZ, World};
