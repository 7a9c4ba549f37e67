//! The foundation commands as a user runs them: keygen, federation new, record inspect.

#![allow(clippy::unwrap_used, clippy::expect_used)] // tests and benches may panic on a broken fixture

use std::path::{Path, PathBuf};
use std::process::{Command, Output};

fn rb2(args: &[&str]) -> Output {
    Command::new(env!("CARGO_BIN_EXE_rb2"))
        .args(args)
        .output()
        .expect("run rb2")
}

fn ok_json(args: &[&str]) -> serde_json::Value {
    let out = rb2(args);
    assert!(
        out.status.success(),
        "rb2 {args:?} failed: {}",
        String::from_utf8_lossy(&out.stderr)
    );
    serde_json::from_slice(&out.stdout).unwrap_or_else(|e| {
        panic!(
            "rb2 {args:?}: bad JSON ({e}): {}",
            String::from_utf8_lossy(&out.stdout)
        )
    })
}

fn golden(name: &str) -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR"))
        .join("../protocol/tests/golden")
        .join(format!("{name}.hex"))
}

fn s(p: &Path) -> &str {
    p.to_str().unwrap()
}

#[test]
fn keygen_writes_a_private_key_file_once() {
    let dir = tempfile::tempdir().unwrap();
    let key = dir.path().join("lab.key");
    let v = ok_json(&["keygen", "--out", s(&key), "--json"]);
    assert_eq!(v["public_key"].as_str().unwrap().len(), 64);
    #[cfg(unix)]
    {
        use std::os::unix::fs::PermissionsExt;
        assert_eq!(
            std::fs::metadata(&key).unwrap().permissions().mode() & 0o777,
            0o600
        );
    }
    let again = rb2(&["keygen", "--out", s(&key)]);
    assert!(!again.status.success(), "overwrote an existing key");
}

#[test]
fn a_new_federation_has_a_genesis_that_verifies() {
    let dir = tempfile::tempdir().unwrap();
    let fed = dir.path().join("fed");
    let v = ok_json(&[
        "federation",
        "new",
        "--name",
        "test-fed",
        "--out",
        s(&fed),
        "--roots",
        "3",
        "--threshold",
        "2",
        "--json",
    ]);
    assert_eq!(v["threshold"], 2);
    assert_eq!(v["root_keys"].as_array().unwrap().len(), 3);
    assert_eq!(v["baselines"].as_array().unwrap().len(), 5);
    for i in 1..=3 {
        assert!(fed.join(format!("root-{i}.key")).exists());
    }
    let rec = ok_json(&["record", "inspect", s(&fed.join("genesis.rec"))]);
    assert_eq!(rec["kind"], "Genesis");
    assert_eq!(rec["checks"]["signature"]["status"], "valid");
    assert_eq!(rec["federation_id"], v["federation_id"]);

    let bad = rb2(&[
        "federation",
        "new",
        "--name",
        "x",
        "--out",
        s(&dir.path().join("f2")),
        "--roots",
        "2",
        "--threshold",
        "3",
    ]);
    assert!(!bad.status.success());
    assert!(String::from_utf8_lossy(&bad.stderr).contains("threshold"));
}

