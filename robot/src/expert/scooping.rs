//! Scooping expert: a plough scoop with a lipped pan. The pan comes in nose-down over the
//! near half of the bowl, pushes its nose down to just above the floor, ploughs forward
//! through the material (which rides over the low front lip into the pan), tips nose-up so
//! the load settles against the back wall, and lifts straight out.

use nalgebra::{Isometry3, Translation3, UnitQuaternion, Vector3};
use rb2_protocol::task::{Task, TaskInstance};

use super::{TcpPlan, keyframes, need_pose, need_value};
use crate::error::RobotError;
use crate::scene::PrivilegedState;
use crate::tasks::{families, scooping::spoon_in_tcp};

/// Nose-down pitch while ploughing, and nose-up pitch while lifting (rad).
pub const DIG_PITCH: f64 = 0.4;
/// (Steeper nose-up tips put the TCP too close to the base at the nearest bowl positions:
/// at −0.35 the IK could not lift the pan out from position 2 of every bowl.)
pub const LIFT_PITCH: f64 = -0.2;
/// Where the nose enters and where the plough stops, as fractions of the floor radius along
/// the radial from the robot through the bowl's centre (negative: the near side).
pub const ENTRY: f64 = -0.3;
pub const STOP: f64 = 0.85;
/// Height of the nose's underside above the bowl's floor while ploughing (m).
pub const GAP: f64 = 0.005;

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
    let floor = 0.008;
    let (l, t) = (spoon.length, spoon.wall);
    // Spoon pose with the outer bottom corner of the pan's nose (the lip) at radial offset
    // `r` from the bowl's centre and height `z` above the floor's top, pitched nose-down by
    // `pitch`.
    let at = |r: f64, z: f64, pitch: f64| {
        let rot = yaw * UnitQuaternion::from_axis_angle(&Vector3::y_axis(), pitch);
        let nose = Vector3::new(c.x, c.y, c.z + floor + z) + radial * r;
        let origin = nose - rot * Vector3::new(l + t, 0.0, -t);
        Isometry3::from_parts(Translation3::from(origin), rot)
    };
    let (r0, r1) = (floor_r * ENTRY, floor_r * STOP);
    let start_spoon = start_tcp * spoon_in_tcp();
    let frames = vec![
        (0.0, start_spoon),
        // Above the near side, already nose-down.
        (2.5, at(r0, rim + 0.03, DIG_PITCH)),
        // Nose down through the material to just above the floor.
        (4.0, at(r0, GAP, DIG_PITCH)),
        // Plough across the floor: material rides over the lip.
        (6.5, at(r1, GAP, DIG_PITCH)),
        // Tip nose-up while rising a little: the load slides against the back wall.
        (7.5, at(r1 - 0.01, GAP + 0.03, LIFT_PITCH)),
        // Straight up and out.
        (9.0, at(r1 - 0.01, rim + 0.08, LIFT_PITCH)),
    ];
    let f = keyframes(frames);
    let tcp_from_spoon = spoon_in_tcp().inverse();
    Ok(Box::new(move |t| f(t) * tcp_from_spoon))
}
