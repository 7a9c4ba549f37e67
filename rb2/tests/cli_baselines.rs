//! The baselines as a user runs them (feature `torch`): `rb2 collect`, `rb2 train` with the
//! `tiny` preset, `rb2 sim eval --policy ckpt:DIR`, and the errors a wrong checkpoint or a
//! malformed `--policy` get. The library's own tests (crate `rb2-baselines`) check what the
//! methods learn; this checks the command line is wired to them.
#![cfg(feature = "torch")]
#![allow(clippy::unwrap_used, clippy::expect_used)] // tests may panic on a broken fixture

use std::path::Path;

mod common;
use common::{dev_lab, ok, rb2, s};

/// A dev federation names the `cpu` recipe as its baselines: the `tiny`-preset run is
/// refused under a baseline's name, and registers as a new method under its own.
fn submit_checks_what_ran(dir: &Path, results: &Path) {
    let lab = dev_lab(dir);
    let mut as_baseline: serde_json::Value =
        serde_json::from_slice(&std::fs::read(results).unwrap()).unwrap();
    as_baseline["method"]["name"] = "BC-Closed".into();
    let forged = dir.join("as-baseline.json");
    std::fs::write(&forged, as_baseline.to_string()).unwrap();
    let out = rb2(&["submit", "--dir", s(&lab), s(&forged)]);
    assert!(!out.status.success());
    let err = String::from_utf8_lossy(&out.stderr);
    assert!(err.contains("genesis baseline BC-Closed"), "{err}");

    let v: serde_json::Value =
        serde_json::from_str(&ok(&["--json", "submit", "--dir", s(&lab), s(results)])).unwrap();
    let kinds: Vec<&str> = v["records"]
        .as_array()
        .unwrap()
        .iter()
        .map(|r| r["kind"].as_str().unwrap())
        .collect();
    assert_eq!(kinds, ["MethodRegister", "EvalRun"], "{v}");
}

#[test]
fn collect_train_and_evaluate_a_baseline_from_the_command_line() {
    let dir = tempfile::tempdir().unwrap();
    let data = dir.path().join("data");
    let small = ["--width", "32", "--height", "24"];
    let mut collect = vec!["collect", "--task", "zipping", "--limit", "2", "--out"];
    let demos = data.join("demos");
    collect.push(s(&demos));
    collect.extend(small);
    ok(&collect);
    let mut pose = vec![
        "collect", "--task", "zipping", "--mode", "pose", "--count", "16",
    ];
    pose.extend(["--out", s(&data)]);
    pose.extend(small);
    ok(&pose);
    assert!(data.join("poses.rb2pose").is_file());

    let ckpt = dir.path().join("bc-closed");
    let train = [
        "--json",
        "train",
        "--method",
        "bc-closed",
        "--task",
        "zipping",
        "--data",
        s(&data),
        "--out",
        s(&ckpt),
        "--preset",
        "tiny",
        "--device",
        "cpu",
    ];
    let v: serde_json::Value = serde_json::from_str(&ok(&train)).unwrap();
    assert_eq!(v["identity"]["code_hash"].as_str().unwrap().len(), 64);
    assert!(v["epochs_run"].as_u64().unwrap() > 0);
    // A second run finds the finished checkpoint and trains nothing more.
    let again: serde_json::Value = serde_json::from_str(&ok(&train)).unwrap();
    assert_eq!(again["epochs_run"], 0);
    assert_eq!(again["identity"], v["identity"]);

    let results = dir.path().join("results.json");
    let policy = format!("ckpt:{}", ckpt.display());
    let mut eval = vec![
        "sim", "eval", "--task", "zipping", "--limit", "1", "--policy", &policy,
    ];
    eval.extend(["--method", "bc-closed", "--out", s(&results)]);
    eval.extend(small);
    ok(&eval);
    let r: serde_json::Value = serde_json::from_slice(&std::fs::read(&results).unwrap()).unwrap();
    assert_eq!(r["trials"].as_array().unwrap().len(), 1);
    assert_eq!(r["method"]["name"], "bc-closed");
    // The results say what ran: this checkpoint's code, config and weights.
    for h in ["code_hash", "config_hash", "weights_hash"] {
        assert_eq!(r["method"][h], v["identity"][h], "{h}");
    }
    submit_checks_what_ran(dir.path(), &results);

    // A checkpoint of another task is refused, naming both tasks.
    let mut wrong = vec![
        "sim", "eval", "--task", "pouring", "--limit", "1", "--policy", &policy,
    ];
    wrong.extend(["--out", s(&results)]);
    let out = rb2(&wrong);
    assert!(!out.status.success());
    let err = String::from_utf8_lossy(&out.stderr);
    assert!(err.contains("zipping") && err.contains("pouring"), "{err}");
    // So is training on a dataset of another task.
    let out = rb2(&[
        "train",
        "--method",
        "bc-closed",
        "--task",
        "pouring",
        "--data",
        s(&data),
        "--out",
        s(&dir.path().join("other")),
        "--preset",
        "tiny",
    ]);
    assert!(!out.status.success());
    // And a --policy without its path, or an unknown method, at parse time.
    let out = rb2(&[
        "sim", "eval", "--task", "zipping", "--policy", "ckpt:", "--out", "x",
    ]);
    assert!(!out.status.success());
    assert!(String::from_utf8_lossy(&out.stderr).contains("ckpt:DIR"));
    let out = rb2(&[
        "train", "--method", "bc-magic", "--task", "zipping", "--data", "d", "--out", "o",
    ]);
    assert!(!out.status.success());
}

