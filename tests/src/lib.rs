//! Shared harness of the integration tests: local federations on loopback with free ports,
//! nodes started in-process, results files, and polling with deadlines.

#![allow(clippy::unwrap_used, clippy::expect_used)] // tests and benches may panic on a broken fixture

pub mod netns;
pub mod pki;
pub mod procs;

use std::path::Path;
use std::time::{Duration, Instant};

use rb2::cmd::federation::dev::{DevFederationArgs, create, use_free_ports};
use rb2_node::daemon::NodeHandle;
use rb2_protocol::results::EvalResults;
use rb2_store::lab::LabDir;

/// Creates a federation of `n` labs under `dir`, each on its own free Zenoh and HTTP port.
pub fn federation(dir: &Path, n: u16, sync_interval_ms: u64) -> Vec<LabDir> {
    federation_with(dir, n, sync_interval_ms, |_| {})
}

/// `federation`, with its `rb2 dev-federation` arguments changed by `edit` first (genesis
/// rules: a ranking version, a registration cap, reduced test sets).
pub fn federation_with(
    dir: &Path,
    n: u16,
    sync_interval_ms: u64,
    edit: impl FnOnce(&mut DevFederationArgs),
) -> Vec<LabDir> {
    let mut args = DevFederationArgs::local(n, dir.to_path_buf(), sync_interval_ms);
    edit(&mut args);
    let labs = create(&args).expect("dev federation");
    let dirs = use_free_ports(&labs, true).expect("free ports");
    for d in &dirs {
        assert!(!d.load_config().unwrap().zenoh.multicast_scouting);
    }
    dirs
}

/// Starts a node in-process and waits for its first board (a node serves before its first
/// derivation ends; the stories here read boards from the start).
pub async fn start(lab: &LabDir) -> NodeHandle {
    let cfg = lab.load_config().unwrap();
    let node = NodeHandle::start(lab, &cfg).await.expect("node starts");
    assert!(
        eventually(Duration::from_secs(60), || !digest(&node).is_empty()).await,
        "the node derived no first board"
    );
    node
}

/// Polls `cond` every 50 ms until it holds or `timeout` passes.
pub async fn eventually(timeout: Duration, mut cond: impl FnMut() -> bool) -> bool {
    let end = Instant::now() + timeout;
    while Instant::now() < end {
        if cond() {
            return true;
        }
        tokio::time::sleep(Duration::from_millis(50)).await;
    }
    cond()
}

/// A results file for `method` on `task` (a seeded skill model: test data, not robot runs).
pub use rb2::cmd::federation::synthetic::synthetic_results as results;

/// The record bodies `rb2 submit` would append for `r` on `node`.
pub fn submission(node: &NodeHandle, r: &EvalResults) -> Vec<rb2_protocol::body::Body> {
    let st = node.shared.state.lock().unwrap();
    rb2_store::submit::bodies_for(r, &st.ledger).expect("the results are the method they name")
}

/// The current board digest of a node ("" until derived).
pub fn digest(node: &NodeHandle) -> String {
    node.shared.board.read().unwrap().digest.clone()
}

pub fn record_count(node: &NodeHandle) -> u64 {
    node.shared.store.len().unwrap()
}

/// Runs the `rb2` binary under test (`bin` = `env!("CARGO_BIN_EXE_rb2-under-test")` at the
/// call site); returns (exit status success, stdout, stderr).
pub async fn cli<S: AsRef<std::ffi::OsStr>>(bin: &str, args: &[S]) -> (bool, String, String) {
    let out = tokio::process::Command::new(bin)
        .args(args)
        .env("RUST_LOG", "warn")
        .output()
        .await
        .expect("the rb2 binary runs");
    (
        out.status.success(),
        String::from_utf8_lossy(&out.stdout).into_owned(),
        String::from_utf8_lossy(&out.stderr).into_owned(),
    )
}

/// A record body of about `kb` KiB that decodes: an EvalRun whose parameter values are long
/// (what a flood of large records is made of).
pub fn big_body(kb: usize) -> rb2_protocol::body::Body {
    let mut run = rb2_protocol::sample::eval_run(&rb2_protocol::sample::method("flood").method, 1);
    run.params = (0..kb / 16)
        .map(|i| rb2_protocol::body::Param {
            key: format!("p{i:04}"),
            value: "x".repeat(16_000),
        })
        .collect();
    rb2_protocol::body::Body::EvalRun(run)
}

/// One plain HTTP/1.0 GET of `path` from `addr`: (status, body); (0, "") when nothing
/// answers.
pub fn http_get(addr: &str, path: &str) -> (u16, String) {
    use std::io::{Read, Write};
    let Ok(mut s) = std::net::TcpStream::connect(addr) else {
        return (0, String::new());
    };
    s.set_read_timeout(Some(Duration::from_secs(10))).unwrap();
    write!(s, "GET {path} HTTP/1.0\r\nHost: {addr}\r\n\r\n").unwrap();
    let mut out = String::new();
    let _ = s.read_to_string(&mut out);
    let status = out
        .split(' ')
        .nth(1)
        .and_then(|c| c.parse().ok())
        .unwrap_or(0);
    let body = out.split_once("\r\n\r\n").map_or("", |(_, b)| b).to_owned();
    (status, body)
}
