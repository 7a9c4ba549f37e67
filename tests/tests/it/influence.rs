//! `rb2 influence` (issue #16 item 6): on a log where one lab alone ran the best method,
//! leaving that lab out takes the method off the board and changes the top; leaving out
//! another lab does not. The node's page section and `GET /api/influence` show the same
//! refits.

use std::time::Duration;

use rb2_protocol::task::Task;
use rb2_tests::{digest, eventually, federation, record_count, results, start, submission};

const BIN: &str = env!("CARGO_BIN_EXE_rb2-under-test");

#[tokio::test(flavor = "multi_thread", worker_threads = 4)]
async fn leaving_out_the_only_lab_that_ran_the_best_method_changes_the_top() {
    let tmp = tempfile::tempdir().unwrap();
    let labs = federation(tmp.path(), 3, 300);
    let mut nodes = Vec::new();
    for l in &labs {
        nodes.push(start(l).await);
    }
    let plan: [&[(&str, f64)]; 3] = [
        &[("BC-Open", 0.5), ("NDP", 0.2)],
        &[("BC-Open", 0.5), ("NDP", 0.2)],
        &[("MOReL", 0.95), ("BC-Open", 0.5)],
    ];
    let mut signed = 3;
    for (i, runs) in plan.iter().enumerate() {
        for (k, (method, skill)) in runs.iter().enumerate() {
            let r = results(Task::Pouring, method, *skill, (10 * i + k) as u64, "c1");
            signed += nodes[i]
                .author(submission(&nodes[i], &r))
                .await
                .unwrap()
                .len() as u64;
        }
    }
    assert!(
        eventually(Duration::from_secs(30), || nodes.iter().all(
            |n| record_count(n) == signed && digest(n) == digest(&nodes[0])
        ))
        .await
    );
    let log = tmp.path().join("log.rb2");
    let (ok, _, err) = rb2_tests::cli(
        BIN,
        &[
            "export",
            "--dir",
            labs[0].0.to_str().unwrap(),
            "--out",
            log.to_str().unwrap(),
        ],
    )
    .await;
    assert!(ok, "{err}");
    let (ok, out, err) = rb2_tests::cli(BIN, &["--json", "influence", log.to_str().unwrap()]).await;
    assert!(ok, "{err}");
    let v: serde_json::Value = serde_json::from_str(&out).unwrap();
    assert_eq!(v["digest"].as_str(), Some(digest(&nodes[0]).as_str()));
    let refits = v["refits"].as_array().unwrap();
    assert_eq!(refits.len(), 6, "three labs and three campaigns: {v}");
    let without = |lab: &str, kind: &str| {
        refits
            .iter()
            .find(|r| r["left_out"]["kind"] == kind && r["left_out"]["name"] == lab)
            .unwrap_or_else(|| panic!("no refit without {kind} {lab}: {v}"))
    };
    let pouring = |r: &serde_json::Value| {
        r["changes"]
            .as_array()
            .unwrap()
            .iter()
            .find(|c| c["scope"] == "pouring")
            .cloned()
    };
    // Without lab 3, MOReL is off the board and the top is another.
    let c = pouring(without("lab3", "lab")).expect("pouring changes without lab 3");
    let morel = c["rank_changes"]
        .as_array()
        .unwrap()
        .iter()
        .find(|m| m["method"].as_str().unwrap().contains("MOReL"))
        .expect("MOReL's rank changes");
    assert_eq!(morel["after"], serde_json::Value::Null, "{c}");
    assert!(c["top_before"].to_string().contains("MOReL"), "{c}");
    assert!(!c["top_after"].to_string().contains("MOReL"), "{c}");
    // Without lab 1, MOReL stays where it was.
    if let Some(c) = pouring(without("lab1", "lab")) {
        assert!(
            !c["rank_changes"].to_string().contains("MOReL"),
            "lab 1 never ran MOReL: {c}"
        );
    }
    // The node's page section: the same refits, run in the background once the board is
    // still, served by `GET /api/influence` for the board it serves.
    let addr = nodes[0].http_addr().unwrap().to_string();
    let mut served = serde_json::Value::Null;
    let done = eventually(Duration::from_secs(60), || {
        let (code, body) = rb2_tests::http_get(&addr, "/api/influence");
        served = serde_json::from_str(&body).unwrap_or_default();
        code == 200 && served["complete"] == true
    })
    .await;
    assert!(done, "the node's refits never completed: {served}");
    assert_eq!(served["digest"], v["digest"]);
    assert_eq!(
        served["refits"], v["refits"],
        "the node's refits are rb2 influence's"
    );
    let (_, page) = rb2_tests::http_get(&addr, "/");
    assert!(page.contains("What the ranking hangs on"));
    assert!(page.contains("Without lab <strong>lab3</strong>"), "{page}");
    for n in nodes {
        n.shutdown().await;
    }
}
