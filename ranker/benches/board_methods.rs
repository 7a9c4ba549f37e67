//! Board derivation against the number of methods in one campaign (issue #13 item 8).
//!
//! One lab runs the five baselines and `N` methods of its own on pouring in one campaign
//! (10 test trials each, means spread over the whole metric range); two more labs run the
//! baselines and three of those methods, so some methods are verified and the global fits
//! have several labs to bootstrap. `RB2_BENCH_METHODS=100,200,400,1000` picks the sizes
//! (default 100,1000); with `RB2_BENCH_VERIFIED` set the second lab runs every method,
//! so all are verified and ranked; `RB2_BENCH_VERSION` the ranking version (default the latest). Prints the median of `RB2_BENCH_REPEAT` (default 3) derivations and
//! the board's digest, so two builds can be compared for identical bytes.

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

use board_support::{Fed, baseline_means};
use rb2_protocol::task::Task;
use rb2_ranker::board::{BoardInput, derive};

fn federation(n_methods: usize) -> BoardInput {
    let version = std::env::var("RB2_BENCH_VERSION")
        .ok()
        .and_then(|v| v.parse().ok())
        .unwrap_or(rb2_ranker::board::LATEST_VERSION);
    let mut fed = Fed::with_genesis(|g| g.ranking_version = version);
    let mut a = fed.lab(1, "org-a");
    let mut b = fed.lab(2, "org-b");
    let mut c = fed.lab(3, "org-c");
    let baselines = baseline_means(fed.genesis());
    let methods: Vec<_> = (0..n_methods)
        .map(|i| {
            let m = fed.register(&mut a, &format!("method-{i:04}"));
            // A fixed permutation of the range: neighbours in name are far apart in mean.
            let mean = 50_000 + ((i as u64 * 7919) % 900_000) as u32;
            (m, mean)
        })
        .collect();
    let mut plan: Vec<(&_, u32)> = baselines.iter().map(|(m, v)| (m, *v)).collect();
    plan.extend(methods.iter().map(|(m, v)| (m, *v)));
    fed.campaign(&mut a, Task::Pouring, 10, &plan);
    let few: Vec<(&_, u32)> = plan.iter().take(baselines.len() + 3).copied().collect();
    if std::env::var_os("RB2_BENCH_VERIFIED").is_some() {
        fed.campaign(&mut b, Task::Pouring, 10, &plan);
    } else {
        fed.campaign(&mut b, Task::Pouring, 10, &few);
    }
    fed.campaign(&mut c, Task::Pouring, 10, &few);
    fed.input()
}

fn main() {
    let sizes: Vec<usize> = std::env::var("RB2_BENCH_METHODS")
        .unwrap_or_else(|_| "100,1000".into())
        .split(',')
        .filter_map(|s| s.trim().parse().ok())
        .collect();
    let repeat: usize = std::env::var("RB2_BENCH_REPEAT")
        .ok()
        .and_then(|s| s.parse().ok())
        .unwrap_or(3)
        .max(1);
    println!("methods  records  derive (median of {repeat})  digest");
    for n in sizes {
        let input = federation(n);
        let mut times = Vec::new();
        let mut digest = String::new();
        for _ in 0..repeat {
            let t = Instant::now();
            let board = derive(&input).expect("the board derives");
            times.push(t.elapsed().as_secs_f64());
            digest = board.digest();
        }
        times.sort_by(f64::total_cmp);
        println!(
            "{n:7}  {:7}  {:8.3} s  {}",
            input.records.len(),
            times[times.len() / 2],
            &digest[..16]
        );
    }
}
