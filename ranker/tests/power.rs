//! The power analysis of `rb2 plan` (`rb2_ranker::power`) on synthetic boards: methods that
//! differ strongly become separable with a few more labs; identical methods never do (their
//! "power" is the false-positive rate, about alpha or below); the same seed gives the same
//! plan; bad requests are refused.

#![allow(clippy::unwrap_used, clippy::expect_used)] // tests may panic

use std::collections::BTreeSet;

use rb2_ranker::hsd::CriticalCache;
use rb2_ranker::local::{MethodTrials, local_ranking_cached, local_ranking_with};
use rb2_ranker::power::{PowerError, PowerGroup, PowerInput, PowerOptions, plan};
use rb2_ranker::version::RankingVersion;

/// `n` trials of which `k` succeed (1.0) and the rest fail (0.0).
fn binary(k: usize, n: usize) -> Vec<f64> {
    (0..n).map(|i| if i < k { 1.0 } else { 0.0 }).collect()
}

fn group(lab: &str, methods: &[(&str, Vec<f64>)]) -> PowerGroup {
    PowerGroup {
        lab: lab.to_string(),
        campaign: "c1".to_string(),
        methods: methods
            .iter()
            .map(|(m, v)| MethodTrials::new(*m, v.clone()))
            .collect(),
    }
}

fn input(groups: Vec<PowerGroup>) -> PowerInput {
    PowerInput {
        task: "pouring".into(),
        groups,
        ranked: ["A", "B", "C"].iter().map(|s| s.to_string()).collect(),
        a: "A".into(),
        b: "B".into(),
        alpha: 0.05,
        version: RankingVersion::LATEST,
    }
}

/// Three labs where A beats B by far at every lab (their raw scores differ between labs).
fn strong() -> PowerInput {
    input(vec![
        group(
            "lab1",
            &[
                ("A", binary(9, 10)),
                ("B", binary(1, 10)),
                ("C", binary(5, 10)),
            ],
        ),
        group(
            "lab2",
            &[
                ("A", binary(8, 10)),
                ("B", binary(2, 10)),
                ("C", binary(4, 10)),
            ],
        ),
        group(
            "lab3",
            &[
                ("A", binary(10, 10)),
                ("B", binary(3, 10)),
                ("C", binary(7, 10)),
            ],
        ),
    ])
}

/// Three labs where A and B have the same results, and C is between other methods.
fn identical() -> PowerInput {
    let same = |k: usize| binary(k, 12);
    input(vec![
        group(
            "lab1",
            &[("A", same(6)), ("B", same(6)), ("C", binary(1, 12))],
        ),
        group(
            "lab2",
            &[("A", same(8)), ("B", same(8)), ("C", binary(2, 12))],
        ),
        group(
            "lab3",
            &[("A", same(5)), ("B", same(5)), ("C", binary(11, 12))],
        ),
    ])
}

fn opts(seed: u64) -> PowerOptions {
    PowerOptions {
        power: 0.8,
        simulations: 60,
        added_trials: vec![0, 10, 40],
        added_labs: vec![0, 1, 6, 12],
        seed,
    }
}

#[test]
fn a_strong_difference_is_separated_with_a_few_more_labs() {
    let p = plan(&strong(), &opts(1)).unwrap();
    // Three labs cannot separate them yet: every local ranking has A above B, but the
    // Plackett-Luce fit over three rankings is too uncertain.
    assert!(!p.current.separated, "{:?}", p.current);
    assert_eq!(p.current.ahead.as_deref(), Some("A"));
    // More trials alone do not help (every lab already ranks A above B); more labs do, and
    // with more trials in each, fewer labs are needed.
    assert_eq!(p.trials_only, None);
    let labs = p.labs_only.expect("more labs reach the target");
    assert!(labs <= 12, "{labs}");
    let six = p.frontier.iter().find(|f| f.added_labs == 6).unwrap();
    assert!(six.added_trials.is_some_and(|t| t <= 40), "{six:?}");
    // Power grows with labs, and when separated, A is the one ahead.
    let at = |t: usize, l: usize| {
        p.points
            .iter()
            .find(|x| x.added_trials == t && x.added_labs == l)
            .unwrap()
    };
    assert!(at(0, 12).power >= at(0, 1).power);
    for x in &p.points {
        assert_eq!(x.failed, 0, "{x:?}");
        assert_eq!(x.a_ahead, x.separated, "{x:?}");
        assert!(x.mc_se <= 0.5 / (x.simulations as f64).sqrt() + 1e-12);
        assert_eq!(x.reaches_target, x.power >= 0.8);
    }
    assert_eq!(p.frontier.len(), 4);
    assert_eq!(p.templates.len(), 3);
}

