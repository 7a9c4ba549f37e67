//! Issue 5 end to end: three labs admitted through the CLI (`rb2 lab init` → two root holders
//! run `rb2 federation admit` on their own → `rb2 lab install-cert`), three nodes on loopback,
//! and the RB2 paper's A1/A2 story told through `rb2 submit` and `rb2 leaderboard`, with the
//! suggested baselines checked at every step and every node agreeing on the board.
//!
//! Lab C (org-c) has run the baselines; lab A (org-a) proposes A1 and runs it next to the
//! suggested baselines; lab B (org-b) proposes A2 and re-runs the suggested ones and the
//! pending A1 (a pending method is listed as pending, never suggested: hardening #13), so A1
//! is verified by one other org and held below the incumbent; lab C re-runs the suggested
//! methods and the pending A2, A1 is verified by a second org and takes the lead.

use std::path::{Path, PathBuf};
use std::time::Duration;

use rb2::cmd::federation::dev::free_port;
use rb2_node::daemon::NodeHandle;
use rb2_protocol::author::BASELINES;
use rb2_protocol::task::Task;
use rb2_ranker::board::{Board, MethodState, MethodStatus, ScopeBoard};
use rb2_store::lab::LabDir;
use rb2_tests::{eventually, record_count, results};
use serde_json::Value;

const BIN: &str = env!("CARGO_BIN_EXE_rb2-under-test");

/// Runs the CLI; returns (success, stdout, stderr).
async fn rb2<S: AsRef<std::ffi::OsStr>>(args: &[S]) -> (bool, String, String) {
    rb2_tests::cli(BIN, args).await
}

async fn rb2_ok<S: AsRef<std::ffi::OsStr> + std::fmt::Debug>(args: &[S]) -> String {
    let (ok, out, err) = rb2(args).await;
    assert!(ok, "rb2 {args:?} failed:\n{out}\n{err}");
    out
}

fn s(p: &Path) -> &str {
    p.to_str().unwrap()
}

/// Skill of each method in this story: A1 clearly best, A2 second, the baselines below.
fn skill(method: &str) -> f64 {
    match method {
        "A1" => 0.95,
        "A2" => 0.86,
        "BC-Open" => 0.70,
        "NDP" => 0.55,
        "BC-Closed" => 0.45,
        "BC-LSTM" => 0.35,
        "MOReL" => 0.20,
        other => panic!("no skill for {other}"),
    }
}

/// `rb2 submit` of `method`'s pouring results at `lab` (its node is running, so through HTTP).
async fn submit(lab: &LabDir, work: &Path, method: &str, seed: u64, campaign: &str) {
    let r = results(Task::Pouring, method, skill(method), seed, campaign);
    let path = work.join(format!("{campaign}-{method}-{seed}.json"));
    std::fs::write(&path, serde_json::to_vec_pretty(&r).unwrap()).unwrap();
    rb2_ok(&["submit", "--dir", s(&lab.0), s(&path)]).await;
}

/// Waits until every node holds `total` records and all derived the same board of them.
async fn converged(nodes: &[NodeHandle], total: u64) {
    let ok = eventually(Duration::from_secs(60), || {
        let boards: Vec<(String, u64)> = nodes
            .iter()
            .map(|n| {
                let b = n.shared.board.read().unwrap();
                (
                    b.digest.clone(),
                    b.board.as_ref().map_or(0, |b| b.counts.records),
                )
            })
            .collect();
        nodes.iter().all(|n| record_count(n) == total)
            && boards.iter().all(|b| b == &boards[0] && b.1 == total)
    })
    .await;
    assert!(
        ok,
        "nodes did not converge on {total} records: {:?}",
        nodes.iter().map(record_count).collect::<Vec<_>>()
    );
}

/// `rb2 leaderboard --json` at `lab`: all three nodes answer and agree; returns the board.
async fn leaderboard(lab: &LabDir) -> Board {
    let out = rb2_ok(&["leaderboard", "--dir", s(&lab.0), "--json"]).await;
    let v: Value = serde_json::from_str(&out).unwrap();
    assert_eq!(v["agree"], Value::Bool(true), "peers disagree: {out}");
    assert_eq!(v["peers"].as_array().unwrap().len(), 3, "{}", v["peers"]);
    serde_json::from_value(v["board"].clone()).unwrap()
}

fn method<'a>(board: &'a Board, label: &str) -> &'a MethodStatus {
    board
        .methods
        .iter()
        .find(|m| m.label == label)
        .unwrap_or_else(|| panic!("{label} is not on the board"))
}

