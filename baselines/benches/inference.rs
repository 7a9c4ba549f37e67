//! Inference cost per control step of every baseline at the `cpu` preset (goal: ≤ 5 ms on
//! two cores), on the real policy path (checkpoint → `Policy::act` with a 64×48 frame), and
//! training throughput of one BC-Closed epoch. The networks are trained for one epoch on one
//! simulator demo: inference cost does not depend on how well they are trained.

#![allow(clippy::unwrap_used, clippy::expect_used)] // tests, benches and examples may panic on a broken fixture

use std::path::PathBuf;
use std::sync::OnceLock;

use rb2_baselines::policy::CheckpointPolicy;
use rb2_baselines::{DeviceChoice, Method, TrainConfig, TrainOptions, train_with};
use rb2_protocol::task::{Split, Task};
use rb2_robot::env::{EnvConfig, Observation};
use rb2_robot::franka;
use rb2_robot::policy::{EpisodeContext, Policy};
use rb2_robot::profile::LabProfile;
use rb2_robot::render::Image;

fn main() {
    divan::main();
}

const W: u32 = 64;
const H: u32 = 48;

fn config() -> TrainConfig {
    let mut c = TrainConfig::cpu();
    for s in [
        &mut c.bc_closed,
        &mut c.bc_open,
        &mut c.ndp,
        &mut c.bc_lstm,
        &mut c.morel.dynamics,
        &mut c.morel.reward,
    ] {
        s.epochs = 1;
    }
    c.threads = 1;
    c
}

fn data() -> &'static PathBuf {
    static D: OnceLock<PathBuf> = OnceLock::new();
    D.get_or_init(|| {
        let dir = std::env::temp_dir().join(format!("rb2-bench-{}", std::process::id()));
        rb2_robot::campaign::collect(
            Task::Zipping,
            &LabProfile::lab_a(),
            &dir,
            0,
            Some(1),
            EnvConfig {
                width: W,
                height: H,
                horizon: None,
            },
            &mut |_, _, _| {},
        )
        .expect("collect");
        dir
    })
}

fn policy(method: Method) -> CheckpointPolicy {
    let out = data().with_extension(method.name());
    let opts = TrainOptions {
        device: DeviceChoice::Cpu,
        seed: 0,
        ..Default::default()
    };
    train_with(
        method,
        Task::Zipping,
        data(),
        &out,
        config(),
        &opts,
        &mut |_| {},
    )
    .expect("train");
    CheckpointPolicy::load(&out, DeviceChoice::Cpu).expect("load")
}

fn obs(step: u32) -> Observation {
    Observation {
        image: Image {
            width: W,
            height: H,
            rgb: (0..W * H * 3).map(|i| (i % 251) as u8).collect(),
        },
        joint_positions: franka::HOME,
        joint_velocities: [0.0; 7],
        step,
    }
}

fn reset(p: &mut CheckpointPolicy) {
    let inst = Task::Zipping.protocol().instances(Split::Test, 0)[0].clone();
    p.reset(&EpisodeContext {
        instance: &inst,
        seed: 0,
        horizon: 299,
        control_hz: 30,
        start_joints: franka::HOME,
        privileged: None,
    })
    .expect("reset");
}

/// One closed-loop step (BC-Closed, BC-LSTM with its state, MOReL's MPPI).
#[divan::bench(args = [Method::BcClosed, Method::BcLstm, Method::Morel], sample_count = 30)]
fn act_per_step(bencher: divan::Bencher, method: Method) {
    tch::set_num_threads(1);
    let mut p = policy(method);
    reset(&mut p);
    let o = obs(1);
    bencher.bench_local(|| p.act(&o).expect("act"));
}

/// Open-loop planning at the first observation (BC-Open: one forward; NDP: forward + DMP).
#[divan::bench(args = [Method::BcOpen, Method::Ndp], sample_count = 30)]
fn plan_at_reset(bencher: divan::Bencher, method: Method) {
    tch::set_num_threads(1);
    let mut p = policy(method);
    let o = obs(0);
    bencher.bench_local(|| {
        reset(&mut p);
        p.act(&o).expect("act")
    });
}

