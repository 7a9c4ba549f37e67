//! The lab node daemon: the store, the ledger and the Zenoh session, wired together.
//!
//! One mutex guards the ledger and the lab's own feed writer; ingest runs on the blocking
//! pool while holding it, so the in-memory state and the committed store move together.
//! Reads (feed ranges, heads) come from redb snapshots or brief locks. The board is derived
//! off the hot path, debounced, whenever a commit changed something.

mod keyexpr;
mod own_feed;
pub mod rejections;
mod sync;
pub mod transport;

#[cfg(any(test, feature = "fault-sim"))]
pub(crate) use sync::MAX_PROOF_BYTES;
pub use sync::{Claim, feed_chunk, feed_window, forks, heads_reply, plan, proofs_reply};
pub(crate) use sync::{pull_proofs, pull_round};
pub use transport::{Transport, Zenoh};

pub use keyexpr::KeyExprs;

use std::sync::{Arc, Mutex, RwLock};
use std::time::Duration;

use rb2_protocol::body::Body;
use rb2_protocol::ids::LabId;
use rb2_protocol::record::SignedRecord;
use tokio::sync::{Notify, watch};
use tokio::task::JoinHandle;

use rb2_store::admin::AdminFile;
use rb2_store::board::DerivedBoard;
use rb2_store::budget::ByteBudget;
use rb2_store::db::Store;

use crate::error::{NodeError, NodeResult};
use rb2_store::lab::{Config, LabDir, OpenedLab, State, open_lab};
use rb2_store::ledger::IngestReport;

/// Everything the node's tasks share; `T` is the network it syncs over (Zenoh, except in
/// the fault simulator, `crate::sim`).
pub struct Shared<T = Zenoh> {
    pub store: Store,
    /// Bytes held of records not accepted yet in the live queue and in fetched replies
    /// awaiting ingest (half the configured budget; the ledger's gap buffer has the other).
    pub budget: Arc<ByteBudget>,
    pub state: Mutex<State>,
    pub board: RwLock<Arc<DerivedBoard>>,
    /// The leave-one-out refits of the served board (`crate::influence`), once begun.
    pub influence: RwLock<crate::influence::InfluenceState>,
    /// Local rankings memoised across re-derivations.
    pub board_cache: Mutex<rb2_ranker::board::LocalCache>,
    /// The store's records in memory, caught up before each re-derivation.
    pub board_records: Mutex<rb2_store::board::RecordMirror>,
    pub board_dirty: Notify,
    pub sync_now: Notify,
    /// Peers that did not serve a head they claimed, passed over by pull rounds until then.
    pub demoted: Mutex<std::collections::BTreeMap<LabId, tokio::time::Instant>>,
    pub keys: KeyExprs,
    pub me: LabId,
    pub transport: T,
    /// Campaigns handed to this node, and the runner that runs them (the binary's).
    pub campaigns: crate::campaigns::Campaigns,
    /// Rate limiter of the "record rejected" warnings, and their counts.
    pub rejections: rejections::RejectionLog,
    /// Derivation times and the last peer view, for `/metrics` and `rb2 status`.
    pub ops: crate::ops::Ops,
    /// Set once the store's file failed under the node (`with_state`): why it must stop.
    pub failure: watch::Sender<Option<String>>,
}

/// A running node.
pub struct NodeHandle {
    pub shared: Arc<Shared>,
    stop: watch::Sender<bool>,
    tasks: Vec<JoinHandle<()>>,
    http_addr: Option<std::net::SocketAddr>,
    admin: AdminFile,
    dir: LabDir,
}

/// The configured admin address, refused unless it is a loopback IP address.
fn admin_address(cfg: &Config) -> NodeResult<std::net::SocketAddr> {
    let listen = &cfg.admin.listen;
    let refuse = |why: &str| NodeError::AdminAddress {
        addr: listen.clone(),
        why: why.to_owned(),
    };
    let addr: std::net::SocketAddr = listen
        .parse()
        .map_err(|e: std::net::AddrParseError| refuse(&e.to_string()))?;
    if !addr.ip().is_loopback() {
        return Err(refuse("anyone who can reach it could make the node sign"));
    }
    Ok(addr)
}

