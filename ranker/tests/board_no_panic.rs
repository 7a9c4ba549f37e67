//! Seeded random federations with degenerate corners (single trials, constant metrics, one
//! method, unregistered methods, same-org labs, every task): `derive` never panics, always
//! returns a board, and the board does not depend on the record order.

#![allow(
    clippy::unwrap_used,
    clippy::expect_used,
    clippy::disallowed_methods,
    clippy::disallowed_types
)] // tests and benches may panic on a broken fixture and read their fixture files

mod board_support;

use board_support::{Fed, Lab, baseline_means};
use rb2_protocol::body::MethodDescriptor;
use rb2_protocol::task::Task;
use rb2_ranker::board::derive;

struct Lcg(u64);

impl Lcg {
    fn next(&mut self, n: u64) -> u64 {
        self.0 = self
            .0
            .wrapping_mul(6_364_136_223_846_793_005)
            .wrapping_add(1_442_695_040_888_963_407);
        (self.0 >> 33) % n
    }
}

#[test]
fn random_federations_derive_deterministically() {
    for seed in 0..12u64 {
        let mut rng = Lcg(seed * 7 + 1);
        let mut fed = Fed::new();
        let n_labs = 1 + rng.next(4) as u8;
        let mut labs: Vec<Lab> = (0..n_labs)
            .map(|i| fed.lab(50 + i, &format!("org-{}", rng.next(2))))
            .collect();
        let mut methods: Vec<MethodDescriptor> = baseline_means(fed.genesis())
            .into_iter()
            .map(|(d, _)| d)
            .collect();
        for k in 0..rng.next(3) {
            let who = rng.next(u64::from(n_labs)) as usize;
            methods.push(fed.register(&mut labs[who], &format!("M{k}")));
        }
        // A method nobody registered.
        methods.push(rb2_protocol::sample::method("ghost").method);
        for _ in 0..(5 + rng.next(25)) {
            let who = rng.next(u64::from(n_labs)) as usize;
            let m = methods[rng.next(methods.len() as u64) as usize].clone();
            let task = Task::ALL[rng.next(4) as usize];
            let n = [0usize, 1, 2, 5, 30, 60][rng.next(6) as usize];
            let mean = [0u32, 1_000_000, 500_000, rng.next(1_000_001) as u32][rng.next(4) as usize];
            fed.run(&mut labs[who], &m, task, n, mean);
        }
        // Every ranking version derives these degenerate federations (zero variances, one
        // trial, empty runs) deterministically.
        for version in rb2_ranker::board::SUPPORTED_VERSIONS {
            let mut input = fed.input();
            input.genesis.ranking_version = version;
            let board =
                derive(&input).unwrap_or_else(|e| panic!("seed {seed} version {version}: {e}"));
            assert_eq!(board.algorithm_version, version);
            input.records.reverse();
            let again = derive(&input).unwrap();
            assert_eq!(
                again.canonical_bytes(),
                board.canonical_bytes(),
                "seed {seed} version {version}"
            );
            let back: rb2_ranker::board::Board =
                serde_json::from_slice(&board.canonical_bytes()).unwrap();
            assert_eq!(
                back.canonical_bytes(),
                board.canonical_bytes(),
                "seed {seed} version {version}"
            );
        }
    }
}
