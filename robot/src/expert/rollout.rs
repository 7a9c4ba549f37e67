//! Headless expert rollouts: the physics of an episode without cameras.
//!
//! Used by the expert success-rate tests and the fuller rate measurement, where rendering
//! would only cost time. It drives the arm exactly as an episode does — one joint target
//! per control period, delayed by the profile's latency, the scene's `pre_step` before every
//! physics step — so the metric it reports is the metric of a rendered episode.

use rand_chacha::ChaCha8Rng;
use rand_core::SeedableRng;
use rb2_protocol::task::TaskInstance;

use crate::error::RobotError;
use crate::franka::DOF;
use crate::profile::LabProfile;
use crate::sim::{ArmConfig, SimArm, World};

/// What a headless rollout measured.
#[derive(Debug, Clone, PartialEq)]
pub struct RolloutOutcome {
    pub metric: f64,
    pub success: bool,
    /// Joint positions after each control step.
    pub joint_pos: Vec<[f64; DOF]>,
}

/// Runs the scripted expert on `instance` under `profile` with simulator seed `seed`.
pub fn run_expert(
    instance: &TaskInstance,
    profile: &LabProfile,
    seed: u64,
) -> Result<RolloutOutcome, RobotError> {
    run_with(instance, profile, seed, |q0, scene_state| {
        super::plan(instance, scene_state, q0)
    })
}

/// Runs a joint trajectory chosen by `policy` (given the start configuration and the
/// privileged state after the scene is built).
pub fn run_with(
    instance: &TaskInstance,
    profile: &LabProfile,
    seed: u64,
    policy: impl FnOnce(
        &[f64; DOF],
        &crate::scene::PrivilegedState,
    ) -> Result<Vec<[f64; DOF]>, RobotError>,
) -> Result<RolloutOutcome, RobotError> {
    profile.validate()?;
    let protocol = instance.task.protocol();
    let mut world = World::new();
    let q0 = crate::tasks::start_configuration(instance.task);
    let config = ArmConfig {
        gain_scale: profile.gain_scale,
        control_hz: protocol.control_hz,
        ..ArmConfig::default()
    };
    let mut arm = SimArm::build(&mut world, &q0, &config)?;
    let mut rng = ChaCha8Rng::seed_from_u64(seed);
    let mut scene = crate::tasks::build_scene(&mut world, &arm, instance, profile, &mut rng)?;
    let privileged = scene.privileged(&world);
    let trajectory = policy(&q0, &privileged)?;
    let latency = profile.latency_steps as usize;
    let mut joint_pos = Vec::with_capacity(protocol.horizon as usize);
    for k in 0..protocol.horizon as usize {
        let target = if k >= latency {
            trajectory.get(k - latency).copied().unwrap_or(q0)
        } else {
            q0
        };
        arm.set_joint_targets(target)?;
        for _ in 0..arm.steps_per_action() {
            scene.pre_step(&mut world, &arm);
            arm.step(&mut world)?;
        }
        joint_pos.push(arm.joint_positions(&world));
    }
    let metric = scene.metric(&world);
    Ok(RolloutOutcome {
        metric,
        success: crate::results::is_success(instance.task, metric),
        joint_pos,
    })
}

#[cfg(test)]
mod tests {
    use super::*;
    use rb2_protocol::task::{Split, Task};

    /// Development aid: prints the expert's metric on a few training instances per task.
    #[test]
    #[ignore]
    fn print_expert_metrics() {
        let task: Option<Task> = std::env::var("RB2_TASK").ok().and_then(|t| t.parse().ok());
        let n: usize = std::env::var("RB2_N")
            .ok()
            .and_then(|t| t.parse().ok())
            .unwrap_or(3);
        for t in Task::ALL {
            if task.is_some_and(|x| x != t) {
                continue;
            }
            let inst = t.protocol().instances(Split::Train, 0);
            let stride = (inst.len() / n).max(1);
            for i in inst.iter().step_by(stride).take(n) {
                let start = std::time::Instant::now();
                let r = run_expert(i, &LabProfile::lab_a(), 1);
                println!(
                    "{t} {} pos {}: {:?} ({:.2}s)",
                    i.object.name,
                    i.position.id,
                    r.map(|r| r.metric),
                    start.elapsed().as_secs_f64()
                );
            }
        }
    }
}