/// One BC-Closed training epoch over one demo (299 samples) at the cpu preset.
#[divan::bench(sample_count = 3)]
fn bc_closed_epoch_299_samples(bencher: divan::Bencher) {
    tch::set_num_threads(1);
    let opts = TrainOptions {
        device: DeviceChoice::Cpu,
        seed: 0,
        ..Default::default()
    };
    let mut k = 0;
    bencher.bench_local(|| {
        k += 1;
        let out = data().with_extension(format!("epoch{k}"));
        let mut c = config();
        c.bc_closed.epochs = 1;
        train_with(
            Method::BcClosed,
            Task::Zipping,
            data(),
            &out,
            c,
            &opts,
            &mut |_| {},
        )
        .expect("train")
    });
}

/// One closed-loop BC-Closed step at the `rb2` preset: the paper's 120×160 input and full
/// VGG-width encoder (goal: ≤ 15 ms), trained for one epoch on one 160×120 demo.
#[divan::bench(sample_count = 20)]
fn act_per_step_rb2_preset(bencher: divan::Bencher) {
    tch::set_num_threads(1);
    let (w, h) = (160, 120);
    let dir = std::env::temp_dir().join(format!("rb2-bench-rb2-{}", std::process::id()));
    let env = EnvConfig {
        width: w,
        height: h,
        horizon: None,
    };
    rb2_robot::campaign::collect(
        Task::Zipping,
        &LabProfile::lab_a(),
        &dir,
        0,
        Some(1),
        env,
        &mut |_, _, _| {},
    )
    .expect("collect");
    let mut cfg = TrainConfig::rb2();
    cfg.bc_closed.epochs = 1;
    cfg.threads = 1;
    let out = dir.with_extension("bc-closed");
    let opts = TrainOptions {
        device: DeviceChoice::Cpu,
        seed: 0,
        ..Default::default()
    };
    train_with(
        Method::BcClosed,
        Task::Zipping,
        &dir,
        &out,
        cfg,
        &opts,
        &mut |_| {},
    )
    .expect("train");
    let mut p = CheckpointPolicy::load(&out, DeviceChoice::Cpu).expect("load");
    reset(&mut p);
    let o = Observation {
        image: Image {
            width: w,
            height: h,
            rgb: (0..w * h * 3).map(|i| (i % 251) as u8).collect(),
        },
        joint_positions: franka::HOME,
        joint_velocities: [0.0; 7],
        step: 1,
    };
    bencher.bench_local(|| p.act(&o).expect("act"));
}

/// One MPPI step alone (100 paths × 10 steps × 4 models at the cpu preset): the planner's
/// stacked ensemble and normalisation tensors rebuilt every step (the code before
/// `planner::Planner`) against built once at load — the old/new ratio in one run.
#[divan::bench(args = ["rebuilt each step", "built once"], sample_count = 30)]
fn mppi_step(bencher: divan::Bencher, how: &str) {
    use rand_chacha::rand_core::SeedableRng;
    tch::set_num_threads(1);
    drop(policy(Method::Morel)); // trains the checkpoint once
    let ck = rb2_baselines::checkpoint::Checkpoint::open(&data().with_extension("morel"))
        .expect("checkpoint");
    let model = ck.load_model(tch::Device::Cpu).expect("model");
    let (parts, st) = (
        model.morel.as_ref().unwrap(),
        ck.norm.morel.as_ref().unwrap(),
    );
    let cfg = model.spec.config.morel.clone();
    let s0 = tch::Tensor::zeros(
        [model.spec.state_dim()],
        (tch::Kind::Float, tch::Device::Cpu),
    );
    let nominal = tch::Tensor::zeros(
        [cfg.horizon as i64, 7],
        (tch::Kind::Float, tch::Device::Cpu),
    );
    let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(1);
    let planner = rb2_baselines::planner::Planner::new(parts, st, tch::Device::Cpu);
    let rebuilt = how == "rebuilt each step";
    bencher.bench_local(|| {
        if rebuilt {
            rb2_baselines::planner::plan(parts, st, &cfg, &s0, &nominal, &mut rng)
        } else {
            planner.plan(parts, &cfg, &s0, &nominal, &mut rng)
        }
    });
}
