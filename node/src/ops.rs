//! What an operator watches: `GET /healthz` and Prometheus-format `GET /metrics` on the
//! public surface, and the admin `GET /api/status` that `rb2 status --dir LAB` prints.
//!
//! Everything is read at the moment it is asked for ([`status`]) from what the daemon
//! already keeps — the store, the ledger, the byte budget, the rejection log — plus the two
//! things only this module records: each board derivation's time ([`Ops::derived`]) and
//! what the peers claimed in the last heads round ([`Ops::peers_answered`]). A peer's claim
//! is not believed by sync; here it only says how far behind this node *may* be: the lag of
//! a feed counts claims of admitted labs' nodes only, so a made-up node id cannot inflate it.

use std::collections::BTreeMap;
use std::sync::Mutex;
use std::sync::atomic::{AtomicU64, Ordering};
use std::time::{Duration, Instant};

use prometheus_client::encoding::text::encode;
use prometheus_client::metrics::counter::Counter;
use prometheus_client::metrics::family::Family;
use prometheus_client::metrics::gauge::Gauge;
use prometheus_client::registry::Registry;
use rb2_protocol::ids::LabId;
use rb2_protocol::sync::Heads;
use serde::{Deserialize, Serialize};

use crate::daemon::Shared;
use crate::daemon::rejections::RecentRejection;

/// Counters and the last peer view, in [`Shared`].
#[derive(Default)]
pub struct Ops {
    derivations: AtomicU64,
    last_derivation_us: AtomicU64,
    derivation_us_sum: AtomicU64,
    peers: Mutex<PeerView>,
}

#[derive(Default)]
struct PeerView {
    at: Option<Instant>,
    /// The nodes that answered the last heads round: (node, admitted, feeds claimed).
    nodes: Vec<(LabId, bool, usize)>,
    /// Per lab, the highest seq an admitted lab's node claimed in that round.
    claimed: BTreeMap<LabId, u64>,
}

impl Ops {
    /// A board derivation took `took`.
    pub fn derived(&self, took: Duration) {
        let us = u64::try_from(took.as_micros()).unwrap_or(u64::MAX);
        self.derivations.fetch_add(1, Ordering::Relaxed);
        self.last_derivation_us.store(us, Ordering::Relaxed);
        self.derivation_us_sum.fetch_add(us, Ordering::Relaxed);
    }

    /// The heads round's answers (at most the round's cap of them); `admitted` says which
    /// node ids are labs this node holds a feed of.
    pub fn peers_answered(&self, answers: &[(LabId, Heads)], admitted: impl Fn(&LabId) -> bool) {
        let mut view = PeerView {
            at: Some(Instant::now()),
            ..PeerView::default()
        };
        for (node, heads) in answers {
            let ok = admitted(node);
            view.nodes.push((*node, ok, heads.len()));
            if ok {
                for (lab, (seq, _)) in heads {
                    if admitted(lab) {
                        let e = view.claimed.entry(*lab).or_insert(*seq);
                        *e = (*e).max(*seq);
                    }
                }
            }
        }
        view.nodes.sort();
        view.nodes.dedup_by_key(|(n, _, _)| *n);
        if let Ok(mut v) = self.peers.lock() {
            *v = view;
        }
    }
}

/// A node's state as `/api/status` gives it and `rb2 status` prints it.
#[derive(Debug, Clone, Serialize, Deserialize)]
pub struct Status {
    /// This node's lab id (all zero for a keyless mirror or sync client).
    pub lab: String,
    /// Records in the store (every feed, evidence included).
    pub records: u64,
    pub board: BoardStatus,
    /// The nodes that answered the last heads round.
    pub peers: Vec<PeerStatus>,
    /// Milliseconds since that round, if there was one.
    pub peers_seen_ms_ago: Option<u64>,
    /// Zenoh sessions this node holds open (peers and routers).
    pub zenoh_links: usize,
    pub feeds: Vec<FeedStatus>,
    /// Bytes held of records not accepted yet (live queue, fetched replies, gap buffer).
    pub unverified_bytes: u64,
    pub unverified_budget_bytes: u64,
    /// Rejections per reason since the node started.
    pub rejections: BTreeMap<String, u64>,
    /// The last ones in full, oldest first.
    pub recent_rejections: Vec<RecentRejection>,
}

#[derive(Debug, Clone, Serialize, Deserialize)]
pub struct BoardStatus {
    pub ready: bool,
    pub digest: Option<String>,
    pub derivations: u64,
    pub last_derivation_ms: f64,
    pub derivation_seconds_total: f64,
}

