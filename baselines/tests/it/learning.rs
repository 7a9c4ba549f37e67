//! Each baseline's loss falls on a tiny dataset, its checkpoint round-trips bit for bit, and
//! the loaded policy drives the simulator; training resumes after an interrupt; BC-Closed
//! beats a mean-action policy on held-out instances.

use rb2_baselines::checkpoint::{self, Checkpoint};
use rb2_baselines::{
    DeviceChoice, Method, TrainConfig, TrainOptions, load_checkpoint_policy, train_with,
};
use rb2_protocol::task::Task;
use rb2_robot::campaign::evaluate_policy;
use rb2_robot::profile::LabProfile;

use crate::common::{env, out_dir, tiny, zipping_data};

fn opts() -> TrainOptions {
    TrainOptions {
        device: DeviceChoice::Cpu,
        seed: 7,
        ..Default::default()
    }
}

/// Trains `method`, checks every stage's loss fell, round-trips the checkpoint and runs the
/// policy for one short episode.
fn learns_and_round_trips(method: Method, cfg: TrainConfig) {
    let data = zipping_data();
    let out = out_dir(method.name());
    let s = train_with(
        method,
        Task::Zipping,
        &data,
        &out,
        cfg,
        &opts(),
        &mut |_| {},
    )
    .unwrap();
    assert!(!s.losses.is_empty());
    for (stage, first, last) in &s.losses {
        assert!(last.is_finite() && first.is_finite());
        assert!(
            last < first,
            "{method}: stage {stage} loss did not fall: {first} → {last}"
        );
    }
    // Round trip: load the saved network and save it again: identical tensors, identical
    // weights file hash.
    let ck = Checkpoint::open(&out).unwrap();
    assert_eq!(ck.spec.method, method);
    assert!(ck.meta.complete);
    let model = ck.load_model(tch::Device::Cpu).unwrap();
    let again = out_dir(&format!("{}-again", method.name()));
    let d2 = checkpoint::save(&again, &model, &ck.norm, &ck.meta).unwrap();
    assert_eq!(Checkpoint::open(&d2).unwrap().weights_hash, ck.weights_hash);
    assert_eq!(s.identity.weights_hash, ck.weights_hash);
    if method.is_policy() {
        let mut p = load_checkpoint_policy(&out).unwrap();
        let r = evaluate_policy(
            Task::Zipping,
            &LabProfile::lab_a(),
            &mut *p,
            0,
            (method.name(), "test"),
            "ci",
            Some(1),
            env(Some(8)),
            &mut |_, _, _| {},
        )
        .unwrap();
        assert_eq!(r.trials.len(), 1);
        // The results file says what ran: this checkpoint's code, config and weights.
        assert_eq!(r.method.identity(), s.identity);
        assert_eq!(r.method.identity(), ck.identity());
    }
    let _ = std::fs::remove_dir_all(&out);
    let _ = std::fs::remove_dir_all(&again);
}

#[test]
fn pose_pretraining_learns() {
    learns_and_round_trips(Method::Pose, tiny());
}

#[test]
fn bc_closed_learns() {
    learns_and_round_trips(Method::BcClosed, tiny());
}

#[test]
fn bc_open_learns() {
    learns_and_round_trips(Method::BcOpen, tiny());
}

#[test]
fn ndp_learns() {
    learns_and_round_trips(Method::Ndp, tiny());
}

#[test]
fn bc_lstm_learns() {
    learns_and_round_trips(Method::BcLstm, tiny());
}

#[test]
fn morel_learns() {
    learns_and_round_trips(Method::Morel, tiny());
}

