//! Hardening #13 item 7: a hostile HTTP client holds 1,000 connections to a node's public
//! listener, half idle and half trickling a request header a byte at a time. The node keeps
//! serving boards and syncing meanwhile, closes every one of them once the header timeout
//! passes, and closes connections beyond its cap as soon as it accepts them.

use std::sync::{Arc, Mutex};
use std::time::{Duration, Instant};

use rb2_protocol::task::Task;
use rb2_tests::{eventually, federation, results, start, submission};
use tokio::io::{AsyncReadExt, AsyncWriteExt};
use tokio::net::TcpStream;

const HEADER_TIMEOUT: Duration = Duration::from_secs(4);
const CAP: usize = 1500;

/// Opens `n` connections; each has a task that records when the server closed it. With
/// `trickle`, each sends the start of a request and then one header byte every 300 ms.
async fn hold(
    addr: std::net::SocketAddr,
    n: usize,
    trickle: bool,
) -> (Arc<Mutex<Vec<Instant>>>, Vec<tokio::task::JoinHandle<()>>) {
    let closed = Arc::new(Mutex::new(Vec::new()));
    let mut tasks = Vec::new();
    for _ in 0..n {
        let stream = TcpStream::connect(addr).await.unwrap();
        let (mut rd, mut wr) = stream.into_split();
        let c = closed.clone();
        tasks.push(tokio::spawn(async move {
            let mut buf = [0u8; 512];
            loop {
                match rd.read(&mut buf).await {
                    Ok(0) | Err(_) => break,
                    Ok(_) => {}
                }
            }
            c.lock().unwrap().push(Instant::now());
        }));
        if trickle {
            tasks.push(tokio::spawn(async move {
                if wr
                    .write_all(b"GET /api/board HTTP/1.1\r\nX-Slow: ")
                    .await
                    .is_err()
                {
                    return;
                }
                loop {
                    tokio::time::sleep(Duration::from_millis(300)).await;
                    if wr.write_all(b"a").await.is_err() {
                        return;
                    }
                }
            }));
        } else {
            tasks.push(tokio::spawn(async move {
                // Keep the write half (an idle client that never sends anything).
                tokio::time::sleep(Duration::from_secs(120)).await;
                drop(wr);
            }));
        }
    }
    (closed, tasks)
}

async fn board_status(addr: std::net::SocketAddr) -> u16 {
    let mut s = TcpStream::connect(addr).await.unwrap();
    s.write_all(
        format!("GET /api/board HTTP/1.1\r\nHost: {addr}\r\nConnection: close\r\n\r\n").as_bytes(),
    )
    .await
    .unwrap();
    let mut answer = Vec::new();
    let _ = s.read_to_end(&mut answer).await;
    String::from_utf8_lossy(&answer)
        .split(' ')
        .nth(1)
        .and_then(|c| c.parse().ok())
        .unwrap_or(0)
}

#[tokio::test(flavor = "multi_thread", worker_threads = 4)]
async fn idle_and_slow_connections_are_closed_while_the_node_keeps_serving() {
    let tmp = tempfile::tempdir().unwrap();
    let labs = federation(tmp.path(), 2, 300);
    let mut cfg = labs[0].load_config().unwrap();
    cfg.http.header_timeout_ms = HEADER_TIMEOUT.as_millis() as u64;
    cfg.http.max_connections = CAP;
    labs[0].write_config(&cfg).unwrap();
    let n1 = start(&labs[0]).await;
    let n2 = start(&labs[1]).await;
    let addr = n1.http_addr().unwrap();

    let opened = Instant::now();
    let (idle_closed, mut tasks) = hold(addr, 500, false).await;
    let (slow_closed, more) = hold(addr, 500, true).await;
    tasks.extend(more);
    let held = opened.elapsed();

    // Meanwhile: boards are served and records sync.
    let t = Instant::now();
    assert_eq!(board_status(addr).await, 200);
    assert!(
        t.elapsed() < Duration::from_secs(2),
        "board took {:?}",
        t.elapsed()
    );
    let r = results(Task::Pouring, "BC-Open", 0.8, 1, "c1");
    n2.author(submission(&n2, &r)).await.unwrap();
    let lab2 = n2.shared.me;
    assert!(
        eventually(Duration::from_secs(10), || {
            n1.shared
                .state
                .lock()
                .unwrap()
                .ledger
                .feed(&lab2)
                .and_then(|f| f.head())
                .map(|h| h.0)
                >= Some(1)
        })
        .await,
        "records stopped syncing"
    );

    // Past the header timeout, the node has closed all of them.
    let all = |c: &Arc<Mutex<Vec<Instant>>>| c.lock().unwrap().len();
    assert!(
        eventually(HEADER_TIMEOUT + held + Duration::from_secs(10), || all(
            &idle_closed
        ) == 500
            && all(&slow_closed) == 500)
        .await,
        "still open after the header timeout: {} idle, {} slow",
        500 - all(&idle_closed),
        500 - all(&slow_closed)
    );
    // None before it (these were closed by the timeout, not at once).
    let first = idle_closed.lock().unwrap().iter().min().copied().unwrap();
    assert!(first >= opened + HEADER_TIMEOUT - Duration::from_millis(500));
    assert_eq!(board_status(addr).await, 200);

    // Beyond the cap, a connection is closed as soon as it is accepted.
    let over = 200;
    let started = Instant::now();
    let (capped, more) = hold(addr, CAP + over, false).await;
    tasks.extend(more);
    let early = |c: &Arc<Mutex<Vec<Instant>>>| {
        c.lock()
            .unwrap()
            .iter()
            .filter(|t| **t < started + HEADER_TIMEOUT - Duration::from_millis(500))
            .count()
    };
    assert!(
        eventually(Duration::from_secs(3), || early(&capped) >= over).await,
        "{} of {over} connections over the cap were closed early",
        early(&capped)
    );
    assert!(
        early(&capped) <= over + 10,
        "{} closed early",
        early(&capped)
    );
    for t in tasks {
        t.abort();
    }
    n1.shutdown().await;
    n2.shutdown().await;
}
