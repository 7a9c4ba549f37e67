//! CLI conformance: `rb2 stats plackett-luce` against the R fixtures, and `rb2 rank global`.

#![allow(clippy::unwrap_used, clippy::expect_used)] // tests and benches may panic on a broken fixture

use serde_json::{Value, json};
use std::process::Command;

fn fixture_path(name: &str) -> String {
    format!(
        "{}/../ranker/tests/fixtures/{name}.json",
        env!("CARGO_MANIFEST_DIR")
    )
}

fn load(name: &str) -> Value {
    serde_json::from_str(&std::fs::read_to_string(fixture_path(name)).unwrap()).unwrap()
}

fn rb2(args: &[&str]) -> (bool, String, String) {
    let out = Command::new(env!("CARGO_BIN_EXE_rb2"))
        .args(args)
        .output()
        .expect("run rb2");
    (
        out.status.success(),
        String::from_utf8_lossy(&out.stdout).into_owned(),
        String::from_utf8_lossy(&out.stderr).into_owned(),
    )
}

fn close(got: &Value, want: &Value, rel: f64, abs: f64, what: &str) {
    let (g, w) = (got.as_f64().unwrap_or(f64::NAN), want.as_f64().unwrap());
    assert!(
        (g - w).abs() <= rel * w.abs() + abs,
        "{what}: got {g}, want {w}"
    );
}

fn close_map(got: &Value, want: &Value, rel: f64, abs: f64, what: &str) {
    let w = want.as_object().unwrap();
    assert_eq!(got.as_object().map(|o| o.len()), Some(w.len()), "{what}");
    for (k, v) in w {
        close(&got[k], v, rel, abs, &format!("{what}[{k}]"));
    }
}

#[test]
fn stats_plackett_luce_matches_fixture_fits() {
    for case in [
        "pl_fruit_example",
        "pl_pudding",
        "pl_rb2_all_tasks",
        "pl_preflib_qualities",
    ] {
        let v = load(case);
        let path = fixture_path(case);
        for want in v["fits"].as_array().unwrap() {
            if !want["settings"]["normal_prior"].is_null() {
                continue;
            }
            let np = want["npseudo"].as_f64().unwrap().to_string();
            let (ok, out, err) =
                rb2(&["stats", "plackett-luce", "--input", &path, "--npseudo", &np]);
            assert!(ok, "{case} {np}: {err}");
            let got: Value = serde_json::from_str(&out).unwrap();
            let label = format!("{case}/{np}");
            assert_eq!(got["tie_orders"], want["tie_orders"], "{label}");
            for key in ["rank", "df_null", "df_residual"] {
                assert_eq!(got[key].as_f64(), want[key].as_f64(), "{label} {key}");
            }
            assert_eq!(got["order_by_worth"], want["order_by_worth"], "{label}");
            close_map(
                &got["log_worth_ref_first"],
                &want["log_worth_ref_first"],
                0.0,
                1e-6,
                &label,
            );
            close_map(
                &got["log_worth_centred"],
                &want["log_worth_centred"],
                0.0,
                1e-6,
                &label,
            );
            close_map(&got["worth"], &want["worth"], 1e-6, 1e-9, &label);
            close_map(&got["log_delta"], &want["log_delta"], 0.0, 1e-6, &label);
            close(&got["loglik"], &want["loglik"], 1e-9, 0.0, &label);
            close(
                &got["null_loglik"],
                &want["null_loglik"],
                1e-12,
                0.0,
                &label,
            );
            for key in ["log_worth_ref_first_se", "log_worth_centred_se"] {
                if want[key].is_null() {
                    assert!(got[key].is_null(), "{label} {key} should be null");
                } else {
                    close_map(
                        &got[key],
                        &want[key],
                        1e-5,
                        1e-13,
                        &format!("{label} {key}"),
                    );
                }
            }
            match want.get("quasi") {
                Some(q) => close_map(&got["quasi"]["quasiSE"], &q["quasiSE"], 1e-4, 0.0, &label),
                None => assert!(got["quasi"].is_null(), "{label}: no quasi expected"),
            }
        }
    }
}

