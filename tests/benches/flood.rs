//! Flood benchmark (hardening #13 item 1), printed as figures for BENCHMARKS.md: a node runs
//! as its own process (`rb2 node`, the default 64 MiB budget for records not accepted yet)
//! while a Zenoh participant pushes it, as fast as the link takes them,
//!
//! - N records of about 4 MB for made-up labs at seq 1 (nobody can verify them),
//! - N records of about 4 MB of an admitted lab, validly signed, past a withheld gap,
//! - 20,000 made-up labs at seq 0 (no certificate),
//!
//! and prints the node's resident memory before, at its peak (VmHWM) and after.
//!
//! `cargo bench -p rb2-tests --bench flood` (RB2_BENCH_FLOOD sets N, default 250).

#![allow(clippy::unwrap_used, clippy::expect_used)] // tests and benches may panic on a broken fixture

use std::process::{Command, Stdio};
use std::time::{Duration, Instant};

use rb2_node::daemon::{KeyExprs, zenoh_config};
use rb2_protocol::author::Author;
use rb2_protocol::body::Body;
use rb2_protocol::ids::RecordId;
use rb2_protocol::record::SignedRecord;
use rb2_protocol::sample::method;
use rb2_tests::{big_body, federation};
use zenoh::qos::CongestionControl;

/// (VmRSS, VmHWM) of a process, in MiB.
fn memory(pid: u32) -> (f64, f64) {
    let status = std::fs::read_to_string(format!("/proc/{pid}/status")).unwrap();
    let field = |name: &str| {
        status
            .lines()
            .find_map(|l| l.strip_prefix(name))
            .and_then(|v| v.trim().trim_end_matches("kB").trim().parse::<f64>().ok())
            .unwrap_or(0.0)
            / 1024.0
    };
    (field("VmRSS:"), field("VmHWM:"))
}

async fn push(session: &zenoh::Session, keys: &KeyExprs, rec: &SignedRecord) {
    session
        .put(
            keys.record(&rec.header().lab, rec.header().seq),
            rec.bytes().to_vec(),
        )
        .congestion_control(CongestionControl::Block)
        .await
        .unwrap();
}

#[tokio::main(flavor = "multi_thread", worker_threads = 2)]
async fn main() {
    let n: usize = std::env::var("RB2_BENCH_FLOOD")
        .ok()
        .and_then(|v| v.parse().ok())
        .unwrap_or(250);
    let tmp = tempfile::tempdir().unwrap();
    let labs = federation(tmp.path(), 2, 1000);
    let cfg = labs[0].load_config().unwrap();
    let mut child = Command::new(env!("CARGO_BIN_EXE_rb2-under-test"))
        .args(["node", "--dir", labs[0].0.to_str().unwrap()])
        .env("RB2_LOG", "error")
        .stdout(Stdio::null())
        .stderr(Stdio::null())
        .spawn()
        .expect("spawn node");
    let pid = child.id();
    let addr = cfg.http.listen.clone().unwrap();
    let end = Instant::now() + Duration::from_secs(60);
    while std::net::TcpStream::connect(&addr).is_err() && Instant::now() < end {
        tokio::time::sleep(Duration::from_millis(100)).await;
    }

    let key = rb2_store::keyfile::read(&labs[1].key()).unwrap();
    let cert = rb2_store::lab::read_record(&labs[1].cert()).unwrap();
    let fed = cert.header().federation;
    let keys = KeyExprs::new(&fed);
    let mut mcfg = labs[1].load_config().unwrap();
    mcfg.zenoh.listen.clear();
    mcfg.zenoh.connect = cfg.zenoh.listen.clone();
    let session = zenoh::open(zenoh_config(&mcfg).unwrap()).await.unwrap();
    tokio::time::sleep(Duration::from_secs(2)).await;
    push(&session, &keys, &cert).await;
    tokio::time::sleep(Duration::from_secs(3)).await;
    let (before, _) = memory(pid);

    let body = big_body(3900);
    let started = Instant::now();
    let mut sent = 0usize;
    for i in 0..n {
        let mut seed = [3u8; 32];
        seed[..8].copy_from_slice(&(i as u64).to_le_bytes());
        let stranger = Author::new(fed, ed25519_dalek::SigningKey::from_bytes(&seed));
        let rec = stranger
            .sign_at(
                1,
                RecordId([7; 32]),
                body.clone(),
                rb2_store::clock::now_ms(),
            )
            .unwrap();
        sent += rec.bytes().len();
        push(&session, &keys, &rec).await;
    }
    let mut lab2 = Author::resume(fed, cert.header().lab, key, Some((0, cert.id())));
    let _withheld = lab2
        .append(
            Body::MethodRegister(method("withheld")),
            rb2_store::clock::now_ms(),
        )
        .unwrap();
    for _ in 0..n {
        let rec = lab2
            .append(body.clone(), rb2_store::clock::now_ms())
            .unwrap();
        sent += rec.bytes().len();
        push(&session, &keys, &rec).await;
    }
    for i in 0..20_000u64 {
        let mut seed = [5u8; 32];
        seed[..8].copy_from_slice(&i.to_le_bytes());
        let stranger = Author::new(fed, ed25519_dalek::SigningKey::from_bytes(&seed));
        let rec = stranger
            .sign_at(
                0,
                RecordId::ZERO,
                Body::MethodRegister(method(&format!("m{i}"))),
                rb2_store::clock::now_ms(),
            )
            .unwrap();
        sent += rec.bytes().len();
        push(&session, &keys, &rec).await;
    }
    let pushed_in = started.elapsed();
    tokio::time::sleep(Duration::from_secs(5)).await;
    let (after, peak) = memory(pid);
    println!(
        "flood: {} records of ~4 MB x 2 + 20,000 seq-0 records, {:.0} MiB pushed in {:.1} s",
        n,
        sent as f64 / (1 << 20) as f64,
        pushed_in.as_secs_f64()
    );
    println!(
        "node RSS: {before:.0} MiB before, {peak:.0} MiB peak (VmHWM), {after:.0} MiB 5 s after; budget {} MiB",
        cfg.sync.unverified_budget_bytes >> 20
    );
    let _ = session.close().await;
    let _ = child.kill();
    let _ = child.wait();
}
