//! The validity study's analysis on synthetic results with a known truth: three labs whose
//! raw scores are the true scores times a lab factor (so every lab keeps the true order while
//! its scores shift by far more than 20 %), and one lab that reverses it. The seeded
//! federation verifies, derives the same digest from the same seed, and the board's order
//! and the τ values follow the data.
#![allow(clippy::unwrap_used, clippy::expect_used)] // tests may panic on a broken fixture

use rb2_protocol::author::BaselinePreset;
use rb2_protocol::body::ReducedTestSet;
use rb2_protocol::ids::Digest;
use rb2_protocol::results::{EvalResults, MethodInfo, TrialResult};
use rb2_protocol::task::{PROTOCOL_VERSION, Task};
use rb2_store::seeded::{SeededError, SeededLab, SeededSpec, federation};
use rb2_store::validity::{PowerSettings, ValidityError, ValidityInput, analyse};

const TASK: Task = Task::Pouring;
const N: u32 = 12;
/// True success probability of each method (distinct, so the true order is strict).
const TRUE: [(&str, f64); 4] = [
    ("m-best", 0.9),
    ("m-good", 0.6),
    ("m-fair", 0.35),
    ("m-poor", 0.1),
];

fn info(name: &str) -> MethodInfo {
    let h = |s: &str| Digest(*blake3::hash(format!("{name}/{s}").as_bytes()).as_bytes());
    MethodInfo {
        name: name.into(),
        version: "1".into(),
        code_hash: h("code"),
        config_hash: h("config"),
        weights_hash: h("weights"),
    }
}

/// `n` trials of `name` with success probability `p` (a deterministic pattern, not a draw:
/// the first round(p·n) of a fixed permutation succeed).
fn results(name: &str, p: f64, n: usize, campaign: &str, profile: &str) -> EvalResults {
    let protocol = TASK.protocol().reduced(N).unwrap();
    let instances = protocol.test_set(0);
    let wins = (p * n as f64).round() as usize;
    let trials = instances
        .iter()
        .take(n)
        .enumerate()
        .map(|(i, inst)| {
            let success = (i * 7) % n < wins;
            TrialResult {
                object: inst.object.id,
                position: inst.position.id,
                split: inst.split,
                metric: if success { 1.0 } else { 0.0 },
                success,
            }
        })
        .collect();
    EvalResults {
        task: TASK,
        protocol_version: PROTOCOL_VERSION,
        method: info(name),
        campaign: campaign.into(),
        profile: profile.into(),
        seed: 0,
        trials,
    }
}

fn lab(i: usize, factor: impl Fn(usize, f64) -> f64) -> SeededLab {
    let name = format!("lab{}", i + 1);
    SeededLab {
        results: TRUE
            .iter()
            .enumerate()
            .map(|(k, (m, p))| results(m, factor(k, *p), N as usize, &name, &name))
            .collect(),
        org: format!("org-{}", i + 1),
        name,
    }
}

fn input(labs: Vec<SeededLab>, seed: u64) -> ValidityInput {
    ValidityInput {
        federation: SeededSpec {
            name: "validity-test".into(),
            seed,
            preset: BaselinePreset::Tiny,
            reduced: vec![ReducedTestSet {
                task: TASK,
                test_instances: N,
            }],
            labs,
        },
        neutral: TRUE
            .iter()
            .map(|(m, p)| {
                let mut r = results(m, *p, N as usize, "neutral", "neutral");
                r.trials.truncate(N as usize);
                r
            })
            .collect(),
        power: PowerSettings {
            simulations: 20,
            added_labs: vec![0, 1, 2, 4],
            seed: 3,
        },
    }
}

/// Lab factors: 1.0, 0.6 and 0.35 of the true scores.
fn shifted_labs() -> Vec<SeededLab> {
    [1.0, 0.6, 0.35]
        .iter()
        .enumerate()
        .map(|(i, f)| lab(i, |_, p| p * f))
        .collect()
}

