//! The export file: a federation's whole signed log in one file, for offline reproduction
//! (`rb2 reproduce`) and for seeding a node (`rb2 import`). Specified in SPEC.md §Export.
//!
//! ```text
//! magic "RB2LOG\0" | version u16 (1) | genesis: bytes | records: seq<bytes> (sorted by lab, seq)
//! | proofs: seq<bytes> (canonical EquivocationProof bodies) | digest: str (board digest at export)
//! ```
//! Integers little-endian, `bytes`/`seq`/`str` with `u32` length prefixes, as in SPEC.md.
//! Certificates are in `records` (record 0 of each lab feed); the cut is the records' heads.
//! Decoding is strict (every record decoded strictly, nothing after the digest); signatures
//! are checked by whoever replays the records.

// Parses input a peer, a web page or a file controls: no index or slice may panic.
#![deny(clippy::indexing_slicing, clippy::string_slice)]

use crate::body::{Canonical, EquivocationProof};
use crate::codec::{DecodeError, Reader, Writer};
use crate::record::{MAX_BODY, SignedRecord};

/// The file's first seven bytes.
pub const MAGIC: &[u8; 7] = b"RB2LOG\0";
/// The only version this build reads and writes.
pub const VERSION: u16 = 1;
/// Longest board digest accepted (a BLAKE3 hex digest is 64 characters).
pub const MAX_DIGEST_LEN: usize = 256;

/// A decoded export file.
#[derive(Debug, Clone)]
pub struct Export {
    pub genesis: SignedRecord,
    pub records: Vec<SignedRecord>,
    pub proofs: Vec<EquivocationProof>,
    /// The board digest the exporting node derived from exactly these records.
    pub digest: String,
}

/// Why bytes are not an export file.
#[derive(Debug, Clone, PartialEq, Eq, thiserror::Error)]
pub enum ExportError {
    #[error("not an rb2 export: the file does not start with \"RB2LOG\\0\"")]
    BadMagic,
    #[error("export version {0} is not supported (this build reads version {VERSION})")]
    Version(u16),
    #[error("the export's genesis record: {0}")]
    Genesis(DecodeError),
    #[error("{0}")]
    Decode(#[from] DecodeError),
}

impl Export {
    /// The canonical bytes of the file.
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
    /// when the records are replayed). Errors name the byte offset at fault.
    pub fn from_bytes(bytes: &[u8]) -> Result<Export, ExportError> {
        let mut r = Reader::new(bytes);
        if &r.array::<7>("the export magic \"RB2LOG\\0\"")? != MAGIC {
            return Err(ExportError::BadMagic);
        }
        let version = r.u16("the export version")?;
        if version != VERSION {
            return Err(ExportError::Version(version));
        }
        let limit = MAX_BODY + 1024;
        let start = r.offset();
        let genesis = SignedRecord::decode(r.bytes(limit, "the genesis record")?).map_err(|e| {
            ExportError::Genesis(DecodeError {
                offset: start + 4 + e.offset,
                ..e
            })
        })?;
        let records = r.seq(usize::MAX, 4, "the records", |r| {
            let start = r.offset();
            let b = r.bytes(limit, "a record")?;
            SignedRecord::decode(b).map_err(|e| DecodeError {
                offset: start + 4 + e.offset,
                ..e
            })
        })?;
        let proofs = r.seq(usize::MAX, 4, "the proofs", |r| {
            let start = r.offset();
            let b = r.bytes(2 * limit, "a proof")?;
            EquivocationProof::decode(&mut Reader::nested(b, start + 4))
        })?;
        let digest = r.string(MAX_DIGEST_LEN, "the board digest")?;
        r.finish("the end of the export")?;
        Ok(Export {
            genesis,
            records,
            proofs,
            digest,
        })
    }
}
