//! The lab node's embedded store (DESIGN §4): one redb file on disk.
//!
//! redb commits with fsync, so a record acknowledged after `commit_chunk` returns survives a
//! crash or `kill -9`. The primary table is `records`: `(lab, seq) → envelope bytes`. Every
//! other table either holds evidence that has no place in a feed (`conflicts`: the second
//! envelope of an equivocation; `proofs`) or is a derived index (`heads`) that
//! `check_and_repair` recomputes from the records alone.
//!
//! There is no durable id → slot index. It used to be the `ids` table, and no production path
//! read it, but it was the most expensive thing ingest wrote: record ids are hashes, so each
//! chunk's inserts landed in random leaves, and every commit rewrote about one 4 KiB page per
//! record (more than the 1.5 KB record itself). That cost a third of ingest throughput (see
//! BENCHMARKS.md, Node). `locate` and `id_index` find records by id with one scan of
//! `records`; `check_and_repair` drops a legacy `ids` table.

mod check;
mod salvage;

pub use check::{CheckReport, check_and_repair};
pub use salvage::{SalvageReport, salvage};

use std::collections::BTreeMap;
use std::path::Path;

use rb2_protocol::body::{Canonical, EquivocationProof};
use rb2_protocol::codec::Reader;
use rb2_protocol::ids::{LabId, RecordId};
use rb2_protocol::record::SignedRecord;
use redb::{Database, ReadableDatabase, ReadableTable, ReadableTableMetadata, TableDefinition};

/// `lab (32) ‖ seq (8, big-endian)` → envelope. Big-endian so a lab's records sort by seq.
const RECORDS: TableDefinition<&[u8], &[u8]> = TableDefinition::new("records");
/// Retired (see the module docs): record id → `lab ‖ seq`, in stores written before.
const LEGACY_IDS: TableDefinition<&[u8], &[u8]> = TableDefinition::new("ids");
/// Derived: lab → `seq (8, BE) ‖ id (32)` of its highest record.
const HEADS: TableDefinition<&[u8], &[u8]> = TableDefinition::new("heads");
/// Second envelopes of equivocations: id → envelope.
const CONFLICTS: TableDefinition<&[u8], &[u8]> = TableDefinition::new("conflicts");
/// Equivocation proofs: lab → canonical `EquivocationProof` bytes (the first one found).
const PROOFS: TableDefinition<&[u8], &[u8]> = TableDefinition::new("proofs");
/// `genesis` → the genesis envelope; `own_feed_unconfirmed` → present while this lab's own
/// feed may be behind its peers' copy (a salvaged store).
const META: TableDefinition<&str, &[u8]> = TableDefinition::new("meta");
const OWN_FEED_UNCONFIRMED: &str = "own_feed_unconfirmed";

/// A store operation that failed.
#[derive(Debug, thiserror::Error)]
pub enum StoreError {
    #[error("store database: {0}")]
    Db(#[from] redb::Error),
    #[error("the store holds a damaged record at {what}: {why}")]
    Corrupt { what: String, why: String },
    #[error("the store belongs to federation {found}, not {expected}")]
    OtherFederation { found: String, expected: String },
    #[error(
        "the store {path} is held by another process (a node or another rb2 command); waited {waited_ms} ms"
    )]
    Locked { path: String, waited_ms: u64 },
    #[error(
        "the store file {path} is damaged ({why}): `rb2 store check --dir LAB --salvage` \
         moves it aside and keeps every record in it that still verifies; the node then pulls \
         the rest from its peers, and signs again once a peer has shown it this lab's own feed"
    )]
    Damaged { path: String, why: String },
}

impl StoreError {
    /// Whether the store's file failed under it (a full disk, an I/O error). redb latches
    /// such a failure: every later operation on this open store fails too, until the file is
    /// opened again.
    pub fn disk_failed(&self) -> bool {
        matches!(
            self,
            StoreError::Db(redb::Error::Io(_) | redb::Error::PreviousIo)
        )
    }
}

/// How long opening a store waits for another process to release it.
pub const LOCK_WAIT: std::time::Duration = std::time::Duration::from_secs(10);

