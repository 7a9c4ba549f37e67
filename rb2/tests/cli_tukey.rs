//! The Tukey-side CLI contract, run through the built `rb2` binary: `rb2 stats tukey-hsd`,
//! `rb2 stats studentized-range` (against the ranker's conformance fixtures) and
//! `rb2 rank local` (the RB2 paper table rows, tables, JSON for `rb2 rank global`, errors).

#![allow(clippy::unwrap_used, clippy::expect_used)] // tests and benches may panic on a broken fixture

use std::path::PathBuf;
use std::process::{Command, Output};

use serde_json::Value;

fn rb2(args: &[&str]) -> Output {
    Command::new(env!("CARGO_BIN_EXE_rb2"))
        .args(args)
        .output()
        .expect("run rb2")
}

fn ok_stdout(args: &[&str]) -> String {
    let out = rb2(args);
    assert!(
        out.status.success(),
        "rb2 {args:?} failed: {}",
        String::from_utf8_lossy(&out.stderr)
    );
    String::from_utf8(out.stdout).expect("utf8")
}

fn path(rel: &str) -> String {
    let p: PathBuf = [env!("CARGO_MANIFEST_DIR"), rel].iter().collect();
    p.to_str().expect("utf8 path").to_string()
}

fn ranker_fixture(name: &str) -> String {
    path(&format!("../ranker/tests/fixtures/{name}.json"))
}

fn load(p: &str) -> Value {
    serde_json::from_str(&std::fs::read_to_string(p).expect("read")).expect("json")
}

#[test]
fn tukey_hsd_matches_the_fixtures() {
    for case in ["hsd_rb2_insertion_binary", "hsd_8groups_unbalanced"] {
        let input = ranker_fixture(case);
        let fx = load(&input);
        let out: Value =
            serde_json::from_str(&ok_stdout(&["stats", "tukey-hsd", "--input", &input])).unwrap();
        assert!((out["mse"].as_f64().unwrap() / fx["mse"].as_f64().unwrap() - 1.0).abs() < 1e-10);
        assert_eq!(out["df_residual"], fx["df_residual"]);
        assert_eq!(out["sizes"], fx["sizes"]);
        let (got, want) = (
            out["pairs"].as_array().unwrap(),
            fx["pairs"].as_array().unwrap(),
        );
        assert_eq!(got.len(), want.len());
        for (g, w) in got.iter().zip(want) {
            assert_eq!(g["first"], w["first"]);
            assert_eq!(g["second"], w["second"]);
            for (field, tol) in [
                ("diff", 1e-10),
                ("lwr", 1e-7),
                ("upr", 1e-7),
                ("p_adj", 1e-7),
            ] {
                let (a, b) = (g[field].as_f64().unwrap(), w[field].as_f64().unwrap());
                assert!((a - b).abs() <= tol, "{case} {field}: {a} vs {b}");
            }
        }
        let want_ranks = fx.get("target_ranks").unwrap_or(&fx["derived_ranks"]);
        assert_eq!(&out["ranks"], want_ranks, "{case}");
        for g in fx["groups"].as_array().unwrap() {
            let letters = out["letters"][g.as_str().unwrap()].as_str().unwrap();
            assert!(!letters.is_empty());
        }
    }
}

#[test]
fn studentized_range_fills_in_cdf_and_q() {
    let input = ranker_fixture("studentized_range_grid_public");
    let fx = load(&input);
    let out: Value = serde_json::from_str(&ok_stdout(&[
        "stats",
        "studentized-range",
        "--input",
        &input,
    ]))
    .unwrap();
    let (got, want) = (
        out["cdf_points"].as_array().unwrap(),
        fx["cdf_points"].as_array().unwrap(),
    );
    assert_eq!(got.len(), want.len());
    for (g, w) in got.iter().zip(want) {
        assert_eq!((&g["k"], &g["df"], &g["q"]), (&w["k"], &w["df"], &w["q"]));
        let (a, b) = (g["cdf"].as_f64().unwrap(), w["cdf"].as_f64().unwrap());
        assert!((a - b).abs() <= 1e-9, "{w}: {a}");
    }
    let (got, want) = (
        out["quantile_points"].as_array().unwrap(),
        fx["quantile_points"].as_array().unwrap(),
    );
    assert_eq!(got.len(), want.len());
    for (g, w) in got.iter().zip(want) {
        assert_eq!((&g["k"], &g["df"], &g["p"]), (&w["k"], &w["df"], &w["p"]));
        let (a, b) = (g["q"].as_f64().unwrap(), w["q"].as_f64().unwrap());
        assert!((a / b - 1.0).abs() <= 1e-8, "{w}: {a}");
    }
}

