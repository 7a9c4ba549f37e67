//! Scripted experts: the demonstrators of the simulated tasks (DESIGN §9).
//!
//! Each expert reads privileged state once at the start of an episode (object poses from
//! the scene, plus the family geometry its instance names), writes down a task-space plan as
//! a function from time to the pose of the held tool, and turns it into 7 joint targets per
//! control step with the damped-least-squares IK, each solve seeded with the previous
//! solution so the joint trajectory is continuous. The joint trajectory is the expert's
//! whole output: it is deterministic in (instance, profile, start configuration), which is
//! what makes recorded demonstrations bit-reproducible and replayable.
//!
//! Measured success on the full training grids (`rollout::success::
//! full_training_success_rate`, 2026-12-13, with the world's 2 solver iterations): under
//! lab-a pouring 135/135, scooping 125/126 (99.2 %, mean metric 0.875; the one miss is a
//! rice scoop of 0.48), zipping 60/60, insertion 63/63. Under lab-c insertion was 25/63
//! until the gain error stopped scaling damping by the full factor: at ×1.2 damping the
//! explicit PD fell into a 120 Hz limit cycle on joints 1 and 3 (a numerical artefact, see
//! `sim::ArmConfig::gain_scale`) that walked the block onto the lid's edge. With damping
//! scaled by the square root (2026-12-13): insertion lab-c 62/63, lab-b 62/63; zipping
//! lab-b and lab-c 60/60; scooping lab-c 124/126 (mean 0.891; 126/126, mean 0.904, before);
//! pouring lab-c 135/135.
//! lab-a is bit-identical (gain 1). Rice became round grains with rolling resistance
//! (`tasks::granular`, 2026-12-13): its 42 training instances then scooped 42/42 under lab-a
//! (mean 0.927) and lab-c (mean 0.956); lentil and beans episodes are unchanged, so lab-a
//! scooping is 126/126. Full scooping grids after the change: lab-b 126/126 (mean 0.928),
//! lab-c 126/126 (mean 0.974).

pub mod insertion;
pub mod pouring;
pub mod rollout;
pub mod scooping;
pub mod zipping;

use nalgebra::{Isometry3, Translation3, UnitQuaternion, Vector3};
use rb2_protocol::task::{Task, TaskInstance};

use crate::error::RobotError;
use crate::franka::{self, DOF, IkOptions};
use crate::scene::PrivilegedState;

/// A task-space plan: the TCP pose the expert wants at time `t` (seconds from the start).
pub type TcpPlan = Box<dyn Fn(f64) -> Isometry3<f64>>;

/// Joint targets for `steps` control steps at `hz`, tracking `plan` from configuration `q0`.
/// Target `k` (0-based) is the IK solution for the plan at `t = (k + 1) / hz`.
pub fn follow(
    plan: &dyn Fn(f64) -> Isometry3<f64>,
    q0: &[f64; DOF],
    steps: u32,
    hz: u32,
) -> Result<Vec<[f64; DOF]>, RobotError> {
    let opts = IkOptions {
        max_iterations: 200,
        position_tolerance: 2e-4,
        orientation_tolerance: 2e-3,
        // Track the seed's posture: keeps the arm in one IK branch for the whole episode.
        null_space_gain: 0.01,
        ..IkOptions::default()
    };
    let mut q = *q0;
    let mut out = Vec::with_capacity(steps as usize);
    for k in 0..steps {
        let t = f64::from(k + 1) / f64::from(hz.max(1));
        let target = plan(t);
        q = match franka::ik(&target, &q, &opts) {
            Ok(sol) => sol,
            // Unreachable this step (the plan brushes a joint limit): hold the last solution
            // rather than jump; the task metric will show any harm.
            Err(RobotError::IkDidNotConverge { .. }) => q,
            Err(e) => return Err(e),
        };
        out.push(q);
    }
    Ok(out)
}

/// The expert's joint trajectory for one episode of `instance`.
pub fn plan(
    instance: &TaskInstance,
    privileged: &PrivilegedState,
    q0: &[f64; DOF],
) -> Result<Vec<[f64; DOF]>, RobotError> {
    let protocol = instance.task.protocol();
    let start = franka::fk_tcp(q0);
    let tcp_plan: TcpPlan = match instance.task {
        Task::Pouring => pouring::plan(instance, privileged, &start)?,
        Task::Scooping => scooping::plan(instance, privileged, &start)?,
        Task::Zipping => zipping::plan(instance, privileged, &start)?,
        Task::Insertion => insertion::plan(instance, privileged, &start)?,
    };
    follow(&*tcp_plan, q0, protocol.horizon, protocol.control_hz)
}

/// A policy that plays a precomputed joint trajectory (the expert's, or a recorded one).
#[derive(Debug, Clone, PartialEq)]
pub struct TrajectoryPolicy {
    pub trajectory: Vec<[f64; DOF]>,
}

