//! `rb2_store::plan` on exports signed here from the sample federation (three labs of three
//! orgs, the genesis baselines on pouring): two baselines that differ strongly at every lab
//! are separated by the board with a few more labs; two with the same results never are; the
//! same seed gives the same plan; methods and tasks the board does not rank are refused.

#![allow(clippy::unwrap_used, clippy::expect_used, clippy::indexing_slicing)] // tests may panic

use rb2_protocol::body::{Body, EvalRun, Genesis, MethodDescriptor, Trial};
use rb2_protocol::export::Export;
use rb2_protocol::ids::Digest;
use rb2_protocol::sample::{SampleFederation, T0};
use rb2_protocol::task::{Split, Task};
use rb2_ranker::power::PowerOptions;
use rb2_store::export::reproduce;
use rb2_store::plan::{PlanError, PlanRequest, plan};

fn baseline(g: &Genesis, name: &str) -> MethodDescriptor {
    g.baselines
        .iter()
        .find(|m| m.name == name)
        .unwrap_or_else(|| panic!("no baseline {name}"))
        .clone()
}

/// An EvalRun of `n` pouring test trials of which `k` succeed.
fn run(m: &MethodDescriptor, k: usize, n: usize, seed: u64) -> EvalRun {
    let protocol = Task::Pouring.protocol();
    let trials = protocol
        .instances(Split::Test, seed)
        .iter()
        .take(n)
        .enumerate()
        .map(|(i, inst)| Trial {
            object: inst.object.id,
            position: inst.position.id,
            split: Split::Test,
            metric_ppm: if i < k { 1_000_000 } else { 0 },
            success: i < k,
        })
        .collect();
    EvalRun {
        task: Task::Pouring,
        protocol_version: protocol.version,
        method: m.id(),
        campaign: "c1".to_owned(),
        setup_hash: Digest([7; 32]),
        params: vec![],
        seed,
        trials,
    }
}

/// An export of three labs, each running `(method, successes of 12)` on pouring.
fn export(plan: [&[(&str, usize)]; 3]) -> Export {
    let fed = SampleFederation::with_genesis(|g| g.ranking_version = 3);
    let mut records = Vec::new();
    for (i, runs) in plan.iter().enumerate() {
        let (mut author, cert) = fed.lab(20 + i as u8, &format!("org-{i}"));
        records.push(cert);
        for (j, (name, k)) in runs.iter().enumerate() {
            let m = baseline(&fed.genesis, name);
            let body = Body::EvalRun(run(&m, *k, 12, (10 * i + j) as u64));
            records.push(
                author
                    .append(body, T0 + 10_000 + (100 * i + j) as u64)
                    .unwrap(),
            );
        }
    }
    Export {
        genesis: fed.genesis_record.clone(),
        records,
        proofs: vec![],
        digest: String::new(),
    }
}

fn request(a: &str, b: &str, seed: u64) -> PlanRequest {
    PlanRequest {
        task: Task::Pouring,
        a: a.into(),
        b: b.into(),
        alpha: None,
        options: PowerOptions {
            power: 0.8,
            simulations: 40,
            added_trials: vec![0, 12],
            added_labs: vec![0, 2, 6, 12],
            seed,
        },
    }
}

fn strong() -> Export {
    export([
        &[("BC-Open", 11), ("NDP", 6), ("MOReL", 1)],
        &[("BC-Open", 10), ("NDP", 5), ("MOReL", 2)],
        &[("BC-Open", 12), ("NDP", 8), ("MOReL", 3)],
    ])
}

#[test]
fn a_strong_difference_is_separated_with_a_few_more_labs() {
    let ex = strong();
    let (ledger, board) = reproduce(&ex).unwrap();
    let b = board.board.as_deref().expect("the export derives a board");
    let p = plan(&ledger, &ex.records, b, &request("BC-Open", "MOReL", 1)).unwrap();
    assert_eq!((p.plan.a.as_str(), p.plan.b.as_str()), ("BC-Open", "MOReL"));
    assert!(!p.plan.current.separated, "three labs do not separate them");
    assert_eq!(p.plan.current.ahead.as_deref(), Some("BC-Open"));
    assert_eq!(p.trials_now.len(), 3);
    assert!(p.trials_now.iter().all(|g| g.a == 12 && g.b == 12));
    assert_eq!(p.plan.templates.len(), 3);
    assert!(
        p.plan
            .templates
            .iter()
            .all(|(lab, _)| lab.starts_with("lab-"))
    );
    let labs = p.plan.labs_only.expect("a few more labs separate them");
    assert!(labs <= 12, "{labs}");
    assert!(p.plan.points.iter().all(|x| x.failed == 0));
}

#[test]
fn methods_with_the_same_results_are_never_separated() {
    let ex = export([
        &[("BC-Open", 6), ("NDP", 6), ("MOReL", 1)],
        &[("BC-Open", 8), ("NDP", 8), ("MOReL", 11)],
        &[("BC-Open", 4), ("NDP", 4), ("MOReL", 2)],
    ]);
    let (ledger, board) = reproduce(&ex).unwrap();
    let b = board.board.as_deref().unwrap();
    let p = plan(&ledger, &ex.records, b, &request("BC-Open", "NDP", 2)).unwrap();
    assert!(!p.plan.current.separated);
    assert_eq!(p.plan.labs_only, None);
    assert!(p.plan.frontier.iter().all(|f| f.added_trials.is_none()));
    let (sep, n) = p
        .plan
        .points
        .iter()
        .fold((0, 0), |(s, n), x| (s + x.separated, n + x.simulations));
    assert!(sep as f64 / n as f64 <= 0.1, "false positives {sep} of {n}");
}

#[test]
fn the_same_seed_gives_the_same_plan_and_bad_requests_are_refused() {
    let ex = strong();
    let (ledger, board) = reproduce(&ex).unwrap();
    let b = board.board.as_deref().unwrap();
    let json = |seed| {
        serde_json::to_string(
            &plan(&ledger, &ex.records, b, &request("NDP", "MOReL", seed)).unwrap(),
        )
        .unwrap()
    };
    assert_eq!(json(5), json(5));

    let err = |r: PlanRequest| plan(&ledger, &ex.records, b, &r).unwrap_err();
    let e = err(request("DiffusionPolicy", "MOReL", 0));
    assert!(matches!(&e, PlanError::UnknownMethod { .. }), "{e:?}");
    assert!(
        e.to_string().contains("BC-Open"),
        "lists what is ranked: {e}"
    );
    // BC-Closed is a baseline of the federation with no pouring results.
    let e = err(request("BC-Closed", "MOReL", 0));
    assert!(matches!(&e, PlanError::NotRanked { .. }), "{e:?}");
    let mut r = request("BC-Open", "MOReL", 0);
    r.task = Task::Zipping;
    assert!(matches!(err(r), PlanError::NoTaskBoard(t) if t == "zipping"));
    let mut r = request("BC-Open", "MOReL", 0);
    r.options.simulations = 0;
    assert!(matches!(err(r), PlanError::Power(_)));
}
