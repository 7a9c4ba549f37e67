//! What travels in Zenoh payloads besides single records.
//!
//! Feed replies are *chunks*: records back to back, each behind a `u32` little-endian length,
//! at most `MAX_CHUNK` bytes per reply. Heads are JSON `{"<lab hex>": [seq, "<id hex>"]}`.

// Parses input a peer, a web page or a file controls: no index or slice may panic.
#![deny(clippy::indexing_slicing, clippy::string_slice)]

use std::collections::BTreeMap;

use crate::ids::{LabId, RecordId};

/// Largest feed reply payload (one Zenoh reply).
pub const MAX_CHUNK: usize = 1 << 20;
/// Most records asked for in one feed query.
pub const MAX_RANGE: u64 = 20_000;

pub fn encode_chunk(records: &[Vec<u8>]) -> Vec<u8> {
    let mut out = Vec::with_capacity(records.iter().map(|r| r.len() + 4).sum());
    for r in records {
        out.extend_from_slice(&(r.len() as u32).to_le_bytes());
        out.extend_from_slice(r);
    }
    out
}

/// Splits a chunk; a malformed tail is dropped (each record is verified on its own anyway).
pub fn decode_chunk(mut bytes: &[u8]) -> Vec<Vec<u8>> {
    let mut out = Vec::new();
    while let Some((len, rest)) = bytes.split_first_chunk::<4>() {
        let n = u32::from_le_bytes(*len) as usize;
        let (Some(rec), Some(after)) = (rest.get(..n), rest.get(n..)) else {
            break;
        };
        out.push(rec.to_vec());
        bytes = after;
    }
    out
}

pub type Heads = BTreeMap<LabId, (u64, RecordId)>;

pub fn encode_heads(heads: &Heads) -> Vec<u8> {
    serde_json::to_vec(heads).unwrap_or_default()
}

pub fn decode_heads(bytes: &[u8]) -> Option<Heads> {
    serde_json::from_slice(bytes).ok()
}

#[cfg(test)]
#[allow(clippy::indexing_slicing)]
mod tests {
    use super::*;

    #[test]
    fn chunks_round_trip_and_tolerate_damage() {
        let recs = vec![vec![1, 2, 3], vec![], vec![9; 300]];
        let bytes = encode_chunk(&recs);
        assert_eq!(decode_chunk(&bytes), recs);
        assert_eq!(decode_chunk(&bytes[..bytes.len() - 1]), recs[..2].to_vec());
        assert!(decode_chunk(&[255, 255, 255, 255, 1]).is_empty());
    }
}