/// Binds the admin surface (loopback only), writes `node.admin` with a fresh token, and
/// starts serving it.
async fn start_admin(
    dir: &LabDir,
    cfg: &Config,
    shared: &Arc<Shared>,
    stop: &watch::Receiver<bool>,
    tasks: &mut Vec<JoinHandle<()>>,
    limits: crate::http::Limits,
) -> NodeResult<AdminFile> {
    let listen = &cfg.admin.listen;
    let addr = admin_address(cfg)?;
    let listener = tokio::net::TcpListener::bind(addr)
        .await
        .map_err(|source| NodeError::Bind {
            addr: listen.clone(),
            source,
        })?;
    let bound = listener.local_addr().map_err(|source| NodeError::Bind {
        addr: listen.clone(),
        source,
    })?;
    let file = tokio::task::block_in_place(|| AdminFile::create(dir, bound))?;
    let admin = Arc::new(crate::admin::Admin {
        shared: shared.clone(),
        file: file.clone(),
    });
    tasks.push(tokio::spawn(crate::admin::serve(
        admin,
        listener,
        stop.clone(),
        limits,
    )));
    Ok(file)
}

/// Builds the Zenoh configuration from the lab's config.
pub fn zenoh_config(cfg: &Config) -> NodeResult<zenoh::Config> {
    let mut z = zenoh::Config::default();
    let set = |z: &mut zenoh::Config, k: &str, v: String| {
        z.insert_json5(k, &v).map_err(|e| NodeError::ZenohConfig {
            key: k.to_owned(),
            value: v.clone(),
            why: e.to_string(),
        })
    };
    set(&mut z, "mode", serde_json::to_string(&cfg.zenoh.mode)?)?;
    set(
        &mut z,
        "listen/endpoints",
        serde_json::to_string(&cfg.zenoh.listen)?,
    )?;
    set(
        &mut z,
        "connect/endpoints",
        serde_json::to_string(&cfg.zenoh.connect)?,
    )?;
    set(
        &mut z,
        "scouting/multicast/enabled",
        cfg.zenoh.multicast_scouting.to_string(),
    )?;
    // Keep retrying configured peers that are not up yet (labs start in any order).
    set(&mut z, "connect/timeout_ms", "-1".into())?;
    set(&mut z, "connect/exit_on_failure", "false".into())?;
    if let Some(tls) = &cfg.zenoh.tls {
        mutual_tls(&mut z, &cfg.zenoh, tls)?;
    }
    Ok(z)
}

