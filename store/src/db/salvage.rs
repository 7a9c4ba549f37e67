//! `rb2 store check --salvage`: what a damaged store file still holds, kept in a new one.
//!
//! A store file the integrity check refuses (bit rot, a bad disk, a half-copied backup) may
//! still hold most of its records, and some of them may be on no peer yet: the lab's own
//! records acknowledged just before the damage. Salvage reads every row it can from a copy
//! of the damaged file, trusting nothing it reads: each record goes through the ledger's
//! ingest into a fresh store, as a peer's record would, so only what verifies is kept. The
//! damaged file itself is left untouched beside the new one, as evidence.
//!
//! A damaged B-tree page loses the rows under it. The scan reads in key order; when a read
//! fails (an error, or a panic inside redb on a page it trusts), it jumps ahead over the key
//! space in growing steps until a read succeeds again, so one bad page costs its own rows
//! and not the rest of the file. The number of jumps is bounded by the key's bits per bad
//! region, and a file with more bad regions than [`MAX_BAD_REGIONS`] stops the scan.
//!
//! The new store is marked [`Store::own_feed_unconfirmed`]: what was lost may include this
//! lab's latest records, which its peers hold, and signing before they are pulled back would
//! fork the lab's feed.

use std::panic::{AssertUnwindSafe, catch_unwind};
use std::path::Path;

use rb2_protocol::record::SignedRecord;
use redb::{ReadableDatabase, ReadableTable, ReadableTableMetadata};
use serde::Serialize;

use super::{RECORDS, Store, split_slot};
use crate::LabError;
use crate::ledger::Ledger;

/// Bad regions a scan steps over before it gives the rest of the file up.
pub const MAX_BAD_REGIONS: usize = 4096;
const KEY_LEN: usize = 40;

/// What `salvage` read and kept.
#[derive(Debug, Default, Serialize)]
pub struct SalvageReport {
    /// Rows the damaged file claimed to hold in `records`, when its table could be opened.
    pub rows_claimed: Option<u64>,
    /// Rows read from the damaged file.
    pub rows_read: u64,
    /// Records the new store accepted (each verified as ingest verifies a peer's).
    pub kept: u64,
    /// Rows read but not kept: damaged themselves, or after a damaged or missing record of
    /// their feed (a feed is a hash chain: the node pulls the rest from its peers).
    pub not_kept: u64,
    /// What could not be read, region by region, and records the ledger refused.
    pub problems: Vec<String>,
}

/// Reads what it can of the damaged store at `damaged` (left as it is: the scan works on a
/// copy beside it) into a new store at `into`, bound to `genesis`, and marks the new store's
/// own feed unconfirmed.
pub fn salvage(
    damaged: &Path,
    into: &Path,
    genesis: &SignedRecord,
) -> Result<SalvageReport, LabError> {
    let mut report = SalvageReport::default();
    let work = damaged.with_extension("salvaging");
    std::fs::copy(damaged, &work).map_err(LabError::io("copying the damaged store to", &work))?;
    let rows = quietly(|| read_rows(&work, &mut report));
    let _ = std::fs::remove_file(&work);
    report.rows_read = rows.len() as u64;

    let store = Store::open(into)?;
    store.init_genesis(genesis)?;
    let mut ledger = Ledger::load(&store, genesis)?;
    // A lab's records verify only after its admission, which sits in another lab's feed that
    // may sort after it: ingest in passes until a pass keeps nothing new.
    let mut pending = rows;
    let mut refused = Vec::new();
    loop {
        let before = pending.len();
        let mut kept = std::collections::BTreeSet::new();
        refused.clear();
        let chunks = pending.chunks(1024).map(<[Vec<u8>]>::to_vec);
        ledger.ingest_chunks(&store, chunks, |r| {
            kept.extend(r.appended.iter().map(SignedRecord::id));
            refused.extend(r.rejected.iter().map(crate::error::sentence));
        })?;
        report.kept += kept.len() as u64;
        pending.retain(|b| {
            SignedRecord::decode(b).is_ok_and(|r| !kept.contains(&r.id()) && !held(&store, &r))
        });
        if pending.is_empty() || pending.len() == before {
            break;
        }
    }
    report.not_kept = pending.len() as u64;
    report.problems.extend(refused);
    store.set_own_feed_unconfirmed(true)?;
    Ok(report)
}

fn held(store: &Store, rec: &SignedRecord) -> bool {
    let h = rec.header();
    store
        .get(&h.lab, h.seq)
        .ok()
        .flatten()
        .is_some_and(|b| b == rec.bytes())
}

