//! `rb2 sync` (issue #14 item 2): someone with no lab key and no lab directory pulls a
//! federation's log from one node's endpoint, gets an export that reproduces the board every
//! node shows, and on later runs fetches only what is new.

use std::time::Duration;

use rb2_protocol::task::Task;
use rb2_tests::{digest, eventually, federation, record_count, results, start, submission};

const BIN: &str = env!("CARGO_BIN_EXE_rb2-under-test");

async fn sync(args: &[String]) -> serde_json::Value {
    let (ok, out, err) = rb2_tests::cli(BIN, args).await;
    assert!(ok, "rb2 sync failed: {err}");
    serde_json::from_str(&out).unwrap_or_else(|e| panic!("{e}: {out}"))
}

#[tokio::test(flavor = "multi_thread", worker_threads = 4)]
async fn a_keyless_sync_reproduces_the_board_and_then_fetches_only_what_is_new() {
    let tmp = tempfile::tempdir().unwrap();
    let labs = federation(tmp.path(), 2, 300);
    let (n1, n2) = (start(&labs[0]).await, start(&labs[1]).await);
    for seed in [1, 2] {
        let r = results(Task::Pouring, "BC-Open", 0.6, seed, "c1");
        n1.author(submission(&n1, &r)).await.unwrap();
    }
    let agreed = |want: u64| {
        record_count(&n1) == want
            && record_count(&n2) == want
            && !digest(&n1).is_empty()
            && digest(&n1) == digest(&n2)
    };
    assert!(eventually(Duration::from_secs(30), || agreed(4)).await);

    // Only the genesis and one node's endpoint.
    let out = tmp.path().join("log.rb2");
    let endpoint = labs[1].load_config().unwrap().zenoh.listen[0].clone();
    let args: Vec<String> = [
        "--json",
        "sync",
        "--genesis",
        labs[0].genesis().to_str().unwrap(),
        "--connect",
        &endpoint,
        "--out",
        out.to_str().unwrap(),
        "--timeout",
        "60",
    ]
    .iter()
    .map(|s| s.to_string())
    .collect();
    let first = sync(&args).await;
    assert_eq!(first["records"], 4, "{first}");
    assert_eq!(first["new"], 4, "{first}");
    assert_eq!(first["caught_up"], true, "{first}");
    assert_eq!(first["digest"].as_str(), Some(digest(&n1).as_str()));
    let (ok, rep, err) = rb2_tests::cli(BIN, &["--json", "reproduce", out.to_str().unwrap()]).await;
    assert!(ok, "{err}");
    let rep: serde_json::Value = serde_json::from_str(&rep).unwrap();
    assert_eq!(rep["digest"].as_str(), Some(digest(&n1).as_str()));

    // Again: nothing new.
    let again = sync(&args).await;
    assert_eq!(
        (again["records"].clone(), again["new"].clone()),
        (4.into(), 0.into())
    );

    // Lab 2 signs one more run; the next sync fetches that record only.
    let r = results(Task::Pouring, "NDP", 0.4, 3, "c1");
    n2.author(submission(&n2, &r)).await.unwrap();
    assert!(eventually(Duration::from_secs(30), || agreed(5)).await);
    let third = sync(&args).await;
    assert_eq!(
        (third["records"].clone(), third["new"].clone()),
        (5.into(), 1.into())
    );
    assert_eq!(third["digest"].as_str(), Some(digest(&n1).as_str()));

    // The leaderboard without a lab directory: keys from a log it synced itself, and both
    // nodes' signed answers counted.
    let state = tmp.path().join("lb-state");
    let (ok, lb, err) = rb2_tests::cli(
        BIN,
        &[
            "--json",
            "leaderboard",
            "--genesis",
            labs[0].genesis().to_str().unwrap(),
            "--connect",
            &endpoint,
            "--state",
            state.to_str().unwrap(),
        ],
    )
    .await;
    assert!(ok, "{err}");
    let lb: serde_json::Value = serde_json::from_str(&lb).unwrap();
    assert_eq!(lb["agree"], true, "{lb}");
    assert_eq!(lb["peers"].as_array().map(Vec::len), Some(2), "{lb}");
    assert_eq!(lb["digest"].as_str(), Some(digest(&n1).as_str()));
    n1.shutdown().await;
    n2.shutdown().await;
}

/// `rb2 mirror` (issue #14 item 3): a keyless mirror serves the board the nodes show, and
/// follows a new record.
#[tokio::test(flavor = "multi_thread", worker_threads = 4)]
async fn a_public_mirror_serves_the_nodes_board_and_follows_it() {
    use std::io::BufRead;
    let tmp = tempfile::tempdir().unwrap();
    let labs = federation(tmp.path(), 2, 300);
    let (n1, n2) = (start(&labs[0]).await, start(&labs[1]).await);
    let r = results(Task::Pouring, "BC-Open", 0.6, 1, "c1");
    n1.author(submission(&n1, &r)).await.unwrap();
    let endpoint = labs[0].load_config().unwrap().zenoh.listen[0].clone();
    let mut child = std::process::Command::new(BIN)
        .args([
            "mirror",
            "--genesis",
            labs[0].genesis().to_str().unwrap(),
            "--connect",
            &endpoint,
            "--http",
            "127.0.0.1:0",
            "--state",
            tmp.path().join("mirror").to_str().unwrap(),
            "--interval-ms",
            "200",
        ])
        .env("RUST_LOG", "warn")
        .stdout(std::process::Stdio::piped())
        .spawn()
        .unwrap();
    let mut line = String::new();
    std::io::BufReader::new(child.stdout.take().unwrap())
        .read_line(&mut line)
        .unwrap();
    let addr = line
        .trim()
        .rsplit("http://")
        .next()
        .unwrap()
        .trim_end_matches('/')
        .to_owned();
    let board_digest = || {
        let (status, body) = rb2_tests::http_get(&addr, "/api/board");
        (status == 200)
            .then(|| serde_json::from_str::<serde_json::Value>(&body).ok())
            .flatten()
            .and_then(|v| v["digest"].as_str().map(str::to_owned))
            .unwrap_or_default()
    };
    let follows = |n: &rb2_node::daemon::NodeHandle| {
        let d = digest(n);
        !d.is_empty() && board_digest() == d
    };
    assert!(
        eventually(Duration::from_secs(30), || follows(&n1)).await,
        "the mirror's board is the nodes' ({})",
        digest(&n1)
    );
    let (status, page) = rb2_tests::http_get(&addr, "/");
    assert_eq!(status, 200);
    assert!(page.contains("RB2 leaderboard"), "{page}");
    // A new run on lab 2: the mirror follows.
    let r = results(Task::Pouring, "NDP", 0.3, 2, "c1");
    n2.author(submission(&n2, &r)).await.unwrap();
    assert!(
        eventually(Duration::from_secs(30), || record_count(&n1) == 4
            && follows(&n1))
        .await,
        "the mirror follows a new record"
    );
    child.kill().unwrap();
    child.wait().unwrap();
    n1.shutdown().await;
    n2.shutdown().await;
}
