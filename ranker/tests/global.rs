//! Global rankings from local rankings: the `pl_rb2_*` reference fits, the Holm/Wald rank
//! rule recomputed from R's own covariance, and the seeded lab-cluster bootstrap.

#![allow(
    clippy::unwrap_used,
    clippy::expect_used,
    clippy::disallowed_methods,
    clippy::disallowed_types
)] // tests and benches may panic on a broken fixture and read their fixture files

use rand::SeedableRng;
use rb2_ranker::global::{
    ChaCha8Rng, GlobalOptions, GlobalRanking, Npseudo, global_rankings, local_to_groups,
};
use rb2_ranker::local::{LocalEntry, LocalRanking};
use serde_json::Value;

fn load(name: &str) -> Value {
    let path = format!("{}/tests/fixtures/{name}.json", env!("CARGO_MANIFEST_DIR"));
    serde_json::from_str(&std::fs::read_to_string(&path).expect("fixture")).expect("json")
}

/// The fixture's local rankings as the shared LocalRanking type.
fn locals(v: &Value) -> Vec<LocalRanking> {
    let items: Vec<String> = serde_json::from_value(v["items"].clone()).unwrap();
    let labels: Vec<String> = serde_json::from_value(v["ranking_labels"].clone()).unwrap();
    labels
        .iter()
        .map(|label| {
            let (task, lab) = label.split_once('/').unwrap();
            let ranks: Vec<u32> =
                serde_json::from_value(v["local_rank_numbers"][label].clone()).unwrap();
            let mut entries: Vec<LocalEntry> = items
                .iter()
                .zip(&ranks)
                .map(|(m, &r)| LocalEntry {
                    method: m.clone(),
                    n: 10,
                    mean: 1.0 / r as f64,
                    ci_lower: 0.0,
                    ci_upper: 1.0,
                    rank: r,
                    letters: String::new(),
                })
                .collect();
            entries.sort_by(|a, b| a.rank.cmp(&b.rank).then(a.method.cmp(&b.method)));
            LocalRanking {
                lab: lab.into(),
                task: task.into(),
                campaign: "c1".into(),
                alpha: 0.05,
                entries,
            }
        })
        .collect()
}

fn sorted_groups(g: &[Vec<String>]) -> Vec<Vec<String>> {
    g.iter()
        .map(|x| {
            let mut x = x.clone();
            x.sort();
            x
        })
        .collect()
}

#[test]
fn local_rank_numbers_become_the_fixture_rankings() {
    for case in [
        "pl_rb2_pouring",
        "pl_rb2_scooping",
        "pl_rb2_insertion",
        "pl_rb2_all_tasks",
    ] {
        let v = load(case);
        let want: Vec<Vec<Vec<String>>> = serde_json::from_value(v["rankings"].clone()).unwrap();
        for (local, want) in locals(&v).iter().zip(&want) {
            assert_eq!(
                sorted_groups(&local_to_groups(local)),
                sorted_groups(want),
                "{case}"
            );
        }
    }
}

fn check_against_fit(r: &GlobalRanking, fit: &Value) {
    assert_eq!(
        r.npseudo, 0.5,
        "RB2 networks are not strongly connected: auto npseudo = 0.5"
    );
    for e in &r.entries {
        let m = e.method.as_str();
        let lw = fit["log_worth_centred"][m].as_f64().unwrap();
        let se = fit["log_worth_centred_se"][m].as_f64().unwrap();
        let q = fit["quasi"]["quasiSE"][m].as_f64().unwrap();
        let w = fit["worth"][m].as_f64().unwrap();
        assert!(
            (e.log_worth - lw).abs() < 1e-6,
            "{} {m}: {} vs {lw}",
            r.scope,
            e.log_worth
        );
        assert!(
            (e.log_worth_se.unwrap() - se).abs() < 1e-5 * se,
            "{} {m} se",
            r.scope
        );
        assert!(
            (e.quasi_se.unwrap() - q).abs() < 1e-4 * q,
            "{} {m} quasi",
            r.scope
        );
        assert!((e.worth - w).abs() < 1e-6 * w || (e.worth - w).abs() < 1e-9);
    }
    assert!((r.loglik - fit["loglik"].as_f64().unwrap()).abs() < 1e-9 * r.loglik.abs());
}

