//! The node's current board: derived from its verified records with `rb2-ranker`, kept
//! with its canonical bytes and digest, re-derived (debounced) after every change.
//!
//! The same function, `derive_from`, serves the live node, `rb2 reproduce` and
//! `rb2 export`, so a board reproduced offline from an export is byte for byte the board the
//! node served at that cut.

use std::sync::Arc;
use std::time::Duration;

use std::collections::BTreeMap;

use rb2_protocol::body::Head;
use rb2_protocol::ids::{LabId, RecordId};
use rb2_protocol::record::SignedRecord;
use rb2_ranker::board::{Board, BoardInput, LocalCache};
use tokio::sync::watch;

use crate::daemon::Shared;
use crate::ledger::Ledger;

/// A derived board with its canonical bytes and digest.
#[derive(Debug, Clone)]
pub struct DerivedBoard {
    pub board: Option<Arc<Board>>,
    pub bytes: Vec<u8>,
    pub digest: String,
    pub error: Option<String>,
}

impl DerivedBoard {
    pub fn empty() -> DerivedBoard {
        DerivedBoard {
            board: None,
            bytes: Vec::new(),
            digest: String::new(),
            error: Some("not derived yet".into()),
        }
    }

    /// The `board/<task>` reply: the digest of the whole board, and the board (or its task part).
    pub fn reply_for(&self, task: &str) -> Vec<u8> {
        let Some(board) = &self.board else {
            return serde_json::to_vec(
                &serde_json::json!({"digest": self.digest, "error": self.error}),
            )
            .unwrap_or_default();
        };
        let body = if task == "all" {
            serde_json::json!({"digest": self.digest, "cut": board.cut, "board": &**board})
        } else {
            let part = board.tasks.iter().find(|t| t.task.name() == task);
            serde_json::json!({"digest": self.digest, "cut": board.cut, "task": part})
        };
        serde_json::to_vec(&body).unwrap_or_default()
    }
}

/// Derives the board from `records` (stored feed records) as `ledger` sees them.
pub fn derive_from(ledger: &Ledger, records: Vec<SignedRecord>) -> DerivedBoard {
    let input = board_input(ledger, records);
    derive_input(&input, &mut LocalCache::default())
}

/// The ranker's input for `records` as `ledger` sees them. The cut is computed from the
/// records themselves, so it always matches what is ranked.
pub fn board_input(ledger: &Ledger, records: Vec<SignedRecord>) -> BoardInput {
    let mut heads: BTreeMap<LabId, (u64, RecordId)> = BTreeMap::new();
    let g = ledger.genesis_record();
    heads.insert(g.header().lab, (0, g.id()));
    for r in &records {
        let h = r.header();
        let e = heads.entry(h.lab).or_insert((h.seq, r.id()));
        if h.seq >= e.0 {
            *e = (h.seq, r.id());
        }
    }
    BoardInput {
        federation: ledger.federation(),
        genesis: ledger.genesis().clone(),
        records: ledger.counted(records),
        equivocators: ledger.equivocators(),
        cut: heads
            .into_iter()
            .map(|(lab, (seq, id))| Head { lab, seq, id })
            .collect(),
    }
}

/// Derives the board, reusing the local rankings memoised in `cache` (same bytes either way).
pub fn derive_input(input: &BoardInput, cache: &mut LocalCache) -> DerivedBoard {
    match rb2_ranker::board::derive_with_cache(input, cache) {
        Ok(board) => {
            let bytes = board.canonical_bytes();
            let digest = board.digest();
            DerivedBoard {
                board: Some(Arc::new(board)),
                bytes,
                digest,
                error: None,
            }
        }
        Err(e) => DerivedBoard {
            error: Some(e.to_string()),
            ..DerivedBoard::empty()
        },
    }
}

/// Re-derives the node's board now.
pub async fn refresh(shared: &Arc<Shared>) {
    let s = shared.clone();
    let derived = tokio::task::spawn_blocking(move || {
        // Records first, then the lock only to read the ledger's view of them; the
        // derivation itself runs without blocking ingest.
        let records = s.store.all_records().unwrap_or_default();
        let input = board_input(&s.state.lock().ok()?.ledger, records);
        let mut cache = s.board_cache.lock().ok()?;
        Some(derive_input(&input, &mut cache))
    })
    .await;
    if let Ok(Some(d)) = derived
        && let Ok(mut b) = shared.board.write()
    {
        *b = Arc::new(d);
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