/// Runs `f` with the panic message of a redb panic on a damaged page kept off stderr (the
/// scan reports each unreadable region itself).
fn quietly<T>(f: impl FnOnce() -> T) -> T {
    let hook = std::panic::take_hook();
    std::panic::set_hook(Box::new(|_| {}));
    let out = f();
    std::panic::set_hook(hook);
    out
}

/// Every row of `records` that reads, in key order.
fn read_rows(path: &Path, report: &mut SalvageReport) -> Vec<Vec<u8>> {
    let opened = catch_unwind(|| redb::Builder::new().open(path));
    let db = match opened {
        Ok(Ok(db)) => db,
        Ok(Err(e)) => {
            report.problems.push(format!("the file does not open: {e}"));
            return Vec::new();
        }
        Err(_) => {
            report
                .problems
                .push("the file does not open: redb failed on its header".into());
            return Vec::new();
        }
    };
    report.rows_claimed = catch_unwind(AssertUnwindSafe(|| {
        let txn = db.begin_read().ok()?;
        txn.open_table(RECORDS).ok()?.len().ok()
    }))
    .ok()
    .flatten();
    let mut rows = Vec::new();
    let mut from = [0u8; KEY_LEN];
    let mut bad_regions = 0;
    loop {
        let (last, failed) = scan(&db, &from, &mut rows);
        let Some(why) = failed else { break };
        bad_regions += 1;
        let after = last.unwrap_or(from);
        let resume = (0..KEY_LEN * 8)
            .filter_map(|bit| add_pow2(&after, bit))
            .find(|k| readable(&db, k));
        report.problems.push(format!(
            "records after {}: unreadable ({why}){}",
            describe(&after),
            match &resume {
                Some(k) => format!("; read again from {}", describe(k)),
                None => String::new(),
            }
        ));
        match resume {
            Some(k) if bad_regions < MAX_BAD_REGIONS => from = k,
            Some(_) => {
                report.problems.push(format!(
                    "stopped after {MAX_BAD_REGIONS} unreadable regions"
                ));
                break;
            }
            None => break,
        }
    }
    rows
}

/// Reads rows from `from` on until the end or the first failure: the last key read, and
/// why it stopped early.
fn scan(
    db: &redb::Database,
    from: &[u8; KEY_LEN],
    rows: &mut Vec<Vec<u8>>,
) -> (Option<[u8; KEY_LEN]>, Option<String>) {
    let mut last = None;
    let outcome = catch_unwind(AssertUnwindSafe(|| -> Result<(), String> {
        let txn = db.begin_read().map_err(|e| e.to_string())?;
        let t = txn.open_table(RECORDS).map_err(|e| e.to_string())?;
        for row in t.range(&from[..]..).map_err(|e| e.to_string())? {
            let (k, v) = row.map_err(|e| e.to_string())?;
            if let Ok(key) = <[u8; KEY_LEN]>::try_from(k.value()) {
                rows.push(v.value().to_vec());
                last = Some(key);
            }
        }
        Ok(())
    }));
    match outcome {
        Ok(Ok(())) => (last, None),
        Ok(Err(why)) => (last, Some(why)),
        Err(_) => (last, Some("redb failed on a damaged page".into())),
    }
}

/// Whether the first row at or after `from` reads (or there is none).
fn readable(db: &redb::Database, from: &[u8; KEY_LEN]) -> bool {
    catch_unwind(AssertUnwindSafe(|| -> Option<()> {
        let txn = db.begin_read().ok()?;
        let t = txn.open_table(RECORDS).ok()?;
        match t.range(&from[..]..).ok()?.next() {
            None | Some(Ok(_)) => Some(()),
            Some(Err(_)) => None,
        }
    }))
    .ok()
    .flatten()
    .is_some()
}

/// `key + 2^bit` as a big-endian number; `None` past the end of the key space.
fn add_pow2(key: &[u8; KEY_LEN], bit: usize) -> Option<[u8; KEY_LEN]> {
    let mut out = *key;
    let mut i = KEY_LEN.checked_sub(1 + bit / 8)?;
    let mut carry = 1u16 << (bit % 8);
    loop {
        let sum = u16::from(*out.get(i)?) + carry;
        *out.get_mut(i)? = (sum & 0xff) as u8;
        carry = sum >> 8;
        if carry == 0 {
            return Some(out);
        }
        i = i.checked_sub(1)?;
    }
}

