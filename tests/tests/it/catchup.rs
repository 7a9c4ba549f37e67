//! A node stopped while 1,000 records are submitted elsewhere catches up after restart.

use std::time::Duration;

use rb2_protocol::task::Task;
use rb2_tests::{eventually, federation, record_count, results, start, submission};

#[tokio::test(flavor = "multi_thread", worker_threads = 4)]
async fn a_restarted_node_catches_up_on_a_thousand_records() {
    let tmp = tempfile::tempdir().unwrap();
    let labs = federation(tmp.path(), 3, 500);
    let n1 = start(&labs[0]).await;
    let n2 = start(&labs[1]).await;
    let n3 = start(&labs[2]).await;
    assert!(
        eventually(Duration::from_secs(20), || record_count(&n3) == 3).await,
        "certs did not spread"
    );
    n3.shutdown().await;

    // 1,000 EvalRuns at lab 1 (plus their method registrations), in batches.
    for batch in 0..10 {
        let mut bodies = Vec::new();
        for k in 0..100u64 {
            let r = results(
                Task::Zipping,
                &format!("method-{}", (batch * 100 + k) % 7),
                0.5,
                k,
                &format!("c{batch}"),
            );
            let mut b = submission(&n1, &r);
            bodies.push(b.pop().unwrap());
        }
        // Register the seven methods once, up front.
        if batch == 0 {
            let mut regs = Vec::new();
            for m in 0..7 {
                let r = results(Task::Zipping, &format!("method-{m}"), 0.5, 0, "c0");
                let b = submission(&n1, &r);
                if b.len() == 2 {
                    regs.push(b[0].clone());
                }
            }
            n1.author(regs).await.unwrap();
        }
        n1.author(bodies).await.unwrap();
    }
    let total = record_count(&n1);
    assert_eq!(total, 3 + 7 + 1000);
    assert!(
        eventually(Duration::from_secs(30), || record_count(&n2) == total).await,
        "lab 2 did not follow live"
    );

    let started = std::time::Instant::now();
    let n3 = start(&labs[2]).await;
    let caught_up = eventually(Duration::from_secs(60), || record_count(&n3) == total).await;
    assert!(
        caught_up,
        "lab 3 has {} of {total} records",
        record_count(&n3)
    );
    eprintln!("caught up {} records in {:?}", total - 3, started.elapsed());
    // The restarted node resumed its own feed where it stopped: its head is still its cert.
    let me = n3.shared.me;
    assert_eq!(
        n3.shared
            .state
            .lock()
            .unwrap()
            .ledger
            .feed(&me)
            .unwrap()
            .next_seq(),
        1
    );
    for n in [n1, n2, n3] {
        n.shutdown().await;
    }
}
