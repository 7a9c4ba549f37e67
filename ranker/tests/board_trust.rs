//! The trust rules (DESIGN §6, issue 5), one scenario per rule, each with its adversary and a
//! control that differs only in the rule under test. Every feed is signed for real.

#![allow(
    clippy::unwrap_used,
    clippy::expect_used,
    clippy::disallowed_methods,
    clippy::disallowed_types
)] // tests and benches may panic on a broken fixture and read their fixture files

mod board_support;

use board_support::{Fed, Lab, baseline_means, ranked_labels, state, suggested_labels};
use rb2_protocol::author::{Author, revoke};
use rb2_protocol::body::{Body, MethodDescriptor, MethodRegister};
use rb2_protocol::keys::PublicKey;
use rb2_protocol::task::Task;
use rb2_ranker::board::{Board, MethodState, derive};

const POURING_MIN: usize = 60;

/// Lab A (org-a) proposes "NewNet" and runs it with the baselines on pouring.
fn proposed() -> (Fed, Lab, MethodDescriptor) {
    let mut fed = Fed::new();
    let mut a = fed.lab(10, "org-a");
    let m = fed.register(&mut a, "NewNet");
    run_all(&mut fed, &mut a, &m, Task::Pouring, POURING_MIN, 450_000);
    (fed, a, m)
}

/// The baselines and `m` (at `mean`) on `task`, `n` trials each.
fn run_all(fed: &mut Fed, lab: &mut Lab, m: &MethodDescriptor, task: Task, n: usize, mean: u32) {
    for (d, v) in baseline_means(fed.genesis()) {
        fed.run(lab, &d, task, n, v);
    }
    fed.run(lab, m, task, n, mean);
}

fn reasons(board: &Board, m: &MethodDescriptor) -> String {
    board.method(&m.id()).unwrap().reasons.join(" | ")
}

fn verifier_names(board: &Board, m: &MethodDescriptor) -> Vec<String> {
    let mut names: Vec<String> = board
        .method(&m.id())
        .unwrap()
        .verifiers
        .iter()
        .map(|v| v.lab_name.clone())
        .collect();
    names.sort();
    names
}

#[test]
fn a_lab_cannot_verify_its_own_method() {
    let (mut fed, mut a, m) = proposed();
    // More runs by the proposer change nothing.
    run_all(&mut fed, &mut a, &m, Task::Pouring, POURING_MIN, 450_000);
    let board = fed.board();
    assert_eq!(state(&board, &m), MethodState::Pending);
    assert!(
        reasons(&board, &m).contains("no lab of another org has run it on pouring"),
        "{}",
        reasons(&board, &m)
    );
    assert!(!ranked_labels(&board, Task::Pouring).contains(&"NewNet".to_string()));
    let pending = &board.task(Task::Pouring).unwrap().board.pending;
    assert_eq!(pending.len(), 1);
    assert_eq!(pending[0].label, "NewNet");
    let status = board.method(&m.id()).unwrap();
    assert_eq!(status.proposer, Some(a.id));
    assert_eq!(status.proposer_name, "lab-10");
}

#[test]
fn a_second_lab_of_the_same_org_does_not_verify() {
    let (mut fed, _a, m) = proposed();
    let mut same = fed.lab(20, "org-a");
    run_all(&mut fed, &mut same, &m, Task::Pouring, POURING_MIN, 450_000);
    let board = fed.board();
    assert_eq!(state(&board, &m), MethodState::Pending);
    let why = reasons(&board, &m);
    assert!(
        why.contains("no lab of another org has run it on pouring"),
        "{why}"
    );
    assert!(
        why.contains("lab-20 does not count: it belongs to the proposer's org org-a"),
        "{why}"
    );

    // Control: the same runs by a lab of another org verify it.
    let (mut fed, _a, m) = proposed();
    let mut other = fed.lab(21, "org-b");
    run_all(
        &mut fed,
        &mut other,
        &m,
        Task::Pouring,
        POURING_MIN,
        450_000,
    );
    let board = fed.board();
    assert_eq!(state(&board, &m), MethodState::Verified);
    assert_eq!(verifier_names(&board, &m), vec!["lab-21"]);
    assert!(ranked_labels(&board, Task::Pouring).contains(&"NewNet".to_string()));
}