/// `--normal-prior FILE` reproduces R's `normal = list(mu = rep(0, 4), Sigma = diag(9, 4))`
/// fit of the fruit example (fixture tolerance 1e-6 on the estimates), and a bad prior is
/// refused with a message naming what is wrong.
#[test]
fn stats_plackett_luce_normal_prior_matches_r() {
    let v = load("pl_fruit_example");
    let want = v["fits"]
        .as_array()
        .unwrap()
        .iter()
        .find(|f| !f["settings"]["normal_prior"].is_null())
        .unwrap();
    assert_eq!(want["settings"]["normal_prior"]["Sigma"], "9 * identity");
    let dir = tempfile::tempdir().unwrap();
    let prior = dir.path().join("prior.json");
    let items = ["apple", "banana", "orange", "pear"];
    let mu: serde_json::Map<String, Value> =
        items.iter().map(|i| (i.to_string(), json!(0))).collect();
    let sigma: serde_json::Map<String, Value> = items
        .iter()
        .map(|i| (i.to_string(), json!({ *i: 9 })))
        .collect();
    std::fs::write(&prior, json!({"mu": mu, "Sigma": sigma}).to_string()).unwrap();
    let path = fixture_path("pl_fruit_example");
    let (ok, out, err) = rb2(&[
        "stats",
        "plackett-luce",
        "--input",
        &path,
        "--normal-prior",
        prior.to_str().unwrap(),
    ]);
    assert!(ok, "{err}");
    let got: Value = serde_json::from_str(&out).unwrap();
    for key in [
        "log_worth_ref_first",
        "log_worth_centred",
        "log_worth_raw",
        "log_delta",
    ] {
        close_map(&got[key], &want[key], 0.0, 1e-6, key);
    }
    close(&got["loglik"], &want["loglik"], 1e-9, 0.0, "loglik");
    close(
        &got["logposterior"],
        &want["logposterior"],
        1e-9,
        0.0,
        "logposterior",
    );
    close_map(
        &got["log_worth_ref_first_se"],
        &want["log_worth_raw_se"],
        1e-5,
        1e-13,
        "se",
    );
    assert_eq!(got["df_residual"].as_f64(), want["df_residual"].as_f64());

    // Sigma not positive definite (a correlation above 1); an unknown item; --npseudo too.
    std::fs::write(
        &prior,
        json!({"mu": mu, "Sigma": {"apple": {"apple": 1, "banana": 2}, "banana": {"banana": 1},
               "orange": {"orange": 1}, "pear": {"pear": 1}}})
        .to_string(),
    )
    .unwrap();
    let p = prior.to_str().unwrap();
    let (ok, _, err) = rb2(&[
        "stats",
        "plackett-luce",
        "--input",
        &path,
        "--normal-prior",
        p,
    ]);
    assert!(!ok && err.contains("not positive definite"), "{err}");
    let mut mu2 = mu.clone();
    mu2.insert("kiwi".into(), json!(0));
    std::fs::write(&prior, json!({"mu": mu2, "Sigma": sigma}).to_string()).unwrap();
    let (ok, _, err) = rb2(&[
        "stats",
        "plackett-luce",
        "--input",
        &path,
        "--normal-prior",
        p,
    ]);
    assert!(!ok && err.contains("\"kiwi\""), "{err}");
    std::fs::write(&prior, json!({"mu": mu, "Sigma": sigma}).to_string()).unwrap();
    let (ok, _, err) = rb2(&[
        "stats",
        "plackett-luce",
        "--input",
        &path,
        "--normal-prior",
        p,
        "--npseudo",
        "0.5",
    ]);
    assert!(!ok && err.contains("npseudo"), "{err}");
}

#[test]
fn stats_plackett_luce_refuses_npseudo0_when_not_connected() {
    let (ok, _, err) = rb2(&[
        "stats",
        "plackett-luce",
        "--input",
        &fixture_path("pl_rb2_pouring"),
    ]);
    assert!(!ok);
    assert!(err.contains("not strongly connected"), "{err}");
}

/// The RB2 table's local rankings in the `rb2 rank local --json` shape.
fn local_rankings_json(v: &Value) -> Value {
    let items = v["items"].as_array().unwrap();
    let mut out = Vec::new();
    for label in v["ranking_labels"].as_array().unwrap() {
        let label = label.as_str().unwrap();
        let (task, lab) = label.split_once('/').unwrap();
        let ranks = v["local_rank_numbers"][label].as_array().unwrap();
        let mut entries: Vec<Value> = items
            .iter()
            .zip(ranks)
            .map(|(m, r)| {
                json!({"method": m, "n": 10, "mean": 0.5, "ci_lower": 0.4, "ci_upper": 0.6,
                       "rank": r, "letters": "a"})
            })
            .collect();
        entries.sort_by_key(|e| e["rank"].as_u64());
        out.push(
            json!({"lab": lab, "task": task, "campaign": "c1", "alpha": 0.05, "entries": entries}),
        );
    }
    json!({ "local_rankings": out })
}

