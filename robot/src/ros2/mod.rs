//! ROS 2 messages as bytes: the CDR payloads a ROS 2 Franka (franka_ros2 over rmw_zenoh)
//! publishes and subscribes, for the ROS 2 backend behind [`crate::backend`] (issue #17).
//!
//! [`msg`] has the few message types the backend needs — `sensor_msgs/JointState` and
//! `Image` in, `trajectory_msgs/JointTrajectory` out — and the encapsulated CDR codec:
//! serde through `cdr-encoding` (RustDDS's plain-CDR serde implementation; hand-writing
//! one would repeat it), plus the 4-byte encapsulation header, chosen byte order, and the
//! leniency rclpy's bytes need (non-zero padding, trailing bytes). Golden vectors from rclpy
//! itself are in `robot/tests/golden/ros2/` with the script that made them. [`rmw`] is how
//! those payloads travel over Zenoh: rmw_zenoh's key expressions, type hashes and per-sample
//! attachment, or zenoh-bridge-ros2dds's plain topic keys; [`camera`] turns an `Image` into
//! the policy's 120×160 RGB observation.

pub mod camera;
pub mod msg;
pub mod rmw;

pub use msg::{CdrError, Image, JointState, JointTrajectory, JointTrajectoryPoint, decode, encode};
