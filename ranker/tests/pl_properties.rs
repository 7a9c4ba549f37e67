//! Plackett-Luce: determinism (bit-identical across runs and input orderings), input
//! validation, and property tests that arbitrary rankings never panic.

#![allow(
    clippy::unwrap_used,
    clippy::expect_used,
    clippy::disallowed_methods,
    clippy::disallowed_types
)] // tests and benches may panic on a broken fixture and read their fixture files

use proptest::prelude::*;
use rb2_ranker::plackett_luce::{PlError, PlFit, PlInput, PlOptions, Rankings, fit, fit_input};

fn load(name: &str) -> PlInput {
    let path = format!("{}/tests/fixtures/{name}.json", env!("CARGO_MANIFEST_DIR"));
    serde_json::from_str(&std::fs::read_to_string(&path).expect("fixture")).expect("json")
}

/// Everything that does not depend on the caller's item order, as bits keyed by item name.
fn order_free_bits(f: &PlFit) -> Vec<(String, u64)> {
    let mut out = vec![
        ("loglik".to_string(), f.loglik.to_bits()),
        ("null_loglik".to_string(), f.null_loglik.to_bits()),
    ];
    let mut add = |prefix: &str, nv: &rb2_ranker::plackett_luce::NamedValues| {
        let mut v: Vec<_> =
            nv.0.iter()
                .map(|(k, x)| (format!("{prefix}/{k}"), x.to_bits()))
                .collect();
        v.sort();
        out.extend(v);
    };
    add("centred", &f.log_worth_centred);
    add("worth", &f.worth);
    add("log_delta", &f.log_delta);
    if let Some(se) = &f.log_worth_centred_se {
        add("centred_se", se);
    }
    if let Some(q) = &f.quasi {
        add("quasi", &q.quasi_se);
    }
    out
}

#[test]
fn bit_identical_across_runs_and_orderings() {
    for (case, npseudo) in [
        ("pl_syn_20items_500", 0.0),
        ("pl_syn_20items_500", 0.5),
        ("pl_rb2_all_tasks", 0.5),
    ] {
        let inp = load(case);
        let opts = PlOptions {
            npseudo,
            ..PlOptions::default()
        };
        let a = fit_input(&inp, &opts).unwrap();
        let b = fit_input(&inp, &opts).unwrap();
        assert_eq!(
            serde_json::to_string(&a).unwrap(),
            serde_json::to_string(&b).unwrap()
        );

        // Rankings reversed, groups' members reversed, items (other than the reference) reversed.
        let mut perm = inp.clone();
        perm.rankings.reverse();
        for r in &mut perm.rankings {
            for g in r.iter_mut() {
                g.reverse();
            }
        }
        perm.weights = inp.weights.clone().map(|mut w| {
            w.reverse();
            w
        });
        perm.items[1..].reverse();
        let c = fit_input(&perm, &opts).unwrap();
        assert_eq!(order_free_bits(&a), order_free_bits(&c), "{case} {npseudo}");
        for (name, v) in &a.log_worth_ref_first.0 {
            assert_eq!(
                v.to_bits(),
                c.log_worth_ref_first.get(name).unwrap().to_bits()
            );
        }
        assert_eq!(a.order_by_worth, c.order_by_worth);

        // A different reference item changes nothing but the referencing.
        let mut other = inp.clone();
        other.items.rotate_left(1);
        let d = fit_input(&other, &opts).unwrap();
        assert_eq!(
            order_free_bits(&a),
            order_free_bits(&d),
            "{case} {npseudo} ref"
        );
    }
}

#[test]
fn weights_equal_repeated_rankings() {
    let inp = load("pl_fruit_example");
    let mut doubled = inp.clone();
    doubled.rankings.extend(inp.rankings.clone());
    let mut weighted = inp.clone();
    weighted.weights = Some(vec![2.0; inp.rankings.len()]);
    let a = fit_input(&doubled, &PlOptions::default()).unwrap();
    let b = fit_input(&weighted, &PlOptions::default()).unwrap();
    assert!((a.loglik - b.loglik).abs() < 1e-10 * a.loglik.abs());
    for (k, v) in &a.log_worth_ref_first.0 {
        assert!((v - b.log_worth_ref_first.get(k).unwrap()).abs() < 1e-9);
    }
}

