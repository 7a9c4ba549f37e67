//! `rb2 campaign` as a lab runs it: plan, run killed with SIGKILL at seeded moments and
//! resumed, status, submit twice. Every (method, instance) trial ends up journaled exactly
//! once, and the board counts each method's run once however often it is submitted.
#![cfg(feature = "sim")]
#![allow(clippy::unwrap_used, clippy::expect_used)] // tests may panic on a broken fixture

use std::collections::BTreeSet;
use std::path::{Path, PathBuf};
use std::process::{Command, Stdio};
use std::time::{Duration, Instant};

use rand::{Rng, SeedableRng};

mod common;
use common::{dev_lab, journal_lines, ok, rb2, s};

/// One zipping demo, then `dir/c.json`: the expert and a replay of that demo on 4 test
/// instances at 16×12 (8 trials). Returns the campaign file and the `plan` arguments.
fn planned_campaign(dir: &Path, lab: &Path) -> (PathBuf, Vec<String>) {
    let small = ["--width", "16", "--height", "12"];
    let demos = common::zipping_demo(dir);
    let campaign = dir.join("c.json");
    let methods = format!("expert,Replay=replay:{}", demos.display());
    let mut plan = vec!["campaign", "plan", "--dir", s(lab), "--task", "zipping"];
    plan.extend(["--methods", &methods, "--limit", "4", "--seed", "5"]);
    plan.extend(["--out", s(&campaign)]);
    plan.extend(small);
    ok(&plan);
    let plan = plan.into_iter().map(String::from).collect();
    (campaign, plan)
}

#[test]
fn a_campaign_survives_kill_9_and_counts_each_trial_once() {
    let tmp = tempfile::tempdir().unwrap();
    let dir = tmp.path();
    let lab = dev_lab(dir);
    let (campaign, plan) = planned_campaign(dir, &lab);
    // A plan is never overwritten (its journal may hold trials).
    let plan: Vec<&str> = plan.iter().map(String::as_str).collect();
    assert!(!rb2(&plan).status.success());
    let journal = dir.join("c.json.journal");

    // Kill the run with SIGKILL after a seeded number of finished trials, twice.
    let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(19);
    for _ in 0..2 {
        let target = journal_lines(&journal) + rng.gen_range(1..=3);
        let mut child = Command::new(env!("CARGO_BIN_EXE_rb2"))
            .args(["campaign", "run", "--dir", s(&lab), s(&campaign)])
            .env("RB2_LOG", "warn")
            .stdout(Stdio::null())
            .stderr(Stdio::null())
            .spawn()
            .unwrap();
        let t = Instant::now();
        while journal_lines(&journal) < target && t.elapsed() < Duration::from_secs(120) {
            if child.try_wait().unwrap().is_some() {
                break;
            }
            std::thread::sleep(Duration::from_millis(rng.gen_range(1..40)));
        }
        child.kill().ok(); // SIGKILL
        child.wait().unwrap();
    }
    let partial = journal_lines(&journal);
    assert!(
        (1..8).contains(&partial),
        "{partial} trials before the last run"
    );
    let v: serde_json::Value = serde_json::from_str(&ok(&[
        "--json",
        "campaign",
        "run",
        "--dir",
        s(&lab),
        s(&campaign),
    ]))
    .unwrap();
    assert_eq!(
        (v["done"].as_u64(), v["total"].as_u64()),
        (Some(8), Some(8))
    );

    // Every slot exactly once, whatever the kills cut.
    let text = std::fs::read_to_string(&journal).unwrap();
    let slots: Vec<u64> = text
        .lines()
        .map(|l| {
            serde_json::from_str::<serde_json::Value>(l).unwrap()["slot"]
                .as_u64()
                .unwrap()
        })
        .collect();
    assert_eq!(slots.len(), 8, "{text}");
    assert_eq!(slots.iter().collect::<BTreeSet<_>>().len(), 8, "{text}");
    let st: serde_json::Value = serde_json::from_str(&ok(&[
        "--json",
        "campaign",
        "status",
        "--dir",
        s(&lab),
        s(&campaign),
    ]))
    .unwrap();
    assert_eq!(st["done"], 8);

    // Submitted twice (a retry): signed twice, counted once.
    ok(&["campaign", "submit", "--dir", s(&lab), s(&campaign)]);
    ok(&["campaign", "submit", "--dir", s(&lab), s(&campaign)]);
    let log = dir.join("log.rb2");
    ok(&["export", "--dir", s(&lab), "--out", s(&log)]);
    let r: serde_json::Value =
        serde_json::from_str(&ok(&["--json", "reproduce", s(&log)])).unwrap();
    assert_eq!(
        r["board"]["algorithm_version"], 3,
        "a new federation ranks with the latest ranking version"
    );
    let counts = &r["board"]["counts"];
    assert_eq!(counts["eval_runs"], 2, "{counts}");
    assert_eq!(counts["test_trials"], 8, "{counts}");
    assert_eq!(
        counts["excluded"]["EvalRun identical to one its lab already signed"], 2,
        "{counts}"
    );
}

