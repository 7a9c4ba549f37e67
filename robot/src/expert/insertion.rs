//! Insertion expert: carry the block above the hole, turn it to the hole's yaw (modulo the
//! outline's symmetry, taking the nearest equivalent), lower it until it rests just above the
//! lid, then push it straight down through the hole.

use nalgebra::{Isometry3, Translation3, UnitQuaternion, Vector3};
use rb2_protocol::task::{Task, TaskInstance};

use super::{TcpPlan, keyframes, need_pose, need_value, wrap};
use crate::error::RobotError;
use crate::scene::PrivilegedState;
use crate::tasks::{families, insertion::block_in_tcp};

/// How far below the lid's underside the block's centre is pushed (m).
pub const PUSH_DEPTH: f64 = 0.013;

fn yaw_of(r: &UnitQuaternion<f64>) -> f64 {
    let x = r * Vector3::x();
    x.y.atan2(x.x)
}

pub fn plan(
    instance: &TaskInstance,
    p: &PrivilegedState,
    start_tcp: &Isometry3<f64>,
) -> Result<TcpPlan, RobotError> {
    let block = families::block(instance.object.shape)
        .map_err(|e| crate::tasks::scene_error(Task::Insertion, e.to_string()))?;
    let hole = *need_pose(p, Task::Insertion, "hole")?;
    let symmetry = need_value(p, Task::Insertion, "block_symmetry")?.max(1.0);
    let lid = need_value(p, Task::Insertion, "lid_thickness")?;
    let in_tcp = block_in_tcp(&block);
    let start_block = start_tcp * in_tcp;
    let start_yaw = yaw_of(&start_block.rotation);
    let hole_yaw = yaw_of(&hole.rotation);
    let period = std::f64::consts::TAU / symmetry;
    let k = (wrap(start_yaw - hole_yaw) / period).round();
    let goal_yaw = hole_yaw + k * period;
    // The block's rotation is the start rotation turned about world z.
    let rot = |yaw: f64| {
        UnitQuaternion::from_axis_angle(&Vector3::z_axis(), wrap(yaw - start_yaw))
            * start_block.rotation
    };
    let c = hole.translation.vector;
    let half = block.height / 2.0;
    let at = |z: f64, yaw: f64| Isometry3::from_parts(Translation3::new(c.x, c.y, z), rot(yaw));
    let lid_top = c.z;
    let frames = vec![
        (0.0, start_block),
        (2.5, at(lid_top + half + 0.06, goal_yaw)),
        (3.5, at(lid_top + half + 0.015, goal_yaw)),
        // Hover until the arm has settled over the hole, then push down slowly.
        (4.3, at(lid_top + half + 0.015, goal_yaw)),
        (7.5, at(lid_top - lid - PUSH_DEPTH, goal_yaw)),
    ];
    let f = keyframes(frames);
    let tcp_from_block = in_tcp.inverse();
    Ok(Box::new(move |t| f(t) * tcp_from_block))
}