#[test]
fn a_lab_admitted_after_the_method_appeared_does_not_verify() {
    let (mut fed, _a, m) = proposed();
    let mut late = fed.lab_admitted_now(30, "org-b", &[0, 1]);
    run_all(&mut fed, &mut late, &m, Task::Pouring, POURING_MIN, 450_000);
    let board = fed.board();
    assert_eq!(state(&board, &m), MethodState::Pending);
    let why = reasons(&board, &m);
    assert!(
        why.contains("lab-30 does not count: it was admitted after the method was registered"),
        "{why}"
    );
    // Its runs still count in its local ranking.
    assert!(board.lab(&late.id).unwrap().certified);
    assert_eq!(board.task(Task::Pouring).unwrap().local.len(), 2);

    // Control: admitted (cert and record) before the registration.
    let mut fed = Fed::new();
    let mut a = fed.lab(10, "org-a");
    let mut early = fed.lab_admitted_now(30, "org-b", &[0, 1]);
    let m = fed.register(&mut a, "NewNet");
    run_all(&mut fed, &mut a, &m, Task::Pouring, POURING_MIN, 450_000);
    run_all(
        &mut fed,
        &mut early,
        &m,
        Task::Pouring,
        POURING_MIN,
        450_000,
    );
    assert_eq!(state(&fed.board(), &m), MethodState::Verified);
}

#[test]
fn a_certificate_below_the_root_threshold_admits_nobody() {
    let mut fed = Fed::new();
    let mut a = fed.lab(10, "org-a");
    // One root signature where the sample federation needs two.
    let mut weak = fed.lab_admitted_now(31, "org-b", &[0]);
    let m = fed.register(&mut a, "NewNet");
    run_all(&mut fed, &mut a, &m, Task::Pouring, POURING_MIN, 450_000);
    run_all(&mut fed, &mut weak, &m, Task::Pouring, POURING_MIN, 450_000);
    let board = fed.board();
    assert_eq!(state(&board, &m), MethodState::Pending);
    assert!(!board.lab(&weak.id).unwrap().certified);
    assert_eq!(
        board
            .counts
            .excluded
            .get("certificate without k valid root signatures"),
        Some(&1)
    );
    assert_eq!(
        board
            .counts
            .excluded
            .get("record of a lab without a valid certificate"),
        Some(&6)
    );
    assert_eq!(board.task(Task::Pouring).unwrap().local.len(), 1);
}

#[test]
fn an_equivocating_verifier_does_not_verify() {
    let (mut fed, _a, m) = proposed();
    let mut b = fed.lab(22, "org-b");
    run_all(&mut fed, &mut b, &m, Task::Pouring, POURING_MIN, 450_000);
    assert_eq!(state(&fed.board(), &m), MethodState::Verified, "control");

    // Told by the caller: a fork after all its runs, so they all still count in the rankings...
    let fork_seq = b.author.next_seq();
    let mut input = fed.input();
    input.equivocators = vec![(b.id, fork_seq)];
    let board = derive(&input).unwrap();
    assert_eq!(state(&board, &m), MethodState::Pending);
    let why = reasons(&board, &m);
    assert!(
        why.contains(&format!(
            "lab-22 does not count: it equivocated (seq {fork_seq})"
        )),
        "{why}"
    );
    assert_eq!(board.lab(&b.id).unwrap().equivocated_at, Some(fork_seq));
    assert_eq!(board.task(Task::Pouring).unwrap().local.len(), 2);
    // ... and its records from the fork on do not count at all.
    let mut input = fed.input();
    input.equivocators = vec![(b.id, 3)];
    let board = derive(&input).unwrap();
    assert_eq!(state(&board, &m), MethodState::Pending);
    assert!(
        board.counts.excluded["record of an equivocating lab at or after its fork"] >= 3,
        "{:?}",
        board.counts.excluded
    );

    // ... or found among the records: two records in one slot.
    let fork = b
        .author
        .sign_at(
            b.author.next_seq(),
            rb2_protocol::ids::RecordId([1; 32]),
            Body::MethodRegister(rb2_protocol::sample::method("fork-a")),
            fed.now + 1,
        )
        .unwrap();
    let fork2 = b
        .author
        .sign_at(
            b.author.next_seq(),
            rb2_protocol::ids::RecordId([1; 32]),
            Body::MethodRegister(rb2_protocol::sample::method("fork-b")),
            fed.now + 1,
        )
        .unwrap();
    fed.records.push(fork);
    fed.records.push(fork2);
    let board = fed.board();
    assert_eq!(state(&board, &m), MethodState::Pending);
    assert_eq!(
        board.lab(&b.id).unwrap().equivocated_at,
        Some(b.author.next_seq())
    );
}