/// Mutual TLS on every link: only `tls/` (TLS over TCP) and `quic/` (QUIC, TLS 1.3 inside)
/// endpoints, the only protocols accepted, the federation's link CA as the one root both
/// ways, this node's certificate for both sides, and a link closed when the peer's
/// certificate expires. Zenoh's QUIC link reads the same `transport/link/tls` settings, so
/// one `[zenoh.tls]` section covers both.
fn mutual_tls(
    z: &mut zenoh::Config,
    section: &rb2_store::lab::ZenohSection,
    tls: &rb2_store::lab::TlsSection,
) -> NodeResult<()> {
    for (list, endpoints) in [("listen", &section.listen), ("connect", &section.connect)] {
        if let Some(e) = endpoints
            .iter()
            .find(|e| !e.starts_with("tls/") && !e.starts_with("quic/"))
        {
            return Err(NodeError::NotTls {
                list,
                endpoint: e.clone(),
            });
        }
    }
    for (what, path, begins) in [
        ("ca", &tls.ca, "-----BEGIN CERTIFICATE-----"),
        (
            "certificate",
            &tls.certificate,
            "-----BEGIN CERTIFICATE-----",
        ),
        ("key", &tls.key, "-----BEGIN PRIVATE KEY-----"),
    ] {
        let text = std::fs::read_to_string(path).map_err(|e| NodeError::Tls {
            what,
            path: path.clone(),
            why: e.to_string(),
        })?;
        if !text.contains(begins) {
            return Err(NodeError::Tls {
                what,
                path: path.clone(),
                why: format!("not PEM holding {begins}"),
            });
        }
    }
    let path = |p: &std::path::Path| serde_json::to_string(&p.to_string_lossy());
    let set = |z: &mut zenoh::Config, k: &str, v: String| {
        z.insert_json5(k, &v).map_err(|e| NodeError::ZenohConfig {
            key: k.to_owned(),
            value: v.clone(),
            why: e.to_string(),
        })
    };
    set(z, "transport/link/protocols", r#"["tls", "quic"]"#.into())?;
    set(z, "transport/link/tls/root_ca_certificate", path(&tls.ca)?)?;
    set(
        z,
        "transport/link/tls/listen_certificate",
        path(&tls.certificate)?,
    )?;
    set(z, "transport/link/tls/listen_private_key", path(&tls.key)?)?;
    set(
        z,
        "transport/link/tls/connect_certificate",
        path(&tls.certificate)?,
    )?;
    set(z, "transport/link/tls/connect_private_key", path(&tls.key)?)?;
    set(z, "transport/link/tls/enable_mtls", "true".into())?;
    set(
        z,
        "transport/link/tls/close_link_on_expiration",
        "true".into(),
    )?;
    Ok(())
}

impl NodeHandle {
    /// Starts the node: store and ledger, Zenoh session, queryables, sync, board, HTTP.
    pub async fn start(dir: &LabDir, cfg: &Config) -> NodeResult<NodeHandle> {
        admin_address(cfg)?;
        let OpenedLab {
            store,
            mut ledger,
            key,
            lab: me,
        } = tokio::task::block_in_place(|| open_lab(dir))?;
        // One budget for records not accepted yet, split so neither part can starve the
        // other: half for the live queue and fetched replies, half for gap buffering.
        let limit = cfg.sync.unverified_budget_bytes;
        let budget = ByteBudget::new(limit / 2);
        ledger.set_budget(ByteBudget::new(limit - limit / 2));
        let keys = KeyExprs::new(&ledger.federation());
        // A genesis this build cannot rank is refused now; the first board itself is derived
        // after Zenoh and HTTP are up (a large log takes a while, and the node syncs and
        // serves heads meanwhile; the board API answers 503 until then).
        rb2_ranker::board::check_genesis(ledger.genesis())
            .map_err(|e| NodeError::Board(e.to_string()))?;
        let session = zenoh::open(zenoh_config(cfg)?)
            .await
            .map_err(|e| NodeError::Zenoh(format!("opening the session: {e}")))?;
        let shared = Arc::new(Shared {
            store,
            budget,
            state: Mutex::new(State::new(ledger, key, me)),
            board: RwLock::new(Arc::new(DerivedBoard::deriving())),
            influence: RwLock::new(Default::default()),
            board_cache: Mutex::new(rb2_ranker::board::LocalCache::default()),
            board_records: Mutex::new(Default::default()),
            board_dirty: Notify::new(),
            sync_now: Notify::new(),
            demoted: Mutex::new(Default::default()),
            keys: keys.clone(),
            me,
            transport: Zenoh { session, keys },
            campaigns: Default::default(),
            rejections: Default::default(),
            ops: Default::default(),
            failure: watch::Sender::new(None),
        });
        let (stop, stop_rx) = watch::channel(false);
        let mut tasks = sync::spawn(
            &shared,
            stop_rx.clone(),
            Duration::from_millis(cfg.sync.interval_ms.max(50)),
        )
        .await?;
        tasks.push(tokio::spawn(crate::refresh::run(
            shared.clone(),
            stop_rx.clone(),
        )));
        // The first derivation.
        shared.board_dirty.notify_one();
        let limits = crate::http::Limits::from_config(&cfg.http);
        let admin_addr = start_admin(dir, cfg, &shared, &stop_rx, &mut tasks, limits).await?;
        let mut http_addr = None;
        if let Some(addr) = &cfg.http.listen {
            let listener = tokio::net::TcpListener::bind(addr)
                .await
                .map_err(|source| NodeError::Bind {
                    addr: addr.clone(),
                    source,
                })?;
            http_addr = listener.local_addr().ok();
            if cfg.http.influence_refits > 0 {
                tasks.push(tokio::spawn(crate::influence::run(
                    shared.clone(),
                    cfg.http.influence_refits,
                    stop_rx.clone(),
                )));
            }
            tasks.push(tokio::spawn(crate::http::serve(
                shared.clone(),
                listener,
                stop_rx,
                limits,
            )));
        }
        tracing::info!(lab = %me.short(), http = ?http_addr, admin = %admin_addr.addr, "node started");
        Ok(NodeHandle {
            shared,
            stop,
            tasks,
            http_addr,
            admin: admin_addr,
            dir: dir.clone(),
        })
    }

    pub fn http_addr(&self) -> Option<std::net::SocketAddr> {
        self.http_addr
    }

    /// Where the signing surface listens and its token (also in `LABDIR/node.admin`).
    pub fn admin(&self) -> &AdminFile {
        &self.admin
    }

    /// Resolves once the node has failed and must stop (the store's file failed under it),
    /// with why; pending for as long as the node is sound.
    pub async fn failed(&self) -> String {
        let mut rx = self.shared.failure.subscribe();
        match rx.wait_for(Option::is_some).await {
            Ok(why) => why.clone().unwrap_or_default(),
            Err(_) => std::future::pending().await,
        }
    }

    /// Signs and publishes records of this lab's own feed.
    pub async fn author(&self, bodies: Vec<Body>) -> NodeResult<Vec<SignedRecord>> {
        author_and_publish(&self.shared, bodies).await
    }

    /// Stops every task, then closes the Zenoh session. Everything acknowledged is on disk.
    pub async fn shutdown(self) {
        let _ = self.stop.send(true);
        for t in self.tasks {
            let _ = tokio::time::timeout(Duration::from_secs(5), t).await;
        }
        let _ = self.shared.transport.session.close().await;
        self.admin.remove(&self.dir);
        tracing::info!("node stopped");
    }
}

/// Runs `f` with the node's state locked, on the blocking pool (ingest and signing do disk
/// I/O and CPU work that must not stall the async runtime).
pub(crate) async fn with_state<N: Transport, T: Send + 'static>(
    shared: &Arc<Shared<N>>,
    f: impl FnOnce(&mut State, &Store) -> NodeResult<T> + Send + 'static,
) -> NodeResult<T> {
    let s = shared.clone();
    let out = shared
        .transport
        .offload(move || {
            let mut st = s.state.lock().map_err(|_| NodeError::Poisoned)?;
            f(&mut st, &s.store)
        })
        .await?;
    if let Err(e) = &out
        && e.disk_failed()
    {
        fail(shared, e);
    }
    out
}

