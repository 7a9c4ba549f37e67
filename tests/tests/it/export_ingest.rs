//! Hardening #13 item 10: `/api/export` does not block ingest. While a dozen exports of a
//! node with a thousand EvalRuns are served at once, the node's state lock (which every
//! ingest and submission takes) is often free: the board of an export is derived after the
//! lock is released, not under it (only the record reads hold it).

use std::sync::Arc;
use std::sync::atomic::{AtomicBool, AtomicUsize, Ordering};
use std::time::{Duration, Instant};

use rb2_protocol::task::Task;
use rb2_tests::{federation, results, start, submission};
use tokio::io::{AsyncReadExt, AsyncWriteExt};

async fn export(addr: std::net::SocketAddr) -> usize {
    let mut s = tokio::net::TcpStream::connect(addr).await.unwrap();
    s.write_all(
        format!("GET /api/export HTTP/1.1\r\nHost: {addr}\r\nConnection: close\r\n\r\n").as_bytes(),
    )
    .await
    .unwrap();
    let mut answer = Vec::new();
    s.read_to_end(&mut answer).await.unwrap();
    assert!(answer.starts_with(b"HTTP/1.1 200"), "export failed");
    answer.len()
}

#[tokio::test(flavor = "multi_thread", worker_threads = 4)]
async fn exports_leave_the_state_lock_free_for_ingest() {
    let tmp = tempfile::tempdir().unwrap();
    let labs = federation(tmp.path(), 1, 500);
    let node = start(&labs[0]).await;
    let mut regs = Vec::new();
    for m in 0..7 {
        let r = results(Task::Zipping, &format!("method-{m}"), 0.5, 0, "c0");
        let b = submission(&node, &r);
        if b.len() == 2 {
            regs.push(b[0].clone());
        }
    }
    node.author(regs).await.unwrap();
    for batch in 0..10u64 {
        let bodies: Vec<_> = (0..100u64)
            .map(|k| {
                let r = results(
                    Task::Zipping,
                    &format!("method-{}", (batch * 100 + k) % 7),
                    0.5,
                    k,
                    &format!("c{batch}"),
                );
                submission(&node, &r).pop().unwrap()
            })
            .collect();
        node.author(bodies).await.unwrap();
    }
    let addr = node.http_addr().unwrap();
    let t = Instant::now();
    export(addr).await;
    let one = t.elapsed();

    // A sampler tries the state lock every millisecond while 12 exports run at once.
    let done = Arc::new(AtomicBool::new(false));
    let (free, held) = (Arc::new(AtomicUsize::new(0)), Arc::new(AtomicUsize::new(0)));
    let sampler = {
        let (shared, done, free, held) = (
            node.shared.clone(),
            done.clone(),
            free.clone(),
            held.clone(),
        );
        tokio::task::spawn_blocking(move || {
            while !done.load(Ordering::Relaxed) {
                match shared.state.try_lock() {
                    Ok(_) => free.fetch_add(1, Ordering::Relaxed),
                    Err(_) => held.fetch_add(1, Ordering::Relaxed),
                };
                std::thread::sleep(Duration::from_millis(1));
            }
        })
    };
    let t = Instant::now();
    let exports: Vec<_> = (0..12).map(|_| tokio::spawn(export(addr))).collect();
    for e in exports {
        e.await.unwrap();
    }
    let all = t.elapsed();
    done.store(true, Ordering::Relaxed);
    sampler.await.unwrap();
    let (free, held) = (free.load(Ordering::Relaxed), held.load(Ordering::Relaxed));
    let share = free as f64 / (free + held).max(1) as f64;
    eprintln!(
        "one export {one:?}, 12 at once {all:?}; state lock free in {free} of {} samples",
        free + held
    );
    assert!(
        // Free in 3 of 1,491 samples when the derivation ran under the lock; about half
        // when only the record reads did; now nearly always (a store snapshot and the
        // ledger's view are taken under the lock, the records read after it).
        share > 0.5,
        "the state lock was free in only {:.0}% of samples while exports ran",
        share * 100.0
    );
    node.shutdown().await;
}
