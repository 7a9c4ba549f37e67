//! Node processes driven from outside, as an operator or a crash would: started, `kill -9`ed,
//! paused (`SIGSTOP`: a peer that stops answering, as behind a partition) and resumed, with
//! every submission each acknowledged recorded. The crash rounds (`it::crash`) and the soak
//! bench (`benches/soak.rs`) share it.

use std::collections::BTreeSet;
use std::process::{Child, Command, Stdio};
use std::time::{Duration, Instant};

use rb2::client::NodeApi;
use rb2_protocol::ids::RecordId;
use rb2_protocol::task::Task;
use rb2_store::db::{Store, check_and_repair};
use rb2_store::lab::LabDir;

use crate::{http_get, results};

/// One lab's node process.
pub struct NodeProc {
    pub lab: LabDir,
    /// Its public HTTP listener.
    pub http: String,
    /// Records this node acknowledged (its own lab's, signed on submission).
    pub acked: BTreeSet<RecordId>,
    /// The `rb2` binary under test (`env!("CARGO_BIN_EXE_rb2-under-test")` at the call site).
    bin: &'static str,
    child: Option<Child>,
}

impl NodeProc {
    pub fn new(bin: &'static str, lab: LabDir) -> NodeProc {
        NodeProc {
            http: lab.load_config().unwrap().http.listen.unwrap(),
            lab,
            acked: BTreeSet::new(),
            bin,
            child: None,
        }
    }

    pub fn start(&mut self) {
        assert!(self.child.is_none(), "start of a running node");
        // A killed node leaves its admin file behind; the new one writes its own.
        let _ = std::fs::remove_file(self.lab.0.join("node.admin"));
        let child = Command::new(self.bin)
            .args(["node", "--dir", self.lab.0.to_str().unwrap()])
            .env("RB2_LOG", "warn")
            .stdout(Stdio::null())
            .stderr(Stdio::null())
            .spawn()
            .expect("spawn node");
        self.child = Some(child);
    }

    pub fn running(&self) -> bool {
        self.child.is_some()
    }

    pub fn pid(&self) -> Option<u32> {
        self.child.as_ref().map(Child::id)
    }

    /// The running node's admin surface, once it answers.
    pub fn api(&self) -> NodeApi {
        let end = Instant::now() + Duration::from_secs(60);
        while Instant::now() < end {
            if let Ok(Some(api)) = NodeApi::find(&self.lab) {
                return api;
            }
            std::thread::sleep(Duration::from_millis(20));
        }
        panic!(
            "node {} did not open its admin surface",
            self.lab.0.display()
        );
    }

    /// `kill -9`, and waits for the process to be gone.
    pub fn kill(&mut self) {
        let mut child = self.child.take().expect("kill of a stopped node");
        child.kill().unwrap(); // SIGKILL
        child.wait().unwrap();
    }

    /// Sends `signal` (`STOP`, `CONT`) to the process.
    pub fn signal(&self, signal: &str) {
        let pid = self.pid().expect("signal to a stopped node");
        let ok = Command::new("kill")
            .args([format!("-{signal}"), pid.to_string()])
            .status()
            .unwrap()
            .success();
        assert!(ok, "kill -{signal} {pid}");
    }

    /// After a kill: the store holds every record this node acknowledged and checks clean.
    /// Returns the records it holds.
    pub fn check_dead(&self, what: &str) -> BTreeSet<RecordId> {
        let store = Store::open(&self.lab.store())
            .unwrap_or_else(|e| panic!("{what}: store does not open after kill -9: {e}"));
        let held: BTreeSet<RecordId> = store.id_index().unwrap().into_keys().collect();
        let lost: Vec<_> = self.acked.difference(&held).collect();
        assert!(
            lost.is_empty(),
            "{what}: {} acknowledged record(s) lost by their own node, {:?}",
            lost.len(),
            lost.first()
        );
        let report = check_and_repair(&store).unwrap();
        assert!(report.invalid.is_empty(), "{what}: {:?}", report.invalid);
        held
    }

    /// Records held, from `/healthz`; `None` when the node does not answer.
    pub fn health_records(&self) -> Option<u64> {
        let (status, body) = http_get(&self.http, "/healthz");
        (status == 200)
            .then(|| serde_json::from_str::<serde_json::Value>(&body).ok())
            .flatten()
            .and_then(|v| v["records"].as_u64())
    }

    /// The board digest from `/api/board` ("" when none).
    pub fn digest(&self) -> String {
        let (status, body) = http_get(&self.http, "/api/board");
        (status == 200)
            .then(|| serde_json::from_str::<serde_json::Value>(&body).ok())
            .flatten()
            .and_then(|v| v["digest"].as_str().map(str::to_owned))
            .unwrap_or_default()
    }

    /// Resident memory (KiB) and open descriptors of the process, from `/proc`.
    pub fn rss_and_fds(&self) -> Option<(u64, usize)> {
        let pid = self.pid()?;
        let status = std::fs::read_to_string(format!("/proc/{pid}/status")).ok()?;
        let rss = status
            .lines()
            .find_map(|l| l.strip_prefix("VmRSS:"))?
            .trim()
            .trim_end_matches("kB")
            .trim()
            .parse()
            .ok()?;
        let fds = std::fs::read_dir(format!("/proc/{pid}/fd")).ok()?.count();
        Some((rss, fds))
    }
}

impl Drop for NodeProc {
    fn drop(&mut self) {
        if let Some(mut c) = self.child.take() {
            let _ = c.kill();
            let _ = c.wait();
        }
    }
}

/// Submits results file number `n` to `api`: the ids of the records the node acknowledged,
/// or `None` when the request failed (the node died or paused under it: nothing
/// acknowledged).
pub fn submit(api: &NodeApi, n: u64) -> Option<Vec<RecordId>> {
    let task = Task::ALL[(n % 4) as usize];
    let r = results(task, &format!("m{}", n % 3), 0.6, n, "rounds");
    let body = serde_json::to_vec(&r).unwrap();
    let reply = api.post("/api/submit", &body, "application/json").ok()?;
    let v: serde_json::Value = serde_json::from_slice(&reply).ok()?;
    Some(
        v["records"]
            .as_array()?
            .iter()
            .filter_map(|r| r["id"].as_str()?.parse().ok())
            .collect(),
    )
}

/// Waits up to `within` until every node answers with the same record count (at least
/// `at_least`) and the same non-empty board digest; returns the digests last seen.
pub fn converge(nodes: &[NodeProc], at_least: u64, within: Duration) -> Vec<String> {
    let end = Instant::now() + within;
    loop {
        let counts: Vec<Option<u64>> = nodes.iter().map(NodeProc::health_records).collect();
        let digests: Vec<String> = nodes.iter().map(NodeProc::digest).collect();
        let agree = counts
            .iter()
            .all(|c| c.is_some_and(|c| c >= at_least) && *c == counts[0])
            && digests.iter().all(|d| !d.is_empty() && *d == digests[0]);
        if agree || Instant::now() >= end {
            return digests;
        }
        std::thread::sleep(Duration::from_millis(200));
    }
}