#[test]
fn bad_input_is_a_typed_error() {
    let base = load("pl_fruit_example");
    let mut unknown = base.clone();
    unknown.rankings[0][0][0] = "kiwi".into();
    assert!(matches!(
        fit_input(&unknown, &PlOptions::default()),
        Err(PlError::UnknownItem { .. })
    ));
    let mut repeated = base.clone();
    repeated.rankings[0].push(vec!["apple".into()]);
    assert!(matches!(
        fit_input(&repeated, &PlOptions::default()),
        Err(PlError::RepeatedItemInRanking { .. })
    ));
    let mut empty = base.clone();
    empty.rankings[0].push(vec![]);
    assert!(matches!(
        fit_input(&empty, &PlOptions::default()),
        Err(PlError::EmptyGroup { .. })
    ));
    let mut w = base.clone();
    w.weights = Some(vec![1.0]);
    assert!(matches!(
        fit_input(&w, &PlOptions::default()),
        Err(PlError::WeightCount { .. })
    ));
    let mut nw = base.clone();
    nw.weights = Some(vec![-1.0; base.rankings.len()]);
    assert!(matches!(
        fit_input(&nw, &PlOptions::default()),
        Err(PlError::BadWeight { .. })
    ));
    let mut dup = base.clone();
    dup.items.push("apple".into());
    assert!(matches!(
        fit_input(&dup, &PlOptions::default()),
        Err(PlError::DuplicateItem(_))
    ));
    let opts = PlOptions {
        npseudo: f64::NAN,
        ..PlOptions::default()
    };
    assert!(matches!(
        fit_input(&base, &opts),
        Err(PlError::BadNpseudo(_))
    ));
    let none = PlInput {
        items: vec![],
        rankings: vec![],
        weights: None,
    };
    assert!(matches!(
        fit_input(&none, &PlOptions::default()),
        Err(PlError::NoItems)
    ));
    // Ties do not connect: a single tie of everything cannot be fitted without pseudo data.
    let tie = PlInput {
        items: vec!["a".into(), "b".into()],
        rankings: vec![vec![vec!["a".into(), "b".into()]]],
        weights: None,
    };
    assert!(matches!(
        fit_input(&tie, &PlOptions::default()),
        Err(PlError::NotStronglyConnected { .. })
    ));
}

#[test]
fn single_item_and_pseudo_only_items() {
    let one = PlInput {
        items: vec!["a".into()],
        rankings: vec![vec![vec!["a".into()]]],
        weights: None,
    };
    let f = fit_input(&one, &PlOptions::default()).unwrap();
    assert_eq!(f.worth.get("a"), Some(1.0));
    assert_eq!(f.loglik, 0.0);
    // An item never ranked is estimated from the pseudo-rankings alone (at log-worth 0).
    let inp = PlInput {
        items: vec!["a".into(), "b".into(), "c".into()],
        rankings: vec![vec![vec!["a".into()], vec!["b".into()]]],
        weights: None,
    };
    let f = fit_input(
        &inp,
        &PlOptions {
            npseudo: 0.5,
            ..PlOptions::default()
        },
    )
    .unwrap();
    let c = f.log_worth_centred.get("c").unwrap();
    let (a, b) = (
        f.log_worth_centred.get("a").unwrap(),
        f.log_worth_centred.get("b").unwrap(),
    );
    assert!(a > c && c > b, "{a} {b} {c}");
    assert!(
        f.log_worth_ref_first_se.is_none(),
        "item c is disconnected: information singular"
    );
}

/// One ranking: ordered groups of item indices and a weight.
type Weighted = (Vec<Vec<usize>>, f64);

fn arb_ranking(n: usize) -> impl Strategy<Value = Weighted> {
    (
        Just((0..n).collect::<Vec<_>>()).prop_shuffle(),
        1..=n,
        proptest::collection::vec(any::<bool>(), n),
        prop_oneof![Just(1.0), 0.0..3.0f64],
    )
        .prop_map(|(order, len, cuts, w)| {
            let mut groups: Vec<Vec<usize>> = Vec::new();
            for (pos, &i) in order[..len].iter().enumerate() {
                if pos == 0 || cuts[pos] {
                    groups.push(vec![i]);
                } else {
                    groups.last_mut().unwrap().push(i);
                }
            }
            (groups, w)
        })
}

