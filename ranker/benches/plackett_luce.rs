//! Plackett-Luce fit benchmarks against the R PlackettLuce anchors (tests/fixtures/perf_anchors.json):
//! the 100-item / 5,000-ranking fixture case and generated 1,000-item cases with
//! 50k / 100k / 200k rankings (the generator of the anchors' notes, with a seeded Rust RNG).
//!
//! Run: `cargo bench -p rb2-ranker --bench plackett_luce`.

#![allow(
    clippy::unwrap_used,
    clippy::expect_used,
    clippy::disallowed_methods,
    clippy::disallowed_types
)] // tests and benches may panic on a broken fixture and read their fixture files

use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;
use rb2_ranker::plackett_luce::{PlInput, PlOptions, Rankings, fit};
use std::sync::OnceLock;

fn main() {
    divan::main();
}

fn fixture_100() -> &'static Rankings {
    static DATA: OnceLock<Rankings> = OnceLock::new();
    DATA.get_or_init(|| {
        let path = format!(
            "{}/tests/fixtures/pl_syn_100items_5000.json",
            env!("CARGO_MANIFEST_DIR")
        );
        let inp: PlInput = serde_json::from_str(&std::fs::read_to_string(path).unwrap()).unwrap();
        Rankings::from_input(&inp).unwrap()
    })
}

/// log-worth ~ N(0,1); ranking size uniform 3..=6; order by log-worth + Gumbel noise;
/// adjacent items merged into a tie group with probability 0.25, up to 3 items per group.
pub fn generate(n_items: usize, n_rankings: usize, seed: u64) -> Rankings {
    let mut rng = ChaCha8Rng::seed_from_u64(seed);
    let theta: Vec<f64> = (0..n_items)
        .map(|_| {
            let (u1, u2): (f64, f64) = (rng.r#gen::<f64>().max(1e-300), rng.r#gen());
            (-2.0 * u1.ln()).sqrt() * (2.0 * std::f64::consts::PI * u2).cos()
        })
        .collect();
    let items: Vec<String> = (0..n_items).map(|i| format!("I{i:04}")).collect();
    let mut set = Rankings::new(items).unwrap();
    let mut chosen: Vec<usize> = Vec::new();
    for _ in 0..n_rankings {
        let size = rng.gen_range(3..=6);
        chosen.clear();
        while chosen.len() < size {
            let i = rng.gen_range(0..n_items);
            if !chosen.contains(&i) {
                chosen.push(i);
            }
        }
        let mut scored: Vec<(f64, usize)> = chosen
            .iter()
            .map(|&i| {
                let u: f64 = rng.r#gen::<f64>().max(1e-300);
                (theta[i] - (-u.ln()).ln(), i)
            })
            .collect();
        scored.sort_by(|a, b| b.0.total_cmp(&a.0));
        let mut groups: Vec<Vec<usize>> = Vec::new();
        for (k, &(_, i)) in scored.iter().enumerate() {
            let merge = k > 0 && groups.last().is_some_and(|g| g.len() < 3) && rng.gen_bool(0.25);
            if merge {
                groups.last_mut().unwrap().push(i);
            } else {
                groups.push(vec![i]);
            }
        }
        set.push(&groups, 1.0).unwrap();
    }
    set
}

fn generated(n_rankings: usize) -> &'static Rankings {
    static DATA: OnceLock<Vec<(usize, Rankings)>> = OnceLock::new();
    let all = DATA.get_or_init(|| {
        [50_000, 100_000, 200_000]
            .iter()
            .map(|&r| (r, generate(1000, r, 20214)))
            .collect()
    });
    &all.iter().find(|(r, _)| *r == n_rankings).unwrap().1
}

const FIT_ONLY: PlOptions = PlOptions {
    npseudo: 0.0,
    vcov: false,
    quasi: false,
    solver: rb2_ranker::plackett_luce::SolverOptions {
        max_iter: 200,
        step_tol: 1e-10,
        large_min_params: 128,
        threads: 0,
    },
};

#[divan::bench(sample_count = 10, sample_size = 1)]
fn syn_100items_5000_fit() {
    divan::black_box(fit(fixture_100(), &FIT_ONLY).unwrap());
}

#[divan::bench(sample_count = 10, sample_size = 1)]
fn syn_100items_5000_fit_vcov_quasi() {
    divan::black_box(fit(fixture_100(), &PlOptions::default()).unwrap());
}

#[divan::bench(args = [50_000, 100_000, 200_000], sample_count = 3, sample_size = 1)]
fn gen_1000items_fit(n_rankings: usize) {
    divan::black_box(fit(generated(n_rankings), &FIT_ONLY).unwrap());
}

#[divan::bench(sample_count = 2, sample_size = 1)]
fn gen_1000items_200000_fit_vcov() {
    let opts = PlOptions {
        quasi: false,
        ..PlOptions::default()
    };
    divan::black_box(fit(generated(200_000), &opts).unwrap());
}
