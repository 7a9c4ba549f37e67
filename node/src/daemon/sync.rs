//! Zenoh wiring (DESIGN §5): live push, the `heads`/`feed`/`board` queryables, liveliness,
//! and the pull rounds that make every node converge whatever the live push lost.
//!
//! Correctness rests on the pull: at start, on every liveliness change and every sync
//! interval, the node asks all peers for their heads and fetches each range it lacks. A
//! heads answer is a claim anyone on the network can make, so claims are ranked (admitted
//! labs' nodes first, then the highest), checked against what the peer then serves, and a
//! peer that fails its claim is demoted and the next one tried: one honest peer among any
//! number of liars is enough. Nothing depends on Zenoh storages or caches.

// Parses input a peer, a web page or a file controls: no index or slice may panic.
#![deny(clippy::indexing_slicing, clippy::string_slice)]

use std::collections::BTreeMap;
use std::sync::Arc;
use std::time::Duration;

use tokio::time::Instant;

use rb2_protocol::body::Canonical;
use rb2_protocol::feed::FeedValidator;
use rb2_protocol::ids::{LabId, RecordId};
use rb2_protocol::record::SignedRecord;
use tokio::sync::{mpsc, watch};
use tokio::task::JoinHandle;

use super::Shared;
use super::transport::{Ask, Payload, Replies, Reply, Transport};
use crate::error::{NodeError, NodeResult};
use rb2_protocol::sync::{self, Heads, MAX_CHUNK, MAX_RANGE};
use rb2_store::budget::Held;

/// Live records buffered between the subscriber and the ingest loop; beyond it, or beyond
/// the node's byte budget for records not yet accepted, records are dropped (and fetched by
/// the next pull round).
const LIVE_QUEUE: usize = 65_536;
/// Records ingested per chunk from the live queue.
const LIVE_BATCH: usize = 1024;

/// Pushes one record to every subscriber.
pub async fn publish<N: Transport>(shared: &Shared<N>, rec: &SignedRecord) {
    let h = rec.header();
    shared
        .transport
        .publish_record(&h.lab, h.seq, rec.bytes().to_vec())
        .await;
}

/// Pushes one equivocation proof to every subscriber.
pub async fn publish_proof<N: Transport>(
    shared: &Shared<N>,
    proof: &rb2_protocol::body::EquivocationProof,
) {
    shared.transport.publish_proof(proof.to_bytes()).await;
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
    let s = &shared.transport.session;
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

    // Live proofs: few and small in number, each verified before anything else is done;
    // queued ones hold their bytes in the budget for unverified input, like live records.
    let (ptx, prx) = mpsc::channel::<(Vec<u8>, Held)>(PROOF_QUEUE);
    let proof_budget = shared.budget.clone();
    let proof_sub = s
        .declare_subscriber(shared.keys.proof())
        .callback(move |sample| {
            let payload = sample.payload();
            if payload.len() <= MAX_PROOF_BYTES
                && let Some(held) = proof_budget.take(payload.len())
            {
                let _ = ptx.try_send((payload.to_bytes().into_owned(), held));
            }
        })
        .await
        .map_err(zerr)?;
    tasks.push(tokio::spawn(proof_loop(
        shared.clone(),
        prx,
        stop.clone(),
        proof_sub,
    )));

    // Queryables.
    let proofs_q = s
        .declare_queryable(shared.keys.proofs_of(&me))
        .await
        .map_err(zerr)?;
    tasks.push(tokio::spawn(serve_proofs(
        shared.clone(),
        proofs_q,
        stop.clone(),
    )));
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
        if let Err(e) = super::ingest(&shared, batch, "live push").await {
            tracing::error!(error = %e, "ingest failed");
        }
        // The batch is accepted or refused: its bytes leave the budget.
        drop(held);
        if stopped(&stop) {
            break;
        }
    }
}

/// Live proofs queued for verification; more are dropped (pull rounds fetch them).
const PROOF_QUEUE: usize = 64;
/// Largest proof accepted live: two envelopes of the largest record and a key.
pub(crate) const MAX_PROOF_BYTES: usize = 2
    * (rb2_protocol::record::HEADER_LEN
        + rb2_protocol::record::MAX_BODY
        + rb2_protocol::record::SIGNATURE_LEN
        + 4)
    + 64;
/// Largest proofs reply read in a pull round.
const MAX_PROOFS_REPLY: usize = 64 << 20;