macro_rules! db_err {
    ($($t:ty),*) => {$(
        impl From<$t> for StoreError {
            fn from(e: $t) -> Self {
                StoreError::Db(e.into())
            }
        }
    )*};
}
db_err!(
    redb::DatabaseError,
    redb::TransactionError,
    redb::TableError,
    redb::StorageError,
    redb::CommitError
);

pub fn slot_key(lab: &LabId, seq: u64) -> [u8; 40] {
    let mut k = [0u8; 40];
    k[..32].copy_from_slice(lab.as_bytes());
    k[32..].copy_from_slice(&seq.to_be_bytes());
    k
}

fn split_slot(k: &[u8]) -> Option<(LabId, u64)> {
    let lab: [u8; 32] = k.get(..32)?.try_into().ok()?;
    let seq: [u8; 8] = k.get(32..40)?.try_into().ok()?;
    Some((LabId(lab), u64::from_be_bytes(seq)))
}

/// A consistent read-only view of the store at one moment (`Store::snapshot`).
pub struct Snapshot {
    txn: redb::ReadTransaction,
}

impl Snapshot {
    /// Every feed record of the snapshot, sorted by (lab, seq).
    pub fn all_records(&self) -> Result<Vec<SignedRecord>, StoreError> {
        let t = self.txn.open_table(RECORDS)?;
        let mut out = Vec::with_capacity(t.len()? as usize);
        for row in t.iter()? {
            let (k, v) = row?;
            out.push(decode_stored(k.value(), v.value())?);
        }
        Ok(out)
    }

    /// The equivocation proofs of the snapshot (one per lab, its lowest).
    pub fn proofs(&self) -> Result<Vec<EquivocationProof>, StoreError> {
        let t = self.txn.open_table(PROOFS)?;
        let mut out = Vec::new();
        for row in t.iter()? {
            let (_, v) = row?;
            let mut r = Reader::new(v.value());
            let p = EquivocationProof::decode(&mut r).map_err(|e| StoreError::Corrupt {
                what: "proofs".into(),
                why: e.to_string(),
            })?;
            out.push(p);
        }
        Ok(out)
    }
}

/// A stored record decoded, or the store named corrupt at its slot.
fn decode_stored(slot: &[u8], bytes: &[u8]) -> Result<SignedRecord, StoreError> {
    SignedRecord::decode(bytes).map_err(|e| StoreError::Corrupt {
        what: split_slot(slot).map_or("records/?".into(), |(l, s)| {
            format!("records/{}/{s}", l.short())
        }),
        why: e.to_string(),
    })
}

fn head_value(seq: u64, id: &RecordId) -> [u8; 40] {
    let mut v = [0u8; 40];
    v[..8].copy_from_slice(&seq.to_be_bytes());
    v[8..].copy_from_slice(id.as_bytes());
    v
}

/// One chunk's changes, written in a single transaction.
#[derive(Debug, Default)]
pub struct Chunk<'a> {
    /// Records that extend their feeds, in (lab, seq) order per lab.
    pub appends: Vec<&'a SignedRecord>,
    /// Second envelopes found at occupied slots, with their proofs.
    pub equivocations: Vec<(&'a SignedRecord, &'a EquivocationProof)>,
}

/// The redb-backed store of one node.
pub struct Store {
    db: Database,
    path: std::path::PathBuf,
}

impl Store {
    /// Opens (or creates) the store file.
    /// Opens (creating if need be) the store at `path`, waiting up to [`LOCK_WAIT`] while
    /// another process holds it (a node starting while `rb2 submit` finishes, two offline
    /// submits at once).
    pub fn open(path: &Path) -> Result<Store, StoreError> {
        Store::open_waiting(path, LOCK_WAIT)
    }

