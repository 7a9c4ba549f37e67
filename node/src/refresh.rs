//! Keeping the node's board current: re-derived (debounced) after every change.
//!
//! The records are kept in memory (`RecordMirror`): each derivation reads only what the
//! store gained since the last one. A store read error leaves the last board in place and is
//! logged: a node never serves an empty board with a valid digest because a read failed.

use std::sync::Arc;
use std::time::Duration;

use rb2_store::board::{board_refs, derive_refs};
use tokio::sync::watch;

use crate::daemon::Shared;

/// Re-derives the node's board now.
pub async fn refresh(shared: &Arc<Shared>) {
    let s = shared.clone();
    let started = std::time::Instant::now();
    let derived = tokio::task::spawn_blocking(move || {
        // The records first (only what the store gained since the last derivation), then the
        // lock only to read the ledger's view of them; the derivation itself runs without
        // blocking ingest.
        let mut mirror = s.board_records.lock().ok()?;
        if let Err(e) = mirror.catch_up(&s.store) {
            tracing::error!(error = %e, "cannot read the store; keeping the last board");
            return None;
        }
        let input = board_refs(&s.state.lock().ok()?.ledger, mirror.records());
        let mut cache = s.board_cache.lock().ok()?;
        Some(derive_refs(&input, &mut cache))
    })
    .await;
    if let Ok(Some(d)) = derived
        && let Ok(mut b) = shared.board.write()
    {
        *b = Arc::new(d);
        shared.ops.derived(started.elapsed());
    }
}

/// Re-derives after changes, at most every 200 ms.
pub async fn run(shared: Arc<Shared>, mut stop: watch::Receiver<bool>) {
    loop {
        tokio::select! {
            _ = shared.board_dirty.notified() => {}
            _ = stop.changed() => break,
        }
        tokio::time::sleep(Duration::from_millis(200)).await;
        refresh(&shared).await;
    }
}
