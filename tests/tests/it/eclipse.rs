//! Hardening #13 item 2: a Zenoh participant with no key answers every heads query claiming
//! that every feed is at seq 10^15 or u64::MAX — under made-up node ids and under an honest
//! node's id — and serves nothing (its feed queryables hold every query unanswered). A
//! restarted node still catches up from the one honest peer left.

use std::time::Duration;

use rb2_node::daemon::{KeyExprs, zenoh_config};
use rb2_protocol::ids::LabId;
use rb2_protocol::sync::{Heads, encode_heads};
use rb2_protocol::task::Task;
use rb2_tests::{eventually, federation, record_count, results, start, submission};

#[tokio::test(flavor = "multi_thread", worker_threads = 4)]
async fn a_node_catches_up_from_one_honest_peer_among_liars() {
    let tmp = tempfile::tempdir().unwrap();
    let labs = federation(tmp.path(), 3, 300);
    let n1 = start(&labs[0]).await;
    let n2 = start(&labs[1]).await;
    let n3 = start(&labs[2]).await;
    assert!(
        eventually(Duration::from_secs(20), || record_count(&n3) == 3).await,
        "certs did not spread"
    );
    n3.shutdown().await;
    for k in 0..20u64 {
        let r = results(Task::Zipping, &format!("m{}", k % 3), 0.5, k, "c");
        n1.author(submission(&n1, &r)).await.unwrap();
    }
    let total = record_count(&n1);
    assert!(
        eventually(Duration::from_secs(20), || record_count(&n2) == total).await,
        "lab 2 did not follow"
    );
    let n1_id = n1.shared.me;
    n1.shutdown().await;

    // The liar: a plain session connected to every lab's endpoint, no key of any lab.
    let fed = n2.shared.state.lock().unwrap().ledger.federation();
    let keys = KeyExprs::new(&fed);
    let heads = n2.shared.state.lock().unwrap().ledger.heads();
    // It listens where the restarting node will connect first thing (an address a lab was
    // told is a peer's), so every pull round of that node hears it.
    let port = std::net::TcpListener::bind("127.0.0.1:0")
        .unwrap()
        .local_addr()
        .unwrap()
        .port();
    let endpoint = format!("tcp/127.0.0.1:{port}");
    let mut cfg = labs[2].load_config().unwrap();
    cfg.zenoh.connect = labs
        .iter()
        .flat_map(|l| l.load_config().unwrap().zenoh.listen)
        .collect();
    cfg.zenoh.listen = vec![endpoint.clone()];
    let liar = zenoh::open(zenoh_config(&cfg).unwrap()).await.unwrap();
    let mut n3_cfg = labs[2].load_config().unwrap();
    n3_cfg.zenoh.connect.insert(0, endpoint);
    labs[2].write_config(&n3_cfg).unwrap();
    let mut fakes: Vec<(LabId, u64)> = (1..=10u8)
        .map(|i| {
            (
                LabId([i; 32]),
                if i % 2 == 0 {
                    u64::MAX
                } else {
                    1_000_000_000_000_000
                },
            )
        })
        .collect();
    // It also speaks for lab 1, whose node is gone.
    fakes.push((n1_id, u64::MAX));
    let mut tasks = Vec::new();
    let mut held = Vec::new();
    for (node, claim) in fakes {
        let lie: Heads = heads
            .iter()
            .map(|(l, (_, id))| (*l, (claim, *id)))
            .collect();
        let lie = encode_heads(&lie);
        let q = liar.declare_queryable(keys.heads_of(&node)).await.unwrap();
        let key = keys.heads_of(&node);
        tasks.push(tokio::spawn(async move {
            while let Ok(query) = q.recv_async().await {
                let _ = query.reply(key.clone(), lie.clone()).await;
            }
        }));
        // Feed queries are taken and never answered (the querier waits for its timeout).
        let f = liar
            .declare_queryable(keys.feed_queryable(&node))
            .await
            .unwrap();
        let (tx, mut rx) = tokio::sync::mpsc::unbounded_channel();
        tasks.push(tokio::spawn(async move {
            while let Ok(query) = f.recv_async().await {
                let _ = tx.send(query);
            }
        }));
        tasks.push(tokio::spawn(async move {
            let mut keep = Vec::new();
            while let Some(q) = rx.recv().await {
                keep.push(q);
            }
        }));
        held.push(node);
    }
    tokio::time::sleep(Duration::from_secs(1)).await;

    let n3 = start(&labs[2]).await;
    let caught_up = eventually(Duration::from_secs(60), || record_count(&n3) == total).await;
    assert!(
        caught_up,
        "lab 3 has {} of {total} records with one honest peer among {} liars",
        record_count(&n3),
        held.len()
    );
    // The liars were found out: each failed its claim and was demoted.
    assert!(
        eventually(Duration::from_secs(30), || !n3
            .shared
            .demoted
            .lock()
            .unwrap()
            .is_empty())
        .await
    );
    for t in tasks {
        t.abort();
    }
    let _ = liar.close().await;
    n2.shutdown().await;
    n3.shutdown().await;
}