    /// Like [`Store::open`], waiting at most `wait` for the store's lock.
    pub fn open_waiting(path: &Path, wait: std::time::Duration) -> Result<Store, StoreError> {
        let started = std::time::Instant::now();
        // Every page's checksum is verified at open: a file altered outside redb (bit rot, a
        // bad disk, a half-copied backup) is refused with a named error, where a plain open
        // trusts it and the first read may panic. It reads the whole file once.
        let db = loop {
            match redb::Builder::new()
                .set_check_integrity_on_open(true)
                .create(path)
            {
                Ok(db) => break db,
                Err(redb::DatabaseError::DatabaseAlreadyOpen) if started.elapsed() < wait => {
                    std::thread::sleep(std::time::Duration::from_millis(50));
                }
                Err(redb::DatabaseError::DatabaseAlreadyOpen) => {
                    return Err(StoreError::Locked {
                        path: path.display().to_string(),
                        waited_ms: started.elapsed().as_millis() as u64,
                    });
                }
                Err(redb::DatabaseError::Storage(redb::StorageError::Corrupted(why))) => {
                    return Err(StoreError::Damaged {
                        path: path.display().to_string(),
                        why,
                    });
                }
                Err(e) => return Err(e.into()),
            }
        };
        let txn = db.begin_write()?;
        for t in [RECORDS, HEADS, CONFLICTS, PROOFS] {
            txn.open_table(t)?;
        }
        txn.open_table(META)?;
        txn.commit()?;
        Ok(Store {
            db,
            path: path.to_path_buf(),
        })
    }

    /// The store's file.
    pub fn path(&self) -> &Path {
        &self.path
    }

    /// The genesis this store was initialised with.
    pub fn genesis(&self) -> Result<Option<SignedRecord>, StoreError> {
        let txn = self.db.begin_read()?;
        let t = txn.open_table(META)?;
        let Some(v) = t.get("genesis")? else {
            return Ok(None);
        };
        SignedRecord::decode(v.value())
            .map(Some)
            .map_err(|e| StoreError::Corrupt {
                what: "meta/genesis".into(),
                why: e.to_string(),
            })
    }

    /// Binds the store to a federation (idempotent; refuses a different genesis).
    pub fn init_genesis(&self, genesis: &SignedRecord) -> Result<(), StoreError> {
        if let Some(g) = self.genesis()? {
            if g.id() != genesis.id() {
                return Err(StoreError::OtherFederation {
                    found: g.id().to_hex(),
                    expected: genesis.id().to_hex(),
                });
            }
            return Ok(());
        }
        let txn = self.db.begin_write()?;
        txn.open_table(META)?.insert("genesis", genesis.bytes())?;
        txn.commit()?;
        Ok(())
    }

    /// Whether this lab's own feed may be behind what its peers hold: set when the store was
    /// salvaged from a damaged file, cleared once a peer has shown it holds no more of the
    /// lab's feed (the node's pull rounds) or the admin confirms the salvaged head. While it is
    /// set the lab signs nothing: a record signed at a seq a peer already holds would fork
    /// the lab's feed, and the proof of it would freeze the lab.
    pub fn own_feed_unconfirmed(&self) -> Result<bool, StoreError> {
        let txn = self.db.begin_read()?;
        let t = txn.open_table(META)?;
        Ok(t.get(OWN_FEED_UNCONFIRMED)?.is_some())
    }

    /// Sets or clears [`Store::own_feed_unconfirmed`].
    pub fn set_own_feed_unconfirmed(&self, unconfirmed: bool) -> Result<(), StoreError> {
        let txn = self.db.begin_write()?;
        {
            let mut t = txn.open_table(META)?;
            if unconfirmed {
                t.insert(OWN_FEED_UNCONFIRMED, &[1u8][..])?;
            } else {
                t.remove(OWN_FEED_UNCONFIRMED)?;
            }
        }
        txn.commit()?;
        Ok(())
    }

