//! Crash rounds across processes (issue #15 item 3): three node processes gossip over
//! loopback while a seeded driver submits results to them and `kill -9`s one of them at a
//! seeded moment, then restarts it. Half the rounds kill a node during live gossip (every node
//! up, submissions arriving at all three); the other half take a node down, submit a backlog
//! to the other two, restart it and kill it again while it catches up.
//!
//! The driver records every submission a node acknowledged. After each kill the dead node's
//! store must hold every record it acknowledged and pass the strict check; after the last
//! round, with every node up, all three must hold the same records, every acknowledged one
//! among them, and show one board digest.
//!
//! `RB2_CRASH_ROUNDS` (default 40, so the suite stays short; 100 passed in 664 s on
//! 2026-12-23, BENCHMARKS.md) and `RB2_CRASH_SEED` (default 15_003) set the run; a
//! failure names the seed and round, and `RB2_CRASH_SEED=S cargo nextest run -p rb2-tests -E
//! 'test(/kill_nine_rounds/)'` runs that schedule again (where each kill lands in a node's
//! work is the machine's timing, not the seed's).

use std::collections::BTreeSet;
use std::sync::Arc;
use std::sync::atomic::{AtomicBool, Ordering};
use std::time::{Duration, Instant};

use rand::{Rng, SeedableRng};
use rb2_protocol::ids::RecordId;
use rb2_store::db::{Store, check_and_repair};
use rb2_tests::federation;
use rb2_tests::procs::{NodeProc, converge, submit};

fn env_or<T: std::str::FromStr>(name: &str, default: T) -> T {
    std::env::var(name)
        .ok()
        .and_then(|s| s.parse().ok())
        .unwrap_or(default)
}

/// Submitters, one thread per node in `on`, until `finish`.
struct Burst {
    stop: Arc<AtomicBool>,
    workers: Vec<(usize, std::thread::JoinHandle<Vec<RecordId>>)>,
}

fn burst(nodes: &[NodeProc], on: &[usize], counter: &mut u64) -> Burst {
    let stop = Arc::new(AtomicBool::new(false));
    let workers = on
        .iter()
        .map(|&i| {
            let (api, stop) = (nodes[i].api(), stop.clone());
            let mut k = *counter + 1_000_000 * (i as u64 + 1);
            let worker = std::thread::spawn(move || {
                let mut acked = Vec::new();
                while !stop.load(Ordering::Relaxed) {
                    k += 1;
                    match submit(&api, k) {
                        Some(ids) => acked.extend(ids),
                        None => break, // the node died under the request: not acknowledged
                    }
                }
                acked
            });
            (i, worker)
        })
        .collect();
    *counter += 10_000;
    Burst { stop, workers }
}

impl Burst {
    /// Stops the submitters and records what each node acknowledged.
    fn finish(self, nodes: &mut [NodeProc]) {
        self.stop.store(true, Ordering::Relaxed);
        for (i, w) in self.workers {
            nodes[i].acked.extend(w.join().unwrap());
        }
    }
}

