//! Tukey side benchmarks: one-shot studentized range CDF and quantile (finite and infinite
//! df; with a finite df this includes tabulating the range probability), a CDF on a
//! prepared distribution, and a full RB2 local ranking (5 methods x 10 trials, as in the
//! paper).
//!
//! Run: `cargo bench -p rb2-ranker --bench tukey`.

#![allow(
    clippy::unwrap_used,
    clippy::expect_used,
    clippy::disallowed_methods,
    clippy::disallowed_types
)] // tests and benches may panic on a broken fixture and read their fixture files

use rb2_ranker::local::{MethodTrials, local_ranking};
use rb2_ranker::studentized_range::{StudentizedRange, cdf, quantile};

fn main() {
    divan::main();
}

#[divan::bench(args = [(5, 45.0), (50, 2.0), (5, f64::INFINITY)])]
fn studentized_range_cdf(args: (u32, f64)) -> f64 {
    cdf(divan::black_box(3.5), args.0, args.1).unwrap()
}

#[divan::bench(args = [(5, 45.0), (50, 2.0), (5, f64::INFINITY)])]
fn studentized_range_quantile_95(args: (u32, f64)) -> f64 {
    quantile(divan::black_box(0.95), args.0, args.1).unwrap()
}

/// With the distribution prepared once (what HSD does for all its pairs).
#[divan::bench(args = [(5, 45.0), (50, 2.0)])]
fn prepared_cdf(bencher: divan::Bencher, args: (u32, f64)) {
    let dist = StudentizedRange::new(args.0, args.1).unwrap();
    bencher.bench(|| dist.cdf(divan::black_box(3.5)).unwrap());
}

/// Five methods x 10 trials of a success fraction, deterministic pseudo-data.
fn paper_sized() -> Vec<MethodTrials> {
    let names = ["BC-Open", "NDP", "BC-Closed", "BC-LSTM", "MOReL"];
    use rand::{Rng, SeedableRng};
    let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(7);
    names
        .iter()
        .enumerate()
        .map(|(m, name)| {
            let values = (0..10)
                .map(|_| {
                    let u: f64 = rng.r#gen();
                    (0.9 - 0.2 * m as f64 + 0.2 * (u - 0.5)).clamp(0.0, 1.0)
                })
                .collect();
            MethodTrials::new(*name, values)
        })
        .collect()
}

#[divan::bench]
fn local_ranking_5x10(bencher: divan::Bencher) {
    let methods = paper_sized();
    bencher.bench(|| {
        local_ranking("lab1", "pouring", "c1", divan::black_box(&methods), 0.05).unwrap()
    });
}
