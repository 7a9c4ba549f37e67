//! The export file: everything needed to re-derive a board offline, byte for byte.
//!
//! ```text
//! magic "RB2LOG\0" | version u16 (1) | genesis: bytes | records: seq<bytes> (sorted by lab, seq)
//! | proofs: seq<bytes> (canonical EquivocationProof bodies) | digest: str (board digest at export)
//! ```
//! Integers little-endian, `bytes`/`seq`/`str` with `u32` length prefixes, as in SPEC.md.
//! Certificates are in `records` (record 0 of each lab feed); the cut is the records' heads.

use rb2_protocol::body::{Canonical, EquivocationProof};
use rb2_protocol::codec::{Reader, Writer};
use rb2_protocol::record::{MAX_BODY, SignedRecord};

use crate::boards::{DerivedBoard, derive_from};
use crate::ledger::Ledger;

const MAGIC: &[u8; 7] = b"RB2LOG\0";
const VERSION: u16 = 1;

pub struct Export {
    pub genesis: SignedRecord,
    pub records: Vec<SignedRecord>,
    pub proofs: Vec<EquivocationProof>,
    pub digest: String,
}

impl Export {
    pub fn to_bytes(&self) -> Vec<u8> {
        let mut w = Writer::new();
        w.raw(MAGIC);
        w.u16(VERSION);
        w.bytes(self.genesis.bytes());
        w.seq(&self.records, |w, r| w.bytes(r.bytes()));
        w.seq(&self.proofs, |w, p| w.bytes(&p.to_bytes()));
        w.str(&self.digest);
        w.into_bytes()
    }

    /// Parses an export strictly; every record is decoded strictly (signatures are checked
    /// when the records are replayed).
    pub fn from_bytes(bytes: &[u8]) -> anyhow::Result<Export> {
        let mut r = Reader::new(bytes);
        let at = r.offset();
        if &r.array::<7>("the export magic \"RB2LOG\\0\"")? != MAGIC {
            anyhow::bail!("at byte {at}: not an rb2 export (bad magic)");
        }
        let version = r.u16("the export version")?;
        if version != VERSION {
            anyhow::bail!("export version {version} is not supported (this build reads {VERSION})");
        }
        let limit = MAX_BODY + 1024;
        let genesis = SignedRecord::decode(r.bytes(limit, "the genesis record")?)
            .map_err(|e| anyhow::anyhow!("genesis: {e}"))?;
        let records = r.seq(usize::MAX, 4, "the records", |r| {
            let start = r.offset();
            let b = r.bytes(limit, "a record")?;
            SignedRecord::decode(b).map_err(|e| rb2_protocol::codec::DecodeError {
                offset: start + 4 + e.offset,
                ..e
            })
        })?;
        let proofs = r.seq(usize::MAX, 4, "the proofs", |r| {
            let b = r.bytes(2 * limit, "a proof")?;
            EquivocationProof::decode(&mut Reader::new(b))
        })?;
        let digest = r.string(256, "the board digest")?;
        r.finish("the end of the export")?;
        Ok(Export {
            genesis,
            records,
            proofs,
            digest,
        })
    }
}

/// The export of a store as `ledger` (loaded from it) sees it, with the board digest.
pub fn snapshot(store: &crate::store::Store, ledger: &Ledger) -> anyhow::Result<Export> {
    let records = store.all_records()?;
    let board = derive_from(ledger, records.clone());
    Ok(Export {
        genesis: ledger.genesis_record().clone(),
        records,
        proofs: store.proofs()?,
        digest: board.digest,
    })
}

/// Rebuilds the ledger from an export with strict signature checks (lab feeds first, the
/// root feed last, so a later revocation never rejects a record a live node accepted), and
/// derives the board.
pub fn reproduce(export: &Export) -> anyhow::Result<(Ledger, DerivedBoard)> {
    let mut ledger = Ledger::new(&export.genesis)?;
    let root = export.genesis.header().lab;
    let (root_recs, lab_recs): (Vec<&SignedRecord>, Vec<&SignedRecord>) =
        export.records.iter().partition(|r| r.header().lab == root);
    for rec in lab_recs.into_iter().chain(root_recs) {
        ledger.replay_strict(rec.bytes()).map_err(|e| {
            anyhow::anyhow!(
                "record {}/{} ({}): {e}",
                rec.header().lab.short(),
                rec.header().seq,
                rec.id().short()
            )
        })?;
    }
    for p in &export.proofs {
        ledger.bind_proof(p.clone());
    }
    let board = derive_from(&ledger, export.records.clone());
    Ok((ledger, board))
}
