//! Node benchmarks (issue 4), printed as figures for BENCHMARKS.md:
//!
//! - ingest: records/s through the whole pipeline (strict decode, batch verify, chain rules,
//!   one durable redb transaction per 256-record chunk) against bare batch verification of the
//!   same records, both with `Ledger::ingest` per chunk and with `Ledger::ingest_chunks`
//!   (commit of chunk n overlapped with chunk n+1); run under `taskset -c 0` for one core;
//! - catch-up: time for a fresh node to pull 100,000 records from a peer over Zenoh;
//! - propagation: submit-to-visible latency at each of the other loopback nodes (median, p99).
//!
//! `cargo bench -p rb2-tests --bench federation` (set RB2_BENCH_CATCHUP to change 100000,
//! RB2_BENCH_NODES to change the 5 nodes of the propagation run, RB2_BENCH_PROPAGATION_ONLY
//! to run that alone; RB2_BENCH_REDERIVE=N runs only the re-derivation after one new record
//! on a store of N records, the node's in-memory records against re-reading the store).

#![allow(clippy::unwrap_used, clippy::expect_used)] // tests and benches may panic on a broken fixture

use std::time::{Duration, Instant};

use rb2_protocol::author::Author;
use rb2_protocol::body::Body;
use rb2_protocol::keys::PublicKey;
use rb2_protocol::record::SignedRecord;
use rb2_protocol::sample::{SampleFederation, T0, eval_run, method};
use rb2_protocol::verify::verify_records;
use rb2_store::db::Store;
use rb2_store::ledger::Ledger;

fn records(fed: &SampleFederation, labs: u8, per_lab: u64) -> Vec<SignedRecord> {
    let m = method("bench").method;
    let mut out = Vec::new();
    for l in 0..labs {
        let (mut a, cert): (Author, SignedRecord) = fed.lab(40 + l, &format!("org-{l}"));
        out.push(cert);
        for i in 0..per_lab {
            out.push(
                a.append(Body::EvalRun(eval_run(&m, i % 50)), T0 + 10_000 + i)
                    .unwrap(),
            );
        }
    }
    out
}

fn bench_ingest() {
    let fed = SampleFederation::new();
    let recs = records(&fed, 8, 2_500);
    let n = recs.len();
    // Bare batch verification of the same records (keys known up front).
    let lab_keys: Vec<PublicKey> = (0..8)
        .map(|l| PublicKey::from(&rb2_protocol::author::key_from_seed(40 + l)))
        .collect();
    let keys: Vec<PublicKey> = recs
        .iter()
        .map(|r| match r.body() {
            Body::LabCert(c) => c.lab_key,
            _ => *lab_keys
                .iter()
                .find(|k| k.lab_id() == r.header().lab)
                .unwrap(),
        })
        .collect();
    let pairs: Vec<(&SignedRecord, &PublicKey)> = recs.iter().zip(&keys).collect();
    let t = Instant::now();
    let ok = verify_records(&pairs);
    let bare = t.elapsed();
    assert!(ok.iter().all(Result::is_ok));

    let chunk_size = std::env::var("RB2_BENCH_CHUNK")
        .ok()
        .and_then(|v| v.parse().ok())
        .unwrap_or(256);
    let bytes: Vec<Vec<u8>> = recs.iter().map(|r| r.bytes().to_vec()).collect();
    let chunks = || bytes.chunks(chunk_size).map(<[Vec<u8>]>::to_vec);

    // One `Ledger::ingest` per chunk (the daemon's path): verify, then wait for the fsync.
    let (dir, store, mut ledger) = fresh_store(&fed);
    let chunks_in = chunks().collect::<Vec<_>>();
    let t = Instant::now();
    let mut appended = 0;
    for chunk in chunks_in {
        appended += ledger.ingest(&store, chunk).unwrap().appended.len();
    }
    let ingest = t.elapsed();
    assert_eq!(appended, n);
    drop((store, dir));

    // `Ledger::ingest_chunks`: the same transactions, chunk n's commit overlapping chunk n+1.
    let (dir, store, mut ledger) = fresh_store(&fed);
    let chunks_in = chunks().collect::<Vec<_>>();
    let t = Instant::now();
    let mut appended = 0;
    ledger
        .ingest_chunks(&store, chunks_in, |r| appended += r.appended.len())
        .unwrap();
    let pipelined = t.elapsed();
    assert_eq!(appended, n);
    drop((store, dir));

    let bare_rate = n as f64 / bare.as_secs_f64();
    let rate = |d: Duration| n as f64 / d.as_secs_f64();
    let cores = std::thread::available_parallelism().map_or(0, usize::from);
    println!(
        "ingest: {n} records (EvalRun, 136 trials), chunks of {chunk_size}, {cores} core(s) \
         available{}",
        if cores == 1 {
            ""
        } else {
            " (pin with `taskset -c 0` for the one-core figures)"
        }
    );
    println!("  bare batch verify       {bare_rate:>10.0} records/s");
    for (what, d) in [
        ("ingest per chunk   ", ingest),
        ("ingest_chunks      ", pipelined),
    ] {
        println!(
            "  {what}     {:>10.0} records/s  ({:.0}% of bare)",
            rate(d),
            100.0 * rate(d) / bare_rate
        );
    }
}

