//! Tukey-Kramer HSD against R `TukeyHSD` (fixtures `hsd_*.json`), the RB2 rank rule against
//! the paper's table (`derived_ranks` / `target_ranks`), degenerate inputs, determinism and
//! order invariance.

#![allow(
    clippy::unwrap_used,
    clippy::expect_used,
    clippy::disallowed_methods,
    clippy::disallowed_types
)] // tests and benches may panic on a broken fixture and read their fixture files

use proptest::prelude::*;
use rb2_ranker::hsd::{Group, HsdError, tukey_hsd};
use rb2_ranker::local::{MethodTrials, hsd_ranks_and_letters, local_ranking};
use serde_json::Value;

const CASES: [&str; 5] = [
    "hsd_2groups",
    "hsd_balanced_3groups",
    "hsd_8groups_unbalanced",
    "hsd_rb2_pouring_fraction",
    "hsd_rb2_insertion_binary",
];

fn fixture(name: &str) -> Value {
    let path = format!("{}/tests/fixtures/{name}.json", env!("CARGO_MANIFEST_DIR"));
    serde_json::from_str(&std::fs::read_to_string(path).expect("fixture")).expect("json")
}

fn names(fx: &Value) -> Vec<String> {
    fx["groups"]
        .as_array()
        .unwrap()
        .iter()
        .map(|g| g.as_str().unwrap().to_string())
        .collect()
}

fn groups(fx: &Value) -> Vec<Group> {
    names(fx)
        .into_iter()
        .map(|name| {
            let values = fx["data"][&name]
                .as_array()
                .unwrap()
                .iter()
                .map(|v| v.as_f64().unwrap())
                .collect();
            Group::new(name, values)
        })
        .collect()
}

fn f(v: &Value) -> f64 {
    v.as_f64().unwrap()
}

#[test]
fn every_fixture_matches_r_tukeyhsd() {
    for case in CASES {
        let fx = fixture(case);
        let tol = &fx["tolerance"];
        let (t_diff, t_p, t_ci, t_mse) = (
            f(&tol["diff"]["abs"]),
            f(&tol["p_adj"]["abs"]),
            f(&tol["ci"]["abs"]),
            f(&tol["mse"]["rel"]),
        );
        let names = names(&fx);
        let hsd = tukey_hsd(&groups(&fx), f(&fx["alpha"])).unwrap();
        assert_eq!(
            hsd.pooled.df_residual as u64,
            fx["df_residual"].as_u64().unwrap()
        );
        assert!(
            (hsd.pooled.mse / f(&fx["mse"]) - 1.0).abs() <= t_mse,
            "{case} mse"
        );
        for (g, name) in hsd.pooled.groups.iter().zip(&names) {
            assert_eq!(&g.name, name);
            assert_eq!(
                g.n as u64,
                fx["sizes"][name].as_u64().unwrap(),
                "{case} {name}"
            );
            assert!(
                (g.mean - f(&fx["means"][name])).abs() <= t_diff,
                "{case} {name} mean"
            );
        }
        assert!(
            (hsd.q_crit - f(&fx["qcrit_95"]["reference"])).abs() <= 1e-9,
            "{case} qcrit {} vs {}",
            hsd.q_crit,
            fx["qcrit_95"]["reference"]
        );
        let want = fx["pairs"].as_array().unwrap();
        assert_eq!(hsd.pairs.len(), want.len(), "{case}");
        for (got, w) in hsd.pairs.iter().zip(want) {
            let ctx = format!("{case} {}-{}", w["second"], w["first"]);
            assert_eq!(names[got.first], w["first"].as_str().unwrap(), "{ctx}");
            assert_eq!(names[got.second], w["second"].as_str().unwrap(), "{ctx}");
            assert!((got.diff - f(&w["diff"])).abs() <= t_diff, "{ctx} diff");
            assert!(
                (got.q - f(&w["q"])).abs() <= 1e-9 * f(&w["q"]).max(1.0),
                "{ctx} q"
            );
            assert!((got.lwr - f(&w["lwr"])).abs() <= t_ci, "{ctx} lwr");
            assert!((got.upr - f(&w["upr"])).abs() <= t_ci, "{ctx} upr");
            assert!((got.p_adj - f(&w["p_adj"])).abs() <= t_p, "{ctx} p_adj");
            // Against the independent reference CDF much tighter.
            assert!(
                (got.p_adj - f(&w["p_adj_reference"])).abs() <= 1e-11,
                "{ctx} p_adj {} vs reference {}",
                got.p_adj,
                w["p_adj_reference"]
            );
            assert_eq!(
                got.p_adj < hsd.alpha,
                w["significant"].as_bool().unwrap(),
                "{ctx} significance"
            );
        }
    }
}

