//! rb2 on a real Franka: backends behind [`rb2_robot::backend::RobotBackend`] that talk to a
//! robot over the network, so every policy, campaign and episode format runs unchanged on
//! hardware. `rb2-robot` stays free of sockets (the simulator and the message codecs are
//! pure); this crate holds the sessions.
//!
//! - [`ros2`]: franka_ros2 (Jazzy, FR3) over Zenoh, through rmw_zenoh's router or
//!   zenoh-bridge-ros2dds: `/joint_states` and a camera image topic in, single-point
//!   `JointTrajectory` targets out at the control rate, with the safety checks of [`safety`].
//! - [`fci`]: straight to the robot's controller over FCI (`franka-rs`, FR3 and Panda),
//!   joint targets tracked by its 1 kHz loop.
//! - [`driver`]: the control discipline every backend shares, over a [`Link`] (how one
//!   backend reads joints and sends a target): safety checks, pacing, stops, the home move.
//! - [`safety`]: what every target must pass before it leaves for a robot (joint limits with
//!   a margin, a maximum step per control period, a workspace box for the TCP), the same for
//!   every backend.
//! - `fake` (feature `fake-robot`, tests only): a fake FR3 behind a loopback router.

pub mod driver;
pub mod error;
#[cfg(feature = "fake-robot")]
pub mod fake;
pub mod fci;
pub mod ros2;
pub mod safety;

pub use driver::{Driver, Link, Motion};
pub use error::BackendError;
pub use fci::{FciBackend, FciConfig};
pub use ros2::{Ros2Backend, Ros2Config};
pub use safety::{Arm, Safety, SafetyError};