#[test]
fn identical_methods_are_never_separated() {
    let p = plan(&identical(), &opts(2)).unwrap();
    assert!(!p.current.separated);
    assert_eq!(p.labs_only, None);
    assert_eq!(p.trials_only, None);
    assert!(p.frontier.iter().all(|f| f.added_trials.is_none()));
    let (mut sep, mut n) = (0, 0);
    for x in &p.points {
        assert_eq!(x.failed, 0, "{x:?}");
        assert!(x.power <= 0.2, "{x:?}");
        sep += x.separated;
        n += x.simulations;
    }
    // Over the whole grid, the false-positive rate is about alpha or below.
    let rate = sep as f64 / n as f64;
    assert!(rate <= 0.1, "false positives {rate}");
}

#[test]
fn the_same_seed_gives_the_same_plan() {
    let (a, b) = (
        plan(&strong(), &opts(7)).unwrap(),
        plan(&strong(), &opts(7)).unwrap(),
    );
    assert_eq!(
        serde_json::to_string(&a).unwrap(),
        serde_json::to_string(&b).unwrap()
    );
    // The groups' order does not matter either.
    let mut shuffled = strong();
    shuffled.groups.reverse();
    for g in &mut shuffled.groups {
        g.methods.reverse();
    }
    let c = plan(&shuffled, &opts(7)).unwrap();
    assert_eq!(
        serde_json::to_string(&a).unwrap(),
        serde_json::to_string(&c).unwrap()
    );
    // Another seed draws other boards.
    let d = plan(&strong(), &opts(8)).unwrap();
    assert_ne!(a.points, d.points);
}

#[test]
fn bad_requests_are_refused() {
    let mut i = strong();
    i.a = "Z".into();
    assert_eq!(
        plan(&i, &opts(0)).unwrap_err(),
        PowerError::NotRanked("Z".into())
    );
    let mut i = strong();
    i.b = "A".into();
    assert!(matches!(plan(&i, &opts(0)), Err(PowerError::SameMethod(_))));
    let mut i = strong();
    i.ranked = BTreeSet::from(["A".to_string(), "C".to_string()]);
    assert!(matches!(plan(&i, &opts(0)), Err(PowerError::NotRanked(m)) if m == "B"));
    let mut o = opts(0);
    o.power = 1.0;
    assert!(matches!(plan(&strong(), &o), Err(PowerError::BadPower(_))));
    let mut o = opts(0);
    o.simulations = 0;
    assert!(matches!(
        plan(&strong(), &o),
        Err(PowerError::BadSimulations(0))
    ));
    let mut o = opts(0);
    o.added_labs = vec![];
    assert!(matches!(
        plan(&strong(), &o),
        Err(PowerError::BadGrid { .. })
    ));
    let mut o = opts(0);
    o.added_trials = vec![1_000_000_000];
    assert!(matches!(
        plan(&strong(), &o),
        Err(PowerError::BadGrid { .. })
    ));
    // No lab ran both: new labs cannot be drawn.
    let split = input(vec![
        group("lab1", &[("A", binary(9, 10)), ("C", binary(5, 10))]),
        group("lab2", &[("B", binary(1, 10)), ("C", binary(5, 10))]),
    ]);
    assert!(matches!(
        plan(&split, &opts(0)),
        Err(PowerError::NoSharedLab { .. })
    ));
}

#[test]
fn cached_local_rankings_are_the_uncached_ones() {
    // One cache across groups of different shapes (k, df) and both version families.
    let mut cache = CriticalCache::default();
    for version in RankingVersion::SUPPORTED {
        for g in strong().groups.iter().chain(identical().groups.iter()) {
            for take in [2, 3] {
                let ms = &g.methods[..take];
                let plain = local_ranking_with("l", "t", "c", ms, 0.05, version).unwrap();
                let cached =
                    local_ranking_cached("l", "t", "c", ms, 0.05, version, &mut cache).unwrap();
                assert_eq!(format!("{plain:?}"), format!("{cached:?}"));
            }
        }
    }
}