#[test]
fn rank_rule_reproduces_derived_and_paper_ranks() {
    let mut paper_cases = 0;
    for case in CASES {
        let fx = fixture(case);
        let names = names(&fx);
        let hsd = tukey_hsd(&groups(&fx), f(&fx["alpha"])).unwrap();
        let (ranks, letters) = hsd_ranks_and_letters(&hsd).unwrap();
        for (i, name) in names.iter().enumerate() {
            let derived = fx["derived_ranks"][name].as_u64().unwrap();
            assert_eq!(u64::from(ranks[i]), derived, "{case} {name}");
            if let Some(target) = fx.get("target_ranks") {
                assert_eq!(
                    u64::from(ranks[i]),
                    target[name].as_u64().unwrap(),
                    "{case} {name}"
                );
            }
        }
        // Letters: shared iff not significantly different.
        for p in &hsd.pairs {
            let share = letters[p.first]
                .chars()
                .any(|c| letters[p.second].contains(c));
            assert_eq!(share, p.p_adj >= hsd.alpha, "{case} letters {letters:?}");
        }
        // The same rule through the local ranking (names sorted, input order shuffled).
        if fx.get("target_ranks").is_some() {
            paper_cases += 1;
            let mut methods: Vec<MethodTrials> = groups(&fx)
                .into_iter()
                .map(|g| MethodTrials::new(g.name, g.values))
                .collect();
            methods.reverse();
            let local = local_ranking("lab1", case, "default", &methods, 0.05).unwrap();
            for e in &local.entries {
                let target = fx["target_ranks"][&e.method].as_u64().unwrap();
                assert_eq!(u64::from(e.rank), target, "{case} {}", e.method);
                assert_eq!(e.n as u64, fx["sizes"][&e.method].as_u64().unwrap());
                assert!((e.mean - f(&fx["means"][&e.method])).abs() <= 1e-10);
                assert!(e.ci_lower <= e.mean && e.mean <= e.ci_upper);
            }
            let ranks: Vec<u32> = local.entries.iter().map(|e| e.rank).collect();
            assert!(ranks.windows(2).all(|w| w[0] <= w[1]), "sorted by rank");
        }
    }
    assert_eq!(paper_cases, 2);
}

#[test]
fn paper_table_rows_and_letters() {
    // RB2 pouring / lab1 (1 2 2 3 5) and insertion / lab1 (1 1 3 3 5), best letter "a".
    let pour = fixture("hsd_rb2_pouring_fraction");
    let methods: Vec<MethodTrials> = groups(&pour)
        .into_iter()
        .map(|g| MethodTrials::new(g.name, g.values))
        .collect();
    let local = local_ranking("lab1", "pouring", "c1", &methods, 0.05).unwrap();
    let row: Vec<(String, u32)> = local
        .entries
        .iter()
        .map(|e| (e.method.clone(), e.rank))
        .collect();
    let want = [
        ("BC-Open", 1),
        ("BC-Closed", 2),
        ("NDP", 2),
        ("BC-LSTM", 3),
        ("MOReL", 5),
    ];
    let want: Vec<(String, u32)> = want.iter().map(|(m, r)| (m.to_string(), *r)).collect();
    assert_eq!(row, want);
    assert!(local.entries[0].letters.starts_with('a'));
    assert_eq!(local.lab, "lab1");
    assert_eq!(local.campaign, "c1");
}

