//! A misbehaving peer sends forged, corrupted, duplicated, replayed, out-of-order and
//! equivocating records: none is accepted wrongly, honest records still flow, and the
//! equivocation proof reaches every node.

use std::time::Duration;

use rb2_node::daemon::{KeyExprs, zenoh_config};
use rb2_protocol::author::Author;
use rb2_protocol::body::Body;
use rb2_protocol::keys::PublicKey;
use rb2_protocol::record::SignedRecord;
use rb2_protocol::sample::method;
use rb2_protocol::task::Task;
use rb2_tests::{digest, eventually, federation, record_count, results, start, submission};
use zenoh::qos::CongestionControl;

async fn push(session: &zenoh::Session, keys: &KeyExprs, rec: &SignedRecord) {
    push_bytes(
        session,
        &keys.record(&rec.header().lab, rec.header().seq),
        rec.bytes().to_vec(),
    )
    .await;
}

async fn push_bytes(session: &zenoh::Session, key: &str, bytes: Vec<u8>) {
    session
        .put(key, bytes)
        .congestion_control(CongestionControl::Block)
        .await
        .unwrap();
}

/// Whether `n` holds `lab` frozen for an equivocation at `seq`.
fn frozen_at(n: &rb2_node::daemon::NodeHandle, lab: rb2_protocol::ids::LabId, seq: u64) -> bool {
    n.shared
        .state
        .lock()
        .unwrap()
        .ledger
        .equivocators()
        .iter()
        .any(|(l, s)| *l == lab && *s == seq)
}

