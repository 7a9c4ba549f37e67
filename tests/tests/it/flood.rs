//! Hardening #13 item 1: a Zenoh participant with no key floods a node with records of
//! made-up labs (large ones ahead of seq 0, and thousands of bogus seq-0 records), and an
//! admitted lab floods it with validly signed records far ahead of its feed. Nothing of a
//! lab without a certificate is kept, and what the node holds of records it has not
//! accepted stays within its configured byte budget.

use std::time::Duration;

use rb2_node::daemon::{KeyExprs, NodeHandle, zenoh_config};
use rb2_protocol::author::Author;
use rb2_protocol::body::Body;
use rb2_protocol::ids::RecordId;
use rb2_protocol::keys::PublicKey;
use rb2_protocol::record::SignedRecord;
use rb2_protocol::sample::method;
use rb2_tests::{big_body, eventually, federation, record_count, start};
use zenoh::qos::CongestionControl;

const BUDGET: usize = 8 << 20;

async fn push(session: &zenoh::Session, keys: &KeyExprs, rec: &SignedRecord) {
    session
        .put(
            keys.record(&rec.header().lab, rec.header().seq),
            rec.bytes().to_vec(),
        )
        .congestion_control(CongestionControl::Block)
        .await
        .unwrap();
}

fn held(n: &NodeHandle) -> (usize, usize) {
    let pending = n.shared.state.lock().unwrap().ledger.pending_bytes();
    (n.shared.budget.used(), pending)
}

#[tokio::test(flavor = "multi_thread", worker_threads = 4)]
async fn a_flood_of_unverifiable_records_is_not_kept_and_stays_within_the_budget() {
    let tmp = tempfile::tempdir().unwrap();
    let labs = federation(tmp.path(), 2, 300);
    let mut cfg = labs[0].load_config().unwrap();
    cfg.sync.unverified_budget_bytes = BUDGET;
    labs[0].write_config(&cfg).unwrap();
    let node = start(&labs[0]).await;

    // Mallory: lab 2's key (an admitted lab) and a session with no node behind it.
    let key = rb2_store::keyfile::read(&labs[1].key()).unwrap();
    let cert = rb2_store::lab::read_record(&labs[1].cert()).unwrap();
    let fed = cert.header().federation;
    let keys = KeyExprs::new(&fed);
    let mut mcfg = labs[1].load_config().unwrap();
    mcfg.zenoh.listen.clear();
    mcfg.zenoh.connect = cfg.zenoh.listen.clone();
    let session = zenoh::open(zenoh_config(&mcfg).unwrap()).await.unwrap();
    // The node's own certificate and lab 2's (the genesis is not counted).
    let mut tries = 0;
    while record_count(&node) < 2 && tries < 100 {
        push(&session, &keys, &cert).await;
        tokio::time::sleep(Duration::from_millis(200)).await;
        tries += 1;
    }
    assert_eq!(record_count(&node), 2, "lab 2's certificate");
    let feeds = node.shared.state.lock().unwrap().ledger.feeds().count();

    // 1. Made-up labs, 1 MiB records at seq 1 (no key of theirs is known anywhere).
    let body = big_body(1024);
    let mut peak = 0;
    for i in 0..40u8 {
        let stranger = Author::new(fed, ed25519_dalek::SigningKey::from_bytes(&[i + 1; 32]));
        let rec = stranger
            .sign_at(
                1,
                RecordId([i; 32]),
                body.clone(),
                rb2_store::clock::now_ms(),
            )
            .unwrap();
        push(&session, &keys, &rec).await;
        let (live, pending) = held(&node);
        peak = peak.max(live + pending);
    }
    // 2. Two thousand made-up labs at seq 0, none with a certificate.
    for i in 0..2000u32 {
        let mut seed = [7u8; 32];
        seed[..4].copy_from_slice(&i.to_le_bytes());
        let stranger = Author::new(fed, ed25519_dalek::SigningKey::from_bytes(&seed));
        let rec = stranger
            .sign_at(
                0,
                RecordId::ZERO,
                Body::MethodRegister(method(&format!("m{i}"))),
                rb2_store::clock::now_ms(),
            )
            .unwrap();
        push(&session, &keys, &rec).await;
    }
    // 3. Lab 2 itself: 40 validly signed 1 MiB records from seq 10 on (seq 1..9 withheld).
    let mut author = Author::resume(fed, cert.header().lab, key.clone(), Some((0, cert.id())));
    let mut chain = Vec::new();
    for _ in 0..50 {
        chain.push(
            author
                .append(body.clone(), rb2_store::clock::now_ms())
                .unwrap(),
        );
    }
    let lab2 = PublicKey::from(&key).lab_id();
    push(&session, &keys, &chain[9]).await;
    assert!(
        eventually(Duration::from_secs(20), || node
            .shared
            .state
            .lock()
            .unwrap()
            .ledger
            .gaps()
            .contains_key(&lab2))
        .await,
        "lab 2's seq 10 was not buffered"
    );
    for rec in &chain[10..] {
        push(&session, &keys, rec).await;
        let (live, pending) = held(&node);
        peak = peak.max(live + pending);
    }
    // A sentinel after the flood: once it is in, everything before it was offered.
    let me = node.shared.me;
    let sentinel = {
        let st = node.shared.state.lock().unwrap();
        st.ledger.feed(&me).unwrap().next_seq()
    };
    node.author(vec![Body::MethodRegister(method("sentinel"))])
        .await
        .unwrap();
    assert!(
        eventually(Duration::from_secs(30), || {
            let (live, pending) = held(&node);
            peak = peak.max(live + pending);
            live == 0
        })
        .await,
        "the live queue did not drain"
    );

    {
        let st = node.shared.state.lock().unwrap();
        let gaps = st.ledger.gaps();
        assert!(
            gaps.keys().all(|l| *l == cert.header().lab),
            "records of labs without a certificate are buffered: {} labs",
            gaps.len()
        );
        assert_eq!(
            st.ledger.feeds().count(),
            feeds,
            "bogus record 0s left feeds behind"
        );
        assert!(
            st.ledger.pending_bytes() <= BUDGET / 2,
            "{} bytes buffered behind lab 2's gap",
            st.ledger.pending_bytes()
        );
        assert!(peak <= BUDGET, "held {peak} bytes at the peak");
        assert!(st.ledger.feed(&me).unwrap().next_seq() > sentinel);
        assert_eq!(st.ledger.feed(&lab2).unwrap().next_seq(), 1);
    }

    // Filling the gap (one record at a time: there is no honest peer here to pull what a
    // full live queue drops): the buffered records follow it in, and their bytes are freed.
    let next = |n: &NodeHandle| {
        let st = n.shared.state.lock().unwrap();
        st.ledger.feed(&lab2).unwrap().next_seq()
    };
    for rec in &chain[..9] {
        let seq = rec.header().seq;
        let mut tries = 0;
        while next(&node) <= seq && tries < 100 {
            push(&session, &keys, rec).await;
            tokio::time::sleep(Duration::from_millis(100)).await;
            tries += 1;
        }
    }
    assert!(
        eventually(Duration::from_secs(10), || next(&node) > 10).await,
        "the gap was filled but the buffered records did not follow: next is {}",
        next(&node)
    );
    session.close().await.unwrap();
    node.shutdown().await;
}