#[derive(Debug, Clone, Serialize, Deserialize)]
pub struct PeerStatus {
    pub node: String,
    /// The node id is a lab this node holds a feed of.
    pub admitted: bool,
    pub feeds_claimed: usize,
}

#[derive(Debug, Clone, Serialize, Deserialize)]
pub struct FeedStatus {
    pub lab: String,
    pub name: Option<String>,
    /// The highest seq held, and the one that counts (a late revocation's evidence after it).
    pub head: Option<u64>,
    pub counted_head: Option<u64>,
    /// The highest seq an admitted peer claimed in the last round.
    pub peer_head: Option<u64>,
    /// Records the peers claim that this node does not hold yet.
    pub lag: u64,
    pub frozen: bool,
}

/// Why the node is not healthy.
#[derive(Debug, thiserror::Error)]
pub enum Unhealthy {
    #[error("the store cannot be read: {0}")]
    Store(String),
    #[error("the node's state lock is poisoned")]
    Poisoned,
}

/// What `GET /healthz` answers: cheap enough to poll (no Zenoh or feed walk).
#[derive(Debug, Clone, Copy)]
pub struct Health {
    pub records: u64,
    pub board_ready: bool,
}

/// Whether the store and the state can be read, and whether the first board is derived.
pub fn health(shared: &Shared) -> Result<Health, Unhealthy> {
    let records = shared
        .store
        .len()
        .map_err(|e| Unhealthy::Store(e.to_string()))?;
    drop(shared.state.lock().map_err(|_| Unhealthy::Poisoned)?);
    let board_ready = shared
        .board
        .read()
        .map_err(|_| Unhealthy::Poisoned)?
        .board
        .is_some();
    Ok(Health {
        records,
        board_ready,
    })
}

/// The node's state now.
pub async fn status(shared: &Shared) -> Result<Status, Unhealthy> {
    let records = shared
        .store
        .len()
        .map_err(|e| Unhealthy::Store(e.to_string()))?;
    let (view_at, nodes, claimed) = {
        let v = shared.ops.peers.lock().map_err(|_| Unhealthy::Poisoned)?;
        (v.at, v.nodes.clone(), v.claimed.clone())
    };
    let (feeds, pending, gap_limit) = {
        let st = shared.state.lock().map_err(|_| Unhealthy::Poisoned)?;
        let feeds: Vec<FeedStatus> = st
            .ledger
            .feeds()
            .map(|f| {
                let lab = f.lab();
                let head = f.head().map(|(s, _)| s);
                let peer_head = claimed.get(&lab).copied();
                let next = head.map_or(0, |h| h + 1);
                FeedStatus {
                    lab: lab.to_hex(),
                    name: f.cert().map(|c| c.lab_name.clone()),
                    head,
                    counted_head: f.counted_head().map(|(s, _)| s),
                    peer_head,
                    lag: peer_head.map_or(0, |p| (p + 1).saturating_sub(next)),
                    frozen: f.frozen().is_some(),
                }
            })
            .collect();
        (feeds, st.ledger.pending_bytes(), st.ledger.budget_limit())
    };
    let board = {
        let b = shared.board.read().map_err(|_| Unhealthy::Poisoned)?;
        BoardStatus {
            ready: b.board.is_some(),
            digest: b.board.as_ref().map(|_| b.digest.clone()),
            derivations: shared.ops.derivations.load(Ordering::Relaxed),
            last_derivation_ms: shared.ops.last_derivation_us.load(Ordering::Relaxed) as f64 / 1e3,
            derivation_seconds_total: shared.ops.derivation_us_sum.load(Ordering::Relaxed) as f64
                / 1e6,
        }
    };
    let info = shared.transport.session.info();
    let zenoh_links = info.peers_zid().await.count() + info.routers_zid().await.count();
    Ok(Status {
        lab: shared.me.to_hex(),
        records,
        board,
        peers: nodes
            .into_iter()
            .map(|(n, admitted, feeds_claimed)| PeerStatus {
                node: n.to_hex(),
                admitted,
                feeds_claimed,
            })
            .collect(),
        peers_seen_ms_ago: view_at
            .map(|t| u64::try_from(t.elapsed().as_millis()).unwrap_or(u64::MAX)),
        zenoh_links,
        feeds,
        unverified_bytes: (shared.budget.used() + pending) as u64,
        unverified_budget_bytes: (shared.budget.limit() + gap_limit) as u64,
        rejections: shared
            .rejections
            .totals()
            .into_iter()
            .map(|(k, n)| (k.to_string(), n))
            .collect(),
        recent_rejections: shared.rejections.recent(),
    })
}

