//! An export file must be readable from SPEC.md alone: `spec_decoder/decode_export.py`, an
//! independent Python reader written from the spec and sharing no code with rb2, must see
//! the same records, proofs and digest as `Export::from_bytes` — for the golden vector and
//! for the committed demo export that the board-digest test reproduces.

#![allow(
    clippy::unwrap_used,
    clippy::expect_used,
    clippy::disallowed_methods,
    clippy::disallowed_types
)] // tests and benches may panic on a broken fixture and read their fixture files

use std::path::{Path, PathBuf};
use std::process::Command;

use rb2_protocol::export::Export;

fn root() -> PathBuf {
    PathBuf::from(env!("CARGO_MANIFEST_DIR"))
}

fn python_reads(file: &Path) -> serde_json::Value {
    let out = Command::new("python3")
        .arg(root().join("tests/spec_decoder/decode_export.py"))
        .arg(file)
        .output()
        .expect("python3 must be installed to run the independent spec decoder");
    assert!(
        out.status.success(),
        "the spec decoder refused {}: {}",
        file.display(),
        String::from_utf8_lossy(&out.stderr)
    );
    serde_json::from_slice(&out.stdout).unwrap()
}

fn rb2_reads(file: &Path) -> Export {
    let raw = std::fs::read(file).unwrap();
    let bytes = if raw.starts_with(rb2_protocol::export::MAGIC) {
        raw
    } else {
        hex::decode(String::from_utf8(raw).unwrap().trim()).unwrap()
    };
    Export::from_bytes(&bytes).unwrap()
}

fn agree(file: &Path) {
    let py = python_reads(file);
    let ours = rb2_reads(file);
    assert_eq!(py["digest"], ours.digest.as_str());
    assert_eq!(py["proofs"], ours.proofs.len());
    assert_eq!(
        py["genesis"]["lab"],
        ours.genesis.header().lab.to_hex().as_str()
    );
    let recs = py["records"].as_array().unwrap();
    assert_eq!(recs.len(), ours.records.len());
    for (p, r) in recs.iter().zip(&ours.records) {
        let h = r.header();
        assert_eq!(p["lab"], h.lab.to_hex().as_str());
        assert_eq!(p["seq"], h.seq);
        assert_eq!(p["kind"], r.kind() as u8);
        assert_eq!(p["time_ms"], h.time_ms);
        assert_eq!(p["federation"], h.federation.to_hex().as_str());
    }
}

#[test]
fn the_golden_export_reads_the_same_from_the_spec() {
    agree(&root().join("tests/golden/export.hex"));
}

#[test]
fn the_demo_export_fixture_reads_the_same_from_the_spec() {
    agree(&root().join("../tests/fixtures/demo-export.rb2"));
}

#[test]
fn the_spec_decoder_refuses_a_damaged_export() {
    let dir = std::env::temp_dir().join(format!("rb2-spec-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    let mut bytes = rb2_reads(&root().join("tests/golden/export.hex")).to_bytes();
    bytes.truncate(bytes.len() - 3);
    let bad = dir.join("bad.rb2");
    std::fs::write(&bad, &bytes).unwrap();
    let out = Command::new("python3")
        .arg(root().join("tests/spec_decoder/decode_export.py"))
        .arg(&bad)
        .output()
        .unwrap();
    assert!(!out.status.success());
    assert!(String::from_utf8_lossy(&out.stderr).contains("truncated"));
    std::fs::remove_dir_all(&dir).unwrap();
}
