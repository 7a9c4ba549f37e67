//! Scooping expert: bring the level pan over the bowl's centre, push it slowly down into the
//! material to near the bowl's floor (the bed closes over its rim and fills it), let it
//! settle, then tip the nose up slightly and lift straight out.

use nalgebra::{Isometry3, Translation3, UnitQuaternion, Vector3};
use rb2_protocol::task::{Task, TaskInstance};

use super::{TcpPlan, keyframes, need_pose, need_value};
use crate::error::RobotError;
use crate::scene::PrivilegedState;
use crate::tasks::{families, scooping::spoon_in_tcp};

/// Nose-up tilt while lifting (rad), so grains roll to the back of the pan.
pub const LIFT_TILT: f64 = 0.12;

pub fn plan(
    _instance: &TaskInstance,
    p: &PrivilegedState,
    start_tcp: &Isometry3<f64>,
) -> Result<TcpPlan, RobotError> {
    let bowl = *need_pose(p, Task::Scooping, "bowl")?;
    let rim = need_value(p, Task::Scooping, "bowl_rim_height")?;
    let spoon = families::spoon();
    let c = bowl.translation.vector;
    let psi = c.y.atan2(c.x);
    let level = UnitQuaternion::from_axis_angle(&Vector3::z_axis(), psi);
    let tilted = level * UnitQuaternion::from_axis_angle(&Vector3::y_axis(), -LIFT_TILT);
    // Spoon frame origin is the pan's near edge; put the pan's centre over the bowl's centre.
    let pan_offset = level * Vector3::new(spoon.length / 2.0, 0.0, 0.0);
    let at = |z: f64, rot: UnitQuaternion<f64>| {
        let o = Vector3::new(c.x, c.y, c.z + z) - pan_offset;
        Isometry3::from_parts(Translation3::from(o), rot)
    };
    let start_spoon = start_tcp * spoon_in_tcp();
    let floor = 0.008 + 0.004 + spoon.wall;
    let frames = vec![
        (0.0, start_spoon),
        (2.5, at(rim + 0.04, level)),
        (3.5, at(rim, level)),
        (6.0, at(floor + 0.004, level)),
        (6.8, at(floor + 0.004, level)),
        (7.3, at(floor + 0.01, tilted)),
        (9.3, at(rim + 0.06, tilted)),
    ];
    let f = keyframes(frames);
    let tcp_from_spoon = spoon_in_tcp().inverse();
    Ok(Box::new(move |t| f(t) * tcp_from_spoon))
}