async fn proof_loop(
    shared: Arc<Shared>,
    mut rx: mpsc::Receiver<(Vec<u8>, Held)>,
    mut stop: watch::Receiver<bool>,
    _sub: zenoh::pubsub::Subscriber<()>,
) {
    loop {
        let (bytes, _held) = tokio::select! {
            r = rx.recv() => match r { Some(r) => r, None => break },
            _ = stop.changed() => break,
        };
        if let Err(e) = super::accept_proofs(&shared, vec![bytes], "live push").await {
            tracing::error!(error = %e, "storing a proof failed");
        }
    }
}

/// Answers with every proof this node holds (one chunk; `sync::encode_chunk`).
async fn serve_proofs(shared: Arc<Shared>, q: QueryRx, mut stop: watch::Receiver<bool>) {
    loop {
        let query = tokio::select! {
            r = q.recv_async() => match r { Ok(q) => q, Err(_) => break },
            _ = stop.changed() => break,
        };
        let reply = match proofs_reply(&shared.store) {
            Ok(p) => p,
            Err(e) => {
                tracing::error!(error = %e, "cannot read the proofs");
                continue;
            }
        };
        let key = shared.keys.proofs_of(&shared.me);
        if let Err(e) = query.reply(key, reply).await {
            tracing::debug!(error = %e, "proofs reply failed");
        }
    }
}

/// The proofs reply: every proof in `store`, in one chunk.
pub fn proofs_reply(store: &rb2_store::db::Store) -> Result<Vec<u8>, rb2_store::db::StoreError> {
    let bytes: Vec<Vec<u8>> = store.proofs()?.iter().map(|p| p.to_bytes()).collect();
    Ok(sync::encode_chunk(&bytes))
}

/// The heads reply of a node whose ledger is `ledger`.
pub fn heads_reply(ledger: &rb2_store::ledger::Ledger) -> Vec<u8> {
    sync::encode_heads(&ledger.heads())
}

/// The range a feed query for `from..to` is answered with: at most `MAX_RANGE` records.
pub fn feed_window(from: u64, to: u64) -> (u64, u64) {
    (from, to.min(from.saturating_add(MAX_RANGE)))
}

/// The next reply chunk of a feed query for `lab` from `*at` up to `to` (at most
/// `MAX_CHUNK` bytes), moving `*at` past it; `None` when the store holds nothing more.
pub fn feed_chunk(
    store: &rb2_store::db::Store,
    lab: &LabId,
    at: &mut u64,
    to: u64,
) -> Result<Option<Vec<u8>>, rb2_store::db::StoreError> {
    if *at >= to {
        return Ok(None);
    }
    let recs = store.range(lab, *at, to, MAX_CHUNK)?;
    if recs.is_empty() {
        return Ok(None);
    }
    *at += recs.len() as u64;
    Ok(Some(sync::encode_chunk(&recs)))
}

/// Asks every peer for the proofs it holds and takes those new here (each verified).
pub(crate) async fn pull_proofs<N: Transport>(shared: &Arc<Shared<N>>) -> NodeResult<()> {
    // Held proofs wait for verification in the budget for unverified input.
    let answers = ask_peers(shared, Ask::Proofs, MAX_PROOFS_REPLY, |bytes| {
        let held = shared.budget.take(bytes.len())?;
        let raw = sync::decode_chunk(bytes);
        (!raw.is_empty()).then_some((raw, held))
    })
    .await?;
    for (node, (raw, _held)) in answers {
        super::accept_proofs(shared, raw, &format!("peer {}", node.short())).await?;
    }
    Ok(())
}

/// Asks every peer one per-node query (`node/*/...`) and returns each other node's answer
/// as `decode` reads it (answers it refuses are dropped): at most `MAX_HEADS_ANSWERS`, none
/// over `max_bytes` (checked before the payload is copied out of zenoh's buffers), each
/// decoded as it arrives. Nothing in an answer is trusted yet.
async fn ask_peers<N: Transport, T>(
    shared: &Arc<Shared<N>>,
    ask: Ask,
    max_bytes: usize,
    decode: impl Fn(&[u8]) -> Option<T>,
) -> NodeResult<Vec<(LabId, T)>> {
    let mut replies = shared.transport.ask_peers(ask).await?;
    let mut answers = Vec::new();
    let mut read = 0;
    while let Some(reply) = replies.next().await {
        read += 1;
        if read > MAX_HEADS_ANSWERS {
            break;
        }
        let Reply::Data { node, payload } = reply else {
            continue;
        };
        let Some(node) = node else {
            continue;
        };
        if node == shared.me || payload.len() > max_bytes {
            continue;
        }
        if let Some(answer) = decode(&payload.bytes()) {
            answers.push((node, answer));
        }
    }
    Ok(answers)
}

