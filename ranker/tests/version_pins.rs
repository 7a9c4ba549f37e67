//! Each ranking version's arithmetic is pinned bit for bit: a federation whose genesis names a
//! version must derive the same board bytes for ever, so the fits and local rankings a board is
//! made of must not move by one bit in any later build. The pins are BLAKE3 digests of the
//! results' JSON (exact float round trip). If one fails, the change alters a shipped version's
//! arithmetic: put it in a new ranking version instead (`rb2_ranker::version`).

#![allow(
    clippy::unwrap_used,
    clippy::expect_used,
    clippy::disallowed_methods,
    clippy::disallowed_types
)] // tests and benches may panic on a broken fixture and read their fixture files

use rand::{Rng, SeedableRng};
use rb2_ranker::local::{MethodTrials, local_ranking_with};
use rb2_ranker::plackett_luce::{PlInput, PlOptions, Rankings, SolverOptions};
use rb2_ranker::version::RankingVersion;

fn digest<T: serde::Serialize>(v: &T) -> String {
    let hex = blake3::hash(&serde_json::to_vec(v).unwrap()).to_hex();
    hex[..16].to_string()
}

fn fixture(name: &str) -> Rankings {
    let path = format!("{}/tests/fixtures/{name}.json", env!("CARGO_MANIFEST_DIR"));
    let input: PlInput = serde_json::from_str(&std::fs::read_to_string(path).unwrap()).unwrap();
    Rankings::from_input(&input).unwrap()
}

/// 300 items, 3,000 rankings of 3-6 with ties: the large-problem path (PCG, chord steps,
/// several data pieces, threaded factorisations) that the small fixtures do not reach.
fn large() -> Rankings {
    let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(2018);
    let n = 300;
    let theta: Vec<f64> = (0..n).map(|_| rng.gen_range(-2.0..2.0)).collect();
    let mut set = Rankings::new((0..n).map(|i| format!("m{i:03}")).collect()).unwrap();
    for _ in 0..3000 {
        let size = rng.gen_range(3..=6);
        let mut chosen: Vec<usize> = Vec::new();
        while chosen.len() < size {
            let i = rng.gen_range(0..n);
            if !chosen.contains(&i) {
                chosen.push(i);
            }
        }
        let mut scored: Vec<(f64, usize)> = chosen
            .iter()
            .map(|&i| {
                let u: f64 = rng.gen_range(1e-12..1.0);
                (theta[i] - (-u.ln()).ln(), i)
            })
            .collect();
        scored.sort_by(|a, b| b.0.total_cmp(&a.0));
        let mut groups: Vec<Vec<usize>> = Vec::new();
        for (k, &(_, i)) in scored.iter().enumerate() {
            match groups.last_mut() {
                Some(g) if k > 0 && g.len() < 3 && rng.gen_bool(0.25) => g.push(i),
                _ => groups.push(vec![i]),
            }
        }
        set.push(&groups, 1.0).unwrap();
    }
    set
}

fn pl_digests(version: RankingVersion) -> Vec<String> {
    let opts = |npseudo: f64, threads: usize| PlOptions {
        npseudo,
        solver: SolverOptions {
            threads,
            ..SolverOptions::default()
        },
        ..PlOptions::default()
    };
    let mut out = Vec::new();
    for (name, npseudo) in [("pl_rb2_all_tasks", 0.5), ("pl_syn_100items_5000", 0.0)] {
        let f = version
            .fit_plackett_luce(&fixture(name), &opts(npseudo, 1))
            .unwrap();
        out.push(digest(&f));
    }
    let set = large();
    let f = version.fit_plackett_luce(&set, &opts(0.5, 1)).unwrap();
    // Any thread count gives the same bits (version 2 is threaded; version 1 is not).
    assert_eq!(
        version.fit_plackett_luce(&set, &opts(0.5, 3)).unwrap(),
        f,
        "{version:?}: threads changed the fit"
    );
    out.push(digest(&f));
    out
}

/// Local rankings of fixed trials (a tie, a zero-variance method) at alpha 0.05 and at 0.95,
/// where the critical values come from the studentized range's lower tail.
fn local_digests(version: RankingVersion) -> Vec<String> {
    let trials = vec![
        MethodTrials::new("A", vec![0.9, 0.8, 0.85, 0.95, 0.7, 0.75]),
        MethodTrials::new("B", vec![0.6, 0.65, 0.5, 0.7, 0.55]),
        MethodTrials::new("C", vec![0.58, 0.62, 0.49, 0.71, 0.6, 0.52]),
        MethodTrials::new("D", vec![0.2, 0.2, 0.2, 0.2]),
        MethodTrials::new("E", vec![0.1, 0.3, 0.15, 0.05, 0.25]),
    ];
    [0.05, 0.95]
        .iter()
        .map(|&alpha| {
            digest(&local_ranking_with("lab", "pouring", "c", &trials, alpha, version).unwrap())
        })
        .collect()
}

#[test]
fn every_versions_arithmetic_is_pinned() {
    let pins: [(RankingVersion, [&str; 5]); 3] = [
        (
            RankingVersion::V1,
            [
                "e7fd13deb05e3609",
                "d46166792d7ea074",
                "9ce39971d3442109",
                "1f04acd9ba0d7bf8",
                "96a42008cbfee980",
            ],
        ),
        (
            RankingVersion::V2,
            [
                "b6e2e69190fff40f",
                "941bc093fdaed74b",
                "3dc06ab8c8ad9eb5",
                "1f04acd9ba0d7bf8",
                "8e71fc7031ccc739",
            ],
        ),
        // Version 3 changes a board rule, not the arithmetic: the same bits as version 2.
        (
            RankingVersion::V3,
            [
                "b6e2e69190fff40f",
                "941bc093fdaed74b",
                "3dc06ab8c8ad9eb5",
                "1f04acd9ba0d7bf8",
                "8e71fc7031ccc739",
            ],
        ),
    ];
    assert_eq!(pins.len(), RankingVersion::SUPPORTED.len());
    for (version, want) in pins {
        let mut got = pl_digests(version);
        got.extend(local_digests(version));
        assert_eq!(
            got,
            want,
            "ranking version {} computes different bits: a federation naming it would move its \
             board digest (put new arithmetic in a new version)",
            version.number()
        );
    }
}