#[test]
fn rank_global_json_and_table() {
    let v = load("pl_rb2_all_tasks");
    let dir = tempfile::tempdir().unwrap();
    let path = dir.path().join("local.json");
    std::fs::write(
        &path,
        serde_json::to_string(&local_rankings_json(&v)).unwrap(),
    )
    .unwrap();
    let p = path.to_str().unwrap();
    let args = [
        "rank",
        "global",
        "--local",
        p,
        "--json",
        "--seed",
        "3",
        "--bootstrap",
        "20",
    ];
    let (ok, out, err) = rb2(&args);
    assert!(ok, "{err}");
    let (ok2, out2, _) = rb2(&args);
    assert!(ok2);
    assert_eq!(out, out2, "same seed, same bytes");
    let rep: Value = serde_json::from_str(&out).unwrap();
    let fit = &v["fits"][0];
    let entries = rep["overall"]["entries"].as_array().unwrap();
    assert_eq!(entries.len(), 5);
    for e in entries {
        let m = e["method"].as_str().unwrap();
        close(&e["log_worth"], &fit["log_worth_centred"][m], 0.0, 1e-6, m);
        close(
            &e["log_worth_se"],
            &fit["log_worth_centred_se"][m],
            1e-5,
            0.0,
            m,
        );
        assert!(e["rank_lower"].as_u64().unwrap() <= e["rank_upper"].as_u64().unwrap());
    }
    assert_eq!(entries[0]["method"], "BC-Open");
    assert_eq!(rep["tasks"].as_array().unwrap().len(), 4);

    let (ok, table, err) = rb2(&["rank", "global", "--local", p, "--bootstrap", "10"]);
    assert!(ok, "{err}");
    assert!(
        table.contains("All tasks") && table.contains("Task pouring"),
        "{table}"
    );
    assert!(table.contains("BC-Open") && table.contains("MOReL"));
}

/// Items but no comparison: with `--npseudo 0.5` this printed a "fit" with
/// `df_residual: -3` and `loglik: 0` and exited 0; now it is refused with a message.
#[test]
fn stats_plackett_luce_refuses_empty_data_with_pseudo_rankings() {
    let dir = tempfile::tempdir().unwrap();
    let path = dir.path().join("empty.json");
    std::fs::write(&path, r#"{"items": ["a", "b", "c"], "rankings": []}"#).unwrap();
    let (ok, out, err) = rb2(&[
        "stats",
        "plackett-luce",
        "--input",
        path.to_str().unwrap(),
        "--npseudo",
        "0.5",
    ]);
    assert!(!ok, "{out}");
    assert!(err.contains("no data to fit"), "{err}");
}

/// `--no-vcov`: the same estimates, and no standard-error fields at all (not nulls).
#[test]
fn stats_plackett_luce_no_vcov_prints_estimates_only() {
    let path = fixture_path("pl_pudding");
    let args = [
        "stats",
        "plackett-luce",
        "--input",
        &path,
        "--npseudo",
        "0.5",
    ];
    let (ok, full, err) = rb2(&args);
    assert!(ok, "{err}");
    let mut lean_args = args.to_vec();
    lean_args.push("--no-vcov");
    let (ok, lean, err) = rb2(&lean_args);
    assert!(ok, "{err}");
    let (full, lean): (Value, Value) = (
        serde_json::from_str(&full).unwrap(),
        serde_json::from_str(&lean).unwrap(),
    );
    for key in [
        "log_worth_ref_first",
        "log_delta",
        "loglik",
        "iter",
        "order_by_worth",
    ] {
        assert_eq!(lean[key], full[key], "{key}");
    }
    assert!(full["log_worth_ref_first_se"].is_object());
    for key in [
        "log_worth_ref_first_se",
        "log_worth_centred_se",
        "worth_se",
        "log_delta_se",
        "quasi",
    ] {
        assert!(lean.get(key).is_none(), "{key} should be left out");
    }
}