/// The store's file failed under the node (a full disk, an I/O error). redb refuses every
/// later operation on it until it is opened again, and a node that cannot write must not
/// take submissions it cannot keep or serve a log it cannot read, so the node stops and says
/// why (`NodeHandle::failed`); a restart, by the operator or by systemd's
/// `Restart=on-failure`, reopens the store once the disk is sound. Everything acknowledged
/// before was committed, and nothing after the failure was acknowledged.
fn fail<N: Transport>(shared: &Shared<N>, e: &NodeError) {
    let why = format!(
        "the store failed to write ({e}); the node stops rather than take what it cannot keep: \
         free space on the disk of {}, then start the node again",
        shared.store.path().display()
    );
    if shared.failure.borrow().is_none() {
        tracing::error!("{why}");
        shared.failure.send_replace(Some(why));
    }
}

/// Commits records of the node's own feed, then pushes them live.
pub async fn author_and_publish<N: Transport>(
    shared: &Arc<Shared<N>>,
    bodies: Vec<Body>,
) -> NodeResult<Vec<SignedRecord>> {
    let now = shared.transport.now_ms();
    let recs = with_state(shared, move |st, store| {
        Ok(st.author_at(store, bodies, now)?)
    })
    .await?;
    if let (Some(first), Some(last)) = (recs.first(), recs.last()) {
        let kinds: Vec<String> = recs.iter().map(|r| format!("{:?}", r.kind())).collect();
        tracing::info!(
            from = first.header().seq,
            to = last.header().seq,
            kinds = %kinds.join(","),
            "signed into the lab's feed"
        );
    }
    shared.board_dirty.notify_one();
    for r in &recs {
        sync::publish(shared, r).await;
    }
    Ok(recs)
}

/// Ingests records handed to this node by a person (`rb2 publish`: a root's revocation, a
/// record carried over from an offline machine) and pushes what it accepted live, as if the
/// node had written it; peers that miss the push pull it in their next round.
pub async fn ingest_and_publish<N: Transport>(
    shared: &Arc<Shared<N>>,
    raw: Vec<Vec<u8>>,
) -> NodeResult<IngestReport> {
    let report = ingest(shared, raw, "the admin API (rb2 publish)").await?;
    for r in &report.appended {
        sync::publish(shared, r).await;
    }
    Ok(report)
}