#[test]
fn an_equivocating_proposer_cannot_have_its_method_verified() {
    let (mut fed, a, m) = proposed();
    let mut b = fed.lab(22, "org-b");
    run_all(&mut fed, &mut b, &m, Task::Pouring, POURING_MIN, 450_000);
    let mut input = fed.input();
    input.equivocators = vec![(a.id, 50)];
    let board = derive(&input).unwrap();
    assert_eq!(state(&board, &m), MethodState::Pending);
    assert!(reasons(&board, &m).contains("its proposer lab-10 equivocated (seq 50)"));
}

#[test]
fn runs_signed_with_a_revoked_key_do_not_verify() {
    let (mut fed, _a, m) = proposed();
    let mut b = fed.lab(23, "org-b");
    let effective = b.author.next_seq();
    run_all(&mut fed, &mut b, &m, Task::Pouring, POURING_MIN, 450_000);
    assert_eq!(state(&fed.board(), &m), MethodState::Verified, "control");
    // The root revokes b's key from before its runs (e.g. it was stolen).
    let roots = &fed.sample.roots;
    let body = revoke(
        &fed.sample.federation,
        &fed.sample.genesis,
        &[&roots[0], &roots[1]],
        b.id,
        PublicKey::from(&rb2_protocol::author::key_from_seed(23)),
        effective,
        "key compromised",
    );
    let root = Author::resume(
        fed.sample.federation,
        PublicKey::from(&roots[0]).lab_id(),
        roots[0].clone(),
        Some((0, fed.sample.genesis_record.id())),
    );
    let mut root_lab = Lab {
        id: root.lab(),
        author: root,
    };
    fed.append(&mut root_lab, Body::Revoke(body));
    let board = fed.board();
    assert_eq!(state(&board, &m), MethodState::Pending);
    assert_eq!(board.counts.excluded["record signed with a revoked key"], 6);

    // A revocation with one root signature is no revocation.
    let (mut fed, _a, m) = proposed();
    let mut b = fed.lab(23, "org-b");
    let effective = b.author.next_seq();
    run_all(&mut fed, &mut b, &m, Task::Pouring, POURING_MIN, 450_000);
    let roots = &fed.sample.roots;
    let body = revoke(
        &fed.sample.federation,
        &fed.sample.genesis,
        &[&roots[0]],
        b.id,
        PublicKey::from(&rb2_protocol::author::key_from_seed(23)),
        effective,
        "not enough roots",
    );
    let root = Author::resume(
        fed.sample.federation,
        PublicKey::from(&roots[0]).lab_id(),
        roots[0].clone(),
        Some((0, fed.sample.genesis_record.id())),
    );
    let mut root_lab = Lab {
        id: root.lab(),
        author: root,
    };
    fed.append(&mut root_lab, Body::Revoke(body));
    assert_eq!(state(&fed.board(), &m), MethodState::Verified);
}

