//! The sync client (`rb2 sync`): what a researcher who is not a lab uses to get a federation's
//! whole log. It holds no lab key and serves nothing: a Zenoh client session pulls every feed
//! and every proof from whichever peers answer, through the node's own pull rounds (each
//! peer's heads claim checked against what it serves, liars demoted), into a redb store of
//! its own where the ledger verifies every record as a node would. The store stays beside
//! the output, so a second run fetches only what is new, and a run stopped with Ctrl-C loses
//! nothing it acknowledged. `mirror` keeps the same client running and serves the node's
//! read-only HTTP surface from it: how a federation publishes its board on the web.
//!
//! Why the daemon's `Shared` with a throwaway key: the pull rounds are the one piece that
//! knows how to catch up from untrusted peers, and they run on that state. The throwaway
//! key is never admitted and signs nothing (no admin surface, no queryables are declared).

use std::path::Path;
use std::sync::{Arc, Mutex, RwLock};
use std::time::{Duration, Instant};

use rb2_protocol::keys::PublicKey;
use rb2_protocol::record::SignedRecord;
use rb2_store::board::DerivedBoard;
use rb2_store::budget::ByteBudget;
use rb2_store::db::Store;
use rb2_store::lab::{Config, State, TlsSection, ZenohSection};
use rb2_store::ledger::Ledger;
use tokio::sync::Notify;

use crate::daemon::{KeyExprs, Shared, zenoh_config};
use crate::error::{NodeError, NodeResult};

/// What one `rb2 sync` run did.
#[derive(Debug, Clone, serde::Serialize)]
pub struct SyncReport {
    /// Records held after the run (every feed).
    pub records: u64,
    /// Records this run added.
    pub new: u64,
    /// Pull rounds run.
    pub rounds: usize,
    /// Whether the last rounds found nothing more (false: stopped at the time limit).
    pub caught_up: bool,
}

/// A Zenoh client's configuration reaching the federation through `connect` (no listener,
/// no scouting), with mutual TLS on its links when `tls` is given (a federation whose
/// links are TLS only): for `rb2 sync`, `rb2 mirror` and `rb2 leaderboard` without a lab
/// directory.
pub fn client_config(connect: &[String], tls: Option<TlsSection>) -> Config {
    Config {
        lab_name: "rb2 client".into(),
        zenoh: ZenohSection {
            mode: "client".into(),
            listen: Vec::new(),
            connect: connect.to_vec(),
            multicast_scouting: false,
            tls,
        },
        http: Default::default(),
        sync: Default::default(),
        admin: Default::default(),
        campaigns: Default::default(),
    }
}

/// Bytes of not-yet-verified records the client holds at once.
const UNVERIFIED_BUDGET: usize = 256 << 20;

/// Opens (or resumes) the client's store at `store_path` for the federation of `genesis`,
/// and a Zenoh client session configured by `client` (`client_config`). With `reach`, the
/// session must open a link within it or the open fails, naming the endpoints (a client
/// session otherwise waits for ever for a router it cannot reach: an endpoint down, or a
/// TLS handshake refused); without, it keeps retrying, as a mirror that outlives its
/// peers' restarts should.
async fn open(
    store_path: &Path,
    genesis: &SignedRecord,
    client: &Config,
    reach: Option<Duration>,
) -> NodeResult<Arc<Shared>> {
    let store = tokio::task::block_in_place(|| Store::open(store_path))?;
    tokio::task::block_in_place(|| store.init_genesis(genesis))?;
    let mut ledger = tokio::task::block_in_place(|| Ledger::load(&store, genesis))
        .map_err(rb2_store::error::LabError::from)?;
    ledger.set_budget(ByteBudget::new(UNVERIFIED_BUDGET / 2));
    let mut z = zenoh_config(client)?;
    if let Some(reach) = reach {
        for (k, v) in [
            ("connect/timeout_ms", reach.as_millis().max(1).to_string()),
            ("connect/exit_on_failure", "true".to_owned()),
        ] {
            z.insert_json5(k, &v).map_err(|e| NodeError::ZenohConfig {
                key: k.to_owned(),
                value: v.clone(),
                why: e.to_string(),
            })?;
        }
    }
    let session = zenoh::open(z).await.map_err(|e| {
        NodeError::Zenoh(format!("reaching {}: {e}", client.zenoh.connect.join(", ")))
    })?;
    let key = rb2_store::keyfile::generate();
    let me = PublicKey::from(&key).lab_id();
    let shared = Arc::new(Shared {
        store,
        budget: ByteBudget::new(UNVERIFIED_BUDGET / 2),
        state: Mutex::new(State::new(ledger, key, me)),
        board: RwLock::new(Arc::new(DerivedBoard::deriving())),
        influence: RwLock::new(Default::default()),
        board_cache: Mutex::new(Default::default()),
        board_records: Mutex::new(Default::default()),
        board_dirty: Notify::new(),
        sync_now: Notify::new(),
        demoted: Mutex::new(Default::default()),
        keys: KeyExprs::new(&genesis.federation()),
        me,
        transport: crate::daemon::Zenoh {
            session,
            keys: KeyExprs::new(&genesis.federation()),
        },
        campaigns: Default::default(),
        rejections: Default::default(),
        ops: Default::default(),
        failure: tokio::sync::watch::Sender::new(None),
    });
    // The session reaches its peers' declarations shortly after it connects.
    tokio::time::sleep(Duration::from_millis(500)).await;
    Ok(shared)
}