    /// Writes a chunk in one transaction; when this returns Ok the chunk is durable.
    pub fn commit_chunk(&self, chunk: &Chunk<'_>) -> Result<(), StoreError> {
        if chunk.appends.is_empty() && chunk.equivocations.is_empty() {
            return Ok(());
        }
        let txn = self.db.begin_write()?;
        {
            let mut records = txn.open_table(RECORDS)?;
            let mut heads = txn.open_table(HEADS)?;
            // Appends extend their feeds in order, so a lab's last append is its new head.
            let mut new_heads: BTreeMap<LabId, (u64, RecordId)> = BTreeMap::new();
            for rec in &chunk.appends {
                let h = rec.header();
                let slot = slot_key(&h.lab, h.seq);
                records.insert(&slot[..], rec.bytes())?;
                new_heads.insert(h.lab, (h.seq, rec.id()));
            }
            for (lab, (seq, id)) in &new_heads {
                heads.insert(&lab.as_bytes()[..], &head_value(*seq, id)[..])?;
            }
            let mut conflicts = txn.open_table(CONFLICTS)?;
            let mut proofs = txn.open_table(PROOFS)?;
            for (rec, proof) in &chunk.equivocations {
                conflicts.insert(&rec.id().as_bytes()[..], rec.bytes())?;
                keep_lowest_proof(&mut proofs, &rec.header().lab, proof)?;
            }
        }
        txn.commit()?;
        Ok(())
    }

    /// `{lab: (seq, id)}` of every feed.
    pub fn heads(&self) -> Result<BTreeMap<LabId, (u64, RecordId)>, StoreError> {
        let txn = self.db.begin_read()?;
        let t = txn.open_table(HEADS)?;
        let mut out = BTreeMap::new();
        for row in t.iter()? {
            let (k, v) = row?;
            let (k, v) = (k.value(), v.value());
            let corrupt = || StoreError::Corrupt {
                what: "heads".into(),
                why: "malformed row".into(),
            };
            let lab = LabId(k.try_into().map_err(|_| corrupt())?);
            let seq = u64::from_be_bytes(
                v.get(..8)
                    .ok_or_else(corrupt)?
                    .try_into()
                    .map_err(|_| corrupt())?,
            );
            let id = RecordId(
                v.get(8..40)
                    .ok_or_else(corrupt)?
                    .try_into()
                    .map_err(|_| corrupt())?,
            );
            out.insert(lab, (seq, id));
        }
        Ok(out)
    }

    /// The envelope at `(lab, seq)`.
    pub fn get(&self, lab: &LabId, seq: u64) -> Result<Option<Vec<u8>>, StoreError> {
        let txn = self.db.begin_read()?;
        let t = txn.open_table(RECORDS)?;
        Ok(t.get(&slot_key(lab, seq)[..])?.map(|v| v.value().to_vec()))
    }

    /// Envelopes of `lab` with `from <= seq < to`, at most `max_bytes` in total (at least one).
    pub fn range(
        &self,
        lab: &LabId,
        from: u64,
        to: u64,
        max_bytes: usize,
    ) -> Result<Vec<Vec<u8>>, StoreError> {
        let txn = self.db.begin_read()?;
        let t = txn.open_table(RECORDS)?;
        let (lo, hi) = (slot_key(lab, from), slot_key(lab, to));
        let mut out = Vec::new();
        let mut size = 0;
        for row in t.range(&lo[..]..&hi[..])? {
            let (_, v) = row?;
            size += v.value().len();
            if size > max_bytes && !out.is_empty() {
                break;
            }
            out.push(v.value().to_vec());
        }
        Ok(out)
    }

    /// Every stored feed record, sorted by (lab, seq).
    pub fn all_records(&self) -> Result<Vec<SignedRecord>, StoreError> {
        self.snapshot()?.all_records()
    }

    /// The store as it is now, to be read later: a node takes it under its state lock (so it
    /// matches the ledger of that moment) and reads it after releasing the lock, while
    /// ingest commits go on.
    pub fn snapshot(&self) -> Result<Snapshot, StoreError> {
        Ok(Snapshot {
            txn: self.db.begin_read()?,
        })
    }

    /// The stored feed records of each lab from seq `next[lab]` on (every record of a lab
    /// not in `next`), sorted by (lab, seq): what was appended since a reader last read up to
    /// `next` (feeds only grow; `crate::board::RecordMirror`).
    pub fn records_from(
        &self,
        next: &BTreeMap<LabId, u64>,
    ) -> Result<Vec<SignedRecord>, StoreError> {
        let txn = self.db.begin_read()?;
        let heads = txn.open_table(HEADS)?;
        let t = txn.open_table(RECORDS)?;
        let mut out = Vec::new();
        for row in heads.iter()? {
            let (k, _) = row?;
            let lab = LabId(k.value().try_into().map_err(|_| StoreError::Corrupt {
                what: "heads".into(),
                why: "malformed row".into(),
            })?);
            let from = next.get(&lab).copied().unwrap_or(0);
            let (lo, hi) = (slot_key(&lab, from), slot_key(&lab, u64::MAX));
            for row in t.range(&lo[..]..=&hi[..])? {
                let (k, v) = row?;
                out.push(decode_stored(k.value(), v.value())?);
            }
        }
        Ok(out)
    }