#[test]
fn too_few_test_trials_do_not_verify_and_runs_add_up() {
    let (mut fed, _a, m) = proposed();
    let mut b = fed.lab(24, "org-b");
    run_all(
        &mut fed,
        &mut b,
        &m,
        Task::Pouring,
        POURING_MIN - 1,
        450_000,
    );
    let board = fed.board();
    assert_eq!(state(&board, &m), MethodState::Pending);
    let why = reasons(&board, &m);
    assert!(
        why.contains("no independent lab has run it on pouring with at least 60 test trials (lab-24 has 59 of the 60 test trials needed)"),
        "{why}"
    );
    fed.run(&mut b, &m, Task::Pouring, 1, 450_000);
    assert_eq!(state(&fed.board(), &m), MethodState::Verified);
}

/// A run at exactly the reduced test set's instances (`TaskProtocol::test_set`), or, with
/// `outside`, with its last trial moved to an instance outside the set.
fn reduced_run(fed: &Fed, m: &MethodDescriptor, mean: u32, outside: bool) -> Body {
    let protocol = fed.genesis().protocol(Task::Pouring);
    let mut run = board_support::eval_body(m, Task::Pouring, "campaign-1", 0, mean);
    run.trials = protocol
        .test_set(7)
        .iter()
        .enumerate()
        .map(|(i, inst)| rb2_protocol::body::Trial {
            object: inst.object.id,
            position: inst.position.id,
            split: rb2_protocol::task::Split::Test,
            metric_ppm: mean - 10_000 * (i as u32 % 3),
            success: mean >= 500_000,
        })
        .collect();
    if outside && let Some(last) = run.trials.last_mut() {
        last.position = 7;
    }
    Body::EvalRun(run)
}

#[test]
fn a_reduced_protocol_verifies_with_half_its_test_set_and_ignores_runs_outside_it() {
    let mut fed = Fed::with_genesis(|g| {
        g.reduced_protocol = vec![rb2_protocol::body::ReducedTestSet {
            task: Task::Pouring,
            test_instances: 10,
        }]
    });
    let mut a = fed.lab(10, "org-a");
    let mut b = fed.lab(24, "org-b");
    let m = fed.register(&mut a, "NewNet");
    for lab in [&mut a, &mut b] {
        for (d, v) in baseline_means(&fed.genesis().clone()) {
            let body = reduced_run(&fed, &d, v, false);
            fed.append(lab, body);
        }
    }
    let body = reduced_run(&fed, &m, 450_000, false);
    fed.append(&mut a, body);
    // B's re-run strays outside the declared set: not counted, so not verified.
    let body = reduced_run(&fed, &m, 450_000, true);
    fed.append(&mut b, body);
    let board = fed.board();
    let pouring = board
        .tasks
        .iter()
        .find(|t| t.task == Task::Pouring)
        .unwrap();
    assert_eq!(
        (pouring.reduced_test_set, pouring.min_test_trials),
        (Some(10), 5)
    );
    assert_eq!(
        board.counts.excluded["EvalRun with a test trial outside the reduced test set"],
        1
    );
    assert_eq!(state(&board, &m), MethodState::Pending);
    // Ten trials inside the set (the full protocol would need 60): verified.
    let body = reduced_run(&fed, &m, 450_000, false);
    fed.append(&mut b, body);
    assert_eq!(state(&fed.board(), &m), MethodState::Verified);
    // Zipping keeps RB2's full protocol in the same federation.
    let zipping = fed
        .board()
        .tasks
        .into_iter()
        .find(|t| t.task == Task::Zipping);
    assert!(zipping.is_none_or(|t| t.reduced_test_set.is_none() && t.min_test_trials == 23));
}