#[tokio::test(flavor = "multi_thread", worker_threads = 4)]
async fn a_misbehaving_peer_cannot_inject_and_gets_frozen() {
    let tmp = tempfile::tempdir().unwrap();
    let labs = federation(tmp.path(), 3, 300);
    let n1 = start(&labs[0]).await;
    let n2 = start(&labs[1]).await;

    // Mallory is lab 3: admitted, but runs a hand-written peer instead of a node.
    let mallory_key = rb2_store::keyfile::read(&labs[2].key()).unwrap();
    let cert = rb2_store::lab::read_record(&labs[2].cert()).unwrap();
    let fed = cert.header().federation;
    let keys = KeyExprs::new(&fed);
    let mut cfg = labs[2].load_config().unwrap();
    cfg.zenoh.listen.clear();
    let session = zenoh::open(zenoh_config(&cfg).unwrap()).await.unwrap();
    let mut mallory = Author::resume(
        fed,
        PublicKey::from(&mallory_key).lab_id(),
        mallory_key.clone(),
        Some((0, cert.id())),
    );
    assert!(
        eventually(Duration::from_secs(20), || record_count(&n1) == 2
            && record_count(&n2) == 2)
        .await
    );
    push(&session, &keys, &cert).await;
    assert!(
        eventually(Duration::from_secs(20), || record_count(&n1) == 3
            && record_count(&n2) == 3)
        .await,
        "mallory's cert"
    );

    // Forged: a record in lab 1's feed signed by mallory.
    let lab1 = n1.shared.me;
    let lab1_head = n1
        .shared
        .state
        .lock()
        .unwrap()
        .ledger
        .feed(&lab1)
        .unwrap()
        .head()
        .unwrap();
    let forger = Author::resume(fed, lab1, mallory_key.clone(), Some(lab1_head));
    let forged = forger
        .sign_at(
            1,
            lab1_head.1,
            Body::MethodRegister(method("forged")),
            rb2_store::clock::now_ms(),
        )
        .unwrap();
    push(&session, &keys, &forged).await;

    // Corrupted: one of mallory's own records with a flipped byte in the body.
    let m1 = mallory
        .append(
            Body::MethodRegister(method("mallory-net")),
            rb2_store::clock::now_ms(),
        )
        .unwrap();
    let mut corrupt = m1.bytes().to_vec();
    corrupt[140] ^= 0x01;
    push_bytes(&session, &keys.record(&m1.header().lab, 1), corrupt).await;

    // Out of order: seq 2 before seq 1, then seq 1 twice (duplicate), then an old replay.
    let m2 = mallory
        .append(
            Body::MethodRegister(method("mallory-net-2")),
            rb2_store::clock::now_ms(),
        )
        .unwrap();
    push(&session, &keys, &m2).await;
    tokio::time::sleep(Duration::from_millis(300)).await;
    assert_eq!(
        record_count(&n1),
        3,
        "seq 2 without seq 1 must not be stored"
    );
    push(&session, &keys, &m1).await;
    push(&session, &keys, &m1).await;
    push(&session, &keys, &cert).await;
    assert!(
        eventually(Duration::from_secs(20), || record_count(&n1) == 5
            && record_count(&n2) == 5)
        .await,
        "out-of-order records not applied"
    );

    // Equivocation: two different records at seq 3.
    let now = rb2_store::clock::now_ms();
    let a = mallory
        .sign_at(3, m2.id(), Body::MethodRegister(method("fork-a")), now)
        .unwrap();
    let b = mallory
        .sign_at(3, m2.id(), Body::MethodRegister(method("fork-b")), now)
        .unwrap();
    push(&session, &keys, &a).await;
    tokio::time::sleep(Duration::from_millis(200)).await;
    push(&session, &keys, &b).await;
    let mallory_lab = mallory.lab();
    assert!(
        eventually(Duration::from_secs(20), || frozen_at(&n1, mallory_lab, 3)
            && frozen_at(&n2, mallory_lab, 3))
        .await,
        "equivocation proof did not reach every node"
    );
    // After the freeze nothing more from mallory is accepted.
    let m4 = mallory
        .sign_at(4, a.id(), Body::MethodRegister(method("after")), now + 1)
        .unwrap();
    push(&session, &keys, &m4).await;

    // Honest records still flow.
    let r = results(Task::Pouring, "BC-Open", 0.8, 1, "c1");
    n2.author(submission(&n2, &r)).await.unwrap();
    let lab2 = n2.shared.me;
    let has = |n: &rb2_node::daemon::NodeHandle| {
        n.shared
            .state
            .lock()
            .unwrap()
            .ledger
            .feed(&lab2)
            .and_then(|f| f.head())
            .map(|h| h.0)
            >= Some(1)
    };
    assert!(
        eventually(Duration::from_secs(20), || has(&n1)).await,
        "honest record did not reach lab 1"
    );

    // Nothing forged was accepted anywhere.
    for n in [&n1, &n2] {
        let st = n.shared.state.lock().unwrap();
        // (Lab 1's own seq 1, if any, is the equivocation proof it published.)
        assert_ne!(
            st.ledger.feed(&lab1).unwrap().id_at(1),
            Some(forged.id()),
            "forged record accepted"
        );
        let mf = st.ledger.feed(&mallory_lab).unwrap();
        assert_eq!(mf.id_at(1), Some(m1.id()));
        assert_eq!(mf.id_at(2), Some(m2.id()));
        assert!(mf.id_at(4).is_none(), "record after the freeze accepted");
        assert_eq!(n.shared.store.proofs().unwrap().len(), 1);
    }
    session.close().await.unwrap();
    n1.shutdown().await;
    n2.shutdown().await;
}

