//! The seam between the sync protocol's logic and the world it runs in.
//!
//! The pull rounds (`sync::pull_round`, `pull_proofs`), live ingest and proof forwarding
//! (`ingest`, `accept_proofs`) are written once against [`Transport`]: what a node sends
//! and asks of its peers, the wall clock it signs with, and where its blocking work (ledger
//! ingest, signing) runs. [`Zenoh`] is the production implementation, the one the daemon and
//! `rb2 sync` use; `crate::sim` implements it with a seeded, single-threaded network that
//! drops, duplicates, delays and reorders messages, partitions nodes and crashes them, so
//! the same logic can be run deterministically through thousands of fault schedules.
//!
//! Timers (timeouts, demotion) are tokio's (`tokio::time`): real time in production, the
//! simulator's paused virtual clock under it.

use std::borrow::Cow;
use std::future::Future;

use rb2_protocol::ids::LabId;
use zenoh::qos::CongestionControl;
use zenoh::query::ConsolidationMode;

use super::KeyExprs;
use crate::error::{NodeError, NodeResult};

/// What a wildcard query asks every peer for.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Ask {
    /// Each peer's heads (`sync::encode_heads`).
    Heads,
    /// Every proof each peer holds (one chunk, `sync::encode_chunk`).
    Proofs,
}

/// A reply's bytes, whose length can be read before they are copied out (the budget for
/// unverified input is taken first).
pub trait Payload: Send {
    fn len(&self) -> usize;
    fn is_empty(&self) -> bool {
        self.len() == 0
    }
    fn bytes(&self) -> Cow<'_, [u8]>;
}

/// One answer to a query.
pub enum Reply<P> {
    /// Bytes from `node` (the replying peer, as its reply's key names it; `None` when the
    /// key names none).
    Data { node: Option<LabId>, payload: P },
    /// The peer answered with an error.
    Error,
}

/// The answers to one query as they arrive; `None` once no more will.
pub trait Replies: Send {
    type Payload: Payload;
    fn next(&mut self) -> impl Future<Output = Option<Reply<Self::Payload>>> + Send;
}

/// The network, clock and blocking-work policy a node's sync logic runs on.
pub trait Transport: Send + Sync + 'static {
    type Replies: Replies;

    /// Pushes one record of `lab` at `seq` to every subscriber (best effort: peers that miss
    /// it pull it).
    fn publish_record(
        &self,
        lab: &LabId,
        seq: u64,
        bytes: Vec<u8>,
    ) -> impl Future<Output = ()> + Send;
    /// Pushes one equivocation proof to every subscriber (best effort).
    fn publish_proof(&self, bytes: Vec<u8>) -> impl Future<Output = ()> + Send;
    /// Asks every peer for `ask`.
    fn ask_peers(&self, ask: Ask) -> impl Future<Output = NodeResult<Self::Replies>> + Send;
    /// Asks `node` for `from..to` of `lab`'s feed, answered in chunks.
    fn fetch(
        &self,
        node: &LabId,
        lab: &LabId,
        from: u64,
        to: u64,
    ) -> impl Future<Output = NodeResult<Self::Replies>> + Send;
    /// The wall clock in ms since the Unix epoch, for the records this node signs.
    fn now_ms(&self) -> u64;
    /// Runs blocking work (ingest, signing: disk I/O and CPU) and returns its result.
    fn offload<R: Send + 'static>(
        &self,
        f: impl FnOnce() -> R + Send + 'static,
    ) -> impl Future<Output = NodeResult<R>> + Send;
}

/// How long a query waits for its answers.
pub const QUERY_TIMEOUT: std::time::Duration = std::time::Duration::from_secs(10);

/// The production transport: a Zenoh session under the federation's key expressions;
/// blocking work goes to tokio's blocking pool.
pub struct Zenoh {
    pub session: zenoh::Session,
    pub keys: KeyExprs,
}

impl Payload for zenoh::bytes::ZBytes {
    fn len(&self) -> usize {
        zenoh::bytes::ZBytes::len(self)
    }
    fn bytes(&self) -> Cow<'_, [u8]> {
        self.to_bytes()
    }
}

/// The replies of one Zenoh `get`.
pub struct ZenohReplies {
    rx: zenoh::handlers::FifoChannelHandler<zenoh::query::Reply>,
    keys: KeyExprs,
}

impl Replies for ZenohReplies {
    type Payload = zenoh::bytes::ZBytes;
    async fn next(&mut self) -> Option<Reply<zenoh::bytes::ZBytes>> {
        let reply = self.rx.recv_async().await.ok()?;
        Some(match reply.result() {
            Ok(sample) => Reply::Data {
                node: self.keys.node_of(sample.key_expr().as_str()),
                payload: sample.payload().clone(),
            },
            Err(_) => Reply::Error,
        })
    }
}

fn zerr(e: zenoh::Error) -> NodeError {
    NodeError::from(e)
}

impl Zenoh {
    async fn get(&self, selector: String) -> NodeResult<ZenohReplies> {
        let rx = self
            .session
            .get(selector)
            .consolidation(ConsolidationMode::None)
            .timeout(QUERY_TIMEOUT)
            .await
            .map_err(zerr)?;
        Ok(ZenohReplies {
            rx,
            keys: self.keys.clone(),
        })
    }
}

impl Transport for Zenoh {
    type Replies = ZenohReplies;

    /// Blocks on congestion rather than dropping.
    async fn publish_record(&self, lab: &LabId, seq: u64, bytes: Vec<u8>) {
        let key = self.keys.record(lab, seq);
        if let Err(e) = self
            .session
            .put(&key, bytes)
            .congestion_control(CongestionControl::Block)
            .await
        {
            tracing::warn!(%key, error = %e, "live push failed; peers will pull it");
        }
    }

    async fn publish_proof(&self, bytes: Vec<u8>) {
        if let Err(e) = self
            .session
            .put(self.keys.proof(), bytes)
            .congestion_control(CongestionControl::Block)
            .await
        {
            tracing::warn!(error = %e, "proof push failed; peers will pull it");
        }
    }

    async fn ask_peers(&self, ask: Ask) -> NodeResult<ZenohReplies> {
        self.get(match ask {
            Ask::Heads => self.keys.all_heads(),
            Ask::Proofs => self.keys.all_proofs(),
        })
        .await
    }

    async fn fetch(
        &self,
        node: &LabId,
        lab: &LabId,
        from: u64,
        to: u64,
    ) -> NodeResult<ZenohReplies> {
        self.get(self.keys.feed(node, lab, from, to)).await
    }

    fn now_ms(&self) -> u64 {
        rb2_store::clock::now_ms()
    }

    async fn offload<R: Send + 'static>(
        &self,
        f: impl FnOnce() -> R + Send + 'static,
    ) -> NodeResult<R> {
        Ok(tokio::task::spawn_blocking(f).await?)
    }
}