fn describe(key: &[u8; KEY_LEN]) -> String {
    if *key == [0; KEY_LEN] {
        return "the start".into();
    }
    split_slot(key).map_or_else(
        || "the start".into(),
        |(lab, seq)| format!("{}/{seq}", lab.short()),
    )
}

#[cfg(test)]
mod tests {
    use rand::{Rng, SeedableRng};

    use super::super::check::{check_and_repair, tests::store_with_feed};
    use super::*;

    /// Seeded damage anywhere in a store file of 301 records (one lab's feed): every file the
    /// integrity check refuses is salvaged without a panic, into a store that checks clean and
    /// signs nothing until its own feed is confirmed, holding a prefix of the feed, byte for
    /// byte, that stops before the first record the damage touched. Over the rounds, most of
    /// the records before the damage are kept (the rest sat on pages the damage made
    /// unreadable).
    #[test]
    fn a_damaged_store_keeps_what_still_verifies() {
        let (dir, store, _, recs) = store_with_feed(300);
        let genesis = store.genesis().unwrap().unwrap();
        drop(store);
        let path = dir.path().join("s.redb");
        let clean = std::fs::read(&path).unwrap();
        // Where each record's bytes sit in the file, found independently of redb.
        let offsets: Vec<usize> = recs
            .iter()
            .map(|r| {
                clean
                    .windows(r.bytes().len())
                    .position(|w| w == r.bytes())
                    .expect("each record is stored whole")
            })
            .collect();
        let mut rng = rand::rngs::StdRng::seed_from_u64(15_003);
        let (mut salvaged, mut kept, mut intact_prefixes) = (0u64, 0u64, 0u64);
        for round in 0..30 {
            let mut bytes = clean.clone();
            let at = rng.gen_range(0..bytes.len());
            let len = rng.gen_range(1..256).min(bytes.len() - at);
            for b in &mut bytes[at..at + len] {
                *b ^= 0x5a;
            }
            let damaged = dir.path().join("damaged.redb");
            std::fs::write(&damaged, &bytes).unwrap();
            if !matches!(
                Store::open(&damaged),
                Err(super::super::StoreError::Damaged { .. })
            ) {
                continue;
            }
            std::fs::write(&damaged, &bytes).unwrap();
            let into = dir.path().join(format!("new-{round}.redb"));
            let report = salvage(&damaged, &into, &genesis)
                .unwrap_or_else(|e| panic!("round {round}: salvage failed: {e}"));
            assert_eq!(
                std::fs::read(&damaged).unwrap(),
                bytes,
                "the damaged file is kept"
            );
            let new = Store::open(&into).unwrap();
            assert!(check_and_repair(&new).unwrap().invalid.is_empty());
            assert!(new.own_feed_unconfirmed().unwrap());
            let held = new.all_records().unwrap();
            let touched = offsets
                .iter()
                .zip(&recs)
                .position(|(o, r)| *o < at + len && at < o + r.bytes().len())
                .unwrap_or(recs.len());
            assert!(
                held.len() <= touched,
                "round {round}: a damaged record was kept"
            );
            for (h, r) in held.iter().zip(&recs) {
                assert_eq!(
                    h.bytes(),
                    r.bytes(),
                    "round {round}: not a prefix of the feed"
                );
            }
            assert_eq!(new.len().unwrap(), report.kept);
            salvaged += 1;
            kept += report.kept;
            intact_prefixes += touched as u64;
        }
        eprintln!(
            "salvage: kept {kept} of {intact_prefixes} records before the damage, {salvaged} files"
        );
        assert!(salvaged >= 5, "only {salvaged} rounds damaged the file");
        assert!(
            kept * 10 >= intact_prefixes * 8,
            "kept {kept} of the {intact_prefixes} records before the damage, over {salvaged} files"
        );
    }

    #[test]
    fn key_steps_carry_and_stop_at_the_end_of_the_key_space() {
        let mut k = [0u8; KEY_LEN];
        k[KEY_LEN - 1] = 0xff;
        let next = add_pow2(&k, 0).unwrap();
        assert_eq!(next[KEY_LEN - 2..], [1, 0]);
        assert_eq!(add_pow2(&[0u8; KEY_LEN], 12).unwrap()[KEY_LEN - 2], 0x10);
        assert!(add_pow2(&[0xff; KEY_LEN], 0).is_none());
        assert!(add_pow2(&[0u8; KEY_LEN], KEY_LEN * 8).is_none());
        assert_eq!(add_pow2(&[0u8; KEY_LEN], KEY_LEN * 8 - 1).unwrap()[0], 0x80);
    }
}