fn fresh_store(fed: &SampleFederation) -> (tempfile::TempDir, Store, Ledger) {
    let dir = tempfile::tempdir().unwrap();
    let store = Store::open(&dir.path().join("bench.redb")).unwrap();
    store.init_genesis(&fed.genesis_record).unwrap();
    let ledger = Ledger::new(&fed.genesis_record).unwrap();
    (dir, store, ledger)
}

/// A board change after one new record, the node's way (`RecordMirror`: only the new record
/// read from the store) against re-reading every record (the previous way), on a store of
/// `n` records of 8 labs; the local-ranking cache warm either way.
fn bench_rederive(n: u64) {
    use rb2_ranker::board::LocalCache;
    use rb2_store::board::{RecordMirror, board_input, board_refs, derive_input, derive_refs};
    let fed = SampleFederation::new();
    let mut recs = records(&fed, 8, n / 8);
    let (_dir, store, mut ledger) = fresh_store(&fed);
    let chunks: Vec<Vec<Vec<u8>>> = recs
        .chunks(256)
        .map(|c| c.iter().map(|r| r.bytes().to_vec()).collect())
        .collect();
    ledger.ingest_chunks(&store, chunks, |_| {}).unwrap();
    // One more author to extend a feed: lab 0's, continued past its last record.
    let m = method("bench").method;
    let key = rb2_protocol::author::key_from_seed(40);
    let lab = PublicKey::from(&key).lab_id();
    let head = recs
        .iter()
        .filter(|r| r.header().lab == lab)
        .map(|r| (r.header().seq, r.id()))
        .max_by_key(|(seq, _)| *seq);
    let mut lab0 = Author::resume(fed.genesis_record.federation(), lab, key, head);
    let (mut mirror, mut cache_new, mut cache_old) = (
        RecordMirror::default(),
        LocalCache::default(),
        LocalCache::default(),
    );
    let t = Instant::now();
    mirror.catch_up(&store).unwrap();
    let first = derive_refs(&board_refs(&ledger, mirror.records()), &mut cache_new);
    println!(
        "re-derivation, {} records: first derivation (the whole store read) {:.3} s",
        store.len().unwrap(),
        t.elapsed().as_secs_f64()
    );
    derive_input(
        &board_input(&ledger, store.all_records().unwrap()),
        &mut cache_old,
    );
    for i in 0..3 {
        let rec = lab0
            .append(Body::EvalRun(eval_run(&m, 7 + i)), T0 + 20_000_000 + i)
            .unwrap();
        ledger.ingest(&store, vec![rec.bytes().to_vec()]).unwrap();
        recs.push(rec);
        let t = Instant::now();
        mirror.catch_up(&store).unwrap();
        let new = derive_refs(&board_refs(&ledger, mirror.records()), &mut cache_new);
        let t_new = t.elapsed().as_secs_f64();
        let t = Instant::now();
        let old = derive_input(
            &board_input(&ledger, store.all_records().unwrap()),
            &mut cache_old,
        );
        let t_old = t.elapsed().as_secs_f64();
        assert_eq!(new.digest, old.digest);
        assert_ne!(new.digest, first.digest);
        println!(
            "after one new record: {:.1} ms (mirror) vs {:.1} ms (whole store re-read), {:.1}x",
            t_new * 1e3,
            t_old * 1e3,
            t_old / t_new
        );
    }
}

