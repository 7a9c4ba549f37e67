//! A board derived from verified records with `rb2-ranker`, kept with its canonical bytes,
//! its digest and the counted trials its local rankings were computed from (for the plots of
//! metric distributions; not part of the board's bytes).
//!
//! The same function, `derive_from`, serves the live node, `rb2 reproduce` and
//! `rb2 export`, so a board reproduced offline from an export is byte for byte the board the
//! node served at that cut.

use std::collections::BTreeMap;
use std::sync::Arc;

use crate::ledger::{CountedHeads, Ledger};
use rb2_protocol::body::Head;
use rb2_protocol::ids::{LabId, RecordId};
use rb2_protocol::record::SignedRecord;
use rb2_ranker::board::{Board, BoardInput, BoardRefs, LocalCache, Samples};

use crate::db::{Store, StoreError};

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
pub fn derive_from(ledger: &Ledger, records: &[SignedRecord]) -> DerivedBoard {
    derive_refs(&board_refs(ledger, records), &mut LocalCache::default())
}

/// What a board needs of the ledger, taken at one moment: a node takes it under its state
/// lock together with a store snapshot of the same moment, and builds the board's input
/// after releasing the lock.
#[derive(Debug, Clone)]
pub struct LedgerView {
    federation: rb2_protocol::ids::FederationId,
    genesis: rb2_protocol::body::Genesis,
    genesis_record: SignedRecord,
    counted: CountedHeads,
    equivocators: Vec<(LabId, u64)>,
}

impl LedgerView {
    pub fn of(ledger: &Ledger) -> LedgerView {
        LedgerView {
            federation: ledger.federation(),
            genesis: ledger.genesis().clone(),
            genesis_record: ledger.genesis_record().clone(),
            counted: ledger.counted_heads(),
            equivocators: ledger.equivocators(),
        }
    }

    pub fn genesis_record(&self) -> &SignedRecord {
        &self.genesis_record
    }

    /// The ranker's input for `records` as the ledger saw them. The cut is computed from the
    /// records themselves, so it always matches what is ranked.
    pub fn input(&self, records: Vec<SignedRecord>) -> BoardInput {
        // Evidence (records after a revoked key's effective point) is neither ranked nor in
        // the cut: a node that refused it derives the same board.
        let records: Vec<SignedRecord> = records
            .into_iter()
            .filter(|r| self.counted.counts(r))
            .collect();
        BoardInput {
            federation: self.federation,
            genesis: self.genesis.clone(),
            cut: self.cut_of(&records),
            records,
            equivocators: self.equivocators.clone(),
        }
    }

    /// `input` over borrowed records (`RecordMirror`): the same input without copying them.
    pub fn refs<'a>(&self, records: &'a [SignedRecord]) -> BoardRefs<'a> {
        let records: Vec<&SignedRecord> =
            records.iter().filter(|r| self.counted.counts(r)).collect();
        BoardRefs {
            federation: self.federation,
            genesis: self.genesis.clone(),
            cut: self.cut_of(records.iter().copied()),
            records,
            equivocators: self.equivocators.clone(),
        }
    }

    /// The highest counted record of each feed (the genesis as its root's head).
    fn cut_of<'a>(&self, records: impl IntoIterator<Item = &'a SignedRecord>) -> Vec<Head> {
        let mut heads: BTreeMap<LabId, (u64, RecordId)> = BTreeMap::new();
        let g = &self.genesis_record;
        heads.insert(g.header().lab, (0, g.id()));
        for r in records {
            let h = r.header();
            let e = heads.entry(h.lab).or_insert((h.seq, r.id()));
            if h.seq >= e.0 {
                *e = (h.seq, r.id());
            }
        }
        heads
            .into_iter()
            .map(|(lab, (seq, id))| Head { lab, seq, id })
            .collect()
    }
}

/// The ranker's input for `records` as `ledger` sees them (`LedgerView::input`).
pub fn board_input(ledger: &Ledger, records: Vec<SignedRecord>) -> BoardInput {
    LedgerView::of(ledger).input(records)
}

/// `board_input` over borrowed records (`LedgerView::refs`).
pub fn board_refs<'a>(ledger: &Ledger, records: &'a [SignedRecord]) -> BoardRefs<'a> {
    LedgerView::of(ledger).refs(records)
}