/// `GET path` on `addr` with a bare HTTP/1.0 request: the response's body.
fn http_get(addr: &str, path: &str) -> String {
    use std::io::{Read, Write};
    let mut c = std::net::TcpStream::connect(addr).unwrap();
    write!(c, "GET {path} HTTP/1.0\r\nHost: {addr}\r\n\r\n").unwrap();
    let mut out = String::new();
    c.read_to_string(&mut out).unwrap();
    out.split_once("\r\n\r\n")
        .map(|x| x.1.to_owned())
        .unwrap_or(out)
}

fn start_node(lab: &Path, extra: &[&str]) -> std::process::Child {
    Command::new(env!("CARGO_BIN_EXE_rb2"))
        .args(["node", "--dir", s(lab)])
        .args(extra)
        .env("RB2_LOG", "warn")
        .stdout(Stdio::null())
        .stderr(Stdio::null())
        .spawn()
        .unwrap()
}

fn wait_until(what: &str, mut cond: impl FnMut() -> bool) {
    let t = Instant::now();
    while !cond() {
        assert!(t.elapsed() < Duration::from_secs(120), "{what}");
        // Often: the kill must land while trials remain (a zipping episode is >= 0.1 s).
        std::thread::sleep(Duration::from_millis(10));
    }
}

#[test]
fn a_node_runs_a_campaign_resumes_it_after_kill_9_and_signs_each_method_once() {
    let tmp = tempfile::tempdir().unwrap();
    let dir = tmp.path();
    let lab = dev_lab(dir);
    let (campaign, _) = planned_campaign(dir, &lab);
    let journal = dir.join("c.json.journal");
    let submitted = dir.join("c.json.submitted");

    // Handed over on the command line; killed with SIGKILL mid-campaign.
    let mut node = start_node(&lab, &["--campaign", s(&campaign)]);
    wait_until("the node ran no trial", || journal_lines(&journal) >= 2);
    node.kill().unwrap();
    node.wait().unwrap();
    let before = journal_lines(&journal);
    assert!(before < 8, "the campaign finished before the kill");

    // Restarted without it, then handed over through the admin API (`--on-node`).
    let mut node = start_node(&lab, &[]);
    let http = rb2_store::lab::LabDir(lab.clone())
        .load_config()
        .unwrap()
        .http
        .listen
        .unwrap();
    wait_until("the restarted node never served", || {
        std::net::TcpStream::connect(&http).is_ok()
    });
    // Hostile hand-overs through the admin API: each refused with its reason, none started.
    let lab_dir = rb2_store::lab::LabDir(lab.clone());
    wait_until("the node never wrote node.admin", || {
        rb2::client::NodeApi::find(&lab_dir).is_ok_and(|a| a.is_some())
    });
    let api = rb2::client::NodeApi::find(&lab_dir).unwrap().unwrap();
    let big = dir.join("big.json");
    std::fs::File::create(&big)
        .unwrap()
        .set_len(17 << 20)
        .unwrap();
    let missing = dir.join("missing.json");
    for (body, why) in [
        (
            serde_json::json!({ "file": big }).to_string(),
            "larger than",
        ),
        (
            serde_json::json!({ "file": missing }).to_string(),
            "reading",
        ),
        (
            serde_json::json!({ "file": journal }).to_string(),
            "not a campaign",
        ),
        (r#"{"file": "c.json", "extra": 1}"#.to_owned(), "expected"),
        ("not json".to_owned(), "expected"),
    ] {
        let err = api
            .post("/api/campaigns", body.as_bytes(), "application/json")
            .unwrap_err();
        assert!(format!("{err:#}").contains(why), "{body}: {err:#}");
    }
    wait_until("the node never wrote node.admin", || {
        rb2(&[
            "campaign",
            "run",
            "--on-node",
            "--dir",
            s(&lab),
            s(&campaign),
        ])
        .status
        .success()
    });
    wait_until("the node did not sign both methods", || {
        std::fs::read_to_string(&submitted).is_ok_and(|t| t.lines().count() == 2)
    });
    assert_eq!(journal_lines(&journal), 8);
    // The page shows the campaign, finished, both methods signed.
    wait_until("the page never said finished", || {
        http_get(&http, "/").contains("finished")
    });
    let page = http_get(&http, "/");
    assert!(page.contains("Campaigns on this node"), "{page}");
    assert!(page.contains("8 / 8 trials"), "{page}");
    // A second hand-over of a finished campaign runs nothing and signs nothing new.
    ok(&[
        "campaign",
        "run",
        "--on-node",
        "--dir",
        s(&lab),
        s(&campaign),
    ]);
    std::thread::sleep(Duration::from_millis(500));
    node.kill().unwrap();
    node.wait().unwrap();

    // Each method's EvalRun signed once: two counted runs, nothing excluded as a repeat.
    let log = dir.join("log.rb2");
    ok(&["export", "--dir", s(&lab), "--out", s(&log)]);
    let r: serde_json::Value =
        serde_json::from_str(&ok(&["--json", "reproduce", s(&log)])).unwrap();
    let counts = &r["board"]["counts"];
    assert_eq!(counts["eval_runs"], 2, "{counts}");
    assert_eq!(counts["test_trials"], 8, "{counts}");
    assert!(
        counts["excluded"]
            .get("EvalRun identical to one its lab already signed")
            .is_none(),
        "{counts}"
    );
}