#[test]
fn two_groups_equal_the_pooled_t_test() {
    let fx = fixture("hsd_2groups");
    let hsd = tukey_hsd(&groups(&fx), 0.05).unwrap();
    assert!((hsd.pairs[0].p_adj - f(&fx["pooled_t_test_p"])).abs() <= 1e-11);
}

#[test]
fn local_interval_is_the_pooled_t_interval() {
    // 2 groups, df = 14: t_{0.975, 14} = 2.1447866879169273.
    let fx = fixture("hsd_2groups");
    let methods: Vec<MethodTrials> = groups(&fx)
        .into_iter()
        .map(|g| MethodTrials::new(g.name, g.values))
        .collect();
    let local = local_ranking("l", "t", "c", &methods, 0.05).unwrap();
    let mse = f(&fx["mse"]);
    for e in &local.entries {
        let half = 2.144_786_687_916_927_3 * (mse / e.n as f64).sqrt();
        assert!((e.ci_upper - e.mean - half).abs() < 1e-10, "{e:?}");
        assert!((e.mean - e.ci_lower - half).abs() < 1e-10, "{e:?}");
    }
}

#[test]
fn degenerate_inputs() {
    let g = |n: &str, v: &[f64]| Group::new(n, v.to_vec());
    assert_eq!(tukey_hsd(&[], 0.05), Err(HsdError::TooFewGroups(0)));
    assert_eq!(
        tukey_hsd(&[g("a", &[1.0, 2.0])], 0.05),
        Err(HsdError::TooFewGroups(1))
    );
    assert_eq!(
        tukey_hsd(&[g("a", &[1.0]), g("b", &[])], 0.05),
        Err(HsdError::EmptyGroup("b".into()))
    );
    assert_eq!(
        tukey_hsd(&[g("a", &[1.0]), g("b", &[2.0])], 0.05),
        Err(HsdError::NoResidualDf)
    );
    assert_eq!(
        tukey_hsd(&[g("a", &[1.0, 2.0]), g("a", &[2.0, 3.0])], 0.05),
        Err(HsdError::DuplicateGroup("a".into()))
    );
    assert!(matches!(
        tukey_hsd(&[g("a", &[1.0, f64::NAN]), g("b", &[2.0])], 0.05),
        Err(HsdError::NonFiniteValue { index: 1, .. })
    ));
    assert!(matches!(
        tukey_hsd(&[g("a", &[1.0, 2.0]), g("b", &[2.0])], 1.0),
        Err(HsdError::InvalidAlpha(_))
    ));
    assert_eq!(
        tukey_hsd(&[g("a", &[1e308, 1e308]), g("b", &[2.0])], 0.05),
        Err(HsdError::NonFiniteStatistic)
    );

    // A single-sample group is fine: it contributes its mean, no residual df.
    let hsd = tukey_hsd(&[g("a", &[1.0, 2.0, 3.0]), g("b", &[10.0])], 0.05).unwrap();
    assert_eq!(hsd.pooled.df_residual, 2);
    assert!(hsd.pairs[0].p_adj < 0.05);

    // Zero pooled variance: unequal means differ with p = 0, a zero-width interval and the
    // largest finite statistic (not infinity, which JSON cannot carry); equal means have p = 1.
    let hsd = tukey_hsd(
        &[
            g("a", &[0.0, 0.0]),
            g("b", &[1.0, 1.0]),
            g("c", &[0.0, 0.0, 0.0]),
        ],
        0.05,
    )
    .unwrap();
    assert_eq!(hsd.pooled.mse, 0.0);
    let ab = hsd.pair(0, 1).unwrap();
    assert_eq!((ab.p_adj, ab.lwr, ab.upr, ab.q), (0.0, 1.0, 1.0, f64::MAX));
    let ac = hsd.pair(0, 2).unwrap();
    assert_eq!((ac.p_adj, ac.diff, ac.q), (1.0, 0.0, 0.0));
    let (ranks, letters) = hsd_ranks_and_letters(&hsd).unwrap();
    assert_eq!(ranks, [2, 1, 2]);
    assert_eq!(letters, ["b", "a", "b"]);
}

