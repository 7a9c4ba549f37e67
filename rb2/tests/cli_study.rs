//! `rb2 study validity --tiny`: the validity study end to end at the test suite's size —
//! training under the neutral profile, three labs' campaigns and the neutral runs, the seeded
//! federation and its board, the report. Checks what a reader of the report relies on: the
//! files are there and referenced, every τ is in [−1, 1] and is what an independent
//! computation gets from the numbers the study wrote, the federation reproduces to the
//! digest the study reports, the SVGs are well-formed and sized, and a second run on the
//! same folder resumes from its cache (no episode runs again) and writes the same numbers.
#![cfg(feature = "torch")]
#![allow(clippy::unwrap_used, clippy::expect_used)] // tests may panic on a broken fixture

mod common;
use common::{ok, rb2, s};
use serde_json::Value;

/// τ-b as Σ sign(Δx)·sign(Δy) / sqrt(Σ sign(Δx)² · Σ sign(Δy)²) over the pairs: the same
/// statistic as `rb2_ranker::kendall` (counts of concordant, discordant and tied pairs),
/// written another way.
fn tau_b(x: &[f64], y: &[f64]) -> Option<f64> {
    let sign = |d: f64| {
        if d > 0.0 {
            1.0
        } else if d < 0.0 {
            -1.0
        } else {
            0.0
        }
    };
    let (mut num, mut sx, mut sy) = (0.0f64, 0.0f64, 0.0f64);
    for i in 0..x.len() {
        for j in i + 1..x.len() {
            let (a, b) = (sign(x[i] - x[j]), sign(y[i] - y[j]));
            num += a * b;
            sx += a * a;
            sy += b * b;
        }
    }
    (sx > 0.0 && sy > 0.0).then(|| num / (sx * sy).sqrt())
}

fn floats(v: &Value) -> Vec<f64> {
    v.as_array()
        .unwrap()
        .iter()
        .map(|x| x.as_f64().unwrap())
        .collect()
}

/// Checks one τ against its numbers; returns it.
fn check_tau(t: &Value, what: &str) -> Option<f64> {
    let (x, y) = (floats(&t["x"]), floats(&t["y"]));
    assert_eq!(x.len(), y.len(), "{what}");
    assert_eq!(t["n"].as_u64().unwrap() as usize, x.len(), "{what}");
    let mine = tau_b(&x, &y);
    match t["value"].as_f64() {
        Some(v) => {
            assert!((-1.0..=1.0).contains(&v), "{what}: τ {v}");
            let m = mine.unwrap_or_else(|| panic!("{what}: τ {v} where it is undefined"));
            assert!((m - v).abs() < 1e-12, "{what}: τ {v}, recomputed {m}");
            Some(v)
        }
        None => {
            assert!(mine.is_none(), "{what}: undefined, but recomputed {mine:?}");
            assert!(t["undefined"].as_str().is_some_and(|w| !w.is_empty()));
            None
        }
    }
}

