//! Board derivation: determinism (same records in any order give the same bytes), the cut,
//! the JSON round trip, and defined results for degenerate and bad input.

#![allow(
    clippy::unwrap_used,
    clippy::expect_used,
    clippy::disallowed_methods,
    clippy::disallowed_types
)] // tests and benches may panic on a broken fixture and read their fixture files

mod board_support;

use board_support::{Fed, baseline, baseline_means, eval_body};
use rb2_protocol::body::{Body, Head};
use rb2_protocol::ids::FederationId;
use rb2_protocol::sample::SampleFederation;
use rb2_protocol::task::Task;
use rb2_ranker::board::{
    Board, BoardDocument, BoardError, LocalCache, MethodState, derive, derive_with_cache,
    derive_with_samples,
};

/// Three labs of three orgs: baselines on pouring and zipping, and a proposed method.
fn federation() -> Fed {
    let mut fed = Fed::new();
    let mut a = fed.lab(10, "org-a");
    let mut b = fed.lab(11, "org-b");
    let mut c = fed.lab(12, "org-c");
    let m = fed.register(&mut a, "NewNet");
    let base = baseline_means(fed.genesis());
    for (i, lab) in [&mut a, &mut b, &mut c].into_iter().enumerate() {
        for (d, mean) in &base {
            fed.run(lab, d, Task::Pouring, 60, mean + 10_000 * i as u32);
            fed.run(lab, d, Task::Zipping, 25, *mean);
        }
        fed.run(lab, &m, Task::Pouring, 60, 450_000);
    }
    fed
}

/// A permutation from a seed.
fn shuffled<T: Clone>(v: &[T], seed: u64) -> Vec<T> {
    use rand::SeedableRng;
    use rand::seq::SliceRandom;
    let mut out = v.to_vec();
    out.shuffle(&mut rand_chacha::ChaCha8Rng::seed_from_u64(seed));
    out
}

#[test]
fn the_same_records_in_any_order_give_the_same_bytes() {
    let fed = federation();
    let board = fed.board();
    let bytes = board.canonical_bytes();
    assert!(!bytes.is_empty());
    for seed in [1, 2, 3] {
        let mut input = fed.input();
        input.records = shuffled(&input.records, seed);
        // Duplicates of a record count once.
        let dup = input.records[0].clone();
        input.records.push(dup);
        let again = derive(&input).unwrap();
        assert_eq!(again.canonical_bytes(), bytes, "order seed {seed}");
        assert_eq!(again.digest(), board.digest());
    }
    assert_eq!(board.digest().len(), 64);
    assert_eq!(
        board.digest(),
        blake3::hash(&bytes).to_hex().to_string(),
        "the digest is BLAKE3 of the canonical bytes"
    );
}

#[test]
fn the_board_has_rankings_intervals_and_local_tables() {
    let board = federation().board();
    assert_eq!(board.algorithm_version, 1);
    assert_eq!(board.labs.len(), 3);
    let pouring = board.task(Task::Pouring).unwrap();
    assert_eq!(pouring.local.len(), 3, "one local ranking per lab");
    assert!(pouring.local.iter().all(|l| l.entries.len() == 6));
    let ranking = pouring.board.ranking.as_ref().unwrap();
    // NewNet is verified by two other orgs, so all six are ranked.
    assert_eq!(ranking.entries.len(), 6);
    assert_eq!(ranking.entries[0].label, "MOReL");
    assert!(ranking.entries.iter().all(|e| e.rank_lower.is_some()));
    assert_eq!(ranking.bootstrap_replicates, 200);
    let overall = board.overall.ranking.as_ref().unwrap();
    assert_eq!(overall.entries.len(), 6);
    assert_eq!(board.overall.suggested.len(), 3);
    let zipping = board.task(Task::Zipping).unwrap();
    assert_eq!(zipping.min_test_trials, 23);
    assert!(
        board.counts.excluded.is_empty(),
        "{:?}",
        board.counts.excluded
    );
    assert_eq!(board.counts.eval_runs, 33);
}

#[test]
fn the_board_survives_a_json_round_trip_byte_for_byte() {
    let board = federation().board();
    let bytes = board.canonical_bytes();
    let back: Board = serde_json::from_slice(&bytes).unwrap();
    assert_eq!(back.canonical_bytes(), bytes);
    let doc: BoardDocument = serde_json::from_slice(&board.document_bytes()).unwrap();
    assert_eq!(doc.digest, board.digest());
    assert_eq!(doc.board.digest(), board.digest());
}

#[test]
fn the_cut_leaves_out_later_records_and_seeds_the_bootstrap() {
    let mut fed = federation();
    let before = fed.board();
    let heads: Vec<Head> = before
        .cut
        .heads
        .iter()
        .map(|h| Head {
            lab: h.lab,
            seq: h.seq,
            id: h.id,
        })
        .collect();
    // A new lab and more results after the cut.
    let mut d = fed.lab(13, "org-d");
    let m = baseline(fed.genesis(), "MOReL");
    fed.run(&mut d, &m, Task::Pouring, 60, 100_000);
    let after = fed.board();
    assert_ne!(after.digest(), before.digest());
    assert_ne!(after.cut.digest, before.cut.digest);
    let mut input = fed.input();
    input.cut = heads;
    let at_cut = derive(&input).unwrap();
    assert_eq!(at_cut.cut, before.cut);
    assert_eq!(at_cut.counts.excluded.get("beyond the cut"), Some(&2));
    assert_eq!(at_cut.tasks, before.tasks);
}

