//! Golden vectors of every interchange format besides records (SPEC.md § Interchange
//! formats): each is built from the sample federation's fixed seeds and must encode to
//! exactly the bytes in `tests/golden/`, and the golden bytes must decode back to the same
//! values. Re-bless with `RB2_BLESS=1 cargo test -p rb2-protocol --test golden_formats` only
//! for a deliberate, versioned format change (and update SPEC.md).

#![allow(
    clippy::unwrap_used,
    clippy::expect_used,
    clippy::disallowed_methods,
    clippy::disallowed_types
)] // tests and benches may panic on a broken fixture and read their fixture files

use std::collections::BTreeMap;
use std::path::PathBuf;

use rb2_protocol::admission::Request;
use rb2_protocol::author::CertRequest;
use rb2_protocol::export::Export;
use rb2_protocol::ids::Digest;
use rb2_protocol::keys::PublicKey;
use rb2_protocol::record::SignedRecord;
use rb2_protocol::results::{EvalResults, MethodIdentity, MethodInfo, TrialResult};
use rb2_protocol::sample::{SampleFederation, T0, YEAR_MS, golden_lab_records};
use rb2_protocol::sync;
use rb2_protocol::task::{Split, Task};

/// The sample federation and lab 10's first three records (the record vectors).
fn records() -> (SampleFederation, Vec<SignedRecord>) {
    let fed = SampleFederation::new();
    let (_, recs) = golden_lab_records(&fed);
    (fed, recs.to_vec())
}

fn golden(name: &str) -> PathBuf {
    PathBuf::from(env!("CARGO_MANIFEST_DIR"))
        .join("tests/golden")
        .join(name)
}

/// Compares `actual` with the golden file (writing it first when blessing).
fn check(name: &str, actual: &str) -> String {
    if std::env::var_os("RB2_BLESS").is_some() {
        std::fs::write(golden(name), actual).unwrap();
    }
    let want = std::fs::read_to_string(golden(name)).unwrap_or_else(|e| panic!("{name}: {e}"));
    assert_eq!(
        actual, want,
        "{name} encodes differently from its golden vector"
    );
    want
}

#[test]
fn sync_chunk_matches_its_golden_vector() {
    let (_, recs) = records();
    let raw: Vec<Vec<u8>> = recs.iter().map(|r| r.bytes().to_vec()).collect();
    let want = check("chunk.hex", &(hex::encode(sync::encode_chunk(&raw)) + "\n"));
    assert_eq!(sync::decode_chunk(&hex::decode(want.trim()).unwrap()), raw);
}

#[test]
fn heads_match_their_golden_vector() {
    let (fed, recs) = records();
    let mut heads = BTreeMap::new();
    heads.insert(
        fed.genesis_record.header().lab,
        (0, fed.genesis_record.id()),
    );
    let last = &recs[2];
    heads.insert(last.header().lab, (last.header().seq, last.id()));
    let text = String::from_utf8(sync::encode_heads(&heads)).unwrap() + "\n";
    let want = check("heads.json", &text);
    assert_eq!(sync::decode_heads(want.trim().as_bytes()), Some(heads));
}

/// Lab 10's golden EvalRun (seq 2) and a fork of it: the same slot, a later time.
#[test]
fn equivocation_proof_matches_its_golden_vector() {
    use rb2_protocol::body::{Body, Canonical, EquivocationProof};
    let fed = SampleFederation::new();
    let (lab, [_, reg, eval]) = golden_lab_records(&fed);
    let Body::EvalRun(run) = eval.body().clone() else {
        panic!("the golden seq 2 is an EvalRun")
    };
    let fork = lab
        .sign_at(2, reg.id(), Body::EvalRun(run), T0 + 3001)
        .unwrap();
    let proof = EquivocationProof::new(
        lab.public_key(),
        eval.bytes().to_vec(),
        fork.bytes().to_vec(),
    );
    let mut w = rb2_protocol::codec::Writer::new();
    proof.encode(&mut w);
    let want = check(
        "equivocation_proof.hex",
        &(hex::encode(w.into_bytes()) + "\n"),
    );
    let bytes = hex::decode(want.trim()).unwrap();
    let mut r = rb2_protocol::codec::Reader::new(&bytes);
    let decoded = EquivocationProof::decode(&mut r).unwrap();
    r.finish("the end of the proof").unwrap();
    let eq = decoded.verify(&fed.genesis_record.federation()).unwrap();
    assert_eq!((eq.lab, eq.seq), (eval.header().lab, 2));
}

