//! The soak (issue #15 item 4): three node processes on loopback for `RB2_SOAK_MINUTES`
//! (default 60) with seeded random submissions, restarts (`kill -9`, then start) and
//! partitions (a node paused with `SIGSTOP` for seconds, so its peers' links to it stall as
//! behind a cut link, then resumed). Every `RB2_SOAK_SAMPLE_S` (default 60) each node's
//! resident memory, open descriptors and store size are sampled and printed. At the end every
//! acknowledged record must be on every node, all three on one board, and nothing may have
//! grown beyond its bound:
//!
//! The first sample is taken one sampling period in, with the nodes warm.
//!
//! - open descriptors: at most the first sample's + 64 (a leak of one per request, per
//!   restart or per peer reconnect crosses it within minutes);
//! - resident memory: at most 1.5 × the first sample's + 64 KiB per record held. Memory grows
//!   with the log today: every board derivation re-reads every record, and malloc keeps
//!   much of those transient peaks (20–28 KiB per record over the hour's run, about half of it
//!   returned by `malloc_trim`; issue #14 item 5 is the incremental derivation that removes
//!   it). A leak shows as growth without records:
//! - idle: after the work, `RB2_SOAK_IDLE_S` (default 180) with no submissions, restarts or
//!   partitions while pull rounds, heads and liveliness go on; resident memory may not grow by
//!   more than 5 % + 8 MiB over it, nor descriptors at all beyond a few;
//! - the store file: at most 16 KiB per record held (a record is about 1.5 KB; redb's pages
//!   and free space stay within a small factor).
//!
//! `cargo bench -p rb2-tests --bench soak` (release build: figures in BENCHMARKS.md).

#![allow(clippy::unwrap_used, clippy::expect_used)]

use std::collections::BTreeSet;
use std::time::{Duration, Instant};

use rand::{Rng, SeedableRng};
use rb2_protocol::ids::RecordId;
use rb2_tests::federation;
use rb2_tests::procs::{NodeProc, converge, submit};

fn env_or<T: std::str::FromStr>(name: &str, default: T) -> T {
    std::env::var(name)
        .ok()
        .and_then(|s| s.parse().ok())
        .unwrap_or(default)
}

struct Sample {
    at_s: u64,
    rss_kib: u64,
    fds: usize,
    store_bytes: u64,
    records: u64,
}

