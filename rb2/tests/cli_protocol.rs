//! The foundation commands as a user runs them: keygen, federation new, record inspect.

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
