//! Verification of many records spread over threads: every thread count gives each record
//! its own signature's answer, in order, with bad signatures wherever they fall.

#![allow(clippy::unwrap_used, clippy::expect_used)] // tests may panic on a broken fixture

use rb2_protocol::author::Author;
use rb2_protocol::body::Body;
use rb2_protocol::keys::PublicKey;
use rb2_protocol::record::SignedRecord;
use rb2_protocol::sample::{SampleFederation, T0, eval_run, method};
use rb2_protocol::verify::{MIN_PER_THREAD, strict_only, verify_records, verify_records_on};

#[test]
fn any_thread_count_gives_each_record_its_own_answer() {
    let fed = SampleFederation::new();
    let m = method("verify").method;
    let mut labs: Vec<Author> = (0..3)
        .map(|i| fed.lab(40 + i, &format!("org-{i}")).0)
        .collect();
    let wrong = fed.lab(50, "other").0.public_key();
    // 300 records: the threads' parts and the 256-record batch equations both split it.
    let bad = [0usize, 5, 63, 64, 100, 200, 255, 256, 299];
    let mut recs: Vec<SignedRecord> = Vec::new();
    let mut keys: Vec<PublicKey> = Vec::new();
    for i in 0..300u64 {
        let lab = &mut labs[(i % 3) as usize];
        let rec = lab
            .append(Body::EvalRun(eval_run(&m, i)), T0 + 10_000 + i)
            .unwrap();
        let index = usize::try_from(i).unwrap();
        keys.push(if bad.contains(&index) {
            wrong
        } else {
            lab.public_key()
        });
        recs.push(rec);
    }
    let items: Vec<(&SignedRecord, &PublicKey)> = recs.iter().zip(&keys).collect();
    // The reference: each record's own strict check, one after another.
    let strict: Vec<bool> = items
        .iter()
        .map(|(r, k)| r.verify_strict(k).is_ok())
        .collect();
    let failed: Vec<usize> = (0..300).filter(|i| !strict[*i]).collect();
    assert_eq!(failed, bad);
    let spread: Vec<bool> = strict_only(&items).iter().map(Result::is_ok).collect();
    assert_eq!(spread, strict, "strict_only over the cores");
    for threads in [1, 2, 3, 4, 300] {
        let got: Vec<bool> = verify_records_on(&items, threads)
            .iter()
            .map(Result::is_ok)
            .collect();
        assert_eq!(got, strict, "{threads} threads");
    }
    assert_eq!(
        verify_records(&items)
            .iter()
            .map(Result::is_ok)
            .collect::<Vec<_>>(),
        strict
    );
    // Fewer records than two threads' minimum: one thread, the same answers.
    let few = &items[..MIN_PER_THREAD + 1];
    let got: Vec<bool> = verify_records_on(few, 8)
        .iter()
        .map(Result::is_ok)
        .collect();
    assert_eq!(got, strict[..MIN_PER_THREAD + 1]);
    assert!(verify_records_on(&[], 4).is_empty());
}
