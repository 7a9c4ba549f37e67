//! The `rb2` commands' HTTP client for the lab's own node (`rb2 submit`, `rb2 publish`,
//! `rb2 export` while the node runs), on ureq: no hand-written HTTP framing or chunked
//! decoding here.
//!
//! The node is found through its admin file (`LABDIR/node.admin`: the loopback address of its
//! signing surface and the token it requires), so this works whether or not the lab's config
//! has a public `[http]` listener.

use std::time::Duration;

use anyhow::{Context, bail};
use rb2_store::admin::AdminFile;
use rb2_store::lab::LabDir;

/// Longest answer accepted from the node (an export of a large federation).
const MAX_ANSWER: u64 = 4 << 30;

fn agent() -> ureq::Agent {
    ureq::Agent::config_builder()
        .http_status_as_error(false)
        .timeout_global(Some(Duration::from_secs(120)))
        .build()
        .into()
}

/// The lab's running node, as its admin file names it.
#[derive(Debug, Clone)]
pub struct NodeApi {
    base: String,
    token: String,
}

impl NodeApi {
    pub fn new(admin: &AdminFile) -> NodeApi {
        NodeApi {
            base: format!("http://{}", admin.addr),
            token: admin.token.clone(),
        }
    }

    /// The node running in `dir`: `None` when there is no admin file, or nothing listens at
    /// its address any more (a node that was killed leaves its file behind).
    pub fn find(dir: &LabDir) -> anyhow::Result<Option<NodeApi>> {
        let Some(admin) = AdminFile::read(dir)? else {
            return Ok(None);
        };
        if std::net::TcpStream::connect_timeout(&admin.addr, Duration::from_secs(2)).is_err() {
            return Ok(None);
        }
        Ok(Some(NodeApi::new(&admin)))
    }

    /// `POST path` with `body` of `content_type`; the answer's body when the status is 200.
    pub fn post(&self, path: &str, body: &[u8], content_type: &str) -> anyhow::Result<Vec<u8>> {
        let resp = agent()
            .post(format!("{}{path}", self.base))
            .header("Content-Type", content_type)
            .header("Authorization", format!("Bearer {}", self.token))
            .send(body)
            .with_context(|| format!("POST {}{path}", self.base))?;
        read(resp)
    }

    /// `GET path`; the answer's body when the status is 200.
    pub fn get(&self, path: &str) -> anyhow::Result<Vec<u8>> {
        let resp = agent()
            .get(format!("{}{path}", self.base))
            .header("Authorization", format!("Bearer {}", self.token))
            .call()
            .with_context(|| format!("GET {}{path}", self.base))?;
        read(resp)
    }
}

/// Where a command's records go: the lab's running node, or (none running) its store.
pub enum Route {
    Node(NodeApi),
    Store(Box<rb2_store::lab::OpenedLab>),
}

/// How long a command waits for a node that is starting, or another command holding the
/// store, before it gives up.
const ROUTE_WAIT: Duration = Duration::from_secs(30);

/// The node running in `dir` if there is one, else the lab's store — opened only while no
/// node has it: a store held by a node that is starting (its admin file not written yet) or
/// by another command is waited for, and the node is used as soon as it answers.
pub fn node_or_store(dir: &LabDir) -> anyhow::Result<Route> {
    let started = std::time::Instant::now();
    loop {
        if let Some(node) = NodeApi::find(dir)? {
            return Ok(Route::Node(node));
        }
        match rb2_store::lab::open_lab_waiting(dir, Duration::from_millis(300)) {
            Ok(lab) => return Ok(Route::Store(Box::new(lab))),
            Err(rb2_store::LabError::Store(rb2_store::StoreError::Locked { .. }))
                if started.elapsed() < ROUTE_WAIT => {}
            Err(e) => {
                return Err(e).context("the node is not running and its store cannot be opened");
            }
        }
    }
}

/// `GET base+path` on a public listener (the leaderboard); the body when the status is 200.
pub fn get(base: &str, path: &str) -> anyhow::Result<Vec<u8>> {
    let resp = agent()
        .get(format!("{base}{path}"))
        .call()
        .with_context(|| format!("GET {base}{path}"))?;
    read(resp)
}

fn read(mut resp: ureq::http::Response<ureq::Body>) -> anyhow::Result<Vec<u8>> {
    let status = resp.status();
    let body = resp
        .body_mut()
        .with_config()
        .limit(MAX_ANSWER)
        .read_to_vec()
        .context("reading the node's answer")?;
    if status != ureq::http::StatusCode::OK {
        bail!(
            "the node answered {}: {}",
            status.as_u16(),
            String::from_utf8_lossy(&body).trim()
        );
    }
    Ok(body)
}