/// The pouring board, where the story's methods are ranked.
fn pouring(board: &Board) -> &ScopeBoard {
    &board
        .task(Task::Pouring)
        .expect("the board has a pouring task")
        .board
}

fn suggested(board: &Board) -> Vec<String> {
    pouring(board)
        .suggested
        .iter()
        .map(|s| s.label.clone())
        .collect()
}

fn ranked(board: &Board) -> Vec<(String, MethodState)> {
    pouring(board)
        .ranking
        .as_ref()
        .map(|r| {
            r.entries
                .iter()
                .map(|e| (e.label.clone(), e.state))
                .collect()
        })
        .unwrap_or_default()
}

fn pending(board: &Board) -> Vec<String> {
    pouring(board)
        .pending
        .iter()
        .map(|p| p.label.clone())
        .collect()
}

/// One root key holder's `rb2 federation admit --json` of `request`; returns the approval.
async fn admit(request: &Path, genesis: &Path, root_key: &Path) -> Value {
    let out = rb2_ok(&[
        "federation",
        "admit",
        s(request),
        "--genesis",
        s(genesis),
        "--root-key",
        s(root_key),
        "--json",
    ])
    .await;
    serde_json::from_str(&out).unwrap()
}

/// Founds the federation and admits labs a, b, c through the CLI, as three institutions
/// and two root key holders would.
async fn admit_three_labs(work: &Path) -> Vec<LabDir> {
    let root = work.join("root");
    rb2_ok(&[
        "federation",
        "new",
        "--name",
        "a1-a2-story",
        "--out",
        s(&root),
        "--roots",
        "3",
        "--threshold",
        "2",
        // The labs run the simulator on CPUs: the two-core baseline recipe.
        "--baseline-preset",
        "cpu",
    ])
    .await;
    let genesis = root.join("genesis.rec");
    let ports: Vec<(u16, u16)> = (0..3)
        .map(|_| (free_port().unwrap(), free_port().unwrap()))
        .collect();
    let mut labs = Vec::new();
    for (i, name) in ["a", "b", "c"].iter().enumerate() {
        let dir = work.join(format!("lab-{name}"));
        let listen = format!("tcp/127.0.0.1:{}", ports[i].0);
        let http = format!("127.0.0.1:{}", ports[i].1);
        let mut args: Vec<String> = [
            "lab",
            "init",
            "--dir",
            s(&dir),
            "--genesis",
            s(&genesis),
            "--name",
            &format!("lab-{name}"),
            "--org",
            &format!("org-{name}"),
            "--listen",
            &listen,
            "--http",
            &http,
            "--sync-interval-ms",
            "300",
        ]
        .iter()
        .map(|a| a.to_string())
        .collect();
        for (j, p) in ports.iter().enumerate() {
            if j != i {
                args.push("--connect".into());
                args.push(format!("tcp/127.0.0.1:{}", p.0));
            }
        }
        rb2_ok(&args).await;
        let lab = LabDir(dir.clone());
        assert!(!lab.load_config().unwrap().zenoh.multicast_scouting);
        let request: PathBuf = dir.join("cert-request.json");

        // Root holder 1 signs on their machine; one signature of the required two admits nobody.
        let approval = admit(&request, &genesis, &root.join("root-1.key")).await;
        assert_eq!(approval["complete"], Value::Bool(false));
        assert_eq!(approval["org"], format!("org-{name}"));
        let (ok, _, err) = rb2(&["lab", "install-cert", "--dir", s(&dir)]).await;
        assert!(!ok && err.contains("1 valid root signature"), "{err}");
        assert!(
            !lab.cert().exists(),
            "nothing is installed below the threshold"
        );

        // Root holder 3 receives the file and adds theirs.
        let approval = admit(&request, &genesis, &root.join("root-3.key")).await;
        assert_eq!(approval["complete"], Value::Bool(true));
        assert_eq!(approval["signed_by"].as_array().unwrap().len(), 2);
        rb2_ok(&["lab", "install-cert", "--dir", s(&dir)]).await;
        labs.push(lab);
    }
    labs
}

