//! Record codec and signature costs for a realistic EvalRun (136 trials).
//!
//! `cargo bench -p rb2-protocol`. Goals (issue 2): decode + id + strict verification within
//! 15% of bare `verify_strict` of the same bytes; batch verification of 256 records at ≥ 2×
//! the strict rate. Figures are recorded in BENCHMARKS.md.

#![allow(
    clippy::unwrap_used,
    clippy::expect_used,
    clippy::disallowed_methods,
    clippy::disallowed_types
)] // tests and benches may panic on a broken fixture and read their fixture files

use divan::{Bencher, black_box};
use rb2_protocol::author::Author;
use rb2_protocol::body::{Body, Canonical};
use rb2_protocol::keys::PublicKey;
use rb2_protocol::record::SignedRecord;
use rb2_protocol::sample::{SampleFederation, T0, eval_run, method};
use rb2_protocol::verify::{strict_only, verify_records, verify_records_on};

fn main() {
    divan::main();
}

/// 256 EvalRuns from 8 labs, as a peer would receive them in one chunk.
fn records() -> (Vec<SignedRecord>, Vec<PublicKey>) {
    let fed = SampleFederation::new();
    let m = method("bench").method;
    let mut labs: Vec<Author> = (0..8)
        .map(|i| fed.lab(30 + i, &format!("org-{i}")).0)
        .collect();
    let mut recs = Vec::new();
    let mut keys = Vec::new();
    for i in 0..256u64 {
        let lab = &mut labs[(i % 8) as usize];
        keys.push(lab.public_key());
        recs.push(
            lab.append(Body::EvalRun(eval_run(&m, i)), T0 + 10_000 + i)
                .unwrap(),
        );
    }
    (recs, keys)
}

fn one() -> (SignedRecord, PublicKey, ed25519_dalek::SigningKey) {
    let fed = SampleFederation::new();
    let (mut lab, _) = fed.lab(30, "org");
    let rec = lab
        .append(
            Body::EvalRun(eval_run(&method("bench").method, 1)),
            T0 + 5000,
        )
        .unwrap();
    (
        rec,
        lab.public_key(),
        rb2_protocol::author::key_from_seed(30),
    )
}

#[divan::bench]
fn encode_eval_run_body(b: Bencher) {
    let (rec, _, _) = one();
    let Body::EvalRun(run) = rec.body().clone() else {
        unreachable!()
    };
    b.bench(|| black_box(&run).to_bytes());
}

#[divan::bench]
fn decode_strict(b: Bencher) {
    let (rec, _, _) = one();
    let bytes = rec.bytes().to_vec();
    b.bench(|| SignedRecord::decode(black_box(&bytes)).unwrap());
}

#[divan::bench]
fn sign(b: Bencher) {
    let (rec, _, key) = one();
    let (header, body) = (*rec.header(), rec.body().clone());
    b.bench(|| SignedRecord::sign(header, black_box(body.clone()), &key).unwrap());
}

#[divan::bench]
fn verify_strict_bare(b: Bencher) {
    let (rec, key, _) = one();
    b.bench(|| {
        key.verify_strict(black_box(rec.signed_bytes()), rec.signature())
            .unwrap()
    });
}

#[divan::bench]
fn decode_id_verify_strict(b: Bencher) {
    let (rec, key, _) = one();
    let bytes = rec.bytes().to_vec();
    b.bench(|| {
        let r = SignedRecord::decode(black_box(&bytes)).unwrap();
        r.verify_strict(&key).unwrap();
        r.id()
    });
}

#[divan::bench(sample_count = 20)]
fn strict_256(b: Bencher) {
    let (recs, keys) = records();
    let items: Vec<(&SignedRecord, &PublicKey)> = recs.iter().zip(&keys).collect();
    b.counter(divan::counter::ItemsCount::new(256usize))
        .bench(|| strict_only(black_box(&items)));
}

#[divan::bench(sample_count = 20)]
fn batch_256(b: Bencher) {
    let (recs, keys) = records();
    let items: Vec<(&SignedRecord, &PublicKey)> = recs.iter().zip(&keys).collect();
    b.counter(divan::counter::ItemsCount::new(256usize))
        .bench(|| {
            let r = verify_records(black_box(&items));
            assert!(r.iter().all(Result::is_ok));
            r
        });
}

/// The same 256 records on one thread and on two (a catch-up chunk split between the
/// cores; `verify_records` takes as many as the process may use).
#[divan::bench(sample_count = 20, args = [1, 2])]
fn batch_256_threads(b: Bencher, threads: usize) {
    let (recs, keys) = records();
    let items: Vec<(&SignedRecord, &PublicKey)> = recs.iter().zip(&keys).collect();
    b.counter(divan::counter::ItemsCount::new(256usize))
        .bench(|| {
            let r = verify_records_on(black_box(&items), threads);
            assert!(r.iter().all(Result::is_ok));
            r
        });
}