#[test]
fn verification_is_per_task_and_the_reason_names_the_task() {
    let (mut fed, mut a, m) = proposed();
    let mut b = fed.lab(25, "org-b");
    run_all(&mut fed, &mut b, &m, Task::Pouring, POURING_MIN, 450_000);
    // The proposer alone runs it on zipping.
    run_all(&mut fed, &mut a, &m, Task::Zipping, 25, 450_000);
    let board = fed.board();
    let status = board.method(&m.id()).unwrap();
    assert_eq!(status.state, MethodState::Pending);
    let by_task: Vec<(Task, MethodState)> =
        status.tasks.iter().map(|t| (t.task, t.state)).collect();
    assert_eq!(
        by_task,
        vec![
            (Task::Pouring, MethodState::Verified),
            (Task::Zipping, MethodState::Pending)
        ]
    );
    assert_eq!(
        status.reasons,
        vec!["zipping: no lab of another org has run it on zipping".to_string()]
    );
    assert!(ranked_labels(&board, Task::Pouring).contains(&"NewNet".to_string()));
    assert!(!ranked_labels(&board, Task::Zipping).contains(&"NewNet".to_string()));
    // Overall it counts only once verified on every task it has results on.
    let overall = board.overall.ranking.as_ref().unwrap();
    assert!(overall.entries.iter().all(|e| e.label != "NewNet"));
    let overall_pending = &board.overall.pending;
    assert_eq!(overall_pending.len(), 1);
    assert!(overall_pending[0].reason.contains("zipping"));
}

#[test]
fn the_earliest_registration_names_the_proposer() {
    let mut fed = Fed::new();
    let mut a = fed.lab(10, "org-a");
    let mut b = fed.lab(11, "org-b");
    let m = fed.register(&mut b, "NewNet");
    // A later registration of the same descriptor by another lab is ignored.
    fed.append(
        &mut a,
        Body::MethodRegister(MethodRegister { method: m.clone() }),
    );
    let board = fed.board();
    let status = board.method(&m.id()).unwrap();
    assert_eq!(status.proposer, Some(b.id));
    assert_eq!(
        board.counts.excluded["registration of an already registered method"],
        1
    );
    // The same name with another version is another method, labelled apart.
    let mut v2 = m.clone();
    v2.version = "2.0.0".into();
    fed.append(
        &mut a,
        Body::MethodRegister(MethodRegister { method: v2.clone() }),
    );
    let board = fed.board();
    assert_eq!(board.method(&v2.id()).unwrap().label, "NewNet 2.0.0");
    assert_eq!(board.method(&m.id()).unwrap().label, "NewNet 1.0.0");
    assert_eq!(board.method(&v2.id()).unwrap().proposer, Some(a.id));
}

/// The paper's worked example, with DESIGN §6's two-org rule for a new leader: A1 is proposed
/// (pending, and not suggested: a pending method's name and results are its proposer's
/// say-so, hardening #13 item 11); lab B proposes A2 and confirms A1 (A1 verified by one org, held below
/// the incumbent); lab C confirms A1 (A1 leads) and A2.
#[test]
fn the_a1_a2_story() {
    let mut fed = Fed::new();
    let mut a = fed.lab(10, "org-a");
    let mut b = fed.lab(11, "org-b");
    let mut c = fed.lab(12, "org-c");
    let a1 = fed.register(&mut a, "A1");
    run_all(&mut fed, &mut a, &a1, Task::Pouring, POURING_MIN, 800_000);

    // Step 1: A1 proposed -> pending; it would top a fit of every method, but only
    // baselines and verified methods are suggested.
    let board = fed.board();
    assert_eq!(state(&board, &a1), MethodState::Pending);
    assert_eq!(
        suggested_labels(&board, Task::Pouring),
        vec!["MOReL", "BC-LSTM", "BC-Closed"]
    );
    assert_eq!(ranked_labels(&board, Task::Pouring)[0], "MOReL");
    assert_eq!(board.overall.suggested[0].label, "MOReL");

    // Step 2: lab B proposes A2, runs the suggested baselines, confirms A1.
    let a2 = fed.register(&mut b, "A2");
    run_all(&mut fed, &mut b, &a1, Task::Pouring, POURING_MIN, 800_000);
    fed.run(&mut b, &a2, Task::Pouring, POURING_MIN, 700_000);
    let board = fed.board();
    assert_eq!(state(&board, &a1), MethodState::AwaitingSecondLab);
    assert_eq!(state(&board, &a2), MethodState::Pending);
    let ranked = ranked_labels(&board, Task::Pouring);
    assert_eq!(
        &ranked[..2],
        &["MOReL", "A1"],
        "A1 is held below the incumbent"
    );
    let rows = &board
        .task(Task::Pouring)
        .unwrap()
        .board
        .ranking
        .as_ref()
        .unwrap()
        .entries;
    assert_eq!(rows[1].state, MethodState::AwaitingSecondLab);
    assert!(rows[1].rank >= rows[0].rank);
    assert!(rows[1].statistical_rank <= rows[0].statistical_rank);
    assert!(reasons(&board, &a1).contains("verified only by labs of org-b"));
    // A1 (verified by one org, held) is suggested; A2 (pending) is not.
    assert_eq!(
        suggested_labels(&board, Task::Pouring),
        vec!["A1", "MOReL", "BC-LSTM"]
    );

    // Step 3: lab C runs the suggested baselines: A1 confirmed by a second org, and A2.
    run_all(&mut fed, &mut c, &a1, Task::Pouring, POURING_MIN, 800_000);
    fed.run(&mut c, &a2, Task::Pouring, POURING_MIN, 700_000);
    let board = fed.board();
    assert_eq!(state(&board, &a1), MethodState::Verified);
    assert_eq!(verifier_names(&board, &a1), vec!["lab-11", "lab-12"]);
    assert_eq!(
        board.method(&a1.id()).unwrap().verifier_orgs,
        vec!["org-b", "org-c"]
    );
    // A2 is verified by one org (C); it does not take the top from A1, so it is not held.
    assert_eq!(state(&board, &a2), MethodState::Verified);
    let ranked = ranked_labels(&board, Task::Pouring);
    assert_eq!(&ranked[..3], &["A1", "A2", "MOReL"]);
    assert_eq!(
        board.overall.ranking.as_ref().unwrap().entries[0].label,
        "A1"
    );
    assert_eq!(
        suggested_labels(&board, Task::Pouring),
        vec!["A1", "A2", "MOReL"]
    );
    assert!(board.task(Task::Pouring).unwrap().board.pending.is_empty());
}

