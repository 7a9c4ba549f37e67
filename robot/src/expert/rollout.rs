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
                let profile = std::env::var("RB2_PROFILE").unwrap_or_else(|_| "lab-a".into());
                let r = run_expert(i, &LabProfile::named(&profile).unwrap(), 1);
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
        let profile =
            LabProfile::named(&std::env::var("RB2_PROFILE").unwrap_or_else(|_| "lab-a".into()))
                .unwrap();
        let protocol = task.protocol();
        let mut world = World::new();
        let q0 = crate::tasks::start_configuration(task);
        let config = ArmConfig {
            gain_scale: profile.gain_scale,
            ..ArmConfig::default()
        };
        let mut arm = SimArm::build(&mut world, &q0, &config).unwrap();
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
        let png = std::env::var("RB2_PNG").ok();
        let mut cam_profile = profile.clone();
        let (ox, oy, _) = inst.position.metres();
        let knob = |n: &str, d: f64| {
            std::env::var(n)
                .ok()
                .and_then(|v| v.parse().ok())
                .unwrap_or(d)
        };
        cam_profile.camera.eye = [
            ox + knob("RB2_EX", 0.05),
            oy + knob("RB2_EY", -0.4),
            knob("RB2_EZ", 0.35),
        ];
        cam_profile.camera.target = [ox, oy, 0.05];
        cam_profile.camera.fov_y_deg = knob("RB2_FOV", 55.0);
        let renderer = crate::render::Renderer::new(&cam_profile, 480, 360).unwrap();
        for (k, target) in traj.iter().enumerate() {
            if let Some(dir) = &png
                && k % (knob("RB2_EVERY", 30.0) as usize) == 0
            {
                world.refresh_queries();
                let img = renderer.render(&world);
                std::fs::write(format!("{dir}/trace_{k:03}.png"), img.to_png().unwrap()).unwrap();
            }
            arm.set_joint_targets(*target).unwrap();
            for _ in 0..arm.steps_per_action() {
                scene.pre_step(&mut world, &arm);
                arm.step(&mut world).unwrap();
            }
            if k % 15 == 0 {
                let t = (k + 1) as f64 / 30.0;
                let want = tcp_plan(t).translation.vector;
                let ik = franka::fk_tcp(target).translation.vector;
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

#[cfg(test)]
mod success {
    use super::*;
    use rb2_protocol::task::{Split, Task};

    /// Every `stride`-th training instance of `task`, at most `n` of them. The stride is
    /// one more than an even split so that consecutive picks differ in position as well as
    /// object (the grid is object-major: a stride that is a multiple of the positions per
    /// object samples one position only, which hid a reach failure at scooping's position 2).
    fn sample(task: Task, n: usize) -> Vec<TaskInstance> {
        let all = task.protocol().instances(Split::Train, 0);
        let stride = (all.len() / n).max(1) + 1;
        all.into_iter().step_by(stride).take(n).collect()
    }

    #[test]
    fn profiles_change_raw_scores_while_staying_solvable() {
        // Insertion: both the reference lab and lab C (two steps of latency, stiffer gains,
        // lighter and slipperier objects) solve the sampled instances (full grids: 63/63 and
        // 62/63, see the module docs of `expert`).
        let insts = sample(Task::Insertion, 6);
        let rate = |p: &LabProfile| {
            insts
                .iter()
                .filter(|i| run_expert(i, p, 1).unwrap().success)
                .count()
        };
        assert_eq!(rate(&LabProfile::lab_a()), insts.len());
        assert!(rate(&LabProfile::lab_c()) + 1 >= insts.len());
        // Zipping, same truncated pull under three labs: different friction, contents mass,
        // gains and latency leave the slider at different places; every lab is solvable by
        // the full expert.
        let inst = &sample(Task::Zipping, 1)[0];
        let truncated = |p: &LabProfile| {
            run_with(inst, p, 1, |q0, s| {
                let mut t = crate::expert::plan(inst, s, q0)?;
                let stop = 170.min(t.len());
                let hold = t[stop - 1];
                t[stop..].fill(hold);
                Ok(t)
            })
            .unwrap()
            .metric
        };
        let labs = [
            LabProfile::lab_a(),
            LabProfile::lab_b(),
            LabProfile::lab_c(),
        ];
        let z: Vec<f64> = labs.iter().map(truncated).collect();
        for (i, a) in z.iter().enumerate() {
            assert!(*a > 0.2, "{z:?}");
            for b in &z[i + 1..] {
                assert!((a - b).abs() > 1e-4, "{z:?}");
            }
        }
        for p in &labs[1..] {
            assert!(run_expert(inst, p, 1).unwrap().success, "{}", p.name);
        }
    }

    #[test]
    fn test_instance_positions_never_equal_training_ones() {
        for task in Task::ALL {
            let p = task.protocol();
            for seed in 0..20 {
                let train: Vec<_> = p
                    .instances(Split::Train, seed)
                    .into_iter()
                    .map(|i| (i.position.x_um, i.position.y_um))
                    .collect();
                for t in p.instances(Split::Test, seed) {
                    assert!(
                        !train.contains(&(t.position.x_um, t.position.y_um)),
                        "{task}"
                    );
                }
            }
        }
    }

    /// The success-rate bar of each task's expert on its training instances (issue 6).
    fn bar(task: Task) -> f64 {
        match task {
            Task::Scooping => 0.7,
            _ => 0.9,
        }
    }

    #[test]
    fn experts_succeed_on_sampled_training_instances() {
        let profile = LabProfile::lab_a();
        for (task, n) in [
            (Task::Pouring, 2),
            (Task::Scooping, 3),
            (Task::Zipping, 3),
            (Task::Insertion, 3),
        ] {
            for (i, inst) in sample(task, n).iter().enumerate() {
                let r = run_expert(inst, &profile, i as u64).unwrap();
                assert!(
                    r.success,
                    "{task} {} pos {}: {}",
                    inst.object.name, inst.position.id, r.metric
                );
            }
        }
    }

    /// The full training-grid success rate of each task's expert (RB2_TASK to pick one,
    /// RB2_PROFILE, default lab-a; RB2_OBJECT to keep only objects whose name contains it,
    /// e.g. `rice`), failing below the task's bar; prints every failure.
    /// Slow (minutes per task): run with `--ignored` and record the figures in the module
    /// docs.
    #[test]
    #[ignore]
    fn full_training_success_rate() {
        let only: Option<Task> = std::env::var("RB2_TASK").ok().and_then(|t| t.parse().ok());
        let only_object = std::env::var("RB2_OBJECT").unwrap_or_default();
        let profile =
            LabProfile::named(&std::env::var("RB2_PROFILE").unwrap_or_else(|_| "lab-a".into()))
                .unwrap();
        for task in Task::ALL {
            if only.is_some_and(|t| t != task) {
                continue;
            }
            // Seeded by the index in the whole grid, so a filtered run repeats its episodes.
            let insts: Vec<_> = task
                .protocol()
                .instances(Split::Train, 0)
                .into_iter()
                .enumerate()
                .filter(|(_, inst)| inst.object.name.contains(&only_object))
                .collect();
            let mut ok = 0;
            let mut sum = 0.0;
            for &(i, ref inst) in &insts {
                let r = run_expert(inst, &profile, i as u64).unwrap();
                ok += usize::from(r.success);
                sum += r.metric;
                if !r.success {
                    println!(
                        "  {task} #{i} {} pos {}: {:.3}",
                        inst.object.name, inst.position.id, r.metric
                    );
                }
            }
            let rate = ok as f64 / insts.len() as f64;
            println!(
                "{task} {}: {ok}/{} successes ({:.1} %), mean metric {:.3}",
                profile.name,
                insts.len(),
                100.0 * rate,
                sum / insts.len() as f64
            );
            if profile.name == "lab-a" {
                assert!(rate >= bar(task), "{task}: {rate} below {}", bar(task));
            }
        }
    }
}
