//! Ranking versions: one log derived under `ranking_version` 1 and 2 gives the same board up
//! to the last bits of its floats and the version it names (3 has version 2's bits and reads
//! its suggested baselines from the ranked fit); version 1 is the old arithmetic
//! (the demo export's recorded digest, `store/tests/board_fixture.rs`, pins it byte for byte).

#![allow(
    clippy::unwrap_used,
    clippy::expect_used,
    clippy::disallowed_methods,
    clippy::disallowed_types
)] // tests and benches may panic on a broken fixture and read their fixture files

mod board_support;

use board_support::{Fed, baseline_means};
use rb2_protocol::task::Task;
use rb2_ranker::board::{Board, BoardError, LATEST_VERSION, SUPPORTED_VERSIONS, derive};
use serde_json::Value;

/// Four labs of three orgs on two tasks: baselines, a method verified by two orgs, one that
/// ties with a baseline, and a pending one (run by its proposer only).
fn federation() -> Fed {
    let mut fed = Fed::new();
    let mut a = fed.lab(20, "org-a");
    let mut b = fed.lab(21, "org-b");
    let mut c = fed.lab(22, "org-c");
    let mut d = fed.lab(23, "org-c");
    let strong = fed.register(&mut a, "StrongNet");
    let tie = fed.register(&mut b, "TieNet");
    let lonely = fed.register(&mut c, "LonelyNet");
    let base = baseline_means(fed.genesis());
    for (i, lab) in [&mut a, &mut b, &mut c, &mut d].into_iter().enumerate() {
        let shift = 7_000 * i as u32;
        for (m, mean) in &base {
            fed.run(lab, m, Task::Pouring, 60, mean + shift);
            fed.run(lab, m, Task::Insertion, 25, mean - shift / 2);
        }
        fed.run(lab, &strong, Task::Pouring, 60, 720_000 + shift);
        fed.run(lab, &strong, Task::Insertion, 25, 650_000);
        fed.run(lab, &tie, Task::Pouring, 60, 500_000 + shift + 3_000);
    }
    fed.run(&mut c, &lonely, Task::Pouring, 60, 900_000);
    fed
}

/// Walks two JSON trees in step: the same shape, the same strings, booleans and integers,
/// floats within a relative 1e-9 (quasi-SEs 1e-7); returns the paths whose values differ at
/// all.
fn compare(a: &Value, b: &Value, path: &str, differ: &mut Vec<String>) {
    match (a, b) {
        (Value::Object(x), Value::Object(y)) => {
            assert_eq!(
                x.keys().collect::<Vec<_>>(),
                y.keys().collect::<Vec<_>>(),
                "{path}: fields"
            );
            for (k, v) in x {
                compare(v, &y[k], &format!("{path}.{k}"), differ);
            }
        }
        (Value::Array(x), Value::Array(y)) => {
            assert_eq!(x.len(), y.len(), "{path}: length");
            for (i, (u, v)) in x.iter().zip(y).enumerate() {
                compare(u, v, &format!("{path}[{i}]"), differ);
            }
        }
        (Value::Number(x), Value::Number(y)) if x.is_f64() || y.is_f64() => {
            let (u, v) = (x.as_f64().unwrap(), y.as_f64().unwrap());
            let scale = u.abs().max(v.abs()).max(1e-300);
            // Quasi-SEs come from an iterative fit of their own, stopped at its tolerance.
            let tol = if path.ends_with("quasi_se") {
                1e-7
            } else {
                1e-9
            };
            assert!(
                (u - v).abs() / scale <= tol,
                "{path}: {u} and {v} differ by more than rounding"
            );
            if u.to_bits() != v.to_bits() {
                differ.push(path.to_string());
            }
        }
        _ => {
            if a != b {
                differ.push(path.to_string());
            }
        }
    }
}

fn board(fed: &Fed, version: u16) -> Board {
    let mut input = fed.input();
    input.genesis.ranking_version = version;
    derive(&input).unwrap()
}

