//! The lab node daemon: the store, the ledger and the Zenoh session, wired together.
//!
//! One mutex guards the ledger and the lab's own feed writer; ingest runs on the blocking
//! pool while holding it, so the in-memory state and the committed store move together.
//! Reads (feed ranges, heads) come from redb snapshots or brief locks. The board is derived
//! off the hot path, debounced, whenever a commit changed something.

mod keyexpr;
mod sync;
pub mod wire;

pub use keyexpr::KeyExprs;

use std::sync::{Arc, Mutex, RwLock};
use std::time::Duration;

use anyhow::{Context, bail};
use ed25519_dalek::SigningKey;
use rb2_protocol::author::Author;
use rb2_protocol::body::Body;
use rb2_protocol::ids::LabId;
use rb2_protocol::keys::PublicKey;
use rb2_protocol::record::SignedRecord;
use tokio::sync::{Notify, watch};
use tokio::task::JoinHandle;

use crate::boards::DerivedBoard;
use crate::config::{Config, LabDir};
use crate::ledger::{IngestReport, Ledger};
use crate::store::Store;

/// Everything the node's tasks share.
pub struct Shared {
    pub store: Store,
    pub state: Mutex<State>,
    pub board: RwLock<Arc<DerivedBoard>>,
    /// Local rankings memoised across re-derivations.
    pub board_cache: Mutex<rb2_ranker::board::LocalCache>,
    pub board_dirty: Notify,
    pub sync_now: Notify,
    pub keys: KeyExprs,
    pub me: LabId,
    pub session: zenoh::Session,
    /// The board derived at start: served until a newer derivation replaces it.
    pub first_board: Arc<rb2_ranker::board::Board>,
}

/// The ledger and this lab's own feed writer.
pub struct State {
    pub ledger: Ledger,
    pub author: Author,
    key: SigningKey,
    last_time_ms: u64,
}

/// A running node.
pub struct NodeHandle {
    pub shared: Arc<Shared>,
    stop: watch::Sender<bool>,
    tasks: Vec<JoinHandle<()>>,
    http_addr: Option<std::net::SocketAddr>,
}

/// Opens the lab's store, seeds it from the lab directory on first start, and rebuilds
/// the ledger. Used by the daemon and by offline commands (submit without a daemon).
/// A lab directory opened for signing: its store and ledger, the key in force, its lab id.
pub struct OpenedLab {
    pub store: Store,
    pub ledger: Ledger,
    pub key: SigningKey,
    /// From the certificate (record 0): a lab keeps its id across key rotations.
    pub lab: LabId,
}

impl OpenedLab {
    /// The store and a signing state for the lab's own feed (for work without the daemon).
    pub fn into_state(self) -> (Store, State) {
        (self.store, State::new(self.ledger, self.key, self.lab))
    }
}

pub fn open_lab(dir: &LabDir) -> anyhow::Result<OpenedLab> {
    let genesis = read_record(&dir.genesis())?;
    let cert = read_record(&dir.cert())?;
    let lab = cert.header().lab;
    let store =
        Store::open(&dir.store()).with_context(|| format!("opening {}", dir.store().display()))?;
    store.init_genesis(&genesis)?;
    let mut ledger = Ledger::load(&store, &genesis)?;
    if ledger.feed(&lab).and_then(|f| f.head()).is_none() {
        let report = ledger.ingest(&store, vec![cert.bytes().to_vec()])?;
        if report.appended.is_empty() {
            bail!(
                "{}: the certificate was not accepted: {:?}",
                dir.cert().display(),
                report.rejected
            );
        }
    }
    let key = key_in_force(dir, &ledger, &lab)?;
    Ok(OpenedLab {
        store,
        ledger,
        key,
        lab,
    })
}

/// `lab.key`, once it is the key the feed expects next. A rotation commits its `KeyRotate`
/// before it switches the key files; if it stopped in between, the switch is finished here.
fn key_in_force(dir: &LabDir, ledger: &Ledger, lab: &LabId) -> anyhow::Result<SigningKey> {
    let key = crate::keyfile::read(&dir.key())?;
    let Some(feed) = ledger.feed(lab) else {
        return Ok(key);
    };
    let want = feed.key_for(feed.next_seq());
    if want.is_none_or(|w| w == PublicKey::from(&key)) {
        return Ok(key);
    }
    if dir.next_key().exists() {
        let next = crate::keyfile::read(&dir.next_key())?;
        if want == Some(PublicKey::from(&next)) {
            dir.promote_next_key(feed.next_seq().saturating_sub(1))?;
            tracing::info!(lab = %lab.short(), "finished a key rotation: lab.key is the new key");
            return Ok(next);
        }
    }
    bail!(
        "{} is not the key in force for lab {} (expected public key {})",
        dir.key().display(),
        lab,
        want.map(|k| hex::encode(k.as_bytes())).unwrap_or_default()
    )
}