#[tokio::test(flavor = "multi_thread", worker_threads = 4)]
async fn the_a1_a2_story_on_three_nodes() {
    let tmp = tempfile::tempdir().unwrap();
    let work = tmp.path();
    let labs = admit_three_labs(work).await;
    let (a, b, c) = (&labs[0], &labs[1], &labs[2]);
    let mut nodes = Vec::new();
    for l in &labs {
        nodes.push(
            NodeHandle::start(l, &l.load_config().unwrap())
                .await
                .unwrap(),
        );
    }
    let mut total = 3; // the three certificates

    // Step 0: lab C has run the five baselines. The suggested baselines are the top three.
    for (k, m) in BASELINES.iter().enumerate() {
        submit(c, work, m, 100 + k as u64, "c0").await;
    }
    total += 5;
    converged(&nodes, total).await;
    let board = leaderboard(a).await;
    assert_eq!(suggested(&board), ["BC-Open", "NDP", "BC-Closed"]);

    // Step 1: lab A proposes A1 and runs it next to the suggested baselines.
    for (k, m) in suggested(&board).iter().enumerate() {
        submit(a, work, m, 200 + k as u64, "a1").await;
    }
    submit(a, work, "A1", 210, "a1").await;
    total += 3 + 2; // three runs, A1's registration and run
    converged(&nodes, total).await;
    let board = leaderboard(b).await;
    let a1 = method(&board, "A1");
    assert_eq!(a1.state, MethodState::Pending);
    assert_eq!(a1.proposer_name, "lab-a");
    assert!(a1.verifiers.is_empty());
    assert!(
        a1.reasons
            .iter()
            .any(|r| r.contains("pouring") && r.contains("another org")),
        "why A1 is pending: {:?}",
        a1.reasons
    );
    assert_eq!(pending(&board), ["A1"]);
    assert_eq!(
        ranked(&board)[0].0,
        "BC-Open",
        "a pending method is not ranked"
    );
    assert_eq!(suggested(&board), ["BC-Open", "NDP", "BC-Closed"]);

    // Step 2: lab B proposes A2 and runs it next to the suggested methods and the pending A1:
    // A1 is verified by one org other than its proposer's, so it stays below the incumbent.
    for (k, m) in suggested(&board).iter().chain(&pending(&board)).enumerate() {
        submit(b, work, m, 300 + k as u64, "b1").await;
    }
    submit(b, work, "A2", 310, "b1").await;
    total += 4 + 2;
    converged(&nodes, total).await;
    let board = leaderboard(c).await;
    let a1 = method(&board, "A1");
    assert_eq!(a1.state, MethodState::AwaitingSecondLab);
    assert_eq!(a1.verifier_orgs, ["org-b"]);
    assert!(
        a1.reasons.iter().any(|r| r.contains("org-b")),
        "{:?}",
        a1.reasons
    );
    assert_eq!(method(&board, "A2").state, MethodState::Pending);
    assert_eq!(method(&board, "A2").proposer_name, "lab-b");
    let rows = ranked(&board);
    assert_eq!(
        rows[..2],
        [
            ("BC-Open".to_string(), MethodState::Baseline),
            ("A1".to_string(), MethodState::AwaitingSecondLab)
        ],
        "A1 is held below the incumbent: {rows:?}"
    );
    assert_eq!(pending(&board), ["A2"]);
    assert_eq!(suggested(&board), ["A1", "BC-Open", "NDP"]);

    // Step 3: lab C runs the suggested methods and the pending A2: A1 is verified by a second
    // other org and leads; A2 is verified by org-c and, not taking the lead, outright.
    for (k, m) in suggested(&board).iter().chain(&pending(&board)).enumerate() {
        submit(c, work, m, 400 + k as u64, "c1").await;
    }
    total += 4;
    converged(&nodes, total).await;
    let board = leaderboard(a).await;
    let a1 = method(&board, "A1");
    assert_eq!(a1.state, MethodState::Verified);
    assert_eq!(a1.verifier_orgs, ["org-b", "org-c"]);
    let a2 = method(&board, "A2");
    assert_eq!(a2.state, MethodState::Verified);
    assert_eq!(a2.verifier_orgs, ["org-c"]);
    let rows = ranked(&board);
    assert_eq!(
        rows[..3],
        [
            ("A1".to_string(), MethodState::Verified),
            ("A2".to_string(), MethodState::Verified),
            ("BC-Open".to_string(), MethodState::Baseline)
        ],
        "{rows:?}"
    );
    assert!(pending(&board).is_empty());
    assert_eq!(suggested(&board), ["A1", "A2", "BC-Open"]);

    // The HTML page a researcher opens shows the same states.
    let http = a.load_config().unwrap().http.listen.unwrap();
    let page =
        String::from_utf8(rb2::client::get(&format!("http://{http}"), "/").unwrap()).unwrap();
    assert!(page.contains("A1") && page.contains("lab-a"), "{page}");
    for n in nodes {
        n.shutdown().await;
    }
}