#[test]
fn registrations_beyond_the_genesis_cap_are_not_counted_until_the_next_period() {
    const HOUR: u64 = 3_600_000;
    let cap = rb2_protocol::body::RegistrationCap {
        methods: 3,
        period_ms: HOUR,
    };
    let mut fed = Fed::with_genesis(|g| g.registration_cap = Some(cap));
    let mut a = fed.lab(10, "org-a");
    let mut b = fed.lab(11, "org-b");
    // Start at the top of an hour so five registrations fall in one period.
    fed.now = (fed.now / HOUR + 1) * HOUR;
    let spam: Vec<MethodDescriptor> = (0..5)
        .map(|i| fed.register(&mut a, &format!("Spam{i}")))
        .collect();
    // Another lab's cap is its own.
    let other = fed.register(&mut b, "OtherNet");
    fed.now += HOUR;
    let later = fed.register(&mut a, "NextHour");
    for m in spam.iter().chain([&later]) {
        fed.run(&mut a, m, Task::Pouring, 20, 500_000);
    }
    fed.run(&mut b, &other, Task::Pouring, 20, 500_000);
    let board = fed.board();
    let registered = |m: &MethodDescriptor| board.method(&m.id()).is_some();
    assert!(spam[..3].iter().all(registered), "the first three count");
    assert!(
        !spam[3..].iter().any(registered),
        "the fourth and fifth do not"
    );
    assert!(registered(&later), "a new period, a new allowance");
    assert!(registered(&other));
    assert_eq!(
        board
            .counts
            .excluded
            .get("registration beyond the genesis's cap for its period"),
        Some(&2),
        "{:?}",
        board.counts.excluded
    );
    // Their runs are not counted either.
    assert_eq!(
        board
            .counts
            .excluded
            .get("EvalRun of an unregistered method"),
        Some(&2)
    );

    // Without a cap all six are registered.
    let mut fed = Fed::new();
    let mut a = fed.lab(10, "org-a");
    let all: Vec<MethodDescriptor> = (0..6)
        .map(|i| fed.register(&mut a, &format!("Spam{i}")))
        .collect();
    let board = fed.board();
    assert!(all.iter().all(|m| board.method(&m.id()).is_some()));
}
