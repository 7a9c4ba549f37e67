//! Zenoh wiring (DESIGN §5): live push, the `heads`/`feed`/`board` queryables, liveliness,
//! and the pull rounds that make every node converge whatever the live push lost.
//!
//! Correctness rests on the pull: at start, on every liveliness change and every sync
//! interval, the node asks all peers for their heads and fetches each range it lacks from
//! the peer that has the most of it. Nothing depends on Zenoh storages or caches.

// Parses input a peer, a web page or a file controls: no index or slice may panic.
#![deny(clippy::indexing_slicing, clippy::string_slice)]

use std::collections::BTreeMap;
use std::sync::Arc;
use std::time::Duration;

use rb2_protocol::ids::LabId;
use rb2_protocol::record::SignedRecord;
use tokio::sync::{mpsc, watch};
use tokio::task::JoinHandle;
use zenoh::qos::CongestionControl;
use zenoh::query::ConsolidationMode;

use super::Shared;
use crate::error::{NodeError, NodeResult};
use rb2_protocol::sync::{self, Heads, MAX_CHUNK, MAX_RANGE};
use rb2_store::budget::Held;

/// Live records buffered between the subscriber and the ingest loop; beyond it, or beyond
/// the node's byte budget for records not yet accepted, records are dropped (and fetched by
/// the next pull round).
const LIVE_QUEUE: usize = 65_536;
/// Records ingested per chunk from the live queue.
const LIVE_BATCH: usize = 1024;
const QUERY_TIMEOUT: Duration = Duration::from_secs(10);

/// Pushes one record to every subscriber (blocking on congestion rather than dropping).
pub async fn publish(shared: &Shared, rec: &SignedRecord) {
    let h = rec.header();
    let key = shared.keys.record(&h.lab, h.seq);
    if let Err(e) = shared
        .session
        .put(&key, rec.bytes().to_vec())
        .congestion_control(CongestionControl::Block)
        .await
    {
        tracing::warn!(%key, error = %e, "live push failed; peers will pull it");
    }
}

fn stopped(rx: &watch::Receiver<bool>) -> bool {
    *rx.borrow()
}

fn zerr(e: zenoh::Error) -> NodeError {
    NodeError::from(e)
}

pub async fn spawn(
    shared: &Arc<Shared>,
    stop: watch::Receiver<bool>,
    interval: Duration,
) -> NodeResult<Vec<JoinHandle<()>>> {
    let s = &shared.session;
    let me = shared.me;
    let mut tasks = Vec::new();

    // Live push: subscriber → bounded queue → batched ingest.
    let (tx, rx) = mpsc::channel::<(Vec<u8>, Held)>(LIVE_QUEUE);
    let budget = shared.budget.clone();
    let sub = s
        .declare_subscriber(shared.keys.all_records())
        .callback(move |sample| {
            // The budget is taken before the payload is copied out of zenoh's buffers.
            let payload = sample.payload();
            if let Some(held) = budget.take(payload.len()) {
                let _ = tx.try_send((payload.to_bytes().into_owned(), held));
            }
        })
        .await
        .map_err(zerr)?;
    tasks.push(tokio::spawn(ingest_loop(
        shared.clone(),
        rx,
        stop.clone(),
        sub,
    )));

    // Queryables.
    let heads_q = s
        .declare_queryable(shared.keys.heads_of(&me))
        .await
        .map_err(zerr)?;
    let feed_q = s
        .declare_queryable(shared.keys.feed_queryable(&me))
        .await
        .map_err(zerr)?;
    let board_q = s
        .declare_queryable(shared.keys.board_queryable(&me))
        .await
        .map_err(zerr)?;
    tasks.push(tokio::spawn(serve_heads(
        shared.clone(),
        heads_q,
        stop.clone(),
    )));
    tasks.push(tokio::spawn(serve_feed(
        shared.clone(),
        feed_q,
        stop.clone(),
    )));
    tasks.push(tokio::spawn(serve_board(
        shared.clone(),
        board_q,
        stop.clone(),
    )));

    // Liveliness: announce ourselves; any peer coming or going triggers a pull round.
    let token = s
        .liveliness()
        .declare_token(shared.keys.alive(&me))
        .await
        .map_err(zerr)?;
    let alive = s
        .liveliness()
        .declare_subscriber(shared.keys.all_alive())
        .history(true)
        .await
        .map_err(zerr)?;
    tasks.push(tokio::spawn(watch_alive(
        shared.clone(),
        alive,
        token,
        stop.clone(),
    )));

    tasks.push(tokio::spawn(sync_loop(shared.clone(), interval, stop)));
    Ok(tasks)
}