#[test]
fn training_resumes_after_an_interrupt_and_refuses_another_config() {
    let data = zipping_data();
    let out = out_dir("resume");
    let mut cfg = tiny();
    cfg.pose.epochs = 2;
    cfg.bc_closed.epochs = 4;
    let interrupted = TrainOptions {
        stop_after: Some(3),
        ..opts()
    };
    let a = train_with(
        Method::BcClosed,
        Task::Zipping,
        &data,
        &out,
        cfg.clone(),
        &interrupted,
        &mut |_| {},
    )
    .unwrap();
    assert_eq!((a.epochs_run, a.resumed_after), (3, None));
    assert!(!Checkpoint::open(&out).unwrap().meta.complete);
    let mut seen = vec![];
    let b = train_with(
        Method::BcClosed,
        Task::Zipping,
        &data,
        &out,
        cfg.clone(),
        &opts(),
        &mut |p| seen.push(p.epoch),
    )
    .unwrap();
    assert_eq!((b.epochs_run, b.resumed_after), (3, Some(3)));
    assert_eq!(seen, vec![4, 5, 6], "continues after the saved epoch");
    let ck = Checkpoint::open(&out).unwrap();
    assert!(ck.meta.complete && ck.meta.epoch == 6);
    let c = train_with(
        Method::BcClosed,
        Task::Zipping,
        &data,
        &out,
        cfg.clone(),
        &opts(),
        &mut |_| {},
    )
    .unwrap();
    assert_eq!(c.epochs_run, 0, "a finished run is not repeated");
    cfg.bc_closed.lr *= 2.0;
    let err = train_with(
        Method::BcClosed,
        Task::Zipping,
        &data,
        &out,
        cfg,
        &opts(),
        &mut |_| {},
    );
    assert!(
        matches!(
            err,
            Err(rb2_baselines::BaselineError::ResumeMismatch { .. })
        ),
        "{err:?}"
    );
    let _ = std::fs::remove_dir_all(&out);
}

/// Plays a constant action: the mean of every training action.
struct MeanAction([f64; 7]);

impl rb2_robot::policy::Policy for MeanAction {
    fn name(&self) -> &str {
        "mean-action"
    }
    fn reset(
        &mut self,
        _: &rb2_robot::policy::EpisodeContext<'_>,
    ) -> Result<(), rb2_robot::policy::PolicyError> {
        Ok(())
    }
    fn act(
        &mut self,
        _: &rb2_robot::env::Observation,
    ) -> Result<rb2_robot::env::Action, rb2_robot::policy::PolicyError> {
        Ok(rb2_robot::env::Action {
            joint_targets: self.0,
        })
    }
    fn identity(&self) -> rb2_baselines::MethodIdentity {
        rb2_robot::policy::builtin_identity("mean-action", &format!("{:?}", self.0), None)
    }
}

