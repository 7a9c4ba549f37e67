//! Issue 5, revocation end to end: k root keys revoke a lab's key from a sequence number on
//! (`rb2 federation revoke`), the record is handed to one node (`rb2 publish`) and reaches
//! every node; the revoked lab can no longer sign past that point, and a record signed with
//! the revoked key there is rejected everywhere, while its earlier records stay.

use std::time::Duration;

use rb2_protocol::author::Author;
use rb2_protocol::body::Body;
use rb2_protocol::keys::PublicKey;
use rb2_protocol::task::Task;
use rb2_store::keyfile;
use rb2_tests::{digest, eventually, federation, record_count, results, start, submission};

const BIN: &str = env!("CARGO_BIN_EXE_rb2-under-test");

async fn rb2<S: AsRef<std::ffi::OsStr>>(args: &[S]) -> (bool, String, String) {
    rb2_tests::cli(BIN, args).await
}

#[tokio::test(flavor = "multi_thread", worker_threads = 4)]
async fn a_revoked_key_signs_nothing_from_its_effective_point() {
    let tmp = tempfile::tempdir().unwrap();
    let labs = federation(tmp.path(), 3, 300);
    let root = tmp.path().join("root");
    let mut nodes = Vec::new();
    for l in &labs {
        nodes.push(start(l).await);
    }
    // Lab 2 signs two runs (seq 1 and 2) before its key is revoked from seq 3.
    for seed in [1, 2] {
        let r = results(Task::Pouring, "BC-Open", 0.7, seed, "c1");
        nodes[1].author(submission(&nodes[1], &r)).await.unwrap();
    }
    assert!(
        eventually(Duration::from_secs(30), || nodes
            .iter()
            .all(|n| record_count(n) == 5))
        .await
    );

    let key2 = PublicKey::from(&keyfile::read(&labs[1].key()).unwrap());
    let key_hex = hex::encode(key2.as_bytes());
    let lab2 = key2.lab_id().to_hex();
    let s = |p: &std::path::Path| p.to_str().unwrap().to_owned();
    let revoke_args = |keys: &[&str]| {
        let mut a: Vec<String> = [
            "federation",
            "revoke",
            "--root-dir",
            &s(&root),
            "--lab",
            &lab2,
            "--key",
            &key_hex,
            "--effective-seq",
            "3",
            "--reason",
            "key leaked",
            "--json",
        ]
        .iter()
        .map(|x| x.to_string())
        .collect();
        for k in keys {
            a.push("--root-key".into());
            a.push(s(&root.join(k)));
        }
        a
    };
    // One root key of the two required is refused before anything is written.
    let args = revoke_args(&["root-1.key"]);
    let (ok, _, err) = rb2(&args).await;
    assert!(!ok && err.contains("requires 2"), "{err}");
    assert!(!root.join("root-feed").exists());

    let args = revoke_args(&["root-1.key", "root-3.key"]);
    let (ok, out, err) = rb2(&args).await;
    assert!(ok, "{err}");
    let v: serde_json::Value = serde_json::from_str(&out).unwrap();
    assert_eq!(
        v["seq"], 1,
        "the first record of the root feed after the genesis"
    );
    let record = v["record"].as_str().unwrap().to_owned();

    // Handed to lab 1's node, it reaches every node.
    let (ok, out, err) = rb2(&["publish", "--dir", &s(&labs[0].0), &record]).await;
    assert!(ok, "{out}{err}");
    assert!(out.contains("accepted"), "{out}");
    assert!(
        eventually(Duration::from_secs(30), || nodes
            .iter()
            .all(|n| record_count(n) == 6))
        .await,
        "{:?}",
        nodes.iter().map(record_count).collect::<Vec<_>>()
    );
    // Publishing it again changes nothing.
    let (ok, out, _) = rb2(&["publish", "--dir", &s(&labs[2].0), &record]).await;
    assert!(ok && out.contains("already known"), "{out}");

    // Lab 2's own node refuses to sign with the revoked key, and `rb2 submit` says why.
    let r = results(Task::Pouring, "NDP", 0.5, 3, "c1");
    let path = tmp.path().join("ndp.json");
    std::fs::write(&path, serde_json::to_vec(&r).unwrap()).unwrap();
    let (ok, _, err) = rb2(&["submit", "--dir", &s(&labs[1].0), &s(&path)]).await;
    assert!(!ok && err.contains("revoked"), "{err}");

    // A record signed with the revoked key at seq 3, sent to another node, is rejected there.
    let (head_seq, head_id) = {
        let st = nodes[0].shared.state.lock().unwrap();
        st.ledger.feed(&key2.lab_id()).unwrap().head().unwrap()
    };
    assert_eq!(head_seq, 2);
    let fed = nodes[0].shared.state.lock().unwrap().ledger.federation();
    let forged = Author::resume(
        fed,
        key2.lab_id(),
        keyfile::read(&labs[1].key()).unwrap(),
        Some((head_seq, head_id)),
    )
    .append(
        submission(&nodes[0], &r).pop().unwrap(),
        rb2_store::clock::now_ms(),
    )
    .unwrap();
    let forged_path = tmp.path().join("forged.rec");
    std::fs::write(&forged_path, forged.bytes()).unwrap();
    let (ok, _, err) = rb2(&["publish", "--dir", &s(&labs[2].0), &s(&forged_path)]).await;
    assert!(!ok && err.contains("revoked"), "{err}");

    // Nobody holds it; the board still counts lab 2's two earlier runs.
    tokio::time::sleep(Duration::from_millis(700)).await;
    assert!(nodes.iter().all(|n| record_count(n) == 6));
    for n in &nodes {
        let b = n.shared.board.read().unwrap().board.clone().unwrap();
        assert_eq!(b.counts.eval_runs, 2);
        assert!(matches!(
            n.shared
                .state
                .lock()
                .unwrap()
                .ledger
                .feed(&key2.lab_id())
                .unwrap()
                .head(),
            Some((2, _))
        ));
    }
    assert!(matches!(forged.body(), Body::EvalRun(_)));
    for n in nodes {
        n.shutdown().await;
    }
}