/// One round: proofs and records side by side. Returns the records appended.
async fn round(shared: &Arc<Shared>) -> usize {
    let (proofs, records) = tokio::join!(
        crate::daemon::pull_proofs(shared),
        crate::daemon::pull_round(shared)
    );
    if let Err(e) = proofs {
        tracing::debug!(error = %e, "proof round incomplete");
    }
    match records {
        Ok(n) => n,
        Err(e) => {
            tracing::debug!(error = %e, "pull round incomplete");
            0
        }
    }
}

/// Pulls from the peers that `client` (`client_config`) reaches into the store at
/// `store_path` until two rounds in a row bring nothing new (or `limit` passes). Returns the
/// report and the store, for the export; fails if no peer is reachable within `limit`.
pub async fn sync(
    store_path: &Path,
    genesis: &SignedRecord,
    client: &Config,
    limit: Duration,
) -> NodeResult<(SyncReport, Store, Ledger)> {
    // A peer must be reachable within the same limit.
    let shared = open(store_path, genesis, client, Some(limit)).await?;
    let before = shared.store.len()?;
    let end = Instant::now() + limit;
    let (mut rounds, mut quiet) = (0, 0);
    while quiet < 2 && Instant::now() < end {
        rounds += 1;
        let got = round(&shared).await;
        tracing::info!(round = rounds, records = got, "sync round");
        quiet = if got == 0 { quiet + 1 } else { 0 };
        if got == 0 {
            tokio::time::sleep(Duration::from_millis(300)).await;
        }
    }
    let _ = shared.transport.session.close().await;
    let shared = Arc::try_unwrap(shared).map_err(|_| NodeError::Poisoned)?;
    let records = shared.store.len()?;
    let state = shared.state.into_inner().map_err(|_| NodeError::Poisoned)?;
    let report = SyncReport {
        records,
        new: records.saturating_sub(before),
        rounds,
        caught_up: quiet >= 2,
    };
    Ok((report, shared.store, state.ledger))
}

/// A public mirror (`rb2 mirror`): the sync client kept running, re-deriving the board after
/// every round that brought something, and serving the node's read-only HTTP surface (the
/// page, `/api/board`, `/api/influence`, `/api/heads`, `/api/export`) on `listener` within
/// `http`'s limits, until `stop`.
pub async fn mirror(
    store_path: &Path,
    genesis: &SignedRecord,
    client: &Config,
    listener: tokio::net::TcpListener,
    interval: Duration,
    http: &rb2_store::lab::HttpSection,
    mut stop: tokio::sync::watch::Receiver<bool>,
) -> NodeResult<()> {
    let shared = open(store_path, genesis, client, None).await?;
    let influence = (http.influence_refits > 0).then(|| {
        tokio::spawn(crate::influence::run(
            shared.clone(),
            http.influence_refits,
            stop.clone(),
        ))
    });
    let http = tokio::spawn(crate::http::serve(
        shared.clone(),
        listener,
        stop.clone(),
        crate::http::Limits::from_config(http),
    ));
    crate::refresh::refresh(&shared).await;
    loop {
        round(&shared).await;
        // Ingest marks the board dirty whenever a record or a proof changed something.
        tokio::select! {
            _ = shared.board_dirty.notified() => crate::refresh::refresh(&shared).await,
            _ = tokio::time::sleep(interval) => {}
            _ = stop.changed() => break,
        }
    }
    let _ = http.await;
    if let Some(task) = influence {
        let _ = task.await;
    }
    let _ = shared.transport.session.close().await;
    Ok(())
}
