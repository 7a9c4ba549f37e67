//! Golden test vectors: records made from fixed seeds must encode to exactly the bytes in
//! `tests/golden/*.hex`, which SPEC.md also lists. A change to any byte of the encoding
//! fails here; re-bless with `RB2_BLESS=1 cargo test -p rb2-protocol --test golden` only for
//! a deliberate, versioned format change (and update SPEC.md).

#![allow(
    clippy::unwrap_used,
    clippy::expect_used,
    clippy::disallowed_methods,
    clippy::disallowed_types
)] // tests and benches may panic on a broken fixture and read their fixture files

use rb2_protocol::keys::PublicKey;
use rb2_protocol::record::SignedRecord;
use rb2_protocol::sample::{SampleFederation, golden_lab_records};

fn vectors() -> Vec<(&'static str, SignedRecord, PublicKey)> {
    let fed = SampleFederation::new();
    let (lab, [cert, reg, eval]) = golden_lab_records(&fed);
    let root = PublicKey::from(&fed.roots[0]);
    let labkey = lab.public_key();
    vec![
        ("genesis", fed.genesis_record, root),
        ("lab_cert", cert, labkey),
        ("method_register", reg, labkey),
        ("eval_run", eval, labkey),
    ]
}

fn path(name: &str) -> std::path::PathBuf {
    std::path::Path::new(env!("CARGO_MANIFEST_DIR"))
        .join("tests/golden")
        .join(format!("{name}.hex"))
}

#[test]
fn records_from_fixed_seeds_match_the_golden_bytes() {
    let bless = std::env::var_os("RB2_BLESS").is_some();
    for (name, rec, key) in vectors() {
        let hex = hex::encode(rec.bytes());
        if bless {
            std::fs::write(path(name), format!("{hex}\n")).unwrap();
        }
        let golden = std::fs::read_to_string(path(name)).unwrap_or_else(|e| panic!("{name}: {e}"));
        assert_eq!(
            hex,
            golden.trim(),
            "{name} encodes differently from its golden vector"
        );
        let decoded = SignedRecord::decode(&hex::decode(golden.trim()).unwrap()).unwrap();
        assert_eq!(decoded.id(), rec.id());
        decoded.verify_strict(&key).unwrap();
    }
}

#[test]
fn spec_lists_every_golden_vector() {
    let spec =
        std::fs::read_to_string(std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("SPEC.md"))
            .unwrap();
    let flat: String = spec.chars().filter(|c| !c.is_whitespace()).collect();
    for (name, rec, _) in vectors() {
        assert!(
            flat.contains(&hex::encode(rec.bytes())),
            "SPEC.md lacks the {name} vector"
        );
        assert!(
            flat.contains(&rec.id().to_hex()),
            "SPEC.md lacks the {name} record id"
        );
    }
}