#[test]
fn bc_closed_beats_the_mean_action_on_held_out_instances() {
    use rb2_robot::campaign::run_episode;
    use rb2_robot::env::SimEnv;
    use rb2_robot::episode::{DatasetWriter, Episode, read_dataset_index};
    use rb2_robot::policy::ExpertPolicy;

    // 12 full-length zipping demos.
    let data = crate::common::cached("zipping-full", |dir| {
        rb2_robot::campaign::collect(
            Task::Zipping,
            &LabProfile::lab_a(),
            &dir.join("demos"),
            0,
            Some(12),
            env(None),
            &mut |_, _, _| {},
        )
        .unwrap();
    });
    let demos = data.join("demos");
    let (_, metas) = read_dataset_index(&demos).unwrap();
    let mut mean = [0.0; 7];
    let mut n = 0.0;
    for m in &metas {
        for a in Episode::read(&DatasetWriter::episode_path(&demos, m.episode_index))
            .unwrap()
            .actions
        {
            for j in 0..7 {
                mean[j] += a[j];
            }
            n += 1.0;
        }
    }
    let mean = mean.map(|s| s / n);

    let mut cfg = tiny();
    cfg.bc_closed.epochs = 12;
    let out = out_dir("bc-vs-mean");
    train_with(
        Method::BcClosed,
        Task::Zipping,
        &data,
        &out,
        cfg,
        &opts(),
        &mut |_| {},
    )
    .unwrap();
    let mut bc = load_checkpoint_policy(&out).unwrap();

    // Held-out instances: the test split's fresh positions (every 3rd, objects seen and unseen).
    let insts: Vec<_> = Task::Zipping
        .protocol()
        .instances(rb2_protocol::task::Split::Test, 5)
        .into_iter()
        .step_by(3)
        .take(4)
        .collect();
    let mut sim = SimEnv::sim(LabProfile::lab_a(), env(None)).unwrap();
    let (mut off_bc, mut off_mean, mut err_bc, mut err_mean, mut m_bc, mut m_mean) =
        (0.0, 0.0, 0.0, 0.0, 0.0, 0.0);
    let sq = |a: &[f64; 7], e: &[f64; 7]| (0..7).map(|j| (a[j] - e[j]).powi(2)).sum::<f64>();
    for (i, inst) in insts.iter().enumerate() {
        let seed = 100 + i as u64;
        let expert = run_episode(&mut sim, &mut ExpertPolicy::new(), inst, seed, false)
            .unwrap()
            .episode;
        let steps = expert.actions.len() as f64;
        // Offline: BC's action for each of the expert's held-out observations.
        let ctx = rb2_robot::policy::EpisodeContext {
            instance: inst,
            seed,
            horizon: expert.actions.len() as u32,
            control_hz: 30,
            start_joints: expert.joint_pos[0],
            privileged: None,
        };
        bc.reset(&ctx).unwrap();
        for (t, a) in expert.actions.iter().enumerate() {
            let obs = rb2_robot::env::Observation {
                image: rb2_robot::render::Image {
                    width: expert.width,
                    height: expert.height,
                    rgb: expert.frame(t).unwrap().to_vec(),
                },
                joint_positions: expert.joint_pos[t],
                joint_velocities: expert.joint_vel[t],
                step: t as u32,
            };
            off_bc += sq(&bc.act(&obs).unwrap().joint_targets, a) / steps;
            off_mean += sq(&mean, a) / steps;
        }
        // Closed loop: the policies drive the simulator.
        let b = run_episode(&mut sim, &mut *bc, inst, seed, false)
            .unwrap()
            .episode;
        let c = run_episode(&mut sim, &mut MeanAction(mean), inst, seed, false)
            .unwrap()
            .episode;
        let mse = |x: &Episode| {
            x.actions
                .iter()
                .zip(&expert.actions)
                .map(|(a, e)| sq(a, e))
                .sum::<f64>()
                / steps
        };
        err_bc += mse(&b);
        err_mean += mse(&c);
        m_bc += b.meta.metric;
        m_mean += c.meta.metric;
    }
    println!(
        "held-out action MSE to the expert, on the expert's observations: bc {off_bc:.4}, \
         mean action {off_mean:.4}; closed loop: bc {err_bc:.4}, mean {err_mean:.4}; \
         metric bc {m_bc:.3}, mean {m_mean:.3}"
    );
    // On held-out instances' observations BC-Closed must read the phase of the task off the
    // image: the expert's targets sweep the arm from the start pose to the tab and along the
    // track, so a constant is far from them most of the episode. Half the constant's error
    // leaves room for a tiny network's noise and fails a policy that learned only the mean
    // (ratio ≈ 1) or nothing (ratio > 1).
    assert!(off_bc < 0.5 * off_mean, "bc {off_bc} vs mean {off_mean}");
    // In closed loop it must not do worse at the task than the constant. (With 24×32 images
    // and 12 demos it mostly stays near the start pose: the expert's first targets barely
    // move, so the start image maps to the start pose — the copycat fixed point of
    // closed-loop BC; baselines/README.md, "Known behaviour".)
    assert!(m_bc >= m_mean, "metric: bc {m_bc} vs mean {m_mean}");
    let _ = std::fs::remove_dir_all(&out);
}
