//! The board page's "what the ranking hangs on" section: the leave-one-lab-out and
//! leave-one-campaign-out refits of `rb2 influence` (`rb2_store::influence`), run in the
//! background for the board the node serves.
//!
//! Why in the background and not in the derivation: every refit is a whole derivation with
//! its bootstrap, so folding them into the board would multiply the cost of every new
//! record by the number of labs and campaigns, and the report is not part of the board's
//! bytes or digest (a node that computes none derives the same board). So the task waits
//! until the board has been still for `QUIET`, refits one unit at a time on a blocking
//! thread (the ledger's lock is held only to build each refit's input), publishes the
//! report after every refit, and starts over as soon as the board changes.

use std::sync::Arc;
use std::time::Duration;

use rb2_ranker::board::LocalCache;
use rb2_store::board::board_input;
use rb2_store::influence::{Influence, kept, refit, units};
use serde::Serialize;
use tokio::sync::watch;

use crate::daemon::Shared;

/// How long the board must stay the same before refits start.
const QUIET: Duration = Duration::from_secs(2);
/// How often the task looks for a new board.
const POLL: Duration = Duration::from_millis(500);

/// The refits done so far for one board (`GET /api/influence`, the page's section).
#[derive(Debug, Clone, Serialize)]
pub struct InfluenceReport {
    /// The digest of the board refitted.
    pub digest: String,
    /// Refits this report will hold once complete (at most `[http] influence_refits`).
    pub total: usize,
    /// Labs and campaigns beyond the cap, not refitted here (`rb2 influence` refits all).
    pub not_refitted: usize,
    pub refits: Vec<Influence>,
}

/// What a node says of its refits.
#[derive(Debug, Clone, Default)]
pub enum InfluenceState {
    /// It computes none (`[http] influence_refits = 0`, or not a node).
    #[default]
    Off,
    /// None begun yet (no board, or the board has not been still for long enough).
    Waiting,
    /// The refits of the board with `digest`, complete or under way.
    Report(Arc<InfluenceReport>),
}

impl InfluenceState {
    /// The report, if it is for the board with `digest`.
    pub fn for_board(&self, digest: &str) -> Option<&InfluenceReport> {
        match self {
            InfluenceState::Report(r) if r.digest == digest => Some(r),
            _ => None,
        }
    }
}

impl InfluenceReport {
    pub fn complete(&self) -> bool {
        self.refits.len() >= self.total
    }
}

fn current(shared: &Shared) -> Option<(String, Arc<rb2_ranker::board::Board>)> {
    let d = shared.board.read().ok()?.clone();
    Some((d.digest.clone(), d.board.clone()?))
}

fn publish(shared: &Shared, state: InfluenceState) {
    if let Ok(mut r) = shared.influence.write() {
        *r = state;
    }
}

/// Keeps `shared.influence` the report of the served board, with at most `cap` refits.
pub async fn run(shared: Arc<Shared>, cap: usize, mut stop: watch::Receiver<bool>) {
    let pause = |d: Duration, stop: &mut watch::Receiver<bool>| {
        let mut stop = stop.clone();
        async move {
            tokio::select! {
                _ = tokio::time::sleep(d) => false,
                _ = stop.changed() => true,
            }
        }
    };
    publish(&shared, InfluenceState::Waiting);
    'boards: loop {
        if pause(POLL, &mut stop).await {
            return;
        }
        let Some((digest, full)) = current(&shared) else {
            continue;
        };
        let done = shared
            .influence
            .read()
            .map(|r| r.for_board(&digest).is_some_and(InfluenceReport::complete));
        if done.unwrap_or(false) {
            continue;
        }
        if pause(QUIET, &mut stop).await {
            return;
        }
        if current(&shared).map(|c| c.0).as_deref() != Some(digest.as_str()) {
            continue;
        }
        let s = shared.clone();
        let read = tokio::task::spawn_blocking(move || s.store.all_records()).await;
        let records = match read {
            Ok(Ok(r)) => Arc::new(r),
            Ok(Err(e)) => {
                tracing::warn!(error = %e, "cannot read the store for the influence refits");
                continue;
            }
            Err(_) => continue,
        };
        let mut all = units(&records, &full);
        let not_refitted = all.len().saturating_sub(cap);
        all.truncate(cap);
        let mut report = InfluenceReport {
            digest: digest.clone(),
            total: all.len(),
            not_refitted,
            refits: Vec::new(),
        };
        publish(&shared, InfluenceState::Report(Arc::new(report.clone())));
        let mut cache: LocalCache = shared
            .board_cache
            .lock()
            .map(|c| c.clone())
            .unwrap_or_default();
        for unit in all {
            if *stop.borrow() {
                return;
            }
            if current(&shared).map(|c| c.0).as_deref() != Some(digest.as_str()) {
                continue 'boards;
            }
            let (s, records, full) = (shared.clone(), records.clone(), full.clone());
            let job = tokio::task::spawn_blocking(move || {
                let kept = kept(&records, &unit);
                let input = board_input(&s.state.lock().ok()?.ledger, kept);
                Some((refit(&input, &full, unit, &mut cache), cache))
            })
            .await;
            let Ok(Some((one, back))) = job else {
                continue 'boards;
            };
            cache = back;
            report.refits.push(one);
            publish(&shared, InfluenceState::Report(Arc::new(report.clone())));
        }
    }
}