#[test]
fn a_demo_federation_declares_its_reduced_test_sets_in_the_genesis() {
    let dir = tempfile::tempdir().unwrap();
    let new = |out: &str, extra: &[&str]| {
        let mut args = vec![
            "federation",
            "new",
            "--name",
            "demo-fed",
            "--baseline-preset",
            "tiny",
        ];
        let out = dir.path().join(out);
        let out = out.to_str().unwrap().to_owned();
        args.extend(["--out", &out]);
        args.extend(extra);
        rb2(&args)
    };
    let made = new(
        "ok",
        &[
            "--reduced-test-set",
            "zipping=9",
            "--reduced-test-set",
            "pouring=15",
        ],
    );
    assert!(
        made.status.success(),
        "{}",
        String::from_utf8_lossy(&made.stderr)
    );
    let rec = ok_json(&["record", "inspect", s(&dir.path().join("ok/genesis.rec"))]);
    let text = rec.to_string();
    assert!(
        text.contains(r#""reduced_protocol":[{"task":"pouring","test_instances":15},{"task":"zipping","test_instances":9}]"#),
        "{text}"
    );
    for (bad, why) in [
        ("pouring=120", "1 to 119 instances"),
        ("pouring", "TASK=N"),
        ("cooking=3", "unknown task"),
    ] {
        let out = new(bad, &["--reduced-test-set", bad]);
        let err = String::from_utf8_lossy(&out.stderr);
        assert!(!out.status.success() && err.contains(why), "{bad}: {err}");
    }
    let twice = new(
        "twice",
        &[
            "--reduced-test-set",
            "pouring=3",
            "--reduced-test-set",
            "pouring=4",
        ],
    );
    let err = String::from_utf8_lossy(&twice.stderr);
    assert!(
        !twice.status.success() && err.contains("pouring twice"),
        "{err}"
    );
}

#[test]
fn inspect_verifies_with_a_given_key_and_checks_certificates_against_the_genesis() {
    let genesis_hex = golden("genesis");
    let cert = ok_json(&[
        "record",
        "inspect",
        s(&golden("lab_cert")),
        "--genesis",
        s(&genesis_hex),
    ]);
    assert_eq!(cert["checks"]["signature"]["status"], "valid");
    assert_eq!(cert["checks"]["certificate"]["root_approved"], true);
    assert_eq!(cert["checks"]["federation"]["matches"], true);
    let lab_key = cert["record"]["body"]["lab_key"]
        .as_str()
        .unwrap()
        .to_owned();

    let run = ok_json(&[
        "record",
        "inspect",
        s(&golden("eval_run")),
        "--key",
        &lab_key,
    ]);
    assert_eq!(run["kind"], "EvalRun");
    assert_eq!(run["checks"]["signature"]["status"], "valid");
    assert_eq!(run["record"]["body"]["trials"].as_array().unwrap().len(), 4);

    // The wrong key: reported invalid, non-zero exit.
    let root_key = ok_json(&["record", "inspect", s(&genesis_hex)])["checks"]["signature"]["key"]
        .as_str()
        .unwrap()
        .to_owned();
    let wrong = rb2(&[
        "record",
        "inspect",
        s(&golden("eval_run")),
        "--key",
        &root_key,
    ]);
    assert!(!wrong.status.success());
}

#[test]
fn a_damaged_file_gets_an_error_naming_the_offset_and_expectation() {
    let dir = tempfile::tempdir().unwrap();
    let bytes = hex::decode(
        std::fs::read_to_string(golden("method_register"))
            .unwrap()
            .trim(),
    )
    .unwrap();

    let truncated = dir.path().join("truncated.rec");
    std::fs::write(&truncated, &bytes[..200]).unwrap();
    let out = rb2(&["record", "inspect", s(&truncated)]);
    assert!(!out.status.success());
    let err = String::from_utf8_lossy(&out.stderr);
    assert!(
        err.contains("at byte 126: expected the record body"),
        "{err}"
    );

    let mut wrong_magic = bytes.clone();
    wrong_magic[0] = b'X';
    let path = dir.path().join("magic.rec");
    std::fs::write(&path, &wrong_magic).unwrap();
    let err = String::from_utf8_lossy(&rb2(&["record", "inspect", s(&path)]).stderr).to_string();
    assert!(err.contains("at byte 0: expected the magic"), "{err}");

    let mut trailing = bytes;
    trailing.push(0);
    let path = dir.path().join("trailing.rec");
    std::fs::write(&path, &trailing).unwrap();
    let err = String::from_utf8_lossy(&rb2(&["record", "inspect", s(&path)]).stderr).to_string();
    assert!(err.contains("1 byte(s) follow"), "{err}");
}

/// `rb2 …` in this process: what `main` would exit 0 for. (Spawning the binary 125 times
/// costs minutes once it links libtorch; the exit-code mapping itself is checked by the
/// spawned runs in the other tests.)
fn succeeds_in_process(args: &[&str]) -> bool {
    use clap::Parser;
    let cli = rb2::cmd::Cli::try_parse_from(std::iter::once("rb2").chain(args.iter().copied()))
        .expect("the arguments parse");
    rb2::cmd::run(cli).is_ok()
}

#[test]
fn no_single_bit_flip_of_a_genesis_passes_inspection() {
    let bytes = hex::decode(std::fs::read_to_string(golden("genesis")).unwrap().trim()).unwrap();
    let dir = tempfile::tempdir().unwrap();
    let path = dir.path().join("flipped.rec");
    assert!(succeeds_in_process(&[
        "record",
        "inspect",
        s(&golden("genesis"))
    ]));
    let bits = bytes.len() * 8;
    let mut passed = Vec::new();
    // 125 flips spread evenly over header, body and signature.
    for i in 0..125 {
        let bit = i * bits / 125;
        let mut b = bytes.clone();
        b[bit / 8] ^= 1 << (bit % 8);
        std::fs::write(&path, &b).unwrap();
        if succeeds_in_process(&["record", "inspect", s(&path)]) {
            passed.push(bit);
        }
    }
    assert!(passed.is_empty(), "flipped bits {passed:?} still exit 0");
    // The binary maps that failure to a non-zero exit.
    let mut b = bytes;
    b[100] ^= 1;
    std::fs::write(&path, &b).unwrap();
    assert!(!rb2(&["record", "inspect", s(&path)]).status.success());
}

#[test]
fn inspect_fails_when_it_cannot_check_or_a_key_contradicts_the_record() {
    // No key for an EvalRun: the JSON is printed, but the signature is unchecked: exit 1.
    let out = rb2(&["record", "inspect", s(&golden("eval_run"))]);
    assert!(!out.status.success());
    let v: serde_json::Value = serde_json::from_slice(&out.stdout).unwrap();
    assert_eq!(v["checks"]["signature"]["status"], "unchecked");
    assert!(String::from_utf8_lossy(&out.stderr).contains("not checked"));

    // `--key` cannot replace the genesis's own key.
    let dir = tempfile::tempdir().unwrap();
    let key = dir.path().join("other.key");
    ok_json(&["keygen", "--out", s(&key), "--json"]);
    let out = rb2(&["record", "inspect", s(&golden("genesis")), "--key", s(&key)]);
    assert!(!out.status.success());
    let v: serde_json::Value = serde_json::from_slice(&out.stdout).unwrap();
    assert_eq!(
        v["checks"]["signature"]["key_from"],
        "the genesis's root keys"
    );
    assert!(String::from_utf8_lossy(&out.stderr).contains("is not the key the record names"));
}

fn fixture() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("../tests/fixtures/demo-export.rb2")
}