#[test]
fn local_ranking_degenerate_inputs() {
    assert!(local_ranking("l", "t", "c", &[], 0.05).is_err());
    let one = [MethodTrials::new("only", vec![0.5, 0.7, 0.6])];
    let r = local_ranking("l", "t", "c", &one, 0.05).unwrap();
    assert_eq!(r.entries.len(), 1);
    assert_eq!((r.entries[0].rank, r.entries[0].letters.as_str()), (1, "a"));
    assert!(r.entries[0].ci_lower < 0.6 && 0.6 < r.entries[0].ci_upper);
    assert!(local_ranking("l", "t", "c", &one, f64::NAN).is_err());
    let single_trials = [
        MethodTrials::new("a", vec![1.0]),
        MethodTrials::new("b", vec![0.0]),
    ];
    assert!(local_ranking("l", "t", "c", &single_trials, 0.05).is_err());
}

#[test]
fn bit_identical_across_runs_and_orderings() {
    let fx = fixture("hsd_8groups_unbalanced");
    let methods: Vec<MethodTrials> = groups(&fx)
        .into_iter()
        .map(|g| MethodTrials::new(g.name, g.values))
        .collect();
    let base = local_ranking("lab", "task", "c", &methods, 0.05).unwrap();
    let again = local_ranking("lab", "task", "c", &methods, 0.05).unwrap();
    let json = |r: &rb2_ranker::local::LocalRanking| serde_json::to_string(r).unwrap();
    assert_eq!(json(&base), json(&again));
    // Reverse the methods and the trials within each method, and rotate.
    let mut shuffled: Vec<MethodTrials> = methods
        .iter()
        .map(|m| {
            let mut v = m.values.clone();
            v.reverse();
            let half = v.len() / 2;
            v.rotate_left(half);
            MethodTrials::new(m.method.clone(), v)
        })
        .collect();
    shuffled.reverse();
    shuffled.rotate_left(3);
    let other = local_ranking("lab", "task", "c", &shuffled, 0.05).unwrap();
    assert_eq!(json(&base), json(&other));
    for (a, b) in base.entries.iter().zip(&other.entries) {
        assert_eq!(a.mean.to_bits(), b.mean.to_bits());
        assert_eq!(a.ci_lower.to_bits(), b.ci_lower.to_bits());
    }
    // HSD itself: within-group order does not matter either.
    let g1 = groups(&fx);
    let g2: Vec<Group> = g1
        .iter()
        .map(|g| {
            let mut v = g.values.clone();
            v.reverse();
            Group::new(g.name.clone(), v)
        })
        .collect();
    assert_eq!(tukey_hsd(&g1, 0.05).unwrap(), tukey_hsd(&g2, 0.05).unwrap());
}

fn arb_value() -> impl Strategy<Value = f64> {
    prop_oneof![
        8 => -10.0f64..10.0,
        1 => Just(0.0),
        1 => Just(1.0),
        1 => proptest::num::f64::ANY,
    ]
}

