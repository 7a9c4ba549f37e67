//! Three nodes on loopback: results submitted at any node reach all, all boards agree, and
//! an export reproduces the same digest offline.

use std::time::Duration;

use rb2_protocol::author::BASELINES;
use rb2_protocol::task::Task;
use rb2_tests::{digest, eventually, federation, record_count, results, start, submission};

#[tokio::test(flavor = "multi_thread", worker_threads = 4)]
async fn results_submitted_anywhere_reach_every_node_and_boards_agree() {
    let tmp = tempfile::tempdir().unwrap();
    let labs = federation(tmp.path(), 3, 300);
    let mut nodes = Vec::new();
    for l in &labs {
        nodes.push(start(l).await);
    }
    // Every lab runs the five baselines on pouring; lab 2 and 3 also on insertion.
    for (i, node) in nodes.iter().enumerate() {
        for (j, m) in BASELINES.iter().enumerate() {
            let skill = 0.9 - 0.17 * j as f64 + 0.02 * i as f64;
            node.author(submission(
                node,
                &results(Task::Pouring, m, skill, 1 + i as u64, "c1"),
            ))
            .await
            .unwrap();
            if i > 0 {
                node.author(submission(
                    node,
                    &results(Task::Insertion, m, skill, 9, "c1"),
                ))
                .await
                .unwrap();
            }
        }
    }
    // 3 certs + 5 + 10 + 10 EvalRuns.
    let total = 3 + 5 + 10 + 10;
    let all_there = eventually(Duration::from_secs(30), || {
        nodes.iter().all(|n| record_count(n) == total)
    })
    .await;
    assert!(
        all_there,
        "record counts: {:?}",
        nodes.iter().map(record_count).collect::<Vec<_>>()
    );
    let agree = eventually(Duration::from_secs(30), || {
        let d: Vec<String> = nodes.iter().map(digest).collect();
        !d[0].is_empty()
            && d.iter().all(|x| x == &d[0])
            && nodes[0]
                .shared
                .board
                .read()
                .unwrap()
                .board
                .as_ref()
                .is_some_and(|b| b.counts.records == total)
    })
    .await;
    assert!(
        agree,
        "digests: {:?}",
        nodes.iter().map(digest).collect::<Vec<_>>()
    );
    let live = digest(&nodes[0]);
    let board = nodes[0].shared.board.read().unwrap().board.clone().unwrap();
    assert!(
        board
            .tasks
            .iter()
            .any(|t| t.task == Task::Pouring && t.local.len() == 3),
        "three local rankings on pouring"
    );

    // Offline: export lab 2's log after stopping it, reproduce, compare.
    let lab2 = nodes.remove(1);
    lab2.shutdown().await;
    let store = rb2_store::db::Store::open(&labs[1].store()).unwrap();
    let genesis = store.genesis().unwrap().unwrap();
    let ledger = rb2_store::ledger::Ledger::load(&store, &genesis).unwrap();
    let records = store.all_records().unwrap();
    let ex = rb2_protocol::export::Export {
        genesis: genesis.clone(),
        digest: rb2_store::board::derive_from(&ledger, &records).digest,
        records,
        proofs: store.proofs().unwrap(),
    };
    let bytes = ex.to_bytes();
    let back = rb2_protocol::export::Export::from_bytes(&bytes).unwrap();
    let (_, reproduced) = rb2_store::export::reproduce(&back).unwrap();
    assert_eq!(
        reproduced.digest, live,
        "offline reproduction differs from the live board"
    );
    assert_eq!(
        reproduced.bytes,
        nodes[0].shared.board.read().unwrap().bytes
    );
    for n in nodes {
        n.shutdown().await;
    }
}