/// Ranks by the documented rule, computed from R's estimates and covariance.
fn expected_ranks(fit: &Value, alpha: f64) -> Vec<(String, u32)> {
    let names: Vec<String> =
        serde_json::from_value(fit["vcov_ref_first"]["names"].clone()).unwrap();
    let v: Vec<Vec<f64>> = serde_json::from_value(fit["vcov_ref_first"]["matrix"].clone()).unwrap();
    let items: Vec<&String> = names.iter().filter(|n| !n.starts_with("tie")).collect();
    let th: Vec<f64> = items
        .iter()
        .map(|m| fit["log_worth_ref_first"][m.as_str()].as_f64().unwrap())
        .collect();
    let n = items.len();
    let mut tests = Vec::new();
    for a in 0..n {
        for b in a + 1..n {
            let se = (v[a][a] + v[b][b] - 2.0 * v[a][b]).sqrt();
            let z = (th[a] - th[b]).abs() / se;
            tests.push((libm::erfc(z / std::f64::consts::SQRT_2), a, b));
        }
    }
    tests.sort_by(|x, y| x.0.total_cmp(&y.0));
    let m = tests.len();
    let mut better = vec![0u32; n];
    let mut run = 0.0f64;
    for (j, &(p, a, b)) in tests.iter().enumerate() {
        run = run.max((p * (m - j) as f64).min(1.0));
        if run < alpha {
            if th[a] > th[b] {
                better[b] += 1
            } else {
                better[a] += 1
            }
        }
    }
    items
        .iter()
        .zip(better)
        .map(|(m, k)| (m.to_string(), k + 1))
        .collect()
}

#[test]
fn per_task_and_overall_match_r_and_the_rank_rule() {
    let opts = GlobalOptions {
        bootstrap: 0,
        ..GlobalOptions::default()
    };
    let mut all = Vec::new();
    for (case, task) in [
        ("pl_rb2_pouring", "pouring"),
        ("pl_rb2_scooping", "scooping"),
        ("pl_rb2_insertion", "insertion"),
    ] {
        let v = load(case);
        let ls = locals(&v);
        all.extend(ls.clone());
        let rep = global_rankings(&ls, &opts, &mut ChaCha8Rng::seed_from_u64(1)).unwrap();
        assert_eq!(rep.tasks.len(), 1);
        assert_eq!(rep.tasks[0].scope, task);
        let fit = &v["fits"][0];
        assert_eq!(fit["npseudo"].as_f64(), Some(0.5));
        check_against_fit(&rep.tasks[0], fit);
        check_against_fit(&rep.overall, fit);
        for (m, r) in expected_ranks(fit, 0.05) {
            let e = rep.tasks[0].entries.iter().find(|e| e.method == m).unwrap();
            assert_eq!(e.rank, r, "{case} {m}");
        }
    }
    let v = load("pl_rb2_all_tasks");
    let rep = global_rankings(&locals(&v), &opts, &mut ChaCha8Rng::seed_from_u64(1)).unwrap();
    assert_eq!(rep.tasks.len(), 4);
    let fit = &v["fits"][0];
    check_against_fit(&rep.overall, fit);
    let want = expected_ranks(fit, 0.05);
    for (m, r) in &want {
        let e = rep.overall.entries.iter().find(|e| &e.method == m).unwrap();
        assert_eq!(e.rank, *r, "all {m}");
    }
    // The paper's table has BC-Open first and MOReL last: the rule must separate them.
    assert_eq!(rep.overall.entries[0].method, "BC-Open");
    assert_eq!(rep.overall.entries[0].rank, 1);
    let morel = rep
        .overall
        .entries
        .iter()
        .find(|e| e.method == "MOReL")
        .unwrap();
    assert!(morel.rank > 1, "{:?}", rep.overall.entries);
    // Entries sorted by rank.
    assert!(
        rep.overall
            .entries
            .windows(2)
            .all(|w| w[0].rank <= w[1].rank)
    );
    // Fixed npseudo is honoured.
    let fixed = GlobalOptions {
        npseudo: Npseudo::Fixed(1.0),
        bootstrap: 0,
        ..GlobalOptions::default()
    };
    let rep1 = global_rankings(&locals(&v), &fixed, &mut ChaCha8Rng::seed_from_u64(1)).unwrap();
    let fit1 = &v["fits"][1];
    assert_eq!(fit1["npseudo"].as_f64(), Some(1.0));
    for e in &rep1.overall.entries {
        let lw = fit1["log_worth_centred"][e.method.as_str()]
            .as_f64()
            .unwrap();
        assert!((e.log_worth - lw).abs() < 1e-6);
    }
}