/// Checks one design's findings, its export and its charts against the report.
fn check_design(d: &Value, out: &std::path::Path, md: &str) {
    let design = d["design"].as_str().unwrap();
    let v = &d["validity"];
    let labs: Vec<&str> = v["labs"]
        .as_array()
        .unwrap()
        .iter()
        .map(|l| l.as_str().unwrap())
        .collect();
    assert_eq!(labs, ["lab-a", "lab-b", "lab-c"]);
    let tasks = v["tasks"].as_array().unwrap();
    assert_eq!(tasks.len(), 1);
    let t = &tasks[0];
    assert_eq!(t["task"], "pouring");
    let methods = t["methods"].as_array().unwrap();
    let names: Vec<&str> = methods
        .iter()
        .map(|m| m["method"].as_str().unwrap())
        .collect();
    assert_eq!(names.len(), 3, "{design}: {names:?}");
    for m in ["BC-Open", "NDP", "expert"] {
        assert!(names.contains(&m), "{design}: {names:?}");
    }
    // Every number came from episodes: 4 neutral episodes and 2 per lab for each method.
    for m in methods {
        assert_eq!(m["neutral_trials"], 4);
        let scores = m["labs"].as_array().unwrap();
        assert_eq!(scores.len(), 3);
        for sc in scores {
            assert_eq!(sc["trials"], 2);
            let mean = sc["mean"].as_f64().unwrap();
            assert!((0.0..=1.0).contains(&mean));
        }
    }
    // The true order is sorted by the neutral means, and τ's numbers are the table's.
    let truth: Vec<f64> = methods
        .iter()
        .map(|m| m["neutral_mean"].as_f64().unwrap())
        .collect();
    assert!(truth.windows(2).all(|w| w[0] >= w[1]), "{truth:?}");
    let ranked: Vec<&Value> = methods
        .iter()
        .filter(|m| !m["board_log_worth"].is_null())
        .collect();
    assert_eq!(ranked.len(), 3, "{design}: every method is on the board");
    let worth = &t["tau_board_worth"];
    assert_eq!(floats(&worth["x"]), truth);
    assert_eq!(
        floats(&worth["y"]),
        ranked
            .iter()
            .map(|m| m["board_log_worth"].as_f64().unwrap())
            .collect::<Vec<_>>()
    );
    check_tau(worth, "board worth");
    check_tau(&t["tau_board_rank"], "board rank");
    for (k, pair) in t["tau_labs"].as_array().unwrap().iter().enumerate() {
        let lab = pair[0].as_str().unwrap();
        assert_eq!(lab, labs[k]);
        let y: Vec<f64> = methods
            .iter()
            .map(|m| m["labs"][k]["mean"].as_f64().unwrap())
            .collect();
        assert_eq!(floats(&pair[1]["y"]), y, "{lab}");
        check_tau(&pair[1], lab);
    }
    // The scripted expert is the true top method.
    assert_eq!(names[0], "expert");
    // The labs-needed figure: the board's power analysis for the true top two.
    let ln = &t["labs_needed"];
    assert_eq!(ln["top"], names[0]);
    assert_eq!(ln["runner_up"], names[1]);
    assert_eq!(ln["labs_now"], 3);
    let rows = ln["power"].as_array().unwrap();
    let labs: Vec<u64> = rows.iter().map(|r| r["labs"].as_u64().unwrap()).collect();
    assert_eq!(labs, [3, 4, 5]);
    for r in rows {
        let (ahead, either) = (
            r["top_ahead"].as_f64().unwrap(),
            r["separated"].as_f64().unwrap(),
        );
        assert!((0.0..=1.0).contains(&either) && ahead <= either, "{r}");
    }
    match ln["labs_needed"].as_u64() {
        Some(n) => assert!(
            rows.iter()
                .any(|r| r["labs"] == n && r["top_ahead"].as_f64().unwrap() >= 0.8)
        ),
        None => assert!(rows.iter().all(|r| r["top_ahead"].as_f64().unwrap() < 0.8)),
    }

    // The federation reproduces offline to the digest the study reports.
    let digest = v["board_digest"].as_str().unwrap();
    assert_eq!(digest.len(), 64);
    let export = out.join(d["export"].as_str().unwrap());
    let rep = ok(&["reproduce", s(&export)]);
    assert!(rep.contains(&format!("board digest {digest}")), "{rep}");
    assert!(md.contains(digest), "the report names {design}'s digest");

    // The charts: well-formed SVG of the size they declare, referenced by the report.
    for name in [
        format!("study-order-pouring-{design}.svg"),
        format!("study-scores-pouring-{design}.svg"),
    ] {
        assert!(
            md.contains(&format!("]({name})")),
            "{name} not in the report"
        );
        let text = std::fs::read_to_string(out.join(&name)).unwrap();
        let doc = roxmltree::Document::parse(&text).unwrap_or_else(|e| panic!("{name}: {e}"));
        let root = doc.root_element();
        assert_eq!(root.tag_name().name(), "svg");
        assert_eq!(
            root.tag_name().namespace(),
            Some("http://www.w3.org/2000/svg")
        );
        let w: f64 = root.attribute("width").unwrap().parse().unwrap();
        let h: f64 = root.attribute("height").unwrap().parse().unwrap();
        assert!(w >= 300.0 && h >= 120.0, "{name}: {w} x {h}");
        assert_eq!(
            root.attribute("viewBox"),
            Some(format!("0 0 {w:.1} {h:.1}").as_str())
        );
        for m in &names {
            assert!(text.contains(m), "{name} does not show {m}");
        }
    }
}

