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
use rb2_tests::{eventually, federation, record_count, results, start, submission};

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