#[test]
fn shifted_labs_keep_the_true_order_on_the_board() {
    let v = analyse(&input(shifted_labs(), 1)).unwrap();
    assert_eq!(v.labs, ["lab1", "lab2", "lab3"]);
    let t = &v.tasks[0];
    assert_eq!(t.task, TASK);
    let order: Vec<&str> = t.methods.iter().map(|m| m.method.as_str()).collect();
    assert_eq!(order, ["m-best", "m-good", "m-fair", "m-poor"]);
    assert!(t.not_ranked.is_empty(), "{:?}", t.not_ranked);
    // Every lab's raw order is the true one. The board reverses no pair of it; it ties what
    // no lab could separate (lab1's HSD ties the top two, lab2 and lab3 tie everything at 12
    // trials), so its τ-b is below 1.
    let worth = &t.tau_board_worth;
    let pairs = rb2_ranker::kendall::pair_counts(&worth.x, &worth.y).unwrap();
    assert_eq!(pairs.discordant, 0, "{worth:?}");
    assert!(worth.value.unwrap() > 0.8, "{worth:?}");
    assert_eq!(t.methods[0].board_log_worth, t.methods[1].board_log_worth);
    for (lab, tau) in &t.tau_labs {
        assert_eq!(tau.value, Some(1.0), "{lab}: {tau:?}");
    }
    // The shifts: lab3 scores about a third of lab1 for every method.
    let best = &t.methods[0];
    let spread = best.lab_spread.unwrap();
    assert!((0.55..0.75).contains(&spread), "{spread}");
    assert!(t.shifted_methods >= 3, "{}", t.shifted_methods);
    assert!(t.max_spread.unwrap() >= 0.2);
    let lab3 = &best.labs[2];
    assert!(lab3.change_vs_neutral.unwrap() < -0.5, "{lab3:?}");
    // The labs-needed figure is about the true top two, which the board ties now.
    let ln = t.labs_needed.as_ref().expect("a labs-needed figure");
    assert_eq!(
        (ln.top.as_str(), ln.runner_up.as_str()),
        ("m-best", "m-good")
    );
    assert_eq!(ln.board_top, ["m-best", "m-good"]);
    assert!(!ln.separated_now && ln.ahead_now.is_none());
    assert_eq!(ln.labs_now, 3);
    let labs: Vec<usize> = ln.power.iter().map(|r| r.labs).collect();
    assert_eq!(labs, [3, 4, 5, 7]);
    for r in &ln.power {
        assert!(r.top_ahead <= r.separated && (0.0..=1.0).contains(&r.separated));
    }
    assert_eq!(ln.power[0].top_ahead, 0.0);
    if let Some(n) = ln.labs_needed {
        assert!(n > 3);
        let row = ln.power.iter().find(|r| r.labs == n).unwrap();
        assert!(row.top_ahead >= 0.8);
    }
    // τ is recomputable from the numbers it carries.
    assert_eq!(t.tau_board_worth.x.len(), 4);
    assert_eq!(
        rb2_ranker::kendall::tau_b(&t.tau_board_worth.x, &t.tau_board_worth.y).ok(),
        t.tau_board_worth.value
    );
}

#[test]
fn a_lab_that_reverses_the_order_shows_in_its_tau_and_the_seed_fixes_the_board() {
    let mut labs = shifted_labs();
    labs[2] = lab(2, |k, _| TRUE[TRUE.len() - 1 - k].1);
    let v = analyse(&input(labs.clone(), 1)).unwrap();
    let t = &v.tasks[0];
    assert_eq!(t.tau_labs[2].1.value, Some(-1.0));
    assert_eq!(t.tau_labs[0].1.value, Some(1.0));
    // A reversing lab pulls the board's order away from the truth.
    let consistent = analyse(&input(shifted_labs(), 1)).unwrap();
    let w = t.tau_board_worth.value.unwrap();
    assert!(
        w < consistent.tasks[0].tau_board_worth.value.unwrap(),
        "{w}"
    );
    // The same seed signs the same log; another seed, other keys and another digest.
    let again = analyse(&input(labs.clone(), 1)).unwrap();
    assert_eq!(again, v);
    let other = analyse(&input(labs, 2)).unwrap();
    assert_ne!(other.board_digest, v.board_digest);
    assert_eq!(other.tasks[0].tau_board_worth, t.tau_board_worth);
}

#[test]
fn bad_input_is_a_typed_error() {
    let mut labs = shifted_labs();
    labs[1].results.pop();
    assert!(matches!(
        analyse(&input(labs, 1)),
        Err(ValidityError::Missing { method, .. }) if method == "m-poor"
    ));
    let mut labs = shifted_labs();
    labs[1].name = "lab1".into();
    assert!(matches!(
        analyse(&input(labs, 1)),
        Err(ValidityError::Federation(SeededError::DuplicateLab(_)))
    ));
    let mut i = input(shifted_labs(), 1);
    i.neutral.clear();
    assert!(matches!(analyse(&i), Err(ValidityError::NoNeutral(_))));
    // A results file the federation refuses (a trial at a position the protocol does not have) names
    // its lab and method.
    let mut labs = shifted_labs();
    labs[0].results[0].trials[0].position = 99;
    let err = analyse(&input(labs, 1)).unwrap_err();
    assert!(
        err.to_string().contains("lab1") && err.to_string().contains("m-best"),
        "{err}"
    );
    assert!(matches!(
        federation(&SeededSpec {
            labs: Vec::new(),
            ..input(shifted_labs(), 1).federation
        }),
        Err(SeededError::Labs(0))
    ));
}