fn main() {
    let minutes: f64 = env_or("RB2_SOAK_MINUTES", 60.0);
    let sample_every = Duration::from_secs(env_or("RB2_SOAK_SAMPLE_S", 60));
    let seed: u64 = env_or("RB2_SOAK_SEED", 15_004);
    let tmp = tempfile::tempdir().unwrap();
    let mut nodes: Vec<NodeProc> = federation(tmp.path(), 3, 500)
        .into_iter()
        .map(|lab| NodeProc::new(env!("CARGO_BIN_EXE_rb2-under-test"), lab))
        .collect();
    for n in &mut nodes {
        n.start();
    }
    for n in &nodes {
        n.api();
    }
    let mut rng = rand::rngs::StdRng::seed_from_u64(seed);
    let started = Instant::now();
    let end = started + Duration::from_secs_f64(minutes * 60.0);
    let mut samples: Vec<Vec<Sample>> = (0..3).map(|_| Vec::new()).collect();
    // The first sample, the baseline of the bounds, after a sampling period of work.
    let mut next_sample = started + sample_every;
    let (mut restarts, mut pauses, mut submissions, mut refused) = (0, 0, 0u64, 0u64);
    let mut paused: Option<(usize, Instant)> = None;
    let mut n = 0u64;
    println!("soak: 3 nodes, {minutes} min, seed {seed}");
    while Instant::now() < end {
        if Instant::now() >= next_sample {
            next_sample += sample_every;
            let at_s = started.elapsed().as_secs();
            for (i, node) in nodes.iter().enumerate() {
                let Some((rss_kib, fds)) = node.rss_and_fds() else {
                    continue;
                };
                let s = Sample {
                    at_s,
                    rss_kib,
                    fds,
                    store_bytes: std::fs::metadata(node.lab.store()).map_or(0, |m| m.len()),
                    // A paused node does not answer: the bound uses its last known count.
                    records: node
                        .health_records()
                        .unwrap_or_else(|| samples[i].last().map_or(0, |x: &Sample| x.records)),
                };
                println!(
                    "t={:>5}s node {i}: rss {:>7} KiB, fds {:>4}, store {:>10} B, records {:>7}",
                    s.at_s, s.rss_kib, s.fds, s.store_bytes, s.records
                );
                samples[i].push(s);
            }
        }
        if let Some((p, until)) = paused
            && Instant::now() >= until
        {
            nodes[p].signal("CONT");
            paused = None;
        }
        match rng.gen_range(0..1000) {
            // About one restart and one partition a minute at ~5 steps a second.
            0..=3 if paused.is_none() => {
                let v = rng.gen_range(0..3);
                nodes[v].kill();
                nodes[v].check_dead(&format!("soak restart {restarts}"));
                nodes[v].start();
                nodes[v].api();
                restarts += 1;
            }
            4..=7 if paused.is_none() => {
                let v = rng.gen_range(0..3);
                nodes[v].signal("STOP");
                paused = Some((
                    v,
                    Instant::now() + Duration::from_secs(rng.gen_range(2..15)),
                ));
                pauses += 1;
            }
            _ => {
                let v = rng.gen_range(0..3);
                if paused.is_some_and(|(p, _)| p == v) {
                    continue;
                }
                n += 1;
                submissions += 1;
                match submit(&nodes[v].api(), n) {
                    Some(ids) => nodes[v].acked.extend(ids),
                    None => refused += 1,
                }
                std::thread::sleep(Duration::from_millis(rng.gen_range(100..300)));
            }
        }
    }
    if let Some((p, _)) = paused {
        nodes[p].signal("CONT");
    }
    let acked: BTreeSet<RecordId> = nodes.iter().flat_map(|n| n.acked.clone()).collect();
    let idle_s: u64 = env_or("RB2_SOAK_IDLE_S", 180);
    // Caught up first, so the idle window holds no catch-up work.
    converge(&nodes, acked.len() as u64, Duration::from_secs(300));
    let before: Vec<Option<(u64, usize)>> = nodes.iter().map(NodeProc::rss_and_fds).collect();
    std::thread::sleep(Duration::from_secs(idle_s));
    let after: Vec<Option<(u64, usize)>> = nodes.iter().map(NodeProc::rss_and_fds).collect();
    let mut idle_over = Vec::new();
    for (i, (b, a)) in before.iter().zip(&after).enumerate() {
        let (Some((rb, fb)), Some((ra, fa))) = (b, a) else {
            continue;
        };
        println!("idle {idle_s} s, node {i}: rss {rb} → {ra} KiB, fds {fb} → {fa}");
        if *ra > rb + rb / 20 + 8 * 1024 || *fa > fb + 4 {
            idle_over.push(format!(
                "node {i} grew while idle: rss {rb} → {ra} KiB, fds {fb} → {fa}"
            ));
        }
    }
    let digests = converge(&nodes, acked.len() as u64, Duration::from_secs(300));
    let agree = digests.iter().all(|d| !d.is_empty() && *d == digests[0]);
    for n in &mut nodes {
        n.kill();
    }
    let mut lost = 0;
    for n in &nodes {
        let held = n.check_dead("soak end");
        lost += acked.difference(&held).count();
    }
    println!(
        "soak: {:.1} min, {submissions} submissions ({refused} not acknowledged: the node was \
         killed or paused under them), {} records acknowledged, {restarts} restarts, {pauses} \
         partitions; {} acknowledged records missing on some node; boards agree: {agree}",
        started.elapsed().as_secs_f64() / 60.0,
        acked.len(),
        lost
    );
    let mut over = Vec::new();
    for (i, s) in samples.iter().enumerate() {
        let (Some(first), Some(last)) = (s.first(), s.last()) else {
            continue;
        };
        let max_fds = s.iter().map(|x| x.fds).max().unwrap_or(0);
        if max_fds > first.fds + 64 {
            over.push(format!(
                "node {i}: {max_fds} descriptors (first {})",
                first.fds
            ));
        }
        for x in s {
            let bound = first.rss_kib * 3 / 2 + 64 * x.records;
            if x.rss_kib > bound {
                over.push(format!(
                    "node {i} at {} s: rss {} KiB > {bound} KiB",
                    x.at_s, x.rss_kib
                ));
            }
            if x.records > 0 && x.store_bytes > x.records * 16 * 1024 {
                over.push(format!(
                    "node {i} at {} s: store {} B for {} records",
                    x.at_s, x.store_bytes, x.records
                ));
            }
        }
        println!(
            "node {i}: rss {} → {} KiB, fds {} → {} (max {max_fds}), store {} → {} B ({} B per record)",
            first.rss_kib,
            last.rss_kib,
            first.fds,
            last.fds,
            first.store_bytes,
            last.store_bytes,
            last.store_bytes / last.records.max(1)
        );
    }
    over.extend(idle_over);
    for o in &over {
        println!("OVER BOUND {o}");
    }
    assert!(
        lost == 0 && agree && over.is_empty(),
        "the soak failed (see above)"
    );
    println!("soak: every bound held");
}