#[cfg(test)]
mod debug {
    use super::*;
    use crate::franka;
    use rb2_protocol::task::{Split, Task};

    /// Development aid: traces one expert episode (RB2_TASK, RB2_I = instance index).
    #[test]
    #[ignore]
    fn trace_expert_episode() {
        let task: Task = std::env::var("RB2_TASK")
            .ok()
            .and_then(|t| t.parse().ok())
            .unwrap_or(Task::Pouring);
        let i: usize = std::env::var("RB2_I")
            .ok()
            .and_then(|t| t.parse().ok())
            .unwrap_or(0);
        let inst = task.protocol().instances(Split::Train, 0)[i].clone();
        let profile = LabProfile::lab_a();
        let protocol = task.protocol();
        let mut world = World::new();
        let q0 = crate::tasks::start_configuration(task);
        let mut arm = SimArm::build(&mut world, &q0, &ArmConfig::default()).unwrap();
        let mut rng = ChaCha8Rng::seed_from_u64(1);
        let mut scene =
            crate::tasks::build_scene(&mut world, &arm, &inst, &profile, &mut rng).unwrap();
        let privileged = scene.privileged(&world);
        println!("{:?} at {:?}", inst.object, inst.position.metres());
        println!("privileged {privileged:?}");
        println!(
            "tcp0 {:?}",
            franka::fk_tcp(&q0).translation.vector.as_slice()
        );
        let start = franka::fk_tcp(&q0);
        let tcp_plan: super::super::TcpPlan = match task {
            Task::Pouring => super::super::pouring::plan(&inst, &privileged, &start).unwrap(),
            Task::Scooping => super::super::scooping::plan(&inst, &privileged, &start).unwrap(),
            Task::Zipping => super::super::zipping::plan(&inst, &privileged, &start).unwrap(),
            Task::Insertion => super::super::insertion::plan(&inst, &privileged, &start).unwrap(),
        };
        let traj = super::super::follow(&*tcp_plan, &q0, protocol.horizon, 30).unwrap();
        for k in 0..protocol.horizon as usize {
            arm.set_joint_targets(traj[k]).unwrap();
            for _ in 0..arm.steps_per_action() {
                scene.pre_step(&mut world, &arm);
                arm.step(&mut world).unwrap();
            }
            if k % 15 == 0 {
                let t = (k + 1) as f64 / 30.0;
                let want = tcp_plan(t).translation.vector;
                let ik = franka::fk_tcp(&traj[k]).translation.vector;
                let got = arm.tcp_pose(&world).translation.vector;
                let p = scene.privileged(&world);
                println!(
                    "t={t:.2} plan {:.3?} ik_err {:.4} track_err {:.4} metric {:.3} vals {:?}",
                    want.as_slice(),
                    (ik - want).norm(),
                    (got - ik).norm(),
                    scene.metric(&world),
                    p.values
                );
            }
        }
    }
}

#[cfg(test)]
mod reach {
    use crate::franka::{self, IkOptions};
    use nalgebra::{Isometry3, Translation3, UnitQuaternion, Vector3};

    /// Development aid: how far the TCP-down hand can roll/pitch at a pouring spot.
    #[test]
    #[ignore]
    fn pour_reach() {
        let opts = IkOptions::default();
        let down = franka::fk_tcp(&franka::HOME).rotation;
        for (name, axis) in [
            ("pitch+y", Vector3::y_axis()),
            ("pitch-y", -Vector3::y_axis()),
            ("roll+x", Vector3::x_axis()),
            ("roll-x", -Vector3::x_axis()),
        ] {
            let mut q = franka::HOME;
            let mut best = 0.0;
            for i in 0..=60 {
                let th = 2.2 * f64::from(i) / 60.0;
                let r = UnitQuaternion::from_axis_angle(&axis, th) * down;
                let t = Isometry3::from_parts(Translation3::new(0.5, -0.1, 0.2), r);
                match franka::ik(&t, &q, &opts) {
                    Ok(s) => {
                        q = s;
                        best = th;
                    }
                    Err(_) => break,
                }
            }
            println!("{name}: reached {best:.2} rad, q {q:.2?}");
        }
    }
}