#[test]
fn board_document_matches_its_golden_vector() {
    let board = br#"{"tasks":[],"cut":{"heads":[]}}"#;
    let doc = String::from_utf8(rb2_protocol::board::document(board)).unwrap() + "\n";
    let want = check("board_document.txt", &doc);
    let (digest, inner) = rb2_protocol::board::split(want.trim_end().as_bytes()).unwrap();
    assert_eq!(inner, board);
    assert_eq!(digest, blake3::hash(board).to_hex().to_string());
}

fn sample_export() -> Export {
    let (fed, recs) = records();
    Export {
        genesis: fed.genesis_record,
        records: recs,
        proofs: Vec::new(),
        digest: "0".repeat(64),
    }
}

#[test]
fn export_matches_its_golden_vector() {
    let export = sample_export();
    let want = check("export.hex", &(hex::encode(export.to_bytes()) + "\n"));
    let back = Export::from_bytes(&hex::decode(want.trim()).unwrap()).unwrap();
    assert_eq!(back.genesis.id(), export.genesis.id());
    let ids = |e: &Export| e.records.iter().map(SignedRecord::id).collect::<Vec<_>>();
    assert_eq!(ids(&back), ids(&export));
    assert_eq!(back.digest, export.digest);
}

#[test]
fn a_damaged_export_is_refused_with_the_offset() {
    let bytes = sample_export().to_bytes();
    let mut bad = bytes.clone();
    bad[0] = b'X';
    assert!(Export::from_bytes(&bad).is_err_and(|e| e.to_string().contains("RB2LOG")));
    for cut in [3, 9, bytes.len() / 2, bytes.len() - 1] {
        let e = Export::from_bytes(&bytes[..cut]).unwrap_err();
        assert!(e.to_string().contains("byte"), "cut at {cut}: {e}");
    }
    let mut long = bytes.clone();
    long.push(0);
    assert!(Export::from_bytes(&long).is_err());
    let mut v2 = bytes;
    v2[7] = 2;
    assert!(Export::from_bytes(&v2).is_err_and(|e| e.to_string().contains("version 2")));
}

#[test]
fn cert_request_matches_its_golden_vector() {
    let fed = SampleFederation::new();
    let key = rb2_protocol::author::key_from_seed(10);
    let req = CertRequest {
        lab_key: PublicKey::from(&key),
        lab_name: "lab-10".into(),
        org: "University A".into(),
        robot: "Franka Emika Panda, RealSense D435 (sample)".into(),
        valid_from_ms: T0,
        valid_until_ms: T0 + YEAR_MS,
    };
    let mut request = Request::cert(fed.federation, &req).unwrap();
    request.admit(&fed.genesis_record, &fed.roots[..2]).unwrap();
    let want = check("cert_request.json", &(request.to_json() + "\n"));
    let back = Request::from_json(&want).unwrap();
    assert_eq!(back, request);
    assert!(back.approval(&fed.genesis_record).unwrap().complete);
}

#[test]
fn results_file_matches_its_golden_vector() {
    let results = EvalResults {
        task: Task::Insertion,
        protocol_version: 1,
        method: MethodInfo::new(
            "expert",
            "0.1.0",
            MethodIdentity {
                code_hash: Digest([0xc0; 32]),
                config_hash: Digest([0xcf; 32]),
                weights_hash: MethodIdentity::no_weights(),
            },
        ),
        campaign: "sim-lab-a".into(),
        profile: "lab-a".into(),
        seed: 7,
        trials: vec![TrialResult {
            object: 0,
            position: 0,
            split: Split::Test,
            metric: 1.0,
            success: true,
        }],
    };
    let want = check("results.json", &(results.to_json() + "\n"));
    assert_eq!(EvalResults::from_json(want.as_bytes()).unwrap(), results);
}

/// The README's example results file is a valid results file (so its quickstart works).
#[test]
fn the_readme_example_results_file_parses() {
    let r = EvalResults::from_json(include_bytes!("../../examples/results-pouring.json")).unwrap();
    assert_eq!(r.method.name, "DiffusionPolicy");
    assert_ne!(r.method.code_hash, r.method.weights_hash);
}
