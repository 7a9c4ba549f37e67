//! Board derivation at the field's scale (issue #14 item 5): `L` labs × `R` EvalRuns each.
//!
//! Every lab runs campaigns of the five baselines and three shared methods (registered by the
//! first three labs) on the four tasks: 32 EvalRuns a campaign, `RB2_BENCH_TRIALS` (default
//! 10) test trials each, means shifted per lab and per campaign so the local rankings differ.
//! Prints the time of a full derivation, then of re-deriving after one new EvalRun with the
//! local-ranking cache warm (what a node does after each record), and the board's digest.
//! `RB2_BENCH_LABS` (default 100), `RB2_BENCH_RUNS` (EvalRuns per lab, default 10,000),
//! `RB2_BENCH_VERSION` (the ranking version, default the latest).

#![allow(
    clippy::unwrap_used,
    clippy::expect_used,
    clippy::indexing_slicing,
    clippy::disallowed_methods,
    clippy::print_stdout
)] // a bench may panic on a broken fixture and prints its figures

#[path = "../tests/board_support/mod.rs"]
mod board_support;

use std::time::Instant;

use board_support::{Fed, baseline_means, eval_body};
use rb2_protocol::body::Body;
use rb2_protocol::task::Task;
use rb2_ranker::board::{LATEST_VERSION, LocalCache, derive_with_cache};

fn env(name: &str, default: usize) -> usize {
    std::env::var(name)
        .ok()
        .and_then(|v| v.parse().ok())
        .unwrap_or(default)
}

fn main() {
    let labs = env("RB2_BENCH_LABS", 100);
    let runs = env("RB2_BENCH_RUNS", 10_000);
    let trials = env("RB2_BENCH_TRIALS", 10);
    let t = Instant::now();
    let version = env("RB2_BENCH_VERSION", usize::from(LATEST_VERSION));
    let mut fed = Fed::with_genesis(|g| g.ranking_version = u16::try_from(version).unwrap());
    let mut lab_handles: Vec<_> = (0..labs)
        .map(|l| fed.lab(u8::try_from(10 + l).unwrap(), &format!("org-{l}")))
        .collect();
    let mut plan = baseline_means(fed.genesis());
    for (i, mean) in [(0usize, 450_000u32), (1, 550_000), (2, 650_000)] {
        let m = fed.register(&mut lab_handles[i], &format!("shared-{i}"));
        plan.push((m, mean));
    }
    let per_campaign = plan.len() * Task::ALL.len();
    let campaigns = runs.div_ceil(per_campaign);
    for (l, lab) in lab_handles.iter_mut().enumerate() {
        for c in 0..campaigns {
            let name = format!("campaign-{c:04}");
            for task in Task::ALL {
                for (k, (m, mean)) in plan.iter().enumerate() {
                    // Lab and campaign effects of up to ±60,000 ppm, different per method.
                    let shift = ((l * 7 + c * 13 + k * 29) % 121) as i64 * 1_000 - 60_000;
                    let mean = (i64::from(*mean) + shift).clamp(0, 1_000_000) as u32;
                    let body = eval_body(m, task, &name, trials, mean);
                    fed.append(lab, Body::EvalRun(body));
                }
            }
        }
    }
    let mut input = fed.input();
    println!(
        "{labs} labs x {} EvalRuns ({campaigns} campaigns of {per_campaign}), {trials} test trials each: {} records, built in {:.1} s",
        campaigns * per_campaign,
        input.records.len(),
        t.elapsed().as_secs_f64()
    );

    let mut cache = LocalCache::default();
    let t = Instant::now();
    let board = derive_with_cache(&input, &mut cache).expect("the board derives");
    println!(
        "full derivation: {:.3} s, digest {}",
        t.elapsed().as_secs_f64(),
        &board.digest()[..16]
    );
    for i in 0..3 {
        let (m, mean) = plan[i].clone();
        let body = eval_body(&m, Task::Pouring, "campaign-extra", trials, mean);
        let rec = fed.append(&mut lab_handles[i], Body::EvalRun(body));
        input.records.push(rec);
        let t = Instant::now();
        let board = derive_with_cache(&input, &mut cache).expect("the board derives");
        println!(
            "after one new EvalRun, cache warm: {:.3} s, digest {}",
            t.elapsed().as_secs_f64(),
            &board.digest()[..16]
        );
    }
}