#[test]
fn a_closed_stdout_is_not_a_panic() {
    let mut child = Command::new(env!("CARGO_BIN_EXE_rb2"))
        .args(["reproduce", s(&fixture()), "--json"])
        .stdout(std::process::Stdio::piped())
        .stderr(std::process::Stdio::piped())
        .spawn()
        .unwrap();
    // Close the reading end before rb2 writes (what `| head -0` does).
    drop(child.stdout.take());
    let out = child.wait_with_output().unwrap();
    let err = String::from_utf8_lossy(&out.stderr);
    assert!(!err.contains("panicked"), "{err}");
    assert!(out.status.success(), "{err}");
}

#[test]
fn errors_read_as_sentences() {
    use rb2_protocol::export::Export;
    let mut export = Export::from_bytes(&std::fs::read(fixture()).unwrap()).unwrap();
    let hole = export
        .records
        .iter()
        .position(|r| r.header().seq == 2)
        .unwrap();
    export.records.remove(hole);
    let dir = tempfile::tempdir().unwrap();
    let path = dir.path().join("holed.rb2");
    std::fs::write(&path, export.to_bytes()).unwrap();
    let out = rb2(&["reproduce", s(&path)]);
    assert!(!out.status.success());
    let err = String::from_utf8_lossy(&out.stderr);
    assert!(err.contains("seq 3 while 2 comes next"), "{err}");
    for debug in ["Err(", "Ok(", " { ", "\x1b["] {
        assert!(!err.contains(debug), "debug formatting {debug:?} in {err}");
    }
}

#[test]
fn the_trials_of_a_log_export_as_one_csv_row_each() {
    let out = rb2(&["export", "trials", "--from", s(&fixture())]);
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    let mut reader = csv::Reader::from_reader(out.stdout.as_slice());
    let header: Vec<String> = reader.headers().unwrap().iter().map(String::from).collect();
    for col in [
        "lab",
        "org",
        "task",
        "campaign",
        "method",
        "code_hash",
        "config_hash",
        "split",
        "object",
        "position",
        "metric",
        "success",
        "record_id",
    ] {
        assert!(
            header.iter().any(|h| h == col),
            "no column {col}: {header:?}"
        );
    }
    let col = |name: &str| header.iter().position(|h| h == name).unwrap();
    let rows: Vec<csv::StringRecord> = reader.records().map(Result::unwrap).collect();
    // The board of the same log, derived independently: every run of the fixture is
    // counted, so its test trials are exactly the table's test rows.
    let board = ok_json(&["--json", "reproduce", s(&fixture())]);
    let counted = board["board"]["counts"]["test_trials"].as_u64().unwrap();
    let test_rows = rows.iter().filter(|r| &r[col("split")] == "test").count();
    assert_eq!(test_rows as u64, counted);
    let names: std::collections::BTreeSet<String> = board["board"]["methods"]
        .as_array()
        .unwrap()
        .iter()
        .map(|m| m["name"].as_str().unwrap().to_owned())
        .collect();
    for r in &rows {
        assert!(
            !r[col("lab")].is_empty() && !r[col("org")].is_empty(),
            "{r:?}"
        );
        assert!(names.contains(&r[col("method")]), "{r:?}");
        let m: f64 = r[col("metric")].parse().unwrap();
        assert!((0.0..=1.0).contains(&m), "{r:?}");
    }
    // A damaged file is refused, not half exported.
    let dir = tempfile::tempdir().unwrap();
    let bad = dir.path().join("bad.rb2");
    let bytes = std::fs::read(fixture()).unwrap();
    std::fs::write(&bad, &bytes[..bytes.len() / 2]).unwrap();
    let out = rb2(&["export", "trials", "--from", s(&bad)]);
    assert!(!out.status.success() && out.stdout.is_empty());
    // Only formats that exist are accepted.
    let out = rb2(&[
        "export",
        "trials",
        "--from",
        s(&fixture()),
        "--format",
        "xlsx",
    ]);
    assert!(!out.status.success());
    assert!(String::from_utf8_lossy(&out.stderr).contains("csv"));
}