/// A revocation that arrives after records it covers were stored (issue #13 item 5). Lab 1's
/// node stored lab 2's seq 3 before the roots revoked lab 2's key from seq 3; lab 3's node
/// had the revocation first and refuses that record. Lab 1 keeps it as evidence, but it is no
/// part of the log: lab 1's heads end at seq 2, both nodes derive the same board, and lab 1's
/// export (which holds the evidence) reproduces that board.
#[tokio::test(flavor = "multi_thread", worker_threads = 4)]
async fn records_a_late_revocation_covers_are_evidence_and_every_node_shows_one_log() {
    let tmp = tempfile::tempdir().unwrap();
    let labs = federation(tmp.path(), 3, 300);
    let root = tmp.path().join("root");
    let s = |p: &std::path::Path| p.to_str().unwrap().to_owned();
    let key2 = PublicKey::from(&keyfile::read(&labs[1].key()).unwrap());
    let lab2 = key2.lab_id();

    // Lab 2 signs seq 1..3 while lab 1's node is up; then both stop.
    let (y, n2) = (start(&labs[0]).await, start(&labs[1]).await);
    for seed in [1, 2, 3] {
        let r = results(Task::Pouring, "BC-Open", 0.7, seed, "c1");
        n2.author(submission(&n2, &r)).await.unwrap();
    }
    let lab2_head = |n: &rb2_node::daemon::NodeHandle| {
        n.shared
            .state
            .lock()
            .unwrap()
            .ledger
            .feed(&lab2)
            .and_then(|f| f.head())
            .map(|h| h.0)
    };
    assert!(eventually(Duration::from_secs(30), || lab2_head(&y) == Some(3)).await);
    n2.shutdown().await;
    y.shutdown().await;

    // The roots revoke lab 2's key from seq 3; lab 3's node, alone, hears it first.
    let (ok, out, err) = rb2(&[
        "federation",
        "revoke",
        "--root-dir",
        &s(&root),
        "--lab",
        &lab2.to_hex(),
        "--key",
        &hex::encode(key2.as_bytes()),
        "--effective-seq",
        "3",
        "--reason",
        "key leaked",
        "--json",
        "--root-key",
        &s(&root.join("root-1.key")),
        "--root-key",
        &s(&root.join("root-2.key")),
    ])
    .await;
    assert!(ok, "{err}");
    let record = serde_json::from_str::<serde_json::Value>(&out).unwrap()["record"]
        .as_str()
        .unwrap()
        .to_owned();
    let x = start(&labs[2]).await;
    let (ok, out, err) = rb2(&["publish", "--dir", &s(&labs[2].0), &record]).await;
    assert!(ok, "{out}{err}");

    // Lab 1's node comes back: each learns what the other has.
    let y = start(&labs[0]).await;
    let revoked = |n: &rb2_node::daemon::NodeHandle| {
        n.shared
            .state
            .lock()
            .unwrap()
            .ledger
            .feed(&lab2)
            .is_some_and(|f| f.revoked_at(3))
    };
    assert!(
        eventually(Duration::from_secs(30), || revoked(&y)
            && lab2_head(&x) == Some(2)
            && !digest(&x).is_empty()
            && digest(&x) == digest(&y))
        .await,
        "one log: x {:?} {}, y {:?} {}",
        lab2_head(&x),
        digest(&x),
        lab2_head(&y),
        digest(&y)
    );
    // Lab 1 still holds seq 3 (evidence); its heads end at seq 2, as lab 3's do.
    assert_eq!(lab2_head(&y), Some(3));
    let heads = y.shared.state.lock().unwrap().ledger.heads();
    assert_eq!(heads.get(&lab2).map(|h| h.0), Some(2));
    let b = y.shared.board.read().unwrap().board.clone().unwrap();
    assert_eq!(
        b.counts.eval_runs, 2,
        "the two runs before the revocation count"
    );

    // Lab 1's export holds the evidence and reproduces the board both nodes show.
    let log = tmp.path().join("y.rb2");
    let (ok, _, err) = rb2(&["export", "--dir", &s(&labs[0].0), "--out", &s(&log)]).await;
    assert!(ok, "{err}");
    let export = rb2_protocol::export::Export::from_bytes(&std::fs::read(&log).unwrap()).unwrap();
    assert!(
        export
            .records
            .iter()
            .any(|r| r.header().lab == lab2 && r.header().seq == 3),
        "the evidence is exported"
    );
    let (ok, out, err) = rb2(&["--json", "reproduce", &s(&log)]).await;
    assert!(ok, "{err}");
    let v: serde_json::Value = serde_json::from_str(&out).unwrap();
    assert_eq!(v["digest"].as_str(), Some(digest(&y).as_str()), "{out}");
    x.shutdown().await;
    y.shutdown().await;
}