async fn ingest_loop(
    shared: Arc<Shared>,
    mut rx: mpsc::Receiver<(Vec<u8>, Held)>,
    mut stop: watch::Receiver<bool>,
    _sub: zenoh::pubsub::Subscriber<()>,
) {
    loop {
        let first = tokio::select! {
            r = rx.recv() => match r { Some(r) => r, None => break },
            _ = stop.changed() => break,
        };
        let (mut batch, mut held) = (Vec::new(), Vec::new());
        let mut next = Some(first);
        while let Some((bytes, h)) = next.take() {
            batch.push(bytes);
            held.push(h);
            if batch.len() < LIVE_BATCH {
                next = rx.try_recv().ok();
            }
        }
        if let Err(e) = super::ingest(&shared, batch).await {
            tracing::error!(error = %e, "ingest failed");
        }
        // The batch is accepted or refused: its bytes leave the budget.
        drop(held);
        if stopped(&stop) {
            break;
        }
    }
}

type QueryRx = zenoh::query::Queryable<zenoh::handlers::FifoChannelHandler<zenoh::query::Query>>;

async fn serve_heads(shared: Arc<Shared>, q: QueryRx, mut stop: watch::Receiver<bool>) {
    loop {
        let query = tokio::select! {
            r = q.recv_async() => match r { Ok(q) => q, Err(_) => break },
            _ = stop.changed() => break,
        };
        let heads = match shared.state.lock() {
            Ok(st) => st.ledger.heads(),
            Err(_) => break,
        };
        let key = shared.keys.heads_of(&shared.me);
        if let Err(e) = query.reply(key, sync::encode_heads(&heads)).await {
            tracing::debug!(error = %e, "heads reply failed");
        }
    }
}

async fn serve_feed(shared: Arc<Shared>, q: QueryRx, mut stop: watch::Receiver<bool>) {
    loop {
        let query = tokio::select! {
            r = q.recv_async() => match r { Ok(q) => q, Err(_) => break },
            _ = stop.changed() => break,
        };
        let key = query.key_expr().to_string();
        // Replies go on our concrete key for that lab (the query could use wildcards).
        let Some(lab) = super::KeyExprs::last_lab(&key) else {
            let _ = query.reply_err(format!("not a lab id in {key}")).await;
            continue;
        };
        let params = query.parameters();
        let from: u64 = params.get("from").and_then(|v| v.parse().ok()).unwrap_or(0);
        let to: u64 = params
            .get("to")
            .and_then(|v| v.parse().ok())
            .unwrap_or(u64::MAX)
            .min(from.saturating_add(MAX_RANGE));
        // Reply in chunks of at most MAX_CHUNK bytes.
        let mut at = from;
        while at < to {
            let recs = match shared.store.range(&lab, at, to, MAX_CHUNK) {
                Ok(r) => r,
                Err(e) => {
                    let _ = query.reply_err(e.to_string()).await;
                    break;
                }
            };
            if recs.is_empty() {
                break;
            }
            at += recs.len() as u64;
            if query
                .reply(key.clone(), sync::encode_chunk(&recs))
                .await
                .is_err()
            {
                break;
            }
        }
    }
}

async fn serve_board(shared: Arc<Shared>, q: QueryRx, mut stop: watch::Receiver<bool>) {
    loop {
        let query = tokio::select! {
            r = q.recv_async() => match r { Ok(q) => q, Err(_) => break },
            _ = stop.changed() => break,
        };
        // The query may use wildcards (`node/*/board/all`); replies go on our concrete key.
        let asked = query.key_expr().to_string();
        let task = asked
            .rsplit('/')
            .next()
            .filter(|t| *t != "*" && *t != "**")
            .unwrap_or("all")
            .to_owned();
        let payload = match shared.board.read() {
            Ok(b) => b.reply_for(&task),
            Err(_) => break,
        };
        let key = shared.keys.board_of(&shared.me, &task);
        if let Err(e) = query.reply(key, payload).await {
            tracing::debug!(error = %e, "board reply failed");
        }
    }
}

async fn watch_alive(
    shared: Arc<Shared>,
    alive: zenoh::pubsub::Subscriber<zenoh::handlers::FifoChannelHandler<zenoh::sample::Sample>>,
    _token: zenoh::liveliness::LivelinessToken,
    mut stop: watch::Receiver<bool>,
) {
    loop {
        tokio::select! {
            r = alive.recv_async() => match r {
                Ok(sample) => {
                    tracing::debug!(key = %sample.key_expr(), kind = ?sample.kind(), "liveliness change");
                    shared.sync_now.notify_one();
                }
                Err(_) => break,
            },
            _ = stop.changed() => break,
        }
    }
}

