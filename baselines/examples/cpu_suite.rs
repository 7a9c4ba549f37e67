//! Trains the whole suite for one task at a preset and prints what each method cost: the
//! check behind the `cpu` preset's "≤ 30 min on two cores" (and a smoke test of the full
//! pipeline: collect → pose pairs → noisy demos → random interaction → six trainings).
//!
//! `cargo run --release -p rb2-baselines --example cpu_suite -- [DIR] [DEMOS] [PAIRS]`
//! (defaults: a temp dir, the task's whole training grid, 1,200 pairs). Env: RB2_TASK
//! (zipping), RB2_PRESET (cpu), RB2_THREADS (the preset's).

#![allow(clippy::unwrap_used, clippy::expect_used)] // tests, benches and examples may panic on a broken fixture

use std::time::Instant;

use rb2_baselines::suite::{self, SuiteData};
use rb2_baselines::{DeviceChoice, Preset, TrainOptions};
use rb2_protocol::task::Task;
use rb2_robot::env::EnvConfig;
use rb2_robot::profile::LabProfile;

fn main() -> Result<(), Box<dyn std::error::Error>> {
    let args: Vec<String> = std::env::args().skip(1).collect();
    let dir = args
        .first()
        .map(Into::into)
        .unwrap_or_else(|| std::env::temp_dir().join("rb2-cpu-suite"));
    let task: Task = std::env::var("RB2_TASK")
        .unwrap_or_else(|_| "zipping".into())
        .parse()?;
    let demos: Option<usize> = args.get(1).map(|s| s.parse()).transpose()?;
    let pairs: u32 = args.get(2).map(|s| s.parse()).transpose()?.unwrap_or(1200);
    let preset: Preset = std::env::var("RB2_PRESET")
        .unwrap_or_else(|_| "cpu".into())
        .parse()?;
    let mut config = preset.config();
    if let Ok(t) = std::env::var("RB2_THREADS") {
        config.threads = t.parse()?;
    }
    let env = EnvConfig {
        width: config.encoder.width as u32,
        height: config.encoder.height as u32,
        horizon: None,
    };
    let profile = LabProfile::lab_a();
    let t = Instant::now();
    let data = SuiteData {
        demos,
        pose_pairs: pairs,
        random_episodes: demos.unwrap_or(60) / 2,
        ..SuiteData::default()
    };
    suite::collect_data(task, &profile, &dir, env, &data, &mut |part| {
        println!("{part}: {:.1} s", t.elapsed().as_secs_f64());
    })?;
    let opts = TrainOptions {
        device: DeviceChoice::Auto,
        seed: 0,
        ..Default::default()
    };
    let train = std::env::var("RB2_EVAL_ONLY").is_err();
    if train {
        let mut total = 0.0;
        for (method, s) in suite::train(task, &dir, &config, &opts, &mut |_, _| {})? {
            total += s.seconds;
            println!(
                "{method}: {:.1} s, {} epochs, {:.0} samples/s, losses {:?}",
                s.seconds, s.epochs_run, s.samples_per_s, s.losses
            );
        }
        println!("whole suite: {:.1} s ({:.1} min)", total, total / 60.0);
    }
    // Evaluate every policy on the first RB2_EVAL (10) test instances under lab-a.
    let n: usize = std::env::var("RB2_EVAL")
        .ok()
        .and_then(|v| v.parse().ok())
        .unwrap_or(10);
    for method in rb2_baselines::Method::ALL
        .into_iter()
        .filter(|m| m.is_policy())
    {
        let mut p = rb2_baselines::load_checkpoint_policy(&dir.join(method.name()))?;
        let t = Instant::now();
        if std::env::var("RB2_EVAL_TRAIN").is_ok() {
            // The training grid's instances (seen objects and positions), for comparison.
            let s = rb2_robot::campaign::collect_policy(
                task,
                &profile,
                &mut *p,
                &dir.join(format!("eval-train-{method}")),
                0,
                Some(n),
                env,
                &mut |_, _, _| {},
            )?;
            println!(
                "eval-train {method}: {} episodes, {} successes, mean metric {:.3} ({:.1} s)",
                s.episodes,
                s.successes,
                s.mean_metric,
                t.elapsed().as_secs_f64()
            );
            continue;
        }
        let r = rb2_robot::campaign::evaluate_policy(
            task,
            &profile,
            &mut *p,
            0,
            (method.name(), "cpu-suite"),
            "cpu-suite",
            Some(n),
            env,
            &mut |_, _, _| {},
        )?;
        println!(
            "eval {method}: {} trials, success rate {:.2}, mean metric {:.3} ({:.1} s)",
            r.trials.len(),
            r.success_rate(),
            r.mean_metric(),
            t.elapsed().as_secs_f64()
        );
    }
    Ok(())
}