fn arb_data() -> impl Strategy<Value = (usize, Vec<Weighted>, f64)> {
    (1usize..7).prop_flat_map(|n| {
        (
            Just(n),
            proptest::collection::vec(arb_ranking(n), 0..12),
            prop_oneof![Just(0.0), Just(0.5), 0.0..2.0f64],
        )
    })
}

proptest! {
    #![proptest_config(ProptestConfig { cases: 400, ..ProptestConfig::default() })]

    #[test]
    fn arbitrary_rankings_never_panic((n, rankings, npseudo) in arb_data()) {
        let items: Vec<String> = (0..n).map(|i| format!("m{i}")).collect();
        let mut set = Rankings::new(items).unwrap();
        for (groups, w) in &rankings {
            set.push(groups, *w).unwrap();
        }
        let opts = PlOptions { npseudo, ..PlOptions::default() };
        if let Ok(f) = fit(&set, &opts) {
            prop_assert!(f.loglik.is_finite() && f.loglik <= 1e-12);
            prop_assert!(f.loglik >= f.null_loglik - 1e-9 || npseudo > 0.0);
            let s: f64 = f.worth.values().sum();
            prop_assert!((s - 1.0).abs() < 1e-9);
            prop_assert_eq!(f.order_by_worth.len(), n);
        }
    }

    #[test]
    fn out_of_range_and_repeats_rejected(n in 1usize..5, extra in 0usize..3) {
        let items: Vec<String> = (0..n).map(|i| format!("m{i}")).collect();
        let mut set = Rankings::new(items).unwrap();
        let bad = vec![vec![n + extra]];
        prop_assert!(set.push(&bad, 1.0).is_err());
        let rep = vec![vec![0usize], vec![0usize]];
        prop_assert!(set.push(&rep, 1.0).is_err());
        prop_assert_eq!(set.n_rankings(), 0);
    }
}

/// A 200-item synthetic case takes the large-problem path (conjugate gradients, chord steps);
/// forcing the dense Cholesky / full-Newton path must give the same optimum.
#[test]
fn large_problem_path_agrees_with_dense_newton() {
    use rand::{Rng, SeedableRng};
    let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(11);
    let n = 200;
    let theta: Vec<f64> = (0..n).map(|_| rng.gen_range(-2.0..2.0)).collect();
    let items: Vec<String> = (0..n).map(|i| format!("x{i:03}")).collect();
    let mut set = Rankings::new(items).unwrap();
    for _ in 0..4000 {
        let mut chosen: Vec<usize> = Vec::new();
        let size = rng.gen_range(3..=6);
        while chosen.len() < size {
            let i = rng.gen_range(0..n);
            if !chosen.contains(&i) {
                chosen.push(i);
            }
        }
        let mut scored: Vec<(f64, usize)> = chosen
            .iter()
            .map(|&i| (theta[i] - (-rng.gen_range(1e-12..1.0f64).ln()).ln(), i))
            .collect();
        scored.sort_by(|a, b| b.0.total_cmp(&a.0));
        let mut groups: Vec<Vec<usize>> = Vec::new();
        for (k, &(_, i)) in scored.iter().enumerate() {
            if k > 0 && groups.last().is_some_and(|g| g.len() < 3) && rng.gen_bool(0.25) {
                groups.last_mut().unwrap().push(i);
            } else {
                groups.push(vec![i]);
            }
        }
        set.push(&groups, 1.0).unwrap();
    }
    let large = fit(&set, &PlOptions::default()).unwrap();
    let mut dense_opts = PlOptions::default();
    dense_opts.solver.large_min_params = usize::MAX;
    let dense = fit(&set, &dense_opts).unwrap();
    assert_eq!(large.tie_orders, vec![1, 2, 3]);
    assert!((large.loglik - dense.loglik).abs() <= 1e-12 * dense.loglik.abs());
    for ((_, a), (_, b)) in large
        .log_worth_ref_first
        .0
        .iter()
        .zip(&dense.log_worth_ref_first.0)
    {
        assert!((a - b).abs() < 1e-8, "{a} {b}");
    }
    for ((_, a), (_, b)) in large.log_delta.0.iter().zip(&dense.log_delta.0) {
        assert!((a - b).abs() < 1e-8, "{a} {b}");
    }
    let (sa, sb) = (
        large.log_worth_ref_first_se.unwrap(),
        dense.log_worth_ref_first_se.unwrap(),
    );
    for ((_, a), (_, b)) in sa.0.iter().zip(&sb.0) {
        assert!((a - b).abs() <= 1e-7 * b.abs(), "{a} {b}");
    }
}

