//! `rb2 plan LOG` (#16 item 5) on the committed demo export: on its pouring board
//! (three labs, 120 test trials per method and lab, every method ranked 1),
//! DiffusionPolicy and MOReL are far apart at every lab yet not separated; the plan says
//! more trials do not separate them and more labs do. The same seed prints the same bytes;
//! an unknown method or task is refused with a message naming it.

#![allow(clippy::unwrap_used, clippy::expect_used)] // tests may panic on a broken fixture

mod common;

use std::path::Path;

use common::{ok, rb2};

fn demo() -> String {
    Path::new(env!("CARGO_MANIFEST_DIR"))
        .join("../tests/fixtures/demo-export.rb2")
        .to_str()
        .unwrap()
        .to_string()
}

fn args<'a>(log: &'a str, seed: &'a str, json: bool) -> Vec<&'a str> {
    let mut a = vec![
        "plan",
        log,
        "--task",
        "pouring",
        "--a",
        "DiffusionPolicy",
        "--b",
        "MOReL",
        "--seed",
        seed,
        "--simulations",
        "40",
        "--trials",
        "0,30",
        "--labs",
        "0,2,6",
    ];
    if json {
        a.insert(0, "--json");
    }
    a
}

#[test]
fn plan_on_the_demo_export_is_seeded_and_says_labs_not_trials() {
    let log = demo();
    let out = ok(&args(&log, "3", true));
    let v: serde_json::Value = serde_json::from_str(&out).unwrap();
    let p = &v["plan"];
    assert_eq!(
        v["digest"].as_str(),
        Some(
            std::fs::read_to_string(
                Path::new(env!("CARGO_MANIFEST_DIR")).join("../tests/fixtures/demo-export.digest")
            )
            .unwrap()
            .trim()
        )
    );
    assert_eq!(p["current"]["separated"], false, "{p}");
    assert_eq!(p["current"]["ahead"], "DiffusionPolicy");
    assert_eq!(p["trials_now"].as_array().unwrap().len(), 3);
    assert_eq!(p["points"].as_array().unwrap().len(), 6);
    assert_eq!(p["trials_only"], serde_json::Value::Null, "{p}");
    assert!(p["labs_only"].as_u64().is_some_and(|l| l <= 6), "{p}");

    // Same seed, same bytes (JSON and table); another seed, another simulation.
    assert_eq!(out, ok(&args(&log, "3", true)));
    let table = ok(&args(&log, "3", false));
    assert_eq!(table, ok(&args(&log, "3", false)));
    assert!(table.contains("more trials only (no new lab): not reached within the grid"));
    assert!(table.contains("new labs are drawn like: lab"), "{table}");
    assert_ne!(out, ok(&args(&log, "4", true)));
}

#[test]
fn plan_refuses_unknown_methods_and_tasks() {
    let log = demo();
    let mut a = args(&log, "0", false);
    a[5] = "NoSuchMethod";
    let out = rb2(&a);
    let err = String::from_utf8_lossy(&out.stderr);
    assert!(!out.status.success());
    assert!(
        err.contains("\"NoSuchMethod\" is not on the board") && err.contains("BC-Open"),
        "{err}"
    );
    let mut a = args(&log, "0", false);
    a[3] = "juggling";
    let out = rb2(&a);
    let err = String::from_utf8_lossy(&out.stderr);
    assert!(!out.status.success());
    assert!(err.contains("juggling"), "{err}");
    // A task of RB2 with no results on this board.
    let mut a = args(&log, "0", false);
    a[3] = "zipping";
    let out = rb2(&a);
    let err = String::from_utf8_lossy(&out.stderr);
    assert!(!out.status.success());
    assert!(err.contains("no zipping results"), "{err}");
}
