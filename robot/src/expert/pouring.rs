//! Pouring expert: carry the cup over the target, turn it so that its lip faces sideways
//! (to the robot's right), and tip it about the lip — a roll of the hand, which the
//! Panda can do to well beyond horizontal — lowering the lip towards the target's rim as the
//! cup's body swings up out of the way; hold it tipped while the almonds run out.

use nalgebra::{Isometry3, Point3, Translation3, UnitQuaternion, Vector3};
use rb2_protocol::task::{Task, TaskInstance};

use super::{TcpPlan, ease, need_pose, need_value};
use crate::error::RobotError;
use crate::scene::PrivilegedState;
use crate::tasks::pouring::{cup_in_tcp, lip_in_cup};

/// Final tilt of the cup from upright (rad).
pub const POUR_ANGLE: f64 = 1.95;
/// How far past the target's centre (away from the robot) the lip is held (m).
pub const LIP_OFFSET: f64 = 0.012;
/// Height of the lip above the target's rim while pouring (m).
pub const LIP_CLEARANCE: f64 = 0.035;

pub fn plan(
    _instance: &TaskInstance,
    p: &PrivilegedState,
    start_tcp: &Isometry3<f64>,
) -> Result<TcpPlan, RobotError> {
    let target = *need_pose(p, Task::Pouring, "target_cup")?;
    let rim = need_value(p, Task::Pouring, "target_rim_height")?;
    let c = target.translation.vector;
    let psi = c.y.atan2(c.x);
    let height = crate::tasks::families::source_cup().outer_height();
    // The lip (cup +x) faces the tangent direction psi − pi/2: turning the cup that way
    // from its start yaw (pi) winds joint 7 away from its limit, which the roll then needs.
    let goal_yaw = psi - std::f64::consts::FRAC_PI_2;
    let lip_dir = Vector3::new(goal_yaw.cos(), goal_yaw.sin(), 0.0);
    // Put the lip a little short of the centre so the stream lands in the middle.
    let lip_xy = Vector3::new(c.x, c.y, 0.0) - lip_dir * LIP_OFFSET;
    // The upright cup's floor is `height` below the lip: keep it clear of the target's rim.
    let lip_z = move |theta: f64| c.z + rim + LIP_CLEARANCE.max(0.015 + height * theta.cos());
    let lip_goal = lip_xy + Vector3::new(0.0, 0.0, lip_z(0.0));
    let lip_local = lip_in_cup();
    let base_rot = UnitQuaternion::from_axis_angle(&Vector3::z_axis(), goal_yaw);
    let cup_at = move |lip: Vector3<f64>, theta: f64| {
        let rot = base_rot * UnitQuaternion::from_axis_angle(&Vector3::y_axis(), theta);
        let origin = lip - rot * lip_local.coords;
        Isometry3::from_parts(Translation3::from(origin), rot)
    };
    let tcp_from_cup = cup_in_tcp().inverse();
    let start_cup = start_tcp * cup_in_tcp();
    let start_lip = start_cup
        .transform_point(&Point3::from(lip_local.coords))
        .coords;
    let above = lip_goal + Vector3::new(0.0, 0.0, 0.04);
    Ok(Box::new(move |t: f64| {
        let cup = if t < 2.5 {
            // Carry upright, turning to face the target.
            let a = ease(t, 0.0, 2.5);
            let lip = start_lip.lerp(&above, a);
            let start_yaw = {
                let x = start_cup.rotation * Vector3::x();
                x.y.atan2(x.x)
            };
            let yaw = start_yaw + super::wrap(goal_yaw - start_yaw) * a;
            let rot = UnitQuaternion::from_axis_angle(&Vector3::z_axis(), yaw);
            Isometry3::from_parts(Translation3::from(lip - rot * lip_local.coords), rot)
        } else if t < 3.5 {
            cup_at(above.lerp(&lip_goal, ease(t, 2.5, 3.5)), 0.0)
        } else {
            let theta = POUR_ANGLE * ease(t, 3.5, 7.0);
            cup_at(lip_xy + Vector3::new(0.0, 0.0, lip_z(theta)), theta)
        };
        cup * tcp_from_cup
    }))
}