pub fn read_record(path: &std::path::Path) -> anyhow::Result<SignedRecord> {
    let bytes = crate::cmd::record::read_record_bytes(path)?;
    SignedRecord::decode(&bytes).map_err(|e| anyhow::anyhow!("{}: {e}", path.display()))
}

impl State {
    pub fn new(ledger: Ledger, key: SigningKey, lab: LabId) -> State {
        let head = ledger.feed(&lab).and_then(|f| f.head());
        let author = Author::resume(ledger.federation(), lab, key.clone(), head);
        State {
            ledger,
            author,
            key,
            last_time_ms: 0,
        }
    }

    /// Signs `bodies` as the next records of this lab's feed and commits them.
    pub fn author(
        &mut self,
        store: &Store,
        bodies: Vec<Body>,
    ) -> anyhow::Result<Vec<SignedRecord>> {
        let mut recs = Vec::with_capacity(bodies.len());
        for body in bodies {
            let now = crate::clock::now_ms().max(self.last_time_ms);
            match self.author.append(body, now) {
                Ok(r) => {
                    self.last_time_ms = now;
                    recs.push(r);
                }
                Err(e) => {
                    self.resync_author();
                    bail!("cannot sign the record: {e}");
                }
            }
        }
        let report = self
            .ledger
            .ingest(store, recs.iter().map(|r| r.bytes().to_vec()).collect());
        match report {
            Ok(r) if r.appended.len() == recs.len() => Ok(r.appended),
            Ok(r) => {
                self.resync_author();
                bail!("own records refused: {:?}", r.rejected)
            }
            Err(e) => {
                self.resync_author();
                Err(e.into())
            }
        }
    }

    fn resync_author(&mut self) {
        let me = self.author.lab();
        let head = self.ledger.feed(&me).and_then(|f| f.head());
        self.author = Author::resume(self.ledger.federation(), me, self.key.clone(), head);
    }
}

/// Builds the Zenoh configuration from the lab's config.
pub fn zenoh_config(cfg: &Config) -> anyhow::Result<zenoh::Config> {
    let mut z = zenoh::Config::default();
    let set = |z: &mut zenoh::Config, k: &str, v: String| {
        z.insert_json5(k, &v)
            .map_err(|e| anyhow::anyhow!("zenoh config {k} = {v}: {e}"))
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
    Ok(z)
}

impl NodeHandle {
    /// Starts the node: store and ledger, Zenoh session, queryables, sync, board, HTTP.
    pub async fn start(dir: &LabDir, cfg: &Config) -> anyhow::Result<NodeHandle> {
        let OpenedLab {
            store,
            ledger,
            key,
            lab: me,
        } = tokio::task::block_in_place(|| open_lab(dir))?;
        let keys = KeyExprs::new(&ledger.federation());
        let first = tokio::task::block_in_place(|| {
            crate::boards::derive_from(&ledger, store.all_records().unwrap_or_default())
        });
        let Some(first_board) = first.board.clone() else {
            bail!(
                "cannot derive the board: {}",
                first.error.unwrap_or_default()
            );
        };
        let session = zenoh::open(zenoh_config(cfg)?)
            .await
            .map_err(|e| anyhow::anyhow!("opening zenoh session: {e}"))?;
        let shared = Arc::new(Shared {
            store,
            state: Mutex::new(State::new(ledger, key, me)),
            board: RwLock::new(Arc::new(first)),
            board_cache: Mutex::new(rb2_ranker::board::LocalCache::default()),
            board_dirty: Notify::new(),
            sync_now: Notify::new(),
            keys,
            me,
            session,
            first_board,
        });
        let (stop, stop_rx) = watch::channel(false);
        let mut tasks = sync::spawn(
            &shared,
            stop_rx.clone(),
            Duration::from_millis(cfg.sync.interval_ms.max(50)),
        )
        .await?;
        tasks.push(tokio::spawn(crate::boards::run(
            shared.clone(),
            stop_rx.clone(),
        )));
        let mut http_addr = None;
        if let Some(addr) = &cfg.http.listen {
            let listener = tokio::net::TcpListener::bind(addr)
                .await
                .with_context(|| format!("binding HTTP on {addr}"))?;
            http_addr = Some(listener.local_addr()?);
            tasks.push(tokio::spawn(crate::http::serve(
                shared.clone(),
                listener,
                stop_rx,
            )));
        }
        tracing::info!(lab = %me.short(), http = ?http_addr, "node started");
        Ok(NodeHandle {
            shared,
            stop,
            tasks,
            http_addr,
        })
    }

    pub fn http_addr(&self) -> Option<std::net::SocketAddr> {
        self.http_addr
    }

    /// Signs and publishes records of this lab's own feed.
    pub async fn author(&self, bodies: Vec<Body>) -> anyhow::Result<Vec<SignedRecord>> {
        author_and_publish(&self.shared, bodies).await
    }

    /// Stops every task, then closes the Zenoh session. Everything acknowledged is on disk.
    pub async fn shutdown(self) {
        let _ = self.stop.send(true);
        for t in self.tasks {
            let _ = tokio::time::timeout(Duration::from_secs(5), t).await;
        }
        let _ = self.shared.session.close().await;
        tracing::info!("node stopped");
    }
}

/// Runs `f` with the node's state locked, on the blocking pool (ingest and signing do disk
/// I/O and CPU work that must not stall the async runtime).
pub(crate) async fn with_state<T: Send + 'static>(
    shared: &Arc<Shared>,
    f: impl FnOnce(&mut State, &Store) -> anyhow::Result<T> + Send + 'static,
) -> anyhow::Result<T> {
    let s = shared.clone();
    tokio::task::spawn_blocking(move || {
        let mut st = s
            .state
            .lock()
            .map_err(|_| anyhow::anyhow!("node state poisoned"))?;
        f(&mut st, &s.store)
    })
    .await?
}