/// Ingests records that came from `origin` (for the log); publishes new equivocation proofs
/// in the node's own feed.
pub async fn ingest<N: Transport>(
    shared: &Arc<Shared<N>>,
    raw: Vec<Vec<u8>>,
    origin: &str,
) -> NodeResult<IngestReport> {
    let report = with_state(shared, move |st, store| Ok(st.ledger.ingest(store, raw)?)).await?;
    after_ingest(shared, &report, origin).await;
    Ok(report)
}

/// Takes proofs a peer forwarded (`Ledger::accept_proofs`) and forwards on the ones that
/// were new here, so every proof reaches every node whatever the state of the feed of the
/// node that found it.
pub async fn accept_proofs<N: Transport>(
    shared: &Arc<Shared<N>>,
    raw: Vec<Vec<u8>>,
    origin: &str,
) -> NodeResult<()> {
    let new = with_state(shared, move |st, store| {
        Ok(st.ledger.accept_proofs(store, raw)?)
    })
    .await?;
    if new.is_empty() {
        return Ok(());
    }
    tracing::warn!(
        origin,
        n = new.len(),
        "equivocation proof received; lab frozen"
    );
    shared.board_dirty.notify_one();
    for p in &new {
        sync::publish_proof(shared, p).await;
    }
    Ok(())
}

/// Like [`ingest`] for a run of chunks (a range fetched from a peer), through
/// `Ledger::ingest_chunks`; returns each chunk's report, all of them durable.
pub async fn ingest_chunks<N: Transport>(
    shared: &Arc<Shared<N>>,
    chunks: Vec<Vec<Vec<u8>>>,
    origin: &str,
) -> NodeResult<Vec<IngestReport>> {
    let reports = with_state(shared, move |st, store| {
        let mut reports = Vec::new();
        st.ledger
            .ingest_chunks(store, chunks, |r| reports.push(r))?;
        Ok(reports)
    })
    .await?;
    for r in &reports {
        after_ingest(shared, r, origin).await;
    }
    Ok(reports)
}

/// What follows an ingested chunk: log rejections, re-derive the board, fetch gaps, and
/// publish proofs of new equivocations in the node's own feed.
async fn after_ingest<N: Transport>(shared: &Arc<Shared<N>>, report: &IngestReport, origin: &str) {
    let mut ahead = false;
    for r in &report.rejected {
        if r.reason.is_ahead() {
            // Not misbehaviour on its own (live pushes overtake each other): pull in order.
            ahead = true;
            tracing::debug!(origin, lab = ?r.lab.map(|l| l.short()), seq = ?r.seq, reason = %r.reason, "record not placed yet");
        } else {
            shared.rejections.note(origin, r);
        }
    }
    for r in &report.appended {
        tracing::debug!(origin, lab = %r.header().lab.short(), seq = r.header().seq, kind = ?r.kind(), "record accepted");
    }
    if report.changed() {
        shared.board_dirty.notify_one();
    }
    if report.buffered > 0 || ahead {
        shared.sync_now.notify_one();
    }
    if !report.equivocations.is_empty() {
        tracing::warn!(
            n = report.equivocations.len(),
            "equivocation detected; publishing proof"
        );
        // Forwarded on the proof channel first: that needs no signature of this lab, so it
        // works even when this lab's own feed is frozen.
        for p in &report.equivocations {
            sync::publish_proof(shared, p).await;
        }
        let own_feed_frozen = shared
            .state
            .lock()
            .ok()
            .and_then(|st| st.ledger.feed(&shared.me).map(|f| f.frozen().is_some()))
            .unwrap_or(false);
        if own_feed_frozen {
            tracing::info!("this lab's own feed is frozen: the proof is forwarded, not signed");
        } else {
            let bodies = report
                .equivocations
                .iter()
                .cloned()
                .map(Body::EquivocationProof)
                .collect();
            if let Err(e) = author_and_publish(shared, bodies).await {
                tracing::error!(error = %e, "could not sign the equivocation proof into this lab's feed");
            }
        }
    }
}