type QueryRx = zenoh::query::Queryable<zenoh::handlers::FifoChannelHandler<zenoh::query::Query>>;

async fn serve_heads(shared: Arc<Shared>, q: QueryRx, mut stop: watch::Receiver<bool>) {
    loop {
        let query = tokio::select! {
            r = q.recv_async() => match r { Ok(q) => q, Err(_) => break },
            _ = stop.changed() => break,
        };
        let heads = match shared.state.lock() {
            Ok(st) => heads_reply(&st.ledger),
            Err(_) => break,
        };
        let key = shared.keys.heads_of(&shared.me);
        if let Err(e) = query.reply(key, heads).await {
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
            .unwrap_or(u64::MAX);
        let (mut at, to) = feed_window(from, to);
        // Reply in chunks of at most MAX_CHUNK bytes.
        loop {
            let chunk = match feed_chunk(&shared.store, &lab, &mut at, to) {
                Ok(Some(c)) => c,
                Ok(None) => break,
                Err(e) => {
                    let _ = query.reply_err(e.to_string()).await;
                    break;
                }
            };
            if query.reply(key.clone(), chunk).await.is_err() {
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
        // A query with a nonce gets the reply signed with this lab's key, bound to that
        // nonce: askers count a node only if it is who it says it is.
        let nonce = query
            .parameters()
            .get("nonce")
            .filter(|n| n.len() <= rb2_protocol::board::MAX_NONCE)
            .map(|n| n.as_bytes().to_vec());
        let block = match (&nonce, shared.state.lock()) {
            (Some(n), Ok(st)) => Some(st.sign_board_reply(n, &payload)),
            _ => None,
        };
        let key = shared.keys.board_of(&shared.me, &task);
        let reply = query.reply(key, payload);
        let sent = match block {
            Some(b) => reply.attachment(b).await,
            None => reply.await,
        };
        if let Err(e) = sent {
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
        shared.rejections.flush_if_due();
        // Side by side: a peer that holds the proofs query until it times out must not
        // delay catching up on records.
        let (proofs, records) = tokio::join!(pull_proofs(&shared), pull_round(&shared));
        if let Err(e) = proofs {
            tracing::debug!(error = %e, "proof round incomplete");
        }
        match records {
            Ok(0) => {}
            Ok(n) => tracing::info!(records = n, "pull round: caught up from peers"),
            Err(e) => tracing::debug!(error = %e, "pull round incomplete"),
        }
    }
}

/// How long a peer that did not serve a head it claimed is passed over by pull rounds.
const DEMOTION: Duration = Duration::from_secs(60);
/// Peers tried for one lab in one round (admitted labs' nodes first, so any number of
/// made-up node ids cannot crowd out an honest one).
const TRIES_PER_LAB: usize = 8;
/// Heads answers read in one round, and the largest heads document read.
const MAX_HEADS_ANSWERS: usize = 1024;
const MAX_HEADS_BYTES: usize = 16 << 20;

/// One peer's claim about one lab's feed: it holds up to `seq`, whose record is `id`.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct Claim {
    pub node: LabId,
    pub seq: u64,
    pub id: RecordId,
}

/// Which peers to ask for each lab, in order: nothing a peer claims is believed, so every
/// claim ahead of this node is a candidate; peers demoted for a claim they did not serve are
/// left out; the nodes of admitted labs come before made-up node ids, then higher claims
/// first. A node that answered twice counts once, with its highest claim. A claim at or past
/// the fork of a lab this node holds frozen (`fork_at`) is no candidate: nothing there is
/// taken, and a peer that has not learnt of the fork yet is not demoted for it.
pub fn plan(
    answers: &[(LabId, Heads)],
    admitted: impl Fn(&LabId) -> bool,
    demoted: impl Fn(&LabId) -> bool,
    next: impl Fn(&LabId) -> u64,
    fork_at: impl Fn(&LabId) -> Option<u64>,
) -> BTreeMap<LabId, Vec<Claim>> {
    let mut best: BTreeMap<(LabId, LabId), (u64, RecordId)> = BTreeMap::new();
    for (node, heads) in answers {
        if demoted(node) {
            continue;
        }
        for (lab, (seq, id)) in heads {
            if *seq < next(lab) || fork_at(lab).is_some_and(|f| *seq >= f) {
                continue;
            }
            let e = best.entry((*lab, *node)).or_insert((*seq, *id));
            if *seq > e.0 {
                *e = (*seq, *id);
            }
        }
    }
    let mut out: BTreeMap<LabId, Vec<Claim>> = BTreeMap::new();
    for ((lab, node), (seq, id)) in best {
        out.entry(lab).or_default().push(Claim { node, seq, id });
    }
    for claims in out.values_mut() {
        claims.sort_by_key(|c| (!admitted(&c.node), std::cmp::Reverse(c.seq), c.node));
        claims.truncate(TRIES_PER_LAB);
    }
    out
}

/// Claims of a record at a seq this node already holds under another id: a fork of that
/// lab's feed, which this node can only learn of by fetching that one record, since
/// [`plan`] never asks for a seq this node holds (a lab that sent one record to some nodes
/// and another to the rest would otherwise split the federation for ever, each part
/// holding its own side and none the proof). One claim per lab, admitted labs' nodes
/// first; demoted peers and labs already frozen are left out.
pub fn forks(
    answers: &[(LabId, Heads)],
    admitted: impl Fn(&LabId) -> bool,
    demoted: impl Fn(&LabId) -> bool,
    held: impl Fn(&LabId, u64) -> Option<RecordId>,
    frozen: impl Fn(&LabId) -> bool,
) -> BTreeMap<LabId, Claim> {
    let mut out: BTreeMap<LabId, Claim> = BTreeMap::new();
    for (node, heads) in answers {
        if demoted(node) {
            continue;
        }
        for (lab, (seq, id)) in heads {
            if frozen(lab) || held(lab, *seq).is_none_or(|h| h == *id) {
                continue;
            }
            let claim = Claim {
                node: *node,
                seq: *seq,
                id: *id,
            };
            let rank = |c: &Claim| (!admitted(&c.node), c.node);
            match out.get(lab) {
                Some(c) if rank(c) <= rank(&claim) => {}
                _ => {
                    out.insert(*lab, claim);
                }
            }
        }
    }
    out
}

/// Asks every peer for its heads and fetches what this node lacks, checking each claim
/// against what the peer actually serves: a peer that does not bring this node up to the
/// head it claimed is demoted for a while and the next candidate is tried. Returns the
/// number of records appended.
pub async fn pull_round<N: Transport>(shared: &Arc<Shared<N>>) -> NodeResult<usize> {
    let answers: Vec<(LabId, Heads)> =
        ask_peers(shared, Ask::Heads, MAX_HEADS_BYTES, sync::decode_heads).await?;
    let now = Instant::now();
    let (plan, forks) = {
        let st = shared.state.lock().map_err(|_| NodeError::Poisoned)?;
        let mut demoted = shared.demoted.lock().map_err(|_| NodeError::Poisoned)?;
        demoted.retain(|_, until| *until > now);
        shared
            .ops
            .peers_answered(&answers, |n| st.ledger.feed(n).is_some());
        let forks = forks(
            &answers,
            |n| st.ledger.feed(n).is_some(),
            |n| demoted.contains_key(n),
            |l, seq| st.ledger.feed(l).and_then(|f| f.id_at(seq)),
            |l| st.ledger.feed(l).is_some_and(|f| f.frozen().is_some()),
        );
        let plan = plan(
            &answers,
            |n| st.ledger.feed(n).is_some(),
            |n| demoted.contains_key(n),
            |l| st.ledger.feed(l).map_or(0, FeedValidator::next_seq),
            |l| st.ledger.feed(l).and_then(|f| f.frozen().map(|e| e.seq)),
        );
        (plan, forks)
    };
    // The other side of each fork seen in the heads: ingesting it proves the equivocation.
    for (lab, claim) in forks {
        let to = claim.seq.saturating_add(1);
        if let Err(e) = fetch_range(shared, &claim.node, &lab, claim.seq, to).await {
            tracing::debug!(peer = %claim.node.short(), lab = %lab.short(), error = %e, "fork fetch failed");
        }
    }
    // In passes: every lab's best candidate first, all labs at once, so a liar that holds
    // its queries until they time out delays the round, not the honest peers' records.
    let mut appended = 0;
    let mut plan: Vec<(LabId, std::vec::IntoIter<Claim>)> = plan
        .into_iter()
        .map(|(lab, claims)| (lab, claims.into_iter()))
        .collect();
    loop {
        let mut pass = tokio::task::JoinSet::new();
        for (lab, claims) in &mut plan {
            let Some(claim) = claims.next() else { continue };
            let (shared, lab) = (shared.clone(), *lab);
            pass.spawn(async move { try_claim(&shared, &lab, claim, now).await });
        }
        if pass.is_empty() {
            break;
        }
        let mut cut = false;
        while let Some(r) = pass.join_next().await {
            let (got, was_cut) = r??;
            appended += got;
            cut |= was_cut;
        }
        if cut {
            // Out of budget for replies: the rest waits for the next round.
            break;
        }
    }
    super::own_feed::after_round(shared, &answers)?;
    Ok(appended)
}

/// Fetches what `claim` says its peer has of `lab`, and demotes the peer if it did not
/// bring this node up to the claimed head. Returns the records appended, and whether the
/// reply budget cut the fetch short (then the claim is not judged).
async fn try_claim<N: Transport>(
    shared: &Arc<Shared<N>>,
    lab: &LabId,
    claim: Claim,
    now: Instant,
) -> NodeResult<(usize, bool)> {
    if next_of(shared, lab)? > claim.seq {
        return Ok((0, false));
    }
    let (got, cut) = match fetch_up_to(shared, lab, &claim).await {
        Ok(r) => r,
        Err(e) => {
            tracing::debug!(peer = %claim.node.short(), lab = %lab.short(), error = %e, "fetch failed");
            (0, false)
        }
    };
    if cut {
        return Ok((got, true));
    }
    let (next, id) = position_at(shared, lab, claim.seq)?;
    if next <= claim.seq || id != Some(claim.id) {
        tracing::info!(
            peer = %claim.node.short(), lab = %lab.short(), claimed = claim.seq, reached = next,
            "peer did not serve the head it claimed; demoted, trying the next"
        );
        shared
            .demoted
            .lock()
            .map_err(|_| NodeError::Poisoned)?
            .insert(claim.node, now + DEMOTION);
    }
    Ok((got, false))
}

/// The next seq this node expects of `lab`, and the id it holds at `seq`.
fn position_at<N>(
    shared: &Shared<N>,
    lab: &LabId,
    seq: u64,
) -> NodeResult<(u64, Option<RecordId>)> {
    let st = shared.state.lock().map_err(|_| NodeError::Poisoned)?;
    let feed = st.ledger.feed(lab);
    Ok((
        feed.map_or(0, FeedValidator::next_seq),
        feed.and_then(|f| f.id_at(seq)),
    ))
}

fn next_of<N>(shared: &Shared<N>, lab: &LabId) -> NodeResult<u64> {
    Ok(position_at(shared, lab, 0)?.0)
}

/// Fetches `lab` from `claim.node` in ranges until this node is past the claimed seq or the
/// peer serves nothing more. Returns the records appended and whether the budget cut it.
async fn fetch_up_to<N: Transport>(
    shared: &Arc<Shared<N>>,
    lab: &LabId,
    claim: &Claim,
) -> NodeResult<(usize, bool)> {
    let mut appended = 0;
    loop {
        let next = next_of(shared, lab)?;
        if next > claim.seq {
            return Ok((appended, false));
        }
        let to = claim
            .seq
            .saturating_add(1)
            .min(next.saturating_add(MAX_RANGE));
        let (got, cut) = fetch_range(shared, &claim.node, lab, next, to).await?;
        appended += got;
        if got == 0 || cut {
            return Ok((appended, cut));
        }
    }
}

/// Fetches `from..to` of `lab` from `node`. Reply chunks are gathered into windows of
/// `WINDOW` chunks; each window is ingested with `ingest_chunks` (each chunk its own durable
/// transaction, overlapped with the preparation of the next) while the next window arrives,
/// and windows are ingested in order. The ledger lock is held only while a window is
/// processed, never while waiting on the network.
async fn fetch_range<N: Transport>(
    shared: &Arc<Shared<N>>,
    node: &LabId,
    lab: &LabId,
    from: u64,
    to: u64,
) -> NodeResult<(usize, bool)> {
    const WINDOW: usize = 4;
    let mut replies = shared.transport.fetch(node, lab, from, to).await?;
    let (mut appended, mut cut) = (0, false);
    let (mut window, mut held) = (Vec::new(), Vec::new());
    let mut in_flight: Option<JoinHandle<NodeResult<usize>>> = None;
    loop {
        let reply = replies.next().await;
        let mut done = reply.is_none();
        if let Some(Reply::Data { payload, .. }) = &reply {
            // A reply is held against the budget until ingested; past it, the rest of the
            // range waits for the next round.
            match shared.budget.take(payload.len()) {
                Some(h) => {
                    let recs = sync::decode_chunk(&payload.bytes());
                    if !recs.is_empty() {
                        window.push(recs);
                        held.push(h);
                    }
                }
                None => (done, cut) = (true, true),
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
            let origin = format!("peer {}", node.short());
            in_flight = Some(tokio::spawn(async move {
                let reports = super::ingest_chunks(&s, w, &origin).await;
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
    Ok((appended, cut))
}

#[cfg(test)]
#[allow(clippy::indexing_slicing)]
mod tests {
    use super::*;

    #[test]
    fn honest_admitted_peers_are_asked_before_any_number_of_liars() {
        let lab = LabId([1; 32]);
        let honest = LabId([2; 32]);
        let id = RecordId([9; 32]);
        let mut answers: Vec<(LabId, Heads)> = (10..40u8)
            .map(|n| {
                (
                    LabId([n; 32]),
                    Heads::from([(lab, (u64::MAX - u64::from(n), id))]),
                )
            })
            .collect();
        answers.push((honest, Heads::from([(lab, (500, id))])));
        // The same node answering twice counts once, with its highest claim.
        answers.push((honest, Heads::from([(lab, (400, id))])));
        let demoted = LabId([10; 32]);
        let plan = plan(
            &answers,
            |n| *n == honest,
            |n| *n == demoted,
            |_| 100,
            |_| None,
        );
        let claims = &plan[&lab];
        assert_eq!(claims.len(), TRIES_PER_LAB);
        assert_eq!(
            claims[0],
            Claim {
                node: honest,
                seq: 500,
                id
            }
        );
        assert!(claims.iter().all(|c| c.node != demoted));
        assert!(claims[1..].windows(2).all(|w| w[0].seq >= w[1].seq));
        // Nothing is planned for a lab this node is already past.
        let plan2 = super::plan(&answers[30..], |_| true, |_| false, |_| 501, |_| None);
        assert!(plan2.is_empty());
        // Nor at or past the fork of a lab this node holds frozen: nothing there is taken.
        let frozen = super::plan(&answers, |_| true, |_| false, |_| 100, |_| Some(400));
        assert!(frozen.is_empty());
        // (A node's claim below the fork still counts, though it claimed more elsewhere.)
        let lower = super::plan(&answers, |_| true, |_| false, |_| 100, |_| Some(500));
        assert_eq!(lower[&lab].len(), 1);
        assert_eq!(lower[&lab][0].seq, 400);
        let below = super::plan(&answers, |_| true, |_| false, |_| 100, |_| Some(501));
        assert_eq!(below[&lab][0].seq, 500);
    }

    #[test]
    fn a_fork_at_a_held_seq_is_fetched_from_one_peer_and_a_frozen_lab_is_left_alone() {
        let (lab, other) = (LabId([1; 32]), LabId([3; 32]));
        let (mine, theirs) = (RecordId([7; 32]), RecordId([8; 32]));
        let (admitted, stranger) = (LabId([20; 32]), LabId([10; 32]));
        let answers = vec![
            (stranger, Heads::from([(lab, (5, theirs))])),
            (
                admitted,
                Heads::from([(lab, (5, theirs)), (other, (2, mine))]),
            ),
        ];
        let held = |l: &LabId, seq: u64| ((*l == lab && seq == 5) || *l == other).then_some(mine);
        let found = forks(&answers, |n| *n == admitted, |_| false, held, |_| false);
        assert_eq!(found.len(), 1, "the same id at a held seq is no fork");
        assert_eq!(found[&lab].node, admitted, "admitted labs' nodes first");
        assert_eq!(found[&lab].seq, 5);
        assert!(forks(&answers, |n| *n == admitted, |_| false, held, |_| true).is_empty());
        // Not held at all: the ordinary plan fetches it.
        assert!(forks(&answers, |_| true, |_| false, |_, _| None, |_| false).is_empty());
    }
}