#[test]
fn bootstrap_is_seeded_deterministic_and_order_free() {
    let v = load("pl_rb2_all_tasks");
    let ls = locals(&v);
    let opts = GlobalOptions {
        bootstrap: 60,
        ..GlobalOptions::default()
    };
    let a = global_rankings(&ls, &opts, &mut ChaCha8Rng::seed_from_u64(7)).unwrap();
    let b = global_rankings(&ls, &opts, &mut ChaCha8Rng::seed_from_u64(7)).unwrap();
    let ja = serde_json::to_string(&a).unwrap();
    assert_eq!(ja, serde_json::to_string(&b).unwrap());
    let mut rev = ls.clone();
    rev.reverse();
    let c = global_rankings(&rev, &opts, &mut ChaCha8Rng::seed_from_u64(7)).unwrap();
    assert_eq!(ja, serde_json::to_string(&c).unwrap());
    for r in a.tasks.iter().chain(std::iter::once(&a.overall)) {
        assert_eq!(r.bootstrap_replicates, 60);
        for e in &r.entries {
            let (lo, hi) = (e.rank_lower.unwrap(), e.rank_upper.unwrap());
            assert!(
                1 <= lo && lo <= hi && hi as usize <= r.entries.len(),
                "{e:?}"
            );
            assert_eq!(e.bootstrap_n + r.bootstrap_failed, 60, "{e:?}");
        }
    }
    // BC-Open wins every lab's ranking: its bootstrap rank is always 1.
    let top = &a.overall.entries[0];
    assert_eq!(
        (top.method.as_str(), top.rank_lower, top.rank_upper),
        ("BC-Open", Some(1), Some(1))
    );
}

#[test]
fn bad_options_and_empty_input() {
    let mut rng = ChaCha8Rng::seed_from_u64(0);
    assert!(global_rankings(&[], &GlobalOptions::default(), &mut rng).is_err());
    let v = load("pl_rb2_pouring");
    let bad = GlobalOptions {
        alpha: 1.5,
        ..GlobalOptions::default()
    };
    assert!(global_rankings(&locals(&v), &bad, &mut rng).is_err());
}

mod arbitrary {
    use super::*;
    use proptest::prelude::*;

    fn arb_local() -> impl Strategy<Value = LocalRanking> {
        (
            0..3usize,
            0..2usize,
            proptest::collection::vec((0..5usize, 1..5u32), 0..5),
        )
            .prop_map(|(lab, task, methods)| LocalRanking {
                lab: format!("lab{lab}"),
                task: format!("task{task}"),
                campaign: "c".into(),
                alpha: 0.05,
                entries: methods
                    .into_iter()
                    .map(|(m, rank)| LocalEntry {
                        method: format!("m{m}"),
                        n: 3,
                        mean: 0.0,
                        ci_lower: 0.0,
                        ci_upper: 0.0,
                        rank,
                        letters: String::new(),
                    })
                    .collect(),
            })
    }

    proptest! {
        #![proptest_config(ProptestConfig { cases: 64, ..ProptestConfig::default() })]

        #[test]
        fn arbitrary_local_rankings_never_panic(
            locals in proptest::collection::vec(arb_local(), 0..6),
            seed in 0u64..1000,
        ) {
            let opts = GlobalOptions { bootstrap: 5, ..GlobalOptions::default() };
            if let Ok(rep) = global_rankings(&locals, &opts, &mut ChaCha8Rng::seed_from_u64(seed)) {
                for r in rep.tasks.iter().chain(std::iter::once(&rep.overall)) {
                    for e in &r.entries {
                        prop_assert!(e.rank >= 1 && e.rank as usize <= r.entries.len());
                    }
                }
            }
        }
    }
}
