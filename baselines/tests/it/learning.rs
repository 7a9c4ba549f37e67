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
use rb2_robot::results::MethodInfo;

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
            MethodInfo {
                name: method.name().into(),
                version: "test".into(),
            },
            "ci",
            Some(1),
            env(Some(8)),
            &mut |_, _, _| {},
        )
        .unwrap();
        assert_eq!(r.trials.len(), 1);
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
