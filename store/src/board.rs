//! A board derived from verified records with `rb2-ranker`, kept with its canonical bytes,
//! its digest and the counted trials its local rankings were computed from (for the plots of
//! metric distributions; not part of the board's bytes).
//!
//! The same function, `derive_from`, serves the live node, `rb2 reproduce` and
//! `rb2 export`, so a board reproduced offline from an export is byte for byte the board the
//! node served at that cut.

use std::collections::BTreeMap;
use std::sync::Arc;

use crate::ledger::Ledger;
use rb2_protocol::body::Head;
use rb2_protocol::ids::{LabId, RecordId};
use rb2_protocol::record::SignedRecord;
use rb2_ranker::board::{Board, BoardInput, LocalCache, Samples};

/// A derived board with its canonical bytes and digest.
#[derive(Debug, Clone)]
pub struct DerivedBoard {
    pub board: Option<Arc<Board>>,
    /// The counted test trials behind the board's local rankings (`None` with no board).
    pub samples: Option<Arc<Samples>>,
    pub bytes: Vec<u8>,
    pub digest: String,
    pub error: Option<String>,
}

impl DerivedBoard {
    pub fn empty() -> DerivedBoard {
        DerivedBoard {
            board: None,
            samples: None,
            bytes: Vec::new(),
            digest: String::new(),
            error: Some("not derived yet".into()),
        }
    }

    /// A node's board before its first derivation ends.
    pub fn deriving() -> DerivedBoard {
        DerivedBoard {
            error: Some("the node is deriving its first board".into()),
            ..DerivedBoard::empty()
        }
    }

    /// The `board/<task>` reply: for `all`, the board document (the same bytes as
    /// `GET /api/board`); for one task, the whole board's digest, its cut and that task's part.
    pub fn reply_for(&self, task: &str) -> Vec<u8> {
        let Some(board) = &self.board else {
            return serde_json::to_vec(
                &serde_json::json!({"digest": self.digest, "error": self.error}),
            )
            .unwrap_or_default();
        };
        if task == "all" {
            return rb2_protocol::board::document(&self.bytes);
        }
        let body = {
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
    // Evidence (records after a revoked key's effective point) is neither ranked nor in the
    // cut: a node that refused it derives the same board.
    let records = ledger.counted(records);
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
        records,
        equivocators: ledger.equivocators(),
        cut: heads
            .into_iter()
            .map(|(lab, (seq, id))| Head { lab, seq, id })
            .collect(),
    }
}

/// Derives the board, reusing the local rankings memoised in `cache` (same bytes either way).
pub fn derive_input(input: &BoardInput, cache: &mut LocalCache) -> DerivedBoard {
    match rb2_ranker::board::derive_with_samples(input, cache) {
        Ok((board, samples)) => {
            let bytes = board.canonical_bytes();
            let digest = board.digest();
            DerivedBoard {
                board: Some(Arc::new(board)),
                samples: Some(Arc::new(samples)),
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
