//! Shared harness of the integration tests: local federations on loopback with free ports,
//! nodes started in-process, results files, and polling with deadlines.

use std::path::Path;
use std::time::{Duration, Instant};

use rb2_node::cmd::dev_federation::{DevFederationArgs, create};
use rb2_node::config::LabDir;
use rb2_node::daemon::NodeHandle;
use rb2_robot::results::EvalResults;

/// A free TCP port on 127.0.0.1 (bound and released; collisions are unlikely, not impossible).
pub fn free_port() -> u16 {
    std::net::TcpListener::bind("127.0.0.1:0")
        .and_then(|l| l.local_addr())
        .map(|a| a.port())
        .expect("a free port")
}

/// Creates a federation of `n` labs under `dir`, each on its own free Zenoh and HTTP port.
pub fn federation(dir: &Path, n: u16, sync_interval_ms: u64) -> Vec<LabDir> {
    let args = DevFederationArgs {
        labs: n,
        dir: dir.to_path_buf(),
        base_port: 20_000,
        sync_interval_ms,
        json: false,
    };
    let labs = create(&args).expect("dev federation");
    let ports: Vec<(u16, u16)> = (0..n).map(|_| (free_port(), free_port())).collect();
    let endpoint = |p: u16| format!("tcp/127.0.0.1:{p}");
    labs.iter()
        .enumerate()
        .map(|(i, l)| {
            let dir = LabDir(l.dir.clone());
            let mut cfg = dir.load_config().unwrap();
            cfg.zenoh.listen = vec![endpoint(ports[i].0)];
            cfg.zenoh.connect = ports
                .iter()
                .enumerate()
                .filter(|(j, _)| *j != i)
                .map(|(_, p)| endpoint(p.0))
                .collect();
            cfg.http.listen = Some(format!("127.0.0.1:{}", ports[i].1));
            assert!(!cfg.zenoh.multicast_scouting);
            dir.write_config(&cfg).unwrap();
            dir
        })
        .collect()
}

pub async fn start(lab: &LabDir) -> NodeHandle {
    let cfg = lab.load_config().unwrap();
    NodeHandle::start(lab, &cfg).await.expect("node starts")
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

/// A results file for `method` on `task` (the demo's seeded skill model).
pub use rb2_node::demo::synthetic_results as results;

/// The record bodies `rb2 submit` would append for `r` on `node`.
pub fn submission(node: &NodeHandle, r: &EvalResults) -> Vec<rb2_protocol::body::Body> {
    let st = node.shared.state.lock().unwrap();
    rb2_node::submit::bodies_for(r, &st.ledger)
}

/// The current board digest of a node ("" until derived).
pub fn digest(node: &NodeHandle) -> String {
    node.shared.board.read().unwrap().digest.clone()
}

pub fn record_count(node: &NodeHandle) -> u64 {
    node.shared.store.len().unwrap()
}
