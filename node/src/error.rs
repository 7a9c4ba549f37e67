//! Why the daemon (or a query from outside one) failed: typed, each variant a sentence.

use rb2_store::LabError;
use rb2_store::db::StoreError;
use rb2_store::export::ReproduceError;

#[derive(Debug, thiserror::Error)]
pub enum NodeError {
    #[error("zenoh: {0}")]
    Zenoh(String),
    #[error("zenoh config {key} = {value}: {why}")]
    ZenohConfig {
        key: String,
        value: String,
        why: String,
    },
    #[error("[zenoh.tls] {what} {path}: {why}")]
    Tls {
        what: &'static str,
        path: std::path::PathBuf,
        why: String,
    },
    #[error(
        "[zenoh.tls] is set, so every link must be mutual TLS: {endpoint:?} in {list} is not a tls/ or quic/ endpoint"
    )]
    NotTls {
        list: &'static str,
        endpoint: String,
    },
    #[error("cannot reach the lab's node: {0}")]
    Unreachable(String),
    #[error("cannot derive the board: {0}")]
    Board(String),
    #[error("binding HTTP on {addr}: {source}")]
    Bind {
        addr: String,
        #[source]
        source: std::io::Error,
    },
    #[error(
        "the admin surface must listen on a loopback IP address and port, not {addr:?} ({why})"
    )]
    AdminAddress { addr: String, why: String },
    #[error("the node's state is poisoned (a task panicked while holding it)")]
    Poisoned,
    #[error("a node task stopped: {0}")]
    Task(#[from] tokio::task::JoinError),
    #[error(transparent)]
    Lab(#[from] LabError),
    #[error(transparent)]
    Store(#[from] StoreError),
    #[error(transparent)]
    Export(#[from] ReproduceError),
    #[error("serialising the zenoh config: {0}")]
    Json(#[from] serde_json::Error),
}

impl NodeError {
    /// Whether the store's file failed under the node (`StoreError::disk_failed`).
    pub fn disk_failed(&self) -> bool {
        match self {
            NodeError::Store(e) | NodeError::Lab(LabError::Store(e)) => e.disk_failed(),
            _ => false,
        }
    }
}

impl From<zenoh::Error> for NodeError {
    fn from(e: zenoh::Error) -> NodeError {
        NodeError::Zenoh(e.to_string())
    }
}

pub type NodeResult<T> = Result<T, NodeError>;