/// The store's feed records held in memory, so that a node re-derives its board without
/// re-reading and decoding every record from the store each time: read whole once, then per
/// feed only what was appended since. Exact because the store's records only grow: a feed is
/// extended in order and never rewritten (a salvage writes a new file).
#[derive(Debug, Default)]
pub struct RecordMirror {
    /// Per feed, the seq after the last record read.
    next: BTreeMap<LabId, u64>,
    records: Vec<SignedRecord>,
}

impl RecordMirror {
    /// Reads what the store gained since the last call; returns how many records that was.
    pub fn catch_up(&mut self, store: &Store) -> Result<usize, StoreError> {
        let new = store.records_from(&self.next)?;
        for r in &new {
            let h = r.header();
            let next = self.next.entry(h.lab).or_insert(0);
            *next = (*next).max(h.seq.saturating_add(1));
        }
        let n = new.len();
        self.records.extend(new);
        Ok(n)
    }

    /// Every record read so far.
    pub fn records(&self) -> &[SignedRecord] {
        &self.records
    }
}

/// Derives the board, reusing the local rankings memoised in `cache` (same bytes either way).
pub fn derive_input(input: &BoardInput, cache: &mut LocalCache) -> DerivedBoard {
    derive_refs(&input.refs(), cache)
}

/// `derive_input` over borrowed records.
pub fn derive_refs(input: &BoardRefs, cache: &mut LocalCache) -> DerivedBoard {
    match rb2_ranker::board::derive_refs_with_samples(input, cache) {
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

#[cfg(test)]
#[allow(clippy::indexing_slicing)]
mod tests {
    use rb2_protocol::body::Body;
    use rb2_protocol::sample::{SampleFederation, T0, eval_run, method};

    use super::*;

    #[test]
    fn the_mirror_holds_what_the_store_holds_and_derives_the_same_board() {
        let fed = SampleFederation::new();
        let dir = tempfile::tempdir().unwrap();
        let store = Store::open(&dir.path().join("s.redb")).unwrap();
        store.init_genesis(&fed.genesis_record).unwrap();
        let mut ledger = Ledger::new(&fed.genesis_record).unwrap();
        let m = method("mirrored");
        let mut labs: Vec<_> = (0..3)
            .map(|l| fed.lab(20 + l, &format!("org-{l}")))
            .collect();
        let mut mirror = RecordMirror::default();
        assert_eq!(mirror.catch_up(&store).unwrap(), 0);
        // Rounds of records from every lab, some labs joining late, the mirror caught up
        // between rounds (as a node re-derives between chunks).
        for round in 0..4u64 {
            let mut raw = Vec::new();
            for (l, (author, cert)) in labs.iter_mut().enumerate() {
                if round == l as u64 {
                    raw.push(cert.bytes().to_vec());
                }
                if round < l as u64 {
                    continue;
                }
                if round == 0 && l == 0 {
                    let reg = Body::MethodRegister(m.clone());
                    raw.push(author.append(reg, T0 + 2_000).unwrap().bytes().to_vec());
                }
                for i in 0..5 {
                    let t = T0 + 10_000 + round * 100 + i;
                    let run = Body::EvalRun(eval_run(&m.method, round * 10 + i));
                    raw.push(author.append(run, t).unwrap().bytes().to_vec());
                }
            }
            let report = ledger.ingest(&store, raw).unwrap();
            assert!(report.rejected.is_empty(), "{:?}", report.rejected);
            let gained = mirror.catch_up(&store).unwrap();
            assert_eq!(gained, report.appended.len());
            let bytes = |rs: &[SignedRecord]| {
                let mut b: Vec<Vec<u8>> = rs.iter().map(|r| r.bytes().to_vec()).collect();
                b.sort();
                b
            };
            let all = store.all_records().unwrap();
            assert_eq!(bytes(mirror.records()), bytes(&all), "round {round}");
            let from_refs = derive_refs(
                &board_refs(&ledger, mirror.records()),
                &mut LocalCache::default(),
            );
            let from_store = derive_from(&ledger, &all);
            assert!(from_store.error.is_none(), "{:?}", from_store.error);
            assert_eq!(from_refs.bytes, from_store.bytes, "round {round}");
        }
        assert_eq!(mirror.catch_up(&store).unwrap(), 0);
    }
}
