//! Signature verification of many records: a batch fast path with a strict fallback.
//!
//! `verify_strict` is the acceptance rule. Batch verification (one random linear
//! combination of all equations) is ~2× cheaper per signature; when a chunk's batch equation
//! fails, every record of that chunk is re-checked strictly to find the bad ones.
//!
//! Where batch and strict could disagree, and what closes the gap:
//! - weak or torsioned public keys: refused when a key is admitted (`PublicKey::from_bytes`);
//! - a non-canonical encoding of `R`: checked here before the batch;
//! - an `R` with a small-order component: the one case left. Only the key holder can make
//!   such a signature, batch accepts it with probability about 1/8, and strict never does;
//!   `strict_only` (used by `rb2 reproduce` and `rb2 store check`) exposes such a lab.

// Parses input a peer, a web page or a file controls: no index or slice may panic.
#![deny(clippy::indexing_slicing, clippy::string_slice)]

use crate::keys::{PublicKey, SignatureInvalid};
use crate::record::SignedRecord;

/// Records per batch equation. Larger chunks amortise better but cost more on a failure.
pub const CHUNK: usize = 256;

/// The fewest records a thread takes: below this a batch equation amortises too little to
/// be worth a thread.
pub const MIN_PER_THREAD: usize = 64;

/// Verifies each `(record, key)` pair; the result has one entry per pair, in order. Spread
/// over the cores this process may use (a node's catch-up ingests a 256-record chunk at a
/// time, so one chunk is split too); the answer is the same on any number of threads, since
/// each record's result is its own signature's.
pub fn verify_records(items: &[(&SignedRecord, &PublicKey)]) -> Vec<Result<(), SignatureInvalid>> {
    verify_records_on(items, cores())
}

/// [`verify_records`] on at most `threads` threads.
pub fn verify_records_on(
    items: &[(&SignedRecord, &PublicKey)],
    threads: usize,
) -> Vec<Result<(), SignatureInvalid>> {
    spread(items, threads, verify_part)
}

/// Strict verification of every pair, no batching, spread over the cores like
/// [`verify_records`].
pub fn strict_only(items: &[(&SignedRecord, &PublicKey)]) -> Vec<Result<(), SignatureInvalid>> {
    spread(items, cores(), strict_part)
}

type Results = Vec<Result<(), SignatureInvalid>>;

/// The cores this process may use, read once (`available_parallelism` reads the cgroup's
/// quota files on every call, which a per-chunk path should not).
fn cores() -> usize {
    static CORES: std::sync::OnceLock<usize> = std::sync::OnceLock::new();
    *CORES.get_or_init(|| std::thread::available_parallelism().map_or(1, std::num::NonZero::get))
}

/// `check` over `items` on at most `threads` threads (scoped, this one among them), each on
/// a contiguous part of at least [`MIN_PER_THREAD`] records; results in order.
fn spread(
    items: &[(&SignedRecord, &PublicKey)],
    threads: usize,
    check: fn(&[(&SignedRecord, &PublicKey)]) -> Results,
) -> Results {
    let threads = threads.min(items.len() / MIN_PER_THREAD).max(1);
    if threads == 1 {
        return check(items);
    }
    let per = items.len().div_ceil(threads);
    std::thread::scope(|s| {
        let mut parts = items.chunks(per);
        let first = parts.next().unwrap_or_default();
        let spawned: Vec<_> = parts
            .map(|part| (part, s.spawn(move || check(part))))
            .collect();
        let mut out = check(first);
        out.reserve(items.len().saturating_sub(out.len()));
        for (part, handle) in spawned {
            // A thread that died (it cannot: nothing here panics) is redone here, strictly.
            out.extend(handle.join().unwrap_or_else(|_| strict_part(part)));
        }
        out
    })
}

fn strict_part(items: &[(&SignedRecord, &PublicKey)]) -> Results {
    items.iter().map(|(r, k)| r.verify_strict(k)).collect()
}

/// One thread's share: batch equations of up to [`CHUNK`] records, strict on a failure.
fn verify_part(items: &[(&SignedRecord, &PublicKey)]) -> Results {
    let mut out = Vec::with_capacity(items.len());
    for chunk in items.chunks(CHUNK) {
        if batch_ok(chunk) {
            out.extend(std::iter::repeat_n(Ok(()), chunk.len()));
        } else {
            out.extend(chunk.iter().map(|(r, k)| r.verify_strict(k)));
        }
    }
    out
}

fn batch_ok(chunk: &[(&SignedRecord, &PublicKey)]) -> bool {
    if !chunk
        .iter()
        .all(|(r, _)| r_is_canonical(&r.signature().r_bytes()[..]))
    {
        return false;
    }
    let messages: Vec<&[u8]> = chunk.iter().map(|(r, _)| r.signed_bytes()).collect();
    let signatures: Vec<ed25519_dalek::Signature> =
        chunk.iter().map(|(r, _)| *r.signature()).collect();
    let keys: Vec<ed25519_dalek::VerifyingKey> =
        chunk.iter().map(|(_, k)| *k.verifying_key()).collect();
    ed25519_dalek::verify_batch(&messages, &signatures, &keys).is_ok()
}

/// True when a compressed Edwards point encodes its y coordinate below p = 2^255 - 19 and
/// is not the non-canonical "negative zero" x (strict verification compares `R` byte for
/// byte with the canonical encoding, so anything else fails it).
fn r_is_canonical(r: &[u8]) -> bool {
    let mut y = [0u8; 32];
    y.copy_from_slice(r);
    let sign = y[31] >> 7;
    y[31] &= 0x7f;
    // y >= p  <=>  y is one of 2^255-19 .. 2^255-1: low byte >= 0xed, middle bytes 0xff, top 0x7f.
    let ge_p = y[0] >= 0xed && y[1..31].iter().all(|&b| b == 0xff) && y[31] == 0x7f;
    // x = 0 happens for y = 1 and y = p - 1; there the sign bit must be 0.
    let y_is_one = y[0] == 1 && y[1..].iter().all(|&b| b == 0);
    let y_is_minus_one = y[0] == 0xec && y[1..31].iter().all(|&b| b == 0xff) && y[31] == 0x7f;
    !ge_p && !(sign == 1 && (y_is_one || y_is_minus_one))
}

#[cfg(test)]
#[allow(clippy::indexing_slicing)]
mod tests {
    use super::r_is_canonical;

    #[test]
    fn canonical_r_check() {
        let mut p = [0xffu8; 32];
        p[0] = 0xed;
        p[31] = 0x7f;
        assert!(!r_is_canonical(&p), "y = p is non-canonical");
        let mut one = [0u8; 32];
        one[0] = 1;
        assert!(r_is_canonical(&one));
        one[31] = 0x80;
        assert!(!r_is_canonical(&one), "negative zero x");
        let mut below = p;
        below[0] = 0xec;
        assert!(r_is_canonical(&below));
    }
}