    /// Whether no feed record is stored yet.
    pub fn is_empty(&self) -> Result<bool, StoreError> {
        Ok(self.len()? == 0)
    }

    /// Number of feed records stored.
    pub fn len(&self) -> Result<u64, StoreError> {
        let txn = self.db.begin_read()?;
        Ok(txn.open_table(RECORDS)?.len()?)
    }

    /// Stores a verified proof against `lab` unless one at a lower or equal seq is held
    /// already; returns whether it was stored.
    pub fn put_proof(&self, lab: &LabId, proof: &EquivocationProof) -> Result<bool, StoreError> {
        let txn = self.db.begin_write()?;
        let stored = {
            let mut proofs = txn.open_table(PROOFS)?;
            keep_lowest_proof(&mut proofs, lab, proof)?
        };
        txn.commit()?;
        Ok(stored)
    }

    /// The equivocation proofs held, one per frozen lab (the lowest seq known).
    pub fn proofs(&self) -> Result<Vec<EquivocationProof>, StoreError> {
        self.snapshot()?.proofs()
    }

    /// Finds a record by id: one scan of `records`, hashing each envelope (for tools and
    /// tests; nothing on the ingest or serving paths looks records up by id).
    pub fn locate(&self, id: &RecordId) -> Result<Option<(LabId, u64)>, StoreError> {
        let mut found = None;
        self.scan_ids(|rid, slot| {
            if rid == *id {
                found = Some(slot);
            }
            found.is_none()
        })?;
        Ok(found)
    }

    /// Every stored record's id and slot, computed from the records in one scan.
    pub fn id_index(&self) -> Result<BTreeMap<RecordId, (LabId, u64)>, StoreError> {
        let mut out = BTreeMap::new();
        self.scan_ids(|id, slot| {
            out.insert(id, slot);
            true
        })?;
        Ok(out)
    }

    /// Calls `f` with each record's id and slot until it returns false.
    fn scan_ids(
        &self,
        mut f: impl FnMut(RecordId, (LabId, u64)) -> bool,
    ) -> Result<(), StoreError> {
        let txn = self.db.begin_read()?;
        let t = txn.open_table(RECORDS)?;
        for row in t.iter()? {
            let (k, v) = row?;
            let slot = split_slot(k.value()).ok_or_else(|| StoreError::Corrupt {
                what: "records".into(),
                why: "a malformed key".into(),
            })?;
            if !f(RecordId(*blake3::hash(v.value()).as_bytes()), slot) {
                break;
            }
        }
        Ok(())
    }

    pub(crate) fn db(&self) -> &Database {
        &self.db
    }
}

/// Keeps one proof per lab, the one at the lowest seq: every node holding the same proofs
/// then holds the same one. Returns whether `proof` was stored.
fn keep_lowest_proof(
    proofs: &mut redb::Table<'_, &[u8], &[u8]>,
    lab: &LabId,
    proof: &EquivocationProof,
) -> Result<bool, StoreError> {
    let seq_of = |bytes: &[u8]| {
        let mut r = Reader::new(bytes);
        EquivocationProof::decode(&mut r)
            .ok()
            .and_then(|p| p.slot())
            .map(|(_, seq)| seq)
    };
    let held = proofs.get(&lab.as_bytes()[..])?.map(|v| seq_of(v.value()));
    let new_seq = proof.slot().map(|(_, seq)| seq);
    let better = match held {
        None => true,
        // A held value that does not decode is replaced by one that does.
        Some(None) => true,
        Some(Some(h)) => new_seq.is_some_and(|n| n < h),
    };
    if better {
        proofs.insert(&lab.as_bytes()[..], &proof.to_bytes()[..])?;
    }
    Ok(better)
}