/// Commits records of the node's own feed, then pushes them live.
pub async fn author_and_publish(
    shared: &Arc<Shared>,
    bodies: Vec<Body>,
) -> anyhow::Result<Vec<SignedRecord>> {
    let recs = with_state(shared, move |st, store| st.author(store, bodies)).await?;
    shared.board_dirty.notify_one();
    for r in &recs {
        sync::publish(shared, r).await;
    }
    Ok(recs)
}

/// Ingests records handed to this node by a person (`rb2 publish`: a root's revocation, a
/// record carried over from an offline machine) and pushes what it accepted live, as if the
/// node had written it; peers that miss the push pull it in their next round.
pub async fn ingest_and_publish(
    shared: &Arc<Shared>,
    raw: Vec<Vec<u8>>,
) -> anyhow::Result<IngestReport> {
    let report = ingest(shared, raw).await?;
    for r in &report.appended {
        sync::publish(shared, r).await;
    }
    Ok(report)
}

/// Ingests records from peers; publishes new equivocation proofs in the node's own feed.
pub async fn ingest(shared: &Arc<Shared>, raw: Vec<Vec<u8>>) -> anyhow::Result<IngestReport> {
    let report = with_state(shared, move |st, store| Ok(st.ledger.ingest(store, raw)?)).await?;
    after_ingest(shared, &report).await;
    Ok(report)
}

/// Like [`ingest`] for a run of chunks (a range fetched from a peer), through
/// `Ledger::ingest_chunks`; returns each chunk's report, all of them durable.
pub async fn ingest_chunks(
    shared: &Arc<Shared>,
    chunks: Vec<Vec<Vec<u8>>>,
) -> anyhow::Result<Vec<IngestReport>> {
    let reports = with_state(shared, move |st, store| {
        let mut reports = Vec::new();
        st.ledger
            .ingest_chunks(store, chunks, |r| reports.push(r))?;
        Ok(reports)
    })
    .await?;
    for r in &reports {
        after_ingest(shared, r).await;
    }
    Ok(reports)
}

/// What follows an ingested chunk: log rejections, re-derive the board, fetch gaps, and
/// publish proofs of new equivocations in the node's own feed.
async fn after_ingest(shared: &Arc<Shared>, report: &IngestReport) {
    for r in &report.rejected {
        tracing::warn!(lab = ?r.lab.map(|l| l.short()), seq = ?r.seq, reason = %r.reason, "record rejected");
    }
    if report.changed() {
        shared.board_dirty.notify_one();
    }
    if report.buffered > 0 {
        shared.sync_now.notify_one();
    }
    if !report.equivocations.is_empty() {
        tracing::warn!(
            n = report.equivocations.len(),
            "equivocation detected; publishing proof"
        );
        let bodies = report
            .equivocations
            .iter()
            .cloned()
            .map(Body::EquivocationProof)
            .collect();
        if let Err(e) = author_and_publish(shared, bodies).await {
            tracing::error!(error = %e, "could not publish equivocation proof");
        }
    }
}