#[test]
fn kill_nine_rounds_over_three_nodes_lose_no_acknowledged_record() {
    let rounds: usize = env_or("RB2_CRASH_ROUNDS", 40);
    let seed: u64 = env_or("RB2_CRASH_SEED", 15_003);
    let tmp = tempfile::tempdir().unwrap();
    let mut nodes: Vec<NodeProc> = federation(tmp.path(), 3, 250)
        .into_iter()
        .map(|lab| NodeProc::new(env!("CARGO_BIN_EXE_rb2-under-test"), lab))
        .collect();
    for n in &mut nodes {
        n.start();
    }
    let mut rng = rand::rngs::StdRng::seed_from_u64(seed);
    let mut counter = 0u64;
    let (mut live_kills, mut catchup_kills, mut cut_short, mut mid_pull) = (0, 0, 0, 0);
    let started = Instant::now();

    for round in 0..rounds {
        let at = format!("seed {seed} round {round}");
        let v = rng.gen_range(0..3);
        if round % 2 == 0 {
            // Live gossip: every node takes submissions; the victim dies mid-stream.
            let all: Vec<usize> = (0..3).collect();
            let burst = burst(&nodes, &all, &mut counter);
            std::thread::sleep(Duration::from_millis(rng.gen_range(150..700)));
            nodes[v].kill();
            burst.finish(&mut nodes);
            nodes[v].check_dead(&at);
            live_kills += 1;
        } else {
            // Catch-up: the victim misses a burst on the other two, restarts, and dies while
            // it pulls the backlog (the driver watches its record count climb).
            nodes[v].kill();
            let before = nodes[v].check_dead(&at).len() as u64;
            let others: Vec<usize> = (0..3).filter(|i| *i != v).collect();
            let b = burst(&nodes, &others, &mut counter);
            std::thread::sleep(Duration::from_millis(rng.gen_range(300..1200)));
            b.finish(&mut nodes);
            let target = nodes[others[0]].health_records().unwrap_or(0);
            // Its first pull round starts as it comes up and takes some tens of milliseconds
            // (on loopback, in a debug build): killed at a seeded moment of the 100 ms after
            // it first answers, mostly while it pulls the backlog.
            nodes[v].start();
            let up = Instant::now() + Duration::from_secs(30);
            while nodes[v].health_records().is_none() && Instant::now() < up {
                std::thread::sleep(Duration::from_millis(2));
            }
            std::thread::sleep(Duration::from_millis(rng.gen_range(0..100)));
            nodes[v].kill();
            let held = nodes[v].check_dead(&at).len() as u64;
            if held < target {
                cut_short += 1;
            }
            if before < held && held < target {
                mid_pull += 1;
            }
            catchup_kills += 1;
        }
        nodes[v].start();
    }

    // Every node up: all converge on the same records, every acknowledged one among them.
    let acked: BTreeSet<RecordId> = nodes.iter().flat_map(|n| n.acked.clone()).collect();
    let digests = converge(&nodes, acked.len() as u64, Duration::from_secs(120));
    for n in &mut nodes {
        n.kill();
    }
    let mut logs = Vec::new();
    for n in &nodes {
        let store = Store::open(&n.lab.store()).unwrap();
        let held: BTreeSet<RecordId> = store.id_index().unwrap().into_keys().collect();
        let lost: Vec<_> = acked.difference(&held).collect();
        assert!(
            lost.is_empty(),
            "seed {seed}: {} acknowledged record(s) missing at {}: {:?}",
            lost.len(),
            n.lab.0.display(),
            lost.iter().take(3).collect::<Vec<_>>()
        );
        let report = check_and_repair(&store).unwrap();
        assert!(
            report.invalid.is_empty(),
            "seed {seed}: {:?}",
            report.invalid
        );
        logs.push(held);
    }
    assert!(
        logs.iter().all(|l| *l == logs[0]),
        "seed {seed}: the nodes hold different logs ({:?} records)",
        logs.iter().map(BTreeSet::len).collect::<Vec<_>>()
    );
    assert!(
        digests.iter().all(|d| !d.is_empty() && *d == digests[0]),
        "seed {seed}: the nodes show different boards: {digests:?}"
    );
    eprintln!(
        "crash rounds: seed {seed}, {rounds} rounds in {:.1} s ({live_kills} during live gossip, \
         {catchup_kills} after a restart: {cut_short} before the node caught up, {mid_pull} of them \
         with part of the backlog pulled); \
         {} acknowledged records, {} held by each node",
        started.elapsed().as_secs_f64(),
        acked.len(),
        logs[0].len()
    );
    // The rounds mean what they say: acknowledged work on every node, and catch-ups cut short.
    assert!(nodes.iter().all(|n| !n.acked.is_empty()));
    assert!(
        catchup_kills < 10 || cut_short > 0,
        "seed {seed}: only {cut_short} of {catchup_kills} kills after a restart landed before \
         the node caught up"
    );
}