/// Random rankings with ties over `n` items (the benchmarks' recipe), `r` of them.
fn synthetic(n: usize, r: usize, seed: u64) -> Rankings {
    use rand::{Rng, SeedableRng};
    let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(seed);
    let theta: Vec<f64> = (0..n).map(|_| rng.gen_range(-2.0..2.0)).collect();
    let items: Vec<String> = (0..n).map(|i| format!("x{i:03}")).collect();
    let mut set = Rankings::new(items).unwrap();
    for _ in 0..r {
        let mut chosen: Vec<usize> = Vec::new();
        let size = rng.gen_range(3..=6);
        while chosen.len() < size {
            let i = rng.gen_range(0..n);
            if !chosen.contains(&i) {
                chosen.push(i);
            }
        }
        let mut scored: Vec<(f64, usize)> = chosen
            .iter()
            .map(|&i| (theta[i] - (-rng.gen_range(1e-12..1.0f64).ln()).ln(), i))
            .collect();
        scored.sort_by(|a, b| b.0.total_cmp(&a.0));
        let mut groups: Vec<Vec<usize>> = Vec::new();
        for (k, &(_, i)) in scored.iter().enumerate() {
            if k > 0 && groups.last().is_some_and(|g| g.len() < 3) && rng.gen_bool(0.25) {
                groups.last_mut().unwrap().push(i);
            } else {
                groups.push(vec![i]);
            }
        }
        set.push(&groups, 1.0).unwrap();
    }
    set
}

/// The passes over the data are split into pieces over threads, and the covariance's
/// Cholesky factor and inverse by rows: with 300 items (parallel factorisations) and 12,000
/// rankings (several pieces), every thread count must give the same bits, a board being the
/// same on every peer whatever its core count.
#[test]
fn bit_identical_for_any_thread_count() {
    let set = synthetic(300, 12_000, 5);
    let with = |threads: usize| {
        let mut o = PlOptions {
            quasi: false,
            ..PlOptions::default()
        };
        o.solver.threads = threads;
        fit(&set, &o).unwrap()
    };
    let one = with(1);
    assert!(one.log_worth_ref_first_se.is_some());
    for threads in [2, 3, 8] {
        assert_eq!(with(threads), one, "threads = {threads}");
    }
}

/// Two or more items and no ranking that compares any of them: with pseudo-rankings this
/// used to "fit" with `df_residual = -3` and `loglik = 0`; it is an error now.
#[test]
fn no_data_with_pseudo_rankings_is_an_error() {
    let pseudo = PlOptions {
        npseudo: 0.5,
        ..PlOptions::default()
    };
    let items: Vec<String> = vec!["a".into(), "b".into(), "c".into()];
    let empty = PlInput {
        items: items.clone(),
        rankings: vec![],
        weights: None,
    };
    assert_eq!(fit_input(&empty, &pseudo), Err(PlError::NoData));
    // Rankings of one item, or of zero weight, compare nothing either.
    let trivial = PlInput {
        items,
        rankings: vec![
            vec![vec!["a".into()]],
            vec![vec!["b".into()], vec!["c".into()]],
        ],
        weights: Some(vec![1.0, 0.0]),
    };
    assert_eq!(fit_input(&trivial, &pseudo), Err(PlError::NoData));
    assert_eq!(
        fit_input(&trivial, &PlOptions::default()),
        Err(PlError::NoData)
    );
}