#[test]
fn rank_local_reproduces_the_paper_rows_as_json() {
    let csv = path("tests/fixtures/paper_trials.csv");
    let text = ok_stdout(&["rank", "local", "--trials", &csv, "--json"]);
    let out: Value = serde_json::from_str(&text).unwrap();
    let rankings = out["local_rankings"].as_array().unwrap();
    assert_eq!(rankings.len(), 2);
    // (lab, task, campaign) order: insertion before pouring.
    let cases = [
        ("insertion", "hsd_rb2_insertion_binary"),
        ("pouring", "hsd_rb2_pouring_fraction"),
    ];
    for (r, (task, case)) in rankings.iter().zip(cases) {
        assert_eq!(r["lab"], "lab1");
        assert_eq!(r["task"], task);
        assert_eq!(r["campaign"], "default");
        assert_eq!(r["alpha"], 0.05);
        let fx = load(&ranker_fixture(case));
        let entries = r["entries"].as_array().unwrap();
        assert_eq!(entries.len(), 5);
        for e in entries {
            let m = e["method"].as_str().unwrap();
            assert_eq!(e["rank"], fx["target_ranks"][m], "{task} {m}");
            assert_eq!(
                e["n"], fx["sizes"][m],
                "{task} {m}: train rows are not ranked"
            );
            for field in ["mean", "ci_lower", "ci_upper"] {
                assert!(e[field].is_f64(), "{field}");
            }
            assert!(e["letters"].is_string());
        }
    }
    // Bit-identical on a second run.
    assert_eq!(
        text,
        ok_stdout(&["rank", "local", "--trials", &csv, "--json"])
    );
}

#[test]
fn rank_local_json_feeds_rank_global() {
    let json = ok_stdout(&[
        "rank",
        "local",
        "--trials",
        &path("../examples/trials.csv"),
        "--json",
    ]);
    let dir = tempfile::tempdir().unwrap();
    let file = dir.path().join("local.json");
    std::fs::write(&file, &json).unwrap();
    let out = ok_stdout(&[
        "rank",
        "global",
        "--local",
        file.to_str().unwrap(),
        "--bootstrap",
        "20",
    ]);
    assert!(out.contains("BC-Open"), "{out}");
}

#[test]
fn rank_local_prints_aligned_tables_for_the_example() {
    let out = ok_stdout(&["rank", "local", "--trials", &path("../examples/trials.csv")]);
    for lab in ["lab-a", "lab-b"] {
        for task in ["insertion", "pouring"] {
            assert!(
                out.contains(&format!("lab {lab}  task {task}  campaign 2026-q4")),
                "{out}"
            );
        }
    }
    let header = out.lines().find(|l| l.starts_with("rank")).unwrap();
    assert!(
        header.contains("95% CI") && header.contains("letters"),
        "{header}"
    );
    // Every table row has its columns where the header has them.
    let col = header.find("method").unwrap();
    for line in out.lines().filter(|l| l.contains("BC-Open")) {
        assert_eq!(line.find("BC-Open"), Some(col), "{line}");
    }
}

#[test]
fn bad_csv_names_line_and_column() {
    let dir = tempfile::tempdir().unwrap();
    let file = dir.path().join("bad.csv");
    std::fs::write(
        &file,
        "lab,task,method,split,metric\nl,t,a,test,0.5\nl,t,b,test,zero\n",
    )
    .unwrap();
    let out = rb2(&["rank", "local", "--trials", file.to_str().unwrap()]);
    assert!(!out.status.success());
    let err = String::from_utf8_lossy(&out.stderr);
    assert!(err.contains("line 3, column 5 (metric)"), "{err}");
}

/// Zero pooled variance: every number the output promises is a number (the statistic of an
/// unequal pair used to print as `"q": null`); the studentized range's p = 1 quantile, which
/// is infinite, is refused with a message instead of printed as null.
#[test]
fn no_json_null_where_a_number_is_promised() {
    let dir = tempfile::tempdir().unwrap();
    let input = dir.path().join("flat.json");
    std::fs::write(
        &input,
        r#"{"groups": ["a", "b", "c"], "data": {"a": [0, 0], "b": [1, 1], "c": [0, 0, 0]}}"#,
    )
    .unwrap();
    let out: Value = serde_json::from_str(&ok_stdout(&[
        "stats",
        "tukey-hsd",
        "--input",
        input.to_str().unwrap(),
    ]))
    .unwrap();
    assert_eq!(out["mse"].as_f64(), Some(0.0));
    for p in out["pairs"].as_array().unwrap() {
        for field in ["diff", "lwr", "upr", "p_adj", "q"] {
            assert!(p[field].is_number(), "{field} in {p}");
        }
    }
    let ab = &out["pairs"][0];
    assert_eq!(
        (ab["p_adj"].as_f64(), ab["q"].as_f64()),
        (Some(0.0), Some(f64::MAX))
    );

    let q1 = dir.path().join("q1.json");
    std::fs::write(&q1, r#"{"quantile_points": [{"p": 1, "k": 3, "df": 10}]}"#).unwrap();
    let out = rb2(&[
        "stats",
        "studentized-range",
        "--input",
        q1.to_str().unwrap(),
    ]);
    assert!(!out.status.success());
    let err = String::from_utf8_lossy(&out.stderr);
    assert!(err.contains("p = 1 quantile is infinite"), "{err}");
}
