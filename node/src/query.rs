//! Asking a federation's nodes for their boards over Zenoh (`rb2 leaderboard`), from outside
//! any daemon: a short-lived client session through the given endpoints.
//!
//! Answers are returned as raw board documents (`rb2_protocol::board`); the caller checks
//! each document's digest against its own bytes before believing it.

use std::time::Duration;

use rb2_protocol::ids::{FederationId, LabId};
use rb2_store::lab::Config;
use zenoh::query::ConsolidationMode;

use crate::daemon::{KeyExprs, zenoh_config};
use crate::error::{NodeError, NodeResult};

/// Every board document that answered within `timeout`, with the answering node.
pub async fn boards(
    cfg: &Config,
    federation: &FederationId,
    timeout: Duration,
) -> NodeResult<Vec<(LabId, Vec<u8>)>> {
    let keys = KeyExprs::new(federation);
    let mut zc = zenoh_config(cfg)?;
    zc.insert_json5("connect/timeout_ms", "5000")
        .map_err(|e| NodeError::ZenohConfig {
            key: "connect/timeout_ms".into(),
            value: "5000".into(),
            why: e.to_string(),
        })?;
    let session = zenoh::open(zc)
        .await
        .map_err(|e| NodeError::Unreachable(e.to_string()))?;
    // Declarations reach a new session shortly after it connects: ask a few times.
    let mut out = Vec::new();
    for attempt in 0..4 {
        tokio::time::sleep(Duration::from_millis(if attempt == 0 { 1000 } else { 700 })).await;
        let replies = session
            .get(keys.all_boards("all"))
            .consolidation(ConsolidationMode::None)
            .timeout(timeout)
            .await
            .map_err(NodeError::from)?;
        while let Ok(reply) = replies.recv_async().await {
            let Ok(sample) = reply.result() else { continue };
            let Some(node) = keys.node_of(sample.key_expr().as_str()) else {
                continue;
            };
            out.push((node, sample.payload().to_bytes().to_vec()));
        }
        if !out.is_empty() {
            break;
        }
    }
    let _ = session.close().await;
    Ok(out)
}