/// `rb2 campaign plan --train`: the lab trains its own five baselines on the simulator, then
/// plans them. At the `tiny` preset they are not this (cpu-recipe) federation's baselines,
/// so they are planned under `NAME/tiny`, and naming one as the genesis baseline is refused
/// before any robot time is spent.
#[test]
fn a_campaign_trains_the_labs_own_baselines_first() {
    let dir = tempfile::tempdir().unwrap();
    let lab = dev_lab(dir.path());
    let campaign = dir.path().join("c.json");
    let plan = [
        "campaign",
        "plan",
        "--dir",
        s(&lab),
        "--task",
        "zipping",
        "--train",
        "--preset",
        "tiny",
        "--demos",
        "2",
        "--pose-pairs",
        "16",
        "--random-episodes",
        "1",
        "--device",
        "cpu",
        "--limit",
        "1",
        "--width",
        "32",
        "--height",
        "24",
        "--out",
        s(&campaign),
    ];
    ok(&plan);
    let v: serde_json::Value = serde_json::from_slice(&std::fs::read(&campaign).unwrap()).unwrap();
    let names: Vec<&str> = v["methods"]
        .as_array()
        .unwrap()
        .iter()
        .map(|m| m["name"].as_str().unwrap())
        .collect();
    assert_eq!(
        names,
        [
            "BC-Open/tiny",
            "NDP/tiny",
            "BC-Closed/tiny",
            "BC-LSTM/tiny",
            "MOReL/tiny"
        ]
    );
    let ckpt = lab.join("baselines/zipping-tiny/bc-closed");
    assert!(ckpt.join("LATEST").exists() || ckpt.join("manifest.json").exists());

    // The same checkpoint named as the genesis baseline: refused at plan time.
    let methods = format!("BC-Closed=ckpt:{}", ckpt.display());
    let out = rb2(&[
        "campaign",
        "plan",
        "--dir",
        s(&lab),
        "--task",
        "zipping",
        "--methods",
        &methods,
        "--device",
        "cpu",
        "--limit",
        "1",
        "--out",
        s(&dir.path().join("d.json")),
    ]);
    assert!(!out.status.success());
    let err = String::from_utf8_lossy(&out.stderr);
    assert!(err.contains("genesis baseline BC-Closed"), "{err}");

    // Run and submit: five new methods, each registered with its run.
    ok(&[
        "campaign",
        "run",
        "--dir",
        s(&lab),
        "--device",
        "cpu",
        s(&campaign),
    ]);
    let v: serde_json::Value = serde_json::from_str(&ok(&[
        "--json",
        "campaign",
        "submit",
        "--dir",
        s(&lab),
        s(&campaign),
    ]))
    .unwrap();
    assert_eq!(v.as_array().unwrap().len(), 5, "{v}");
}