/// Two equivocations in a row, both detected by a node whose own lab is the first of them
/// (issue #13 item 4). That node cannot sign either proof into its frozen feed, and a node
/// that starts later pulls only one record of each forked slot, so it could learn of neither:
/// the proofs travel on their own channel, and the board's cut names the equivocations.
#[tokio::test(flavor = "multi_thread", worker_threads = 4)]
async fn proofs_reach_a_node_that_missed_both_forks_from_a_frozen_lab() {
    let tmp = tempfile::tempdir().unwrap();
    let labs = federation(tmp.path(), 3, 300);
    let n1 = start(&labs[0]).await;
    let lab_a = n1.shared.me;
    let fed = rb2_store::lab::read_record(&labs[0].cert())
        .unwrap()
        .header()
        .federation;
    let keys = KeyExprs::new(&fed);
    // Lab A's own node signs its seq 1.
    let r = results(Task::Pouring, "BC-Open", 0.8, 1, "c1");
    let signed = n1.author(submission(&n1, &r)).await.unwrap();
    let a1 = signed.first().unwrap().clone();

    // A client session (no lab key of its own) that reaches lab A's node only.
    let mut cfg = labs[2].load_config().unwrap();
    cfg.zenoh.mode = "client".into();
    cfg.zenoh.connect = labs[0].load_config().unwrap().zenoh.listen;
    cfg.zenoh.listen.clear();
    let session = zenoh::open(zenoh_config(&cfg).unwrap()).await.unwrap();
    tokio::time::sleep(Duration::from_millis(500)).await;

    // Lab A's key (stolen, or a second machine of lab A) signs another seq 1.
    let a_key = rb2_store::keyfile::read(&labs[0].key()).unwrap();
    let a_cert = rb2_store::lab::read_record(&labs[0].cert()).unwrap();
    let fork = Author::resume(fed, lab_a, a_key, Some((0, a_cert.id())))
        .sign_at(
            1,
            a_cert.id(),
            Body::MethodRegister(method("fork-of-a")),
            a1.header().time_ms,
        )
        .unwrap();
    assert_ne!(fork.id(), a1.id());
    push(&session, &keys, &fork).await;
    let frozen = |n: &rb2_node::daemon::NodeHandle, lab| frozen_at(n, lab, 1);
    assert!(
        eventually(Duration::from_secs(20), || frozen(&n1, lab_a)).await,
        "lab A's node saw its own lab fork"
    );

    // Then lab C forks its seq 1, seen by lab A's (frozen) node only.
    let c_key = rb2_store::keyfile::read(&labs[2].key()).unwrap();
    let c_cert = rb2_store::lab::read_record(&labs[2].cert()).unwrap();
    let lab_c = c_cert.header().lab;
    push(&session, &keys, &c_cert).await;
    let c = Author::resume(fed, lab_c, c_key, Some((0, c_cert.id())));
    let now = rb2_store::clock::now_ms();
    for name in ["fork-c-1", "fork-c-2"] {
        let rec = c
            .sign_at(1, c_cert.id(), Body::MethodRegister(method(name)), now)
            .unwrap();
        push(&session, &keys, &rec).await;
        tokio::time::sleep(Duration::from_millis(200)).await;
    }
    assert!(
        eventually(Duration::from_secs(20), || frozen(&n1, lab_c)).await,
        "lab A's node saw lab C fork"
    );
    session.close().await.unwrap();
    assert_eq!(
        record_count(&n1),
        3 + signed.len() as u64,
        "A's cert and its submission, C's cert and one of its forks; no proof signed"
    );

    // Lab B's node starts afterwards and syncs from lab A's node alone.
    let n2 = start(&labs[1]).await;
    assert!(
        eventually(Duration::from_secs(30), || frozen(&n2, lab_a)
            && frozen(&n2, lab_c))
        .await,
        "both proofs reached the node that missed both forks"
    );
    assert_eq!(n2.shared.store.proofs().unwrap().len(), 2);
    // The same records and the same proofs: the same board, whose cut names both.
    assert!(
        eventually(Duration::from_secs(30), || {
            let (d1, d2) = (digest(&n1), digest(&n2));
            !d1.is_empty() && d1 == d2
        })
        .await,
        "the boards agree"
    );
    let board = n2.shared.board.read().unwrap().board.clone().unwrap();
    let named: Vec<_> = board
        .cut
        .equivocations
        .iter()
        .map(|e| (e.lab, e.seq))
        .collect();
    let mut want = vec![(lab_a, 1), (lab_c, 1)];
    want.sort();
    assert_eq!(named, want);
    n1.shutdown().await;
    n2.shutdown().await;
}