/// The content type of [`prometheus`]'s text (the OpenMetrics text format, which Prometheus
/// scrapes natively).
pub const METRICS_CONTENT_TYPE: &str = "application/openmetrics-text; version=1.0.0; charset=utf-8";

/// `status` in the OpenMetrics text format.
pub fn prometheus(s: &Status) -> String {
    let mut reg = Registry::with_prefix("rb2");
    let gauge = |reg: &mut Registry, name: &str, help: &str, v: i64| {
        let g: Gauge = Gauge::default();
        g.set(v);
        reg.register(name, help, g);
    };
    let int = |v: u64| i64::try_from(v).unwrap_or(i64::MAX);
    gauge(&mut reg, "records", "Records in the store", int(s.records));
    gauge(
        &mut reg,
        "peers",
        "Nodes that answered the last heads round",
        int(s.peers.len() as u64),
    );
    gauge(
        &mut reg,
        "zenoh_links",
        "Zenoh sessions held open (peers and routers)",
        int(s.zenoh_links as u64),
    );
    gauge(
        &mut reg,
        "unverified_bytes",
        "Bytes held of records not accepted yet",
        int(s.unverified_bytes),
    );
    gauge(
        &mut reg,
        "unverified_budget_bytes",
        "The budget for records not accepted yet",
        int(s.unverified_budget_bytes),
    );
    gauge(
        &mut reg,
        "board_ready",
        "1 once the first board is derived",
        i64::from(s.board.ready),
    );
    let derivations: Counter = Counter::default();
    derivations.inc_by(s.board.derivations);
    reg.register("board_derivations", "Board derivations", derivations);
    let last: Gauge<f64, AtomicU64> = Gauge::default();
    last.set(s.board.last_derivation_ms / 1e3);
    reg.register(
        "board_last_derivation_seconds",
        "How long the last board derivation took",
        last,
    );
    let sum: Counter<f64, AtomicU64> = Counter::default();
    sum.inc_by(s.board.derivation_seconds_total);
    reg.register(
        "board_derivation_seconds",
        "Time spent deriving boards",
        sum,
    );
    type Labels = Vec<(&'static str, String)>;
    let head: Family<Labels, Gauge> = Family::default();
    let lag: Family<Labels, Gauge> = Family::default();
    let frozen: Family<Labels, Gauge> = Family::default();
    for f in &s.feeds {
        let l = vec![("lab", f.lab.clone())];
        head.get_or_create(&l).set(f.counted_head.map_or(-1, int));
        lag.get_or_create(&l).set(int(f.lag));
        frozen.get_or_create(&l).set(i64::from(f.frozen));
    }
    reg.register("feed_head_seq", "Each feed's counted head (-1: none)", head);
    reg.register(
        "feed_lag_records",
        "Records of each feed that admitted peers claim and this node lacks",
        lag,
    );
    reg.register(
        "feed_frozen",
        "1 when the feed is frozen by an equivocation proof",
        frozen,
    );
    let rejected: Family<Labels, Counter> = Family::default();
    for (reason, n) in &s.rejections {
        rejected
            .get_or_create(&vec![("reason", reason.clone())])
            .inc_by(*n);
    }
    reg.register("rejections", "Records rejected, by reason", rejected);
    let mut out = String::new();
    // Writing into a String cannot fail.
    let _ = encode(&mut out, &reg);
    out
}

#[cfg(test)]
mod tests {
    use super::*;
    use rb2_protocol::ids::RecordId;

    fn lab(b: u8) -> LabId {
        LabId([b; 32])
    }

    #[test]
    fn only_admitted_nodes_claims_count_towards_lag() {
        let ops = Ops::default();
        let heads = |seq: u64| -> Heads { [(lab(1), (seq, RecordId([0; 32])))].into() };
        // lab 9 is a made-up node id claiming a far head; lab 2 is an admitted lab's node.
        let answers = vec![
            (lab(9), heads(1_000_000)),
            (lab(2), heads(7)),
            (lab(2), heads(5)),
        ];
        ops.peers_answered(&answers, |l| *l != lab(9));
        let v = ops.peers.lock().unwrap();
        assert_eq!(v.claimed.get(&lab(1)), Some(&7));
        assert_eq!(v.nodes, vec![(lab(2), true, 1), (lab(9), false, 1)]);
    }
}
