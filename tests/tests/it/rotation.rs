//! Issue 5, key rotation end to end: a lab makes a new key and a rotation request
//! (`rb2 lab rotate-key`), two root holders approve it (`rb2 federation admit`), the lab
//! installs it with its node stopped (`rb2 lab install-key`); the lab keeps its id, its new
//! records are accepted by peers, and the retired key can no longer sign. A rotation that
//! committed but stopped before switching the key files is finished when the lab reopens.

use std::time::Duration;

use rb2_protocol::admission::Request;
use rb2_protocol::author::Author;
use rb2_protocol::body::Body;
use rb2_protocol::keys::PublicKey;
use rb2_protocol::task::Task;
use rb2_store::keyfile;
use rb2_store::keyfile::generate as generate_signing_key;
use rb2_store::lab::LabDir;
use rb2_store::lab::open_lab;
use rb2_tests::{eventually, federation, record_count, results, start, submission};

const BIN: &str = env!("CARGO_BIN_EXE_rb2-under-test");

async fn rb2<S: AsRef<std::ffi::OsStr>>(args: &[S]) -> (bool, String, String) {
    rb2_tests::cli(BIN, args).await
}

fn s(p: &std::path::Path) -> String {
    p.to_str().unwrap().to_owned()
}

fn public(lab: &LabDir) -> PublicKey {
    PublicKey::from(&keyfile::read(&lab.key()).unwrap())
}

#[tokio::test(flavor = "multi_thread", worker_threads = 4)]
async fn a_rotated_key_takes_over_and_the_retired_one_signs_nothing() {
    let tmp = tempfile::tempdir().unwrap();
    let labs = federation(tmp.path(), 2, 300);
    let root = tmp.path().join("root");
    let genesis = s(&root.join("genesis.rec"));
    let (lab1, lab2) = (&labs[0], &labs[1]);
    let lab_id = public(lab1).lab_id();
    let old_key = public(lab1);

    let mut n1 = start(lab1).await;
    let n2 = start(lab2).await;
    let r = results(Task::Zipping, "BC-Open", 0.7, 1, "c1");
    n1.author(submission(&n1, &r)).await.unwrap();
    assert!(eventually(Duration::from_secs(30), || record_count(&n2) == 3).await);
    n1.shutdown().await;

    // The lab asks; one root approves; that is not enough to install.
    let (ok, out, err) = rb2(&["lab", "rotate-key", "--dir", &s(&lab1.0), "--json"]).await;
    assert!(ok, "{err}");
    let v: serde_json::Value = serde_json::from_str(&out).unwrap();
    let request = v["request"].as_str().unwrap().to_owned();
    let admit = |key: &str| {
        vec![
            "federation".to_string(),
            "admit".into(),
            request.clone(),
            "--genesis".into(),
            genesis.clone(),
            "--root-key".into(),
            s(&root.join(key)),
        ]
    };
    let a = admit("root-2.key");
    let (ok, out, err) = rb2(&a).await;
    assert!(ok && out.contains("new signing key"), "{out}{err}");
    let (ok, _, err) = rb2(&["lab", "install-key", "--dir", &s(&lab1.0)]).await;
    assert!(!ok && err.contains("requires 2"), "{err}");
    assert_eq!(public(lab1), old_key, "lab.key is untouched");

    // A second root approves; the lab installs it.
    let a = admit("root-3.key");
    let (ok, _, err) = rb2(&a).await;
    assert!(ok, "{err}");
    let (ok, out, err) = rb2(&["lab", "install-key", "--dir", &s(&lab1.0), "--json"]).await;
    assert!(ok, "{err}");
    let v: serde_json::Value = serde_json::from_str(&out).unwrap();
    assert_eq!(v["seq"], 2);
    let new_key = public(lab1);
    assert_ne!(new_key, old_key);
    assert_eq!(
        PublicKey::from(&keyfile::read(&lab1.retired_key(2)).unwrap()),
        old_key
    );
    assert!(!lab1.next_key().exists());

    // Restarted, the node signs with the new key under the same lab id; the peer accepts it.
    n1 = start(lab1).await;
    assert_eq!(n1.shared.me, lab_id);
    let r = results(Task::Zipping, "NDP", 0.5, 2, "c1");
    n1.author(submission(&n1, &r)).await.unwrap();
    assert!(
        eventually(Duration::from_secs(30), || record_count(&n2) == 5).await,
        "{}",
        record_count(&n2)
    );
    let head = {
        let st = n2.shared.state.lock().unwrap();
        let feed = st.ledger.feed(&lab_id).unwrap();
        assert_eq!(feed.key_for(3), Some(new_key));
        feed.head().unwrap()
    };
    assert_eq!(head.0, 3);

    // The retired key signs seq 4; the peer refuses it.
    let fed = n2.shared.state.lock().unwrap().ledger.federation();
    let stale = Author::resume(
        fed,
        lab_id,
        keyfile::read(&lab1.retired_key(2)).unwrap(),
        Some(head),
    )
    .append(
        submission(&n2, &results(Task::Zipping, "MOReL", 0.2, 3, "c1"))
            .pop()
            .unwrap(),
        rb2_store::clock::now_ms(),
    )
    .unwrap();
    let path = tmp.path().join("stale.rec");
    std::fs::write(&path, stale.bytes()).unwrap();
    let (ok, _, err) = rb2(&["publish", "--dir", &s(&lab2.0), &s(&path)]).await;
    assert!(!ok && err.contains("signature"), "{err}");
    assert_eq!(record_count(&n2), 5);
    let board = n2.shared.board.read().unwrap().board.clone().unwrap();
    assert_eq!(board.labs.len(), 2, "the lab kept its id");
    n1.shutdown().await;
    n2.shutdown().await;
}

#[test]
fn a_rotation_interrupted_before_the_key_switch_is_finished_on_reopen() {
    let tmp = tempfile::tempdir().unwrap();
    let labs = federation(tmp.path(), 1, 1000);
    let lab = &labs[0];
    let root = tmp.path().join("root");
    let roots: Vec<_> = ["root-1.key", "root-2.key"]
        .iter()
        .map(|k| keyfile::read(&root.join(k)).unwrap())
        .collect();
    let opened = open_lab(lab).unwrap();
    let genesis = opened.ledger.genesis_record().clone();
    let next = generate_signing_key();
    keyfile::write_new(&lab.next_key(), &next).unwrap();
    let mut req = Request::rotation(genesis.federation(), opened.lab, &next);
    req.admit(&genesis, &roots).unwrap();
    let (body, _) = req.key_rotate(&genesis, &opened.lab).unwrap();
    let (store, mut state) = opened.into_state();
    state.author(&store, vec![Body::KeyRotate(body)]).unwrap();
    // Stopped here: the rotation is committed, lab.key is still the old key.
    drop(state);
    drop(store);
    assert_ne!(public(lab), PublicKey::from(&next));

    let reopened = open_lab(lab).unwrap();
    assert_eq!(PublicKey::from(&reopened.key), PublicKey::from(&next));
    assert_eq!(public(lab), PublicKey::from(&next));
    assert!(lab.retired_key(1).exists() && !lab.next_key().exists());
    // And it signs: the next record goes in with the new key.
    let (store, mut state) = reopened.into_state();
    let r = results(Task::Insertion, "BC-Open", 0.6, 1, "c1");
    let bodies = rb2_store::submit::bodies_for(&r, &state.ledger).unwrap();
    assert_eq!(state.author(&store, bodies).unwrap()[0].header().seq, 2);
}
