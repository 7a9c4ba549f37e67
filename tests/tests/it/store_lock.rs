//! Hardening #13 item 9: store-lock races. A node started while another process holds the
//! store (an offline `rb2 submit` finishing) waits for it instead of exiting with redb's
//! lock error, and parallel offline submits all succeed, each waiting its turn.

use std::time::Duration;

use rb2_protocol::task::Task;
use rb2_store::db::Store;
use rb2_tests::{cli, federation, record_count, results, start};

const BIN: &str = env!("CARGO_BIN_EXE_rb2-under-test");

#[tokio::test(flavor = "multi_thread", worker_threads = 4)]
async fn a_held_store_is_waited_for_by_the_node_and_by_parallel_submits() {
    let tmp = tempfile::tempdir().unwrap();
    let labs = federation(tmp.path(), 1, 500);
    let lab = &labs[0];

    // Parallel offline submits (no node): every one succeeds.
    let n = 8;
    let mut runs = Vec::new();
    for i in 0..n {
        let file = tmp.path().join(format!("r{i}.json"));
        let r = results(Task::Pouring, "BC-Open", 0.6, i, &format!("c{i}"));
        std::fs::write(&file, serde_json::to_vec(&r).unwrap()).unwrap();
        let dir = lab.0.to_str().unwrap().to_owned();
        runs.push(tokio::spawn(async move {
            cli(BIN, &["submit", "--dir", &dir, file.to_str().unwrap()]).await
        }));
    }
    let mut failed = Vec::new();
    for r in runs {
        let (ok, _, err) = r.await.unwrap();
        if !ok {
            failed.push(err);
        }
    }
    assert!(
        failed.is_empty(),
        "{} of {n} submits failed: {failed:?}",
        failed.len()
    );

    // A node starting while the store is held waits for it.
    let store = Store::open(&lab.store()).unwrap();
    let held = store.len().unwrap();
    let release = tokio::spawn(async move {
        tokio::time::sleep(Duration::from_millis(1500)).await;
        drop(store);
    });
    let node = start(lab).await;
    release.await.unwrap();
    // The certificate and one EvalRun per submit (BC-Open is a genesis baseline).
    assert_eq!(record_count(&node), held);
    assert_eq!(held, 1 + n);
    node.shutdown().await;
}