#[test]
fn the_tiny_validity_study_writes_a_consistent_report_and_resumes_from_its_cache() {
    let tmp = tempfile::tempdir().unwrap();
    let out = tmp.path().join("study");
    let study = || {
        ok(&[
            "study",
            "validity",
            "--tiny",
            "--seed",
            "3",
            "--out",
            s(&out),
        ])
    };
    let first = study();
    assert!(first.contains("(tiny size, seed 3)"), "{first}");

    let md = std::fs::read_to_string(out.join("validity.md")).unwrap();
    assert!(md.contains("the **tiny** size"), "{md}");
    assert!(md.contains("`rb2 study validity --tiny --seed 3 --tasks pouring`"));
    assert_eq!(
        std::fs::read_to_string(out.join(".gitignore"))
            .unwrap()
            .lines()
            .last(),
        Some("cache/")
    );
    let json_bytes = std::fs::read(out.join("validity.json")).unwrap();
    let j: Value = serde_json::from_slice(&json_bytes).unwrap();
    assert_eq!(j["meta"]["size"], "tiny");
    let designs = j["designs"].as_array().unwrap();
    let names: Vec<&str> = designs
        .iter()
        .map(|d| d["design"].as_str().unwrap())
        .collect();
    assert_eq!(names, ["own", "shared"]);
    for d in designs {
        check_design(d, &out, &md);
    }
    // Both designs rank against the same true scores; under `shared` every lab ran the
    // neutral room's checkpoints, under `own` its own (other weights, the same methods).
    let truth = |d: &Value| d["validity"]["tasks"][0]["tau_board_worth"]["x"].clone();
    assert_eq!(truth(&designs[0]), truth(&designs[1]));
    assert_ne!(
        designs[0]["validity"]["board_digest"],
        designs[1]["validity"]["board_digest"]
    );

    // Again on the same folder: everything from the cache, the same numbers and files.
    let second = study();
    assert!(
        second.contains("campaigns run (0 episodes now, 48 in all)"),
        "{second}"
    );
    assert_eq!(
        std::fs::read(out.join("validity.json")).unwrap(),
        json_bytes
    );
    let md2 = std::fs::read_to_string(out.join("validity.md")).unwrap();
    let strip = |m: &str| {
        m.lines()
            .filter(|l| !l.starts_with("**Run:**"))
            .collect::<Vec<_>>()
            .join("\n")
    };
    assert_eq!(strip(&md2), strip(&md));
}

#[test]
fn bad_arguments_are_refused_with_the_reason() {
    let tmp = tempfile::tempdir().unwrap();
    let out = tmp.path().join("study");
    for (args, why) in [
        (
            vec!["--tasks", "pouring,pouring"],
            "--tasks names pouring twice",
        ),
        (vec!["--tasks", "juggling"], "unknown task"),
        (vec!["--jobs", "0"], "--jobs must be at least 1"),
        (vec!["--tiny", "--quick"], "cannot be used with"),
    ] {
        let mut all = vec!["study", "validity", "--out", s(&out)];
        all.extend(args.iter().copied());
        let r = rb2(&all);
        assert!(!r.status.success(), "{all:?}");
        let err = String::from_utf8_lossy(&r.stderr);
        assert!(err.contains(why), "{all:?}: {err}");
    }
    // Nothing was trained or written for a refused command.
    assert!(!out.join("validity.md").exists());
}