async fn bench_catchup(n: u64) {
    let tmp = tempfile::tempdir().unwrap();
    let labs = rb2_tests_like::federation(tmp.path(), 2);
    // Lab 1's store gets n records of its own feed, written directly (fast set-up).
    {
        let (store, mut st) = rb2_store::lab::open_lab(&labs[0]).unwrap().into_state();
        let m = method("bench").method;
        let mut left = n;
        let mut i = 0;
        while left > 0 {
            let k = left.min(2_000);
            let bodies = (0..k)
                .map(|j| Body::EvalRun(eval_run(&m, (i + j) % 50)))
                .collect();
            st.author(&store, bodies).unwrap();
            left -= k;
            i += k;
        }
    }
    let a = rb2_tests_like::start(&labs[0]).await;
    let t = Instant::now();
    let b = rb2_tests_like::start(&labs[1]).await;
    let total = a.shared.store.len().unwrap();
    while b.shared.store.len().unwrap() < total {
        tokio::time::sleep(Duration::from_millis(20)).await;
        if t.elapsed() > Duration::from_secs(600) {
            break;
        }
    }
    println!(
        "catch-up: {} records pulled by a fresh node in {:.2} s",
        total - 2,
        t.elapsed().as_secs_f64()
    );
    a.shutdown().await;
    b.shutdown().await;
}

async fn bench_propagation(count: u16) {
    let tmp = tempfile::tempdir().unwrap();
    let labs = rb2_tests_like::federation(tmp.path(), count);
    let mut nodes = Vec::new();
    for l in &labs {
        nodes.push(rb2_tests_like::start(l).await);
    }
    // Let the mesh form and the certificates spread.
    while nodes
        .iter()
        .any(|n| n.shared.store.len().unwrap() < u64::from(count))
    {
        tokio::time::sleep(Duration::from_millis(20)).await;
    }
    tokio::time::sleep(Duration::from_secs(1)).await;
    let m = method("bench").method;
    let mut lat = Vec::new();
    for i in 0..200u64 {
        let t = Instant::now();
        let rec = nodes[0]
            .author(vec![Body::EvalRun(eval_run(&m, i % 50))])
            .await
            .unwrap();
        let (lab, seq) = (rec[0].header().lab, rec[0].header().seq);
        for n in &nodes[1..] {
            loop {
                let have = n
                    .shared
                    .state
                    .lock()
                    .unwrap()
                    .ledger
                    .feed(&lab)
                    .map_or(0, |f| f.next_seq());
                if have > seq {
                    break;
                }
                tokio::time::sleep(Duration::from_micros(200)).await;
            }
            lat.push(t.elapsed());
        }
        tokio::time::sleep(Duration::from_millis(5)).await;
    }
    lat.sort();
    let p = |q: f64| lat[((lat.len() as f64 - 1.0) * q) as usize].as_secs_f64() * 1e3;
    println!(
        "propagation: submit → visible at each of {} peers ({count} nodes), {} samples",
        count - 1,
        lat.len()
    );
    println!(
        "  median {:.2} ms, p99 {:.2} ms, max {:.2} ms",
        p(0.5),
        p(0.99),
        p(1.0)
    );
    for n in nodes {
        n.shutdown().await;
    }
}

/// Local federations on free ports, as the integration tests make them.
mod rb2_tests_like {
    use rb2::cmd::federation::dev::{DevFederationArgs, create, use_free_ports};
    use rb2_node::daemon::NodeHandle;
    use rb2_store::lab::LabDir;

    pub fn federation(dir: &std::path::Path, n: u16) -> Vec<LabDir> {
        let args = DevFederationArgs::local(n, dir.to_path_buf(), 500);
        use_free_ports(&create(&args).unwrap(), false).unwrap()
    }

    pub async fn start(lab: &LabDir) -> NodeHandle {
        NodeHandle::start(lab, &lab.load_config().unwrap())
            .await
            .unwrap()
    }
}

fn main() {
    if std::env::args().any(|a| a == "--list") {
        return;
    }
    if let Some(n) = std::env::var("RB2_BENCH_REDERIVE")
        .ok()
        .and_then(|v| v.parse().ok())
    {
        bench_rederive(n);
        return;
    }
    let propagation_only = std::env::var_os("RB2_BENCH_PROPAGATION_ONLY").is_some();
    if !propagation_only {
        bench_ingest();
    }
    if std::env::var_os("RB2_BENCH_INGEST_ONLY").is_some() {
        return;
    }
    let rt = tokio::runtime::Builder::new_multi_thread()
        .worker_threads(2)
        .enable_all()
        .build()
        .unwrap();
    let n = std::env::var("RB2_BENCH_CATCHUP")
        .ok()
        .and_then(|v| v.parse().ok())
        .unwrap_or(100_000);
    if !propagation_only {
        rt.block_on(bench_catchup(n));
    }
    let nodes = std::env::var("RB2_BENCH_NODES")
        .ok()
        .and_then(|v| v.parse().ok())
        .filter(|n| *n >= 2)
        .unwrap_or(5);
    rt.block_on(bench_propagation(nodes));
}