#[test]
fn degenerate_inputs_give_defined_boards() {
    // No records at all.
    let fed = Fed::new();
    let empty = fed.board();
    assert!(empty.tasks.is_empty());
    assert!(empty.overall.ranking.is_none());
    assert_eq!(empty.methods.len(), 5, "the five baselines");
    assert!(
        empty
            .methods
            .iter()
            .all(|m| m.state == MethodState::Baseline)
    );

    // One lab, one method, one trial; an unregistered method; a run without test trials.
    let mut fed = Fed::new();
    let mut a = fed.lab(10, "org-a");
    let morel = baseline(fed.genesis(), "MOReL");
    fed.run(&mut a, &morel, Task::Insertion, 1, 500_000);
    let ghost = rb2_protocol::sample::method("ghost").method;
    fed.run(&mut a, &ghost, Task::Insertion, 30, 500_000);
    let mut no_test = eval_body(&morel, Task::Zipping, "c", 0, 0);
    no_test.trials.truncate(2);
    fed.append(&mut a, Body::EvalRun(no_test));
    let board = fed.board();
    assert_eq!(
        board
            .counts
            .excluded
            .get("EvalRun of an unregistered method"),
        Some(&1)
    );
    assert_eq!(
        board.counts.excluded.get("EvalRun without test trials"),
        Some(&1)
    );
    let insertion = board.task(Task::Insertion).unwrap();
    assert!(insertion.board.ranking.is_none());
    assert_eq!(insertion.local.len() + insertion.local_failures.len(), 1);

    // One lab, two methods: a ranking with one local ranking.
    let mut fed = Fed::new();
    let mut a = fed.lab(10, "org-a");
    let base = baseline_means(fed.genesis());
    fed.run(&mut a, &base[0].0, Task::Pouring, 60, 200_000);
    fed.run(&mut a, &base[4].0, Task::Pouring, 60, 700_000);
    let board = fed.board();
    let r = board
        .task(Task::Pouring)
        .unwrap()
        .board
        .ranking
        .as_ref()
        .unwrap();
    assert_eq!(r.entries.len(), 2);
    assert_eq!(r.entries[0].label, "MOReL");
}

#[test]
fn bad_input_is_a_typed_error() {
    let fed = federation();
    let mut input = fed.input();
    for unknown in [0, 4, u16::MAX] {
        input.genesis.ranking_version = unknown;
        assert_eq!(
            derive(&input),
            Err(BoardError::UnsupportedVersion {
                genesis: unknown,
                supported: &[1, 2, 3]
            })
        );
    }
    let mut input = fed.input();
    input.federation = FederationId([3; 32]);
    assert!(matches!(
        derive(&input),
        Err(BoardError::ForeignRecord { .. })
    ));
    // The genesis record itself among the records.
    let other = SampleFederation::new();
    let mut input = fed.input();
    input.records.push(other.genesis_record.clone());
    assert!(derive(&input).is_ok(), "a genesis record is ignored");
}

#[test]
fn the_local_cache_changes_nothing_but_the_work() {
    let mut fed = federation();
    let mut cache = LocalCache::default();
    let first = derive_with_cache(&fed.input(), &mut cache).unwrap();
    assert_eq!(first.canonical_bytes(), fed.board().canonical_bytes());
    assert_eq!(cache.len(), 6, "3 labs x 2 tasks");
    // One more run changes one group; the cached board equals a fresh derivation.
    let mut d = fed.lab(13, "org-d");
    let morel = baseline(fed.genesis(), "MOReL");
    fed.run(&mut d, &morel, Task::Insertion, 30, 500_000);
    let second = derive_with_cache(&fed.input(), &mut cache).unwrap();
    assert_eq!(second.canonical_bytes(), fed.board().canonical_bytes());
    assert_ne!(second.digest(), first.digest());
    assert_eq!(cache.len(), 7);
}

