//! Zipping expert: reach the pull's tab from above, then draw it along the zip's track
//! (straight, round the corner, straight) at a steady pace, leading the slider by the grip's
//! stretch so the pull always moves along the track and never against it.

use nalgebra::{Isometry3, Point3, Translation3, UnitQuaternion, Vector3};
use rb2_protocol::task::{Task, TaskInstance};

use super::{TcpPlan, blend, ease, need_pose};
use crate::error::RobotError;
use crate::scene::PrivilegedState;
use crate::tasks::families;
use crate::tasks::zipping::TAB_HEIGHT;

/// Time the pull reaches the tab and starts pulling, and the time the track is done (s).
pub const PULL_START: f64 = 3.0;
pub const PULL_END: f64 = 8.5;
/// How far ahead of the slider's nominal point the fingers are kept (m).
pub const LEAD: f64 = 0.003;

pub fn plan(
    instance: &TaskInstance,
    p: &PrivilegedState,
    start_tcp: &Isometry3<f64>,
) -> Result<TcpPlan, RobotError> {
    let lunchbox = families::lunchbox(instance.object.shape)
        .map_err(|e| crate::tasks::scene_error(Task::Zipping, e.to_string()))?;
    let frame = *need_pose(p, Task::Zipping, "lunchbox")?;
    let track = lunchbox.track();
    let len = track.length();
    let yaw = {
        let x = frame.rotation * Vector3::x();
        x.y.atan2(x.x)
    };
    let start_yaw = {
        let x = start_tcp.rotation * Vector3::x();
        x.y.atan2(x.x)
    };
    let rot = UnitQuaternion::from_axis_angle(&Vector3::z_axis(), super::wrap(yaw - start_yaw))
        * start_tcp.rotation;
    let point = move |s: f64| {
        let (q, t) = track.at(s);
        let over = s - len;
        let mut w = frame.transform_point(&Point3::new(q[0], q[1], q[2]));
        let tw = frame.transform_vector(&Vector3::new(t[0], t[1], t[2]));
        if over > 0.0 {
            w += tw * over;
        }
        w.coords + Vector3::new(0.0, 0.0, TAB_HEIGHT)
    };
    let tab = point(0.0);
    let start = *start_tcp;
    let above = Isometry3::from_parts(Translation3::from(tab + Vector3::new(0.0, 0.0, 0.06)), rot);
    let on_tab = Isometry3::from_parts(Translation3::from(tab), rot);
    Ok(Box::new(move |t: f64| {
        if t < 2.0 {
            blend(&start, &above, ease(t, 0.0, 2.0))
        } else if t < PULL_START {
            blend(&above, &on_tab, ease(t, 2.0, PULL_START))
        } else {
            let a = ease(t, PULL_START, PULL_END);
            let s = a * (len + 0.01) + LEAD * ease(t, PULL_START, PULL_START + 0.5);
            Isometry3::from_parts(Translation3::from(point(s)), rot)
        }
    }))
}