impl TrajectoryPolicy {
    /// The target for control step `k`; past the end, the last target (or `fallback`).
    pub fn act(&self, k: usize, fallback: &[f64; DOF]) -> [f64; DOF] {
        self.trajectory
            .get(k)
            .or(self.trajectory.last())
            .copied()
            .unwrap_or(*fallback)
    }
}

/// A named pose from privileged state, or a scene error naming what was missing.
pub fn need_pose<'a>(
    p: &'a PrivilegedState,
    task: Task,
    name: &str,
) -> Result<&'a Isometry3<f64>, RobotError> {
    p.pose(name)
        .ok_or_else(|| crate::tasks::scene_error(task, format!("privileged state lacks {name}")))
}

/// A named value from privileged state.
pub fn need_value(p: &PrivilegedState, task: Task, name: &str) -> Result<f64, RobotError> {
    p.value(name)
        .ok_or_else(|| crate::tasks::scene_error(task, format!("privileged state lacks {name}")))
}

/// Smoothstep in [0, 1] of `t` between `t0` and `t1` (zero velocity at both ends).
pub fn ease(t: f64, t0: f64, t1: f64) -> f64 {
    if t1 <= t0 {
        return if t >= t1 { 1.0 } else { 0.0 };
    }
    let x = ((t - t0) / (t1 - t0)).clamp(0.0, 1.0);
    x * x * (3.0 - 2.0 * x)
}

/// Interpolates two poses (linear translation, slerp rotation) at `a` in [0, 1].
pub fn blend(p: &Isometry3<f64>, q: &Isometry3<f64>, a: f64) -> Isometry3<f64> {
    let t = p.translation.vector.lerp(&q.translation.vector, a);
    let r = p
        .rotation
        .try_slerp(&q.rotation, a, 1e-9)
        .unwrap_or(if a < 0.5 { p.rotation } else { q.rotation });
    Isometry3::from_parts(Translation3::from(t), r)
}

/// Piecewise plan through `(time, pose)` keyframes with eased segments; holds the last.
pub fn keyframes(frames: Vec<(f64, Isometry3<f64>)>) -> impl Fn(f64) -> Isometry3<f64> {
    move |t| {
        let mut pose = frames
            .first()
            .map(|f| f.1)
            .unwrap_or_else(Isometry3::identity);
        for w in frames.windows(2) {
            let ((t0, p0), (t1, p1)) = (w[0], w[1]);
            if t >= t0 {
                pose = blend(&p0, &p1, ease(t, t0, t1));
            }
        }
        pose
    }
}

/// Rotation about world z by `yaw` applied to `base`.
pub fn yawed(base: &UnitQuaternion<f64>, yaw: f64) -> UnitQuaternion<f64> {
    UnitQuaternion::from_axis_angle(&Vector3::z_axis(), yaw) * base
}

/// Wraps an angle into (−π, π].
pub fn wrap(a: f64) -> f64 {
    let t = std::f64::consts::TAU;
    let r = a.rem_euclid(t);
    if r > std::f64::consts::PI { r - t } else { r }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn keyframes_interpolate_and_hold() {
        let a = Isometry3::translation(0.0, 0.0, 0.0);
        let b = Isometry3::translation(1.0, 0.0, 0.0);
        let f = keyframes(vec![(0.0, a), (1.0, b)]);
        assert_eq!(f(-1.0).translation.x, 0.0);
        assert!((f(0.5).translation.x - 0.5).abs() < 1e-12);
        assert_eq!(f(2.0).translation.x, 1.0);
        assert!((wrap(3.0 * std::f64::consts::PI) - std::f64::consts::PI).abs() < 1e-12);
        assert_eq!(ease(0.5, 1.0, 1.0), 0.0);
    }

    #[test]
    fn following_a_reachable_line_tracks_it_with_ik() {
        let start = franka::fk_tcp(&franka::HOME);
        let goal = Isometry3::from_parts(Translation3::new(0.5, 0.1, 0.3), start.rotation);
        let f = keyframes(vec![(0.0, start), (1.0, goal)]);
        let q = follow(&f, &franka::HOME, 45, 30).unwrap();
        assert_eq!(q.len(), 45);
        let end = franka::fk_tcp(q.last().unwrap());
        assert!((end.translation.vector - goal.translation.vector).norm() < 1e-3);
        for w in q.windows(2) {
            for (a, b) in w[0].iter().zip(&w[1]) {
                assert!((b - a).abs() < 0.2, "continuous");
            }
        }
        let p = TrajectoryPolicy {
            trajectory: q.clone(),
        };
        assert_eq!(p.act(1000, &franka::HOME), *q.last().unwrap());
    }
}