proptest! {
    #![proptest_config(ProptestConfig::with_cases(48))]

    #[test]
    fn arbitrary_groups_never_panic(
        groups in proptest::collection::vec(proptest::collection::vec(arb_value(), 0..6), 0..6),
        alpha in prop_oneof![Just(0.05), -1.0f64..2.0],
        dup in any::<bool>(),
    ) {
        let mut named: Vec<Group> = groups
            .iter()
            .enumerate()
            .map(|(i, v)| Group::new(format!("m{i}"), v.clone()))
            .collect();
        if dup && named.len() > 1 {
            named[1].name = named[0].name.clone();
        }
        if let Ok(hsd) = tukey_hsd(&named, alpha) {
            for p in &hsd.pairs {
                prop_assert!((0.0..=1.0).contains(&p.p_adj));
                prop_assert!(p.lwr <= p.upr);
            }
            let (ranks, letters) = hsd_ranks_and_letters(&hsd).unwrap();
            prop_assert!(ranks.iter().all(|&r| r >= 1 && r as usize <= named.len()));
            prop_assert!(letters.iter().all(|l| !l.is_empty()));
        }
        let methods: Vec<MethodTrials> = named
            .into_iter()
            .map(|g| MethodTrials::new(g.name, g.values))
            .collect();
        if let Ok(local) = local_ranking("l", "t", "c", &methods, alpha) {
            prop_assert_eq!(local.entries.len(), methods.len());
            prop_assert!(local.entries.iter().any(|e| e.rank == 1));
        }
    }
}

/// Each pair's results keyed by its (sorted) names, as bits: diff oriented from the
/// name-earlier group to the later one.
fn pair_bits(hsd: &rb2_ranker::hsd::Hsd) -> Vec<(String, String, [u64; 5])> {
    let g = &hsd.pooled.groups;
    let mut out: Vec<_> = hsd
        .pairs
        .iter()
        .map(|p| {
            let (a, b) = (&g[p.first].name, &g[p.second].name);
            let (first, second, sign, lwr, upr) = if a < b {
                (a, b, 1.0, p.lwr, p.upr)
            } else {
                (b, a, -1.0, -p.upr, -p.lwr)
            };
            let bits = [
                (sign * p.diff).to_bits(),
                lwr.to_bits(),
                upr.to_bits(),
                p.p_adj.to_bits(),
                p.q.to_bits(),
            ];
            (first.clone(), second.clone(), bits)
        })
        .collect();
    out.sort();
    out
}

/// Reversing the `groups` list used to change the pooled variance in its last bit (the sums
/// of squares were added in input order); every order of groups and of observations must
/// give the same bits.
#[test]
fn hsd_bit_identical_under_any_order_of_groups_and_observations() {
    use rand::{Rng, SeedableRng};
    let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(7);
    let mut sets = vec![groups(&fixture("hsd_8groups_unbalanced"))];
    for _ in 0..20 {
        let k = rng.gen_range(3..9);
        sets.push(
            (0..k)
                .map(|i| {
                    let n = rng.gen_range(2..12);
                    let mu = rng.gen_range(0.0..1.0);
                    let v = (0..n).map(|_| mu + rng.gen_range(-0.3..0.3)).collect();
                    Group::new(format!("method-{i}"), v)
                })
                .collect(),
        );
    }
    for base in &sets {
        let want = tukey_hsd(base, 0.05).unwrap();
        for trial in 0..6 {
            let mut g = base.clone();
            match trial {
                0 => g.reverse(),
                1 => g.rotate_left(1),
                2 => {
                    let last = g.len() - 1;
                    g.swap(0, last);
                }
                _ => {
                    for i in (1..g.len()).rev() {
                        g.swap(i, rng.gen_range(0..=i));
                    }
                    for grp in &mut g {
                        grp.values.reverse();
                        let r = rng.gen_range(0..grp.values.len());
                        grp.values.rotate_left(r);
                    }
                }
            }
            let got = tukey_hsd(&g, 0.05).unwrap();
            assert_eq!(
                got.pooled.mse.to_bits(),
                want.pooled.mse.to_bits(),
                "mse, trial {trial}: {} vs {}",
                got.pooled.mse,
                want.pooled.mse
            );
            assert_eq!(got.q_crit.to_bits(), want.q_crit.to_bits());
            assert_eq!(pair_bits(&got), pair_bits(&want), "trial {trial}");
        }
    }
}