#[test]
fn one_log_ranks_the_same_under_versions_1_and_2() {
    let fed = federation();
    assert_eq!(
        fed.genesis().ranking_version,
        1,
        "the sample pins version 1"
    );
    let (v1, v2) = (board(&fed, 1), board(&fed, 2));
    assert_eq!(v1.algorithm_version, 1);
    assert_eq!(v2.algorithm_version, 2);
    assert_eq!(v1.canonical_bytes(), fed.board().canonical_bytes());

    // The board is not trivial: ranked scopes, a tie, pending methods.
    let pouring = v1.task(Task::Pouring).unwrap();
    let ranking = pouring.board.ranking.as_ref().unwrap();
    assert!(ranking.entries.len() >= 6, "{ranking:?}");
    assert!(
        ranking.entries.windows(2).any(|w| w[0].rank == w[1].rank),
        "some methods tie"
    );
    assert!(!pouring.board.pending.is_empty(), "LonelyNet is pending");
    assert!(v1.overall.ranking.is_some());

    let mut differ = Vec::new();
    compare(
        &serde_json::to_value(&v1).unwrap(),
        &serde_json::to_value(&v2).unwrap(),
        "board",
        &mut differ,
    );
    // Orders, ranks, intervals, letters, states and reasons are equal; what differs is the
    // version and the last bits of the arithmetic (the two are different code).
    assert!(differ.contains(&"board.algorithm_version".to_string()));
    let floats: Vec<&String> = differ
        .iter()
        .filter(|p| *p != "board.algorithm_version")
        .collect();
    assert!(
        !floats.is_empty(),
        "version 2 ran the same arithmetic as version 1"
    );
    assert!(
        floats.iter().any(|p| p.contains("worth")),
        "PL worths differ in their last bits: {floats:?}"
    );
    assert_ne!(v1.digest(), v2.digest());

    // Each version is deterministic on its own.
    assert_eq!(board(&fed, 2).canonical_bytes(), v2.canonical_bytes());
}

#[test]
fn version_3_ranks_with_version_2s_bits_and_suggests_from_the_ranked_fit() {
    let fed = federation();
    let (v2, v3) = (board(&fed, 2), board(&fed, 3));
    assert_eq!(v3.algorithm_version, 3);
    // Same arithmetic: apart from the version and the suggested lists, the same bytes.
    // (And version 3's rows carry positions by worth, which version 2's do not.)
    let without_suggestions = |b: &Board| {
        let mut b = b.clone();
        b.algorithm_version = 0;
        let scopes =
            std::iter::once(&mut b.overall).chain(b.tasks.iter_mut().map(|t| &mut t.board));
        for scope in scopes {
            scope.suggested.clear();
            for row in scope.ranking.iter_mut().flat_map(|r| r.entries.iter_mut()) {
                row.position = None;
                row.position_lower = None;
                row.position_upper = None;
            }
        }
        b.canonical_bytes()
    };
    let v2_rows = v2.overall.ranking.as_ref().unwrap();
    assert!(
        v2_rows.entries.iter().all(|r| r.position.is_none()),
        "version 2 rows keep their shape"
    );
    assert_eq!(without_suggestions(&v2), without_suggestions(&v3));
    assert_ne!(
        v2.overall.suggested, v3.overall.suggested,
        "the fixture's pending methods move version 2's suggestions"
    );
    // Version 3's suggestions are the ranked methods in the order of the board's fit.
    for scope in v3.tasks.iter().map(|t| &t.board).chain([&v3.overall]) {
        let Some(ranking) = &scope.ranking else {
            assert!(
                scope.suggested.is_empty(),
                "{}: nothing ranked",
                scope.scope
            );
            continue;
        };
        assert!(!scope.suggested.is_empty(), "{}", scope.scope);
        let ranks: Vec<u32> = scope.suggested.iter().map(|s| s.rank).collect();
        assert!(ranks.windows(2).all(|w| w[0] <= w[1]), "{ranks:?}");
        for s in &scope.suggested {
            let row = ranking
                .entries
                .iter()
                .find(|e| e.method == s.method)
                .unwrap_or_else(|| panic!("{}: suggested {} is not ranked", scope.scope, s.label));
            assert_eq!(row.worth, s.worth, "{}: {}", scope.scope, s.label);
            assert_eq!(row.statistical_rank, s.rank, "{}: {}", scope.scope, s.label);
        }
    }
}

#[test]
fn only_the_supported_versions_derive() {
    assert_eq!(SUPPORTED_VERSIONS, [1, 2, 3]);
    assert_eq!(LATEST_VERSION, 3);
    assert_eq!(
        rb2_protocol::author::RANKING_VERSION,
        LATEST_VERSION,
        "new federations get the latest version"
    );
    let fed = federation();
    for v in 0..=5u16 {
        let mut input = fed.input();
        input.genesis.ranking_version = v;
        match derive(&input) {
            Ok(b) => {
                assert!(SUPPORTED_VERSIONS.contains(&v));
                assert_eq!(b.algorithm_version, v);
            }
            Err(e) => {
                assert!(!SUPPORTED_VERSIONS.contains(&v));
                assert_eq!(
                    e,
                    BoardError::UnsupportedVersion {
                        genesis: v,
                        supported: &SUPPORTED_VERSIONS
                    }
                );
                assert!(e.to_string().contains(&format!("version {v}")), "{e}");
            }
        }
    }
}