#[test]
fn the_samples_are_the_trials_each_local_ranking_counted() {
    let mut fed = federation();
    // A run that does not count (its test trials repeat an instance) is in no sample.
    let mut a = fed.lab(13, "org-d");
    let base = baseline_means(fed.genesis());
    let mut bad = eval_body(&base[0].0, Task::Pouring, "campaign-1", 10, 900_000);
    bad.trials[1] = bad.trials[0];
    fed.append(&mut a, Body::EvalRun(bad));
    fed.run(&mut a, &base[1].0, Task::Pouring, 20, 700_000);
    let (board, samples) = derive_with_samples(&fed.input(), &mut LocalCache::default()).unwrap();
    assert_eq!(board.canonical_bytes(), fed.board().canonical_bytes());
    let locals: Vec<_> = board
        .tasks
        .iter()
        .flat_map(|t| t.local.iter().map(move |l| (t.task, l)))
        .collect();
    let failures: usize = board.tasks.iter().map(|t| t.local_failures.len()).sum();
    assert_eq!(samples.groups.len(), locals.len() + failures);
    for (task, l) in locals {
        let g = samples.group(task, &l.lab, &l.campaign).unwrap();
        assert_eq!(g.methods.len(), l.entries.len());
        for e in &l.entries {
            let v = &g.methods[&e.method];
            assert_eq!(v.len(), e.n, "{} on {task}", e.label);
            let mean = v.iter().sum::<f64>() / v.len() as f64;
            assert!((mean - e.mean).abs() < 1e-12, "{mean} vs {}", e.mean);
            assert!(v.iter().all(|x| (0.0..=1.0).contains(x)));
        }
    }
    // The lab whose first run repeats an instance has one method in its pouring group.
    let d = samples.group(Task::Pouring, &a.id, "campaign-1").unwrap();
    assert_eq!(d.methods.len(), 1);
    assert_eq!(d.methods[&base[1].0.id()].len(), 20);
}

#[test]
fn a_resubmitted_run_counts_once_and_a_run_repeating_an_instance_not_at_all() {
    let mut fed = Fed::new();
    let mut a = fed.lab(10, "org-a");
    let base = baseline_means(fed.genesis());
    let run = eval_body(&base[0].0, Task::Pouring, "c1", 60, 200_000);
    fed.append(&mut a, Body::EvalRun(run.clone()));
    fed.run(&mut a, &base[1].0, Task::Pouring, 60, 600_000);
    let once = fed.board();
    assert_eq!((once.counts.eval_runs, once.counts.test_trials), (2, 120));

    // The same file submitted again (a retry): a second record, the same run on the board.
    fed.append(&mut a, Body::EvalRun(run.clone()));
    let twice = fed.board();
    assert_eq!(
        twice
            .counts
            .excluded
            .get("EvalRun identical to one its lab already signed"),
        Some(&1)
    );
    assert_eq!((twice.counts.eval_runs, twice.counts.test_trials), (2, 120));
    assert_eq!(twice.tasks, once.tasks, "the rankings are unchanged");

    // Another seed is another run: it counts.
    let mut rerun = run.clone();
    rerun.seed += 1;
    fed.append(&mut a, Body::EvalRun(rerun));
    assert_eq!(fed.board().counts.eval_runs, 3);

    // A run naming one instance twice is left out whole, not counted with the repeat.
    let mut repeated = eval_body(&base[2].0, Task::Pouring, "c1", 60, 900_000);
    repeated.trials.push(repeated.trials[0]);
    fed.append(&mut a, Body::EvalRun(repeated));
    let board = fed.board();
    assert_eq!(
        board
            .counts
            .excluded
            .get("EvalRun repeating a test instance within the run"),
        Some(&1)
    );
    assert_eq!(board.counts.eval_runs, 3);
}

/// Honest intervals (issue #16 item 4): two baselines that labs order differently, one lab
/// against two. Neither beats the other significantly, and the rank shows that; the position
/// by worth and its bootstrap interval show how unsettled their order is.
#[test]
fn the_board_shows_each_methods_position_by_worth_with_its_bootstrap_interval() {
    let mut fed = Fed::with_genesis(|g| g.ranking_version = 3);
    let mut a = fed.lab(10, "org-a");
    let mut b = fed.lab(11, "org-b");
    let mut c = fed.lab(12, "org-c");
    let base = baseline_means(fed.genesis());
    for (i, lab) in [&mut a, &mut b, &mut c].into_iter().enumerate() {
        for (k, (d, _)) in base.iter().enumerate() {
            // BC-Open and NDP at 0.6 / 0.4, swapped in lab b; the rest well below.
            let mean = match (k, i) {
                (0, 1) | (1, 0) | (1, 2) => 400_000,
                (0, _) | (1, _) => 600_000,
                _ => 100_000 + 30_000 * k as u32,
            };
            fed.run(lab, d, Task::Pouring, 60, mean);
        }
    }
    let board = fed.board();
    let r = board
        .task(Task::Pouring)
        .unwrap()
        .board
        .ranking
        .clone()
        .unwrap();
    for e in &r.entries {
        let (p, lo, hi) = (
            e.position.unwrap(),
            e.position_lower.unwrap(),
            e.position_upper.unwrap(),
        );
        assert!(lo <= hi && p as usize <= r.entries.len(), "{e:?}");
        // The position follows the worth.
        let above = r.entries.iter().filter(|o| o.worth > e.worth).count() as u32;
        assert_eq!(p, above + 1, "{}", e.label);
    }
    let row = |name: &str| {
        r.entries
            .iter()
            .find(|e| e.label.starts_with(name))
            .unwrap()
    };
    let (open, ndp) = (row("BC-Open"), row("NDP"));
    assert_eq!(
        open.position,
        Some(1),
        "two labs of three put BC-Open first"
    );
    assert_eq!(ndp.position, Some(2));
    assert_eq!(
        (open.position_lower, open.position_upper),
        (Some(1), Some(2)),
        "resampling labs, BC-Open is sometimes second"
    );
}
