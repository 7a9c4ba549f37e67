//! Scooping expert: a plough scoop. The pan comes in nose-down over the near half of the
//! bowl, digs its nose in just above the floor, ploughs forward through the material (which
//! spills over the low front rim into the pan), rolls back to nose-up against the far side,
//! and lifts straight out.

use nalgebra::{Isometry3, Translation3, UnitQuaternion, Vector3};
use rb2_protocol::task::{Task, TaskInstance};

use super::{TcpPlan, keyframes, need_pose, need_value};
use crate::error::RobotError;
use crate::scene::PrivilegedState;
use crate::tasks::{families, scooping::spoon_in_tcp};

/// Nose-down pitch while ploughing, and nose-up pitch while lifting (rad).
pub const DIG_PITCH: f64 = 0.55;
pub const LIFT_PITCH: f64 = -0.2;

pub fn plan(
    _instance: &TaskInstance,
    p: &PrivilegedState,
    start_tcp: &Isometry3<f64>,
) -> Result<TcpPlan, RobotError> {
    let bowl = *need_pose(p, Task::Scooping, "bowl")?;
    let rim = need_value(p, Task::Scooping, "bowl_rim_height")?;
    let floor_r = need_value(p, Task::Scooping, "bowl_floor_radius")?;
    let spoon = families::spoon();
    let c = bowl.translation.vector;
    let psi = c.y.atan2(c.x);
    let yaw = UnitQuaternion::from_axis_angle(&Vector3::z_axis(), psi);
    let radial = yaw * Vector3::x();
    let half = spoon.length / 2.0 + spoon.wall;
    let floor = 0.008;
    // Spoon pose with the pan's centre `r` along the radial from the bowl's centre at height
    // `z`, pitched nose-down by `pitch`.
    let at = |r: f64, z: f64, pitch: f64| {
        let rot = yaw * UnitQuaternion::from_axis_angle(&Vector3::y_axis(), pitch);
        let centre = Vector3::new(c.x, c.y, c.z + z) + radial * r;
        let origin = centre - rot * Vector3::new(spoon.length / 2.0, 0.0, 0.0);
        Isometry3::from_parts(Translation3::from(origin), rot)
    };
    // Centre height that puts the nose's underside `gap` above the bowl's floor.
    let dig_z = |gap: f64| floor + gap + half * DIG_PITCH.sin() + spoon.wall;
    let back = -(floor_r - half * DIG_PITCH.cos()).max(0.0) * 0.6;
    let front = (floor_r - half).max(0.0) * 0.5;
    let start_spoon = start_tcp * spoon_in_tcp();
    let frames = vec![
        (0.0, start_spoon),
        (2.5, at(back, rim + 0.05, DIG_PITCH)),
        (4.0, at(back, dig_z(0.006), DIG_PITCH)),
        (6.0, at(front, dig_z(0.006), DIG_PITCH)),
        (7.0, at(front, dig_z(0.02) + 0.01, LIFT_PITCH)),
        (9.0, at(front, rim + 0.07, LIFT_PITCH)),
    ];
    let f = keyframes(frames);
    let tcp_from_spoon = spoon_in_tcp().inverse();
    Ok(Box::new(move |t| f(t) * tcp_from_spoon))
}
