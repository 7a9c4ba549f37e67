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
use rb2_tests::{eventually, federation, record_count, results, start, submission};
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
    let frozen = |n: &rb2_node::daemon::NodeHandle| {
        n.shared
            .state
            .lock()
            .unwrap()
            .ledger
            .equivocators()
            .iter()
            .any(|(l, s)| *l == mallory_lab && *s == 3)
    };
    assert!(
        eventually(Duration::from_secs(20), || frozen(&n1) && frozen(&n2)).await,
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
