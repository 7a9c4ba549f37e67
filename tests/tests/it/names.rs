//! Hardening #13 item 11: an admitted lab running a hand-written peer registers a method
//! whose name hides a right-to-left override (U+202E), and a pending method with a name of
//! its choosing and the best results on the board. The first is refused by the node's
//! decoder; the second is on the board as pending but never among the suggested baselines.

use std::time::Duration;

use ed25519_dalek::Signer;
use rb2_node::daemon::{KeyExprs, NodeHandle, zenoh_config};
use rb2_protocol::author::Author;
use rb2_protocol::body::Body;
use rb2_protocol::record::SignedRecord;
use rb2_protocol::sample::method;
use rb2_protocol::task::Task;
use rb2_tests::{eventually, federation, record_count, results, start};
use zenoh::qos::CongestionControl;

async fn push(session: &zenoh::Session, keys: &KeyExprs, at: (String, u64), bytes: Vec<u8>) {
    let lab: rb2_protocol::ids::LabId = at.0.parse().unwrap();
    session
        .put(keys.record(&lab, at.1), bytes)
        .congestion_control(CongestionControl::Block)
        .await
        .unwrap();
}

fn next_of(n: &NodeHandle, lab: &rb2_protocol::ids::LabId) -> u64 {
    let st = n.shared.state.lock().unwrap();
    st.ledger.feed(lab).map_or(0, |f| f.next_seq())
}

#[tokio::test(flavor = "multi_thread", worker_threads = 4)]
async fn disguised_names_are_refused_and_pending_methods_are_never_suggested() {
    let tmp = tempfile::tempdir().unwrap();
    let labs = federation(tmp.path(), 2, 300);
    let node = start(&labs[0]).await;
    let key = rb2_store::keyfile::read(&labs[1].key()).unwrap();
    let cert = rb2_store::lab::read_record(&labs[1].cert()).unwrap();
    let fed = cert.header().federation;
    let lab = cert.header().lab;
    let keys = KeyExprs::new(&fed);
    let mut cfg = labs[1].load_config().unwrap();
    cfg.zenoh.listen.clear();
    cfg.zenoh.connect = labs[0].load_config().unwrap().zenoh.listen;
    let session = zenoh::open(zenoh_config(&cfg).unwrap()).await.unwrap();
    let send = |rec: &SignedRecord| {
        (
            (rec.header().lab.to_hex(), rec.header().seq),
            rec.bytes().to_vec(),
        )
    };
    let mut tries = 0;
    while record_count(&node) < 2 && tries < 100 {
        let (k, b) = send(&cert);
        push(&session, &keys, k, b).await;
        tokio::time::sleep(Duration::from_millis(200)).await;
        tries += 1;
    }
    assert_eq!(next_of(&node, &lab), 1, "lab 2's certificate");

    // 1. "BC-Open" followed by U+202E and "nepO": signed over the patched bytes, as a hostile
    //    peer would (the library's own signing refuses to build it).
    let mut mallory = Author::resume(fed, lab, key.clone(), Some((0, cert.id())));
    let now = rb2_store::clock::now_ms();
    let decoy = mallory
        .sign_at(
            1,
            cert.id(),
            Body::MethodRegister(method("BC-OpenXYZnepO")),
            now,
        )
        .unwrap();
    let mut unsigned = decoy.signed_bytes().to_vec();
    let at = unsigned
        .windows(3)
        .position(|w| w == b"XYZ")
        .expect("the decoy name");
    unsigned.splice(at..at + 3, "\u{202E}".bytes());
    let sig = key.sign(&unsigned);
    unsigned.extend_from_slice(&sig.to_bytes());
    assert!(
        SignedRecord::decode(&unsigned).is_err(),
        "the decoder takes it"
    );
    push(&session, &keys, (lab.to_hex(), 1), unsigned).await;

    // 2. A pending method with the best results, next to two baselines, in one campaign.
    let mut bodies = Vec::new();
    for (m, skill) in [("Zz-Use-Me", 0.97), ("BC-Open", 0.6), ("NDP", 0.5)] {
        let r = results(Task::Pouring, m, skill, 7, "camp");
        let st = node.shared.state.lock().unwrap();
        bodies.extend(rb2_store::submit::bodies_for(&r, &st.ledger).unwrap());
    }
    let zz = bodies
        .iter()
        .find_map(|b| match b {
            Body::MethodRegister(r) => Some(r.method.id()),
            _ => None,
        })
        .expect("the new method is registered");
    let recs: Vec<SignedRecord> = bodies
        .into_iter()
        .map(|b| mallory.append(b, rb2_store::clock::now_ms()).unwrap())
        .collect();
    let last = recs.last().unwrap().header().seq;
    for rec in &recs {
        let (k, b) = send(rec);
        push(&session, &keys, k, b).await;
    }
    assert!(
        eventually(Duration::from_secs(20), || next_of(&node, &lab) > last).await,
        "mallory's honest-looking records were not taken (next {})",
        next_of(&node, &lab)
    );
    {
        let st = node.shared.state.lock().unwrap();
        let bidi = method("BC-Open\u{202E}nepO").method.id();
        assert!(
            !st.ledger.knows_method(&bidi),
            "the disguised name was registered"
        );
        assert!(st.ledger.knows_method(&zz));
    }
    let on_board = |n: &NodeHandle| {
        let b = n.shared.board.read().unwrap().board.clone();
        // The board is derived in the background: wait for one whose cut holds every record
        // pushed, not an earlier one with the new method but without the baselines' runs.
        b.is_some_and(|b| {
            b.cut.heads.iter().any(|h| h.lab == lab && h.seq >= last)
                && b.tasks
                    .iter()
                    .any(|t| t.board.pending.iter().any(|p| p.method == zz))
        })
    };
    assert!(
        eventually(Duration::from_secs(20), || on_board(&node)).await,
        "no board with every record pushed and the pending method on it"
    );
    let board = node.shared.board.read().unwrap().board.clone().unwrap();
    let scopes = board.tasks.iter().map(|t| &t.board).chain([&board.overall]);
    let mut suggested = 0;
    for scope in scopes {
        suggested += scope.suggested.len();
        assert!(
            scope.suggested.iter().all(|s| s.method != zz),
            "a pending method is suggested on {}: {:?}",
            scope.scope,
            scope.suggested
        );
    }
    assert!(suggested > 0, "no baseline is suggested at all");
    session.close().await.unwrap();
    node.shutdown().await;
}