async fn sync_loop(shared: Arc<Shared>, interval: Duration, mut stop: watch::Receiver<bool>) {
    let mut tick = tokio::time::interval(interval);
    tick.set_missed_tick_behavior(tokio::time::MissedTickBehavior::Delay);
    loop {
        tokio::select! {
            _ = tick.tick() => {}
            _ = shared.sync_now.notified() => {}
            _ = stop.changed() => break,
        }
        if stopped(&stop) {
            break;
        }
        if let Err(e) = pull_round(&shared).await {
            tracing::debug!(error = %e, "pull round incomplete");
        }
    }
}

/// Asks every peer for its heads and fetches what this node lacks. Returns the number of
/// records appended.
pub async fn pull_round(shared: &Arc<Shared>) -> NodeResult<usize> {
    let replies = shared
        .session
        .get(shared.keys.all_heads())
        .consolidation(ConsolidationMode::None)
        .timeout(QUERY_TIMEOUT)
        .await
        .map_err(zerr)?;
    let mut peers: Vec<(LabId, Heads)> = Vec::new();
    while let Ok(reply) = replies.recv_async().await {
        let Ok(sample) = reply.result() else { continue };
        let (Some(node), Some(heads)) = (
            shared.keys.node_of(sample.key_expr().as_str()),
            sync::decode_heads(&sample.payload().to_bytes()),
        ) else {
            continue;
        };
        if node != shared.me {
            peers.push((node, heads));
        }
    }
    // For each lab, the peer with the highest head (ties: the smallest node id).
    let mut best: BTreeMap<LabId, (u64, LabId)> = BTreeMap::new();
    for (node, heads) in &peers {
        for (lab, (seq, _)) in heads {
            let e = best.entry(*lab).or_insert((*seq, *node));
            if *seq > e.0 {
                *e = (*seq, *node);
            }
        }
    }
    let mut appended = 0;
    for (lab, (peer_seq, node)) in best {
        loop {
            let next = {
                let st = shared.state.lock().map_err(|_| NodeError::Poisoned)?;
                st.ledger.feed(&lab).map_or(0, |f| f.next_seq())
            };
            if next > peer_seq {
                break;
            }
            let got = fetch_range(
                shared,
                &node,
                &lab,
                next,
                (peer_seq + 1).min(next + MAX_RANGE),
            )
            .await?;
            appended += got;
            if got == 0 {
                break;
            }
        }
    }
    Ok(appended)
}

/// Fetches `from..to` of `lab` from `node`. Reply chunks are gathered into windows of
/// `WINDOW` chunks; each window is ingested with `ingest_chunks` (each chunk its own durable
/// transaction, overlapped with the preparation of the next) while the next window arrives,
/// and windows are ingested in order. The ledger lock is held only while a window is
/// processed, never while waiting on the network.
async fn fetch_range(
    shared: &Arc<Shared>,
    node: &LabId,
    lab: &LabId,
    from: u64,
    to: u64,
) -> NodeResult<usize> {
    const WINDOW: usize = 4;
    let replies = shared
        .session
        .get(shared.keys.feed(node, lab, from, to))
        .consolidation(ConsolidationMode::None)
        .timeout(QUERY_TIMEOUT)
        .await
        .map_err(zerr)?;
    let mut appended = 0;
    let (mut window, mut held) = (Vec::new(), Vec::new());
    let mut in_flight: Option<JoinHandle<NodeResult<usize>>> = None;
    loop {
        let reply = replies.recv_async().await;
        let mut done = reply.is_err();
        if let Ok(Ok(sample)) = reply.as_ref().map(|r| r.result()) {
            // A reply is held against the budget until ingested; past it, the rest of the
            // range waits for the next round.
            let payload = sample.payload();
            match shared.budget.take(payload.len()) {
                Some(h) => {
                    let recs = sync::decode_chunk(&payload.to_bytes());
                    if !recs.is_empty() {
                        window.push(recs);
                        held.push(h);
                    }
                }
                None => done = true,
            }
        }
        if !done && window.len() < WINDOW {
            continue;
        }
        if let Some(h) = in_flight.take() {
            appended += h.await??;
        }
        if !window.is_empty() {
            let (s, w) = (shared.clone(), std::mem::take(&mut window));
            let h = std::mem::take(&mut held);
            in_flight = Some(tokio::spawn(async move {
                let reports = super::ingest_chunks(&s, w).await;
                drop(h);
                Ok(reports?.iter().map(|r| r.appended.len()).sum())
            }));
        }
        if done {
            break;
        }
    }
    if let Some(h) = in_flight {
        appended += h.await??;
    }
    Ok(appended)
}
