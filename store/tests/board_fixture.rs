//! The board of a committed export is a contract: `tests/fixtures/demo-export.rb2` (an
//! export of the three-lab demo federation, made before the crates were split) must
//! reproduce to exactly the digest it was exported with, recorded beside it. Any change to
//! the ranker, the trust rules or the canonical bytes that moves a board shows up here.

#![allow(clippy::unwrap_used, clippy::expect_used)] // tests and benches may panic on a broken fixture

use std::path::PathBuf;

use rb2_protocol::export::Export;
use rb2_store::export::reproduce;

fn fixture(name: &str) -> PathBuf {
    PathBuf::from(env!("CARGO_MANIFEST_DIR"))
        .join("../tests/fixtures")
        .join(name)
}

#[test]
fn the_demo_export_reproduces_its_recorded_digest() {
    let bytes = std::fs::read(fixture("demo-export.rb2")).unwrap();
    let recorded = std::fs::read_to_string(fixture("demo-export.digest")).unwrap();
    let export = Export::from_bytes(&bytes).unwrap();
    assert_eq!(
        export.digest,
        recorded.trim(),
        "the fixture and its digest file disagree"
    );
    let (_, board) = reproduce(&export).unwrap();
    assert_eq!(board.error, None);
    assert_eq!(board.digest, recorded.trim());
    let b = board.board.unwrap();
    assert!(b.tasks.len() >= 2, "the demo ranks pouring and insertion");
    assert!(b.labs.len() >= 3);
}

#[test]
fn a_record_tampered_with_in_the_export_is_refused() {
    let bytes = std::fs::read(fixture("demo-export.rb2")).unwrap();
    let mut export = Export::from_bytes(&bytes).unwrap();
    // Drop a record from the middle of a lab feed: the chain breaks after it.
    let victim = export
        .records
        .iter()
        .position(|r| r.header().seq == 2)
        .unwrap();
    export.records.remove(victim);
    let Err(e) = reproduce(&export) else {
        panic!("an export with a hole in a feed reproduced");
    };
    assert!(e.to_string().contains("seq"), "{e}");
}
