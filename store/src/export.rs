//! Exports of a store and offline reproduction from one. The file format itself is
//! `rb2_protocol::export` (SPEC.md §Export); this module makes one from a store and replays
//! one into a fresh ledger with strict signature checks.

use rb2_protocol::export::Export;
use rb2_protocol::record::SignedRecord;

use crate::board::{DerivedBoard, LedgerView, derive_from, derive_refs};
use crate::db::{Snapshot, Store, StoreError};
use crate::ledger::{Ledger, LedgerError};

/// Why an export could not be made or replayed.
#[derive(Debug, thiserror::Error)]
pub enum ReproduceError {
    #[error(transparent)]
    Store(#[from] StoreError),
    #[error(transparent)]
    Ledger(#[from] LedgerError),
    #[error("record {lab}/{seq} ({id}): {why}")]
    Record {
        lab: String,
        seq: u64,
        id: String,
        why: Box<crate::ledger::Rejected>,
    },
}

/// The export of a store as `ledger` (loaded from it) sees it, with the board digest.
pub fn snapshot(store: &Store, ledger: &Ledger) -> Result<Export, ReproduceError> {
    begin_snapshot(store, ledger)?.finish()
}

/// An export of a store at one moment, not read yet: a store snapshot and the ledger's view of
/// that moment. A node takes this under its state lock (both are quick to take) and reads the
/// records and derives the board — the slow parts — with [`PendingExport::finish`] after
/// releasing it, so exports never hold up ingest.
pub struct PendingExport {
    snapshot: Snapshot,
    view: LedgerView,
}

/// The store snapshot and ledger view of [`snapshot`], nothing read yet.
pub fn begin_snapshot(store: &Store, ledger: &Ledger) -> Result<PendingExport, ReproduceError> {
    Ok(PendingExport {
        snapshot: store.snapshot()?,
        view: LedgerView::of(ledger),
    })
}

impl PendingExport {
    /// Reads the snapshot, derives the board and completes the export; needs neither the
    /// store nor the ledger.
    pub fn finish(self) -> Result<Export, ReproduceError> {
        let records = self.snapshot.all_records()?;
        let proofs = self.snapshot.proofs()?;
        let input = self.view.refs(&records);
        let board = derive_refs(&input, &mut rb2_ranker::board::LocalCache::default());
        Ok(Export {
            genesis: self.view.genesis_record().clone(),
            records,
            proofs,
            digest: board.digest,
        })
    }
}

/// Rebuilds the ledger from an export with strict signature checks (lab feeds first, the
/// root feed last, so a later revocation never rejects a record a live node accepted), and
/// derives the board.
pub fn reproduce(export: &Export) -> Result<(Ledger, DerivedBoard), ReproduceError> {
    let mut ledger = Ledger::new(&export.genesis)?;
    let root = export.genesis.header().lab;
    let (root_recs, lab_recs): (Vec<&SignedRecord>, Vec<&SignedRecord>) =
        export.records.iter().partition(|r| r.header().lab == root);
    for rec in lab_recs.into_iter().chain(root_recs) {
        ledger
            .replay_strict(rec.bytes())
            .map_err(|why| ReproduceError::Record {
                lab: rec.header().lab.short(),
                seq: rec.header().seq,
                id: rec.id().short(),
                why: Box::new(why),
            })?;
    }
    ledger.bind_held_proofs();
    for p in &export.proofs {
        ledger.bind_proof(p.clone());
    }
    let board = derive_from(&ledger, &export.records);
    Ok((ledger, board))
}
