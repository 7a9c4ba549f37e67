//! `rb2 store check`: verify every stored record and rebuild the derived heads index.
//!
//! The records table is the truth; `heads` is recomputed from it and compared with what is
//! stored, and the retired `ids` table of older stores is dropped. Signatures are checked strictly (never batched) by replaying every
//! feed through the validator, so a record that only a batch check would accept is found.

use std::collections::BTreeMap;

use rb2_protocol::ids::{LabId, RecordId};
use redb::{ReadableDatabase, ReadableTable, ReadableTableMetadata};
use serde::Serialize;

use super::{HEADS, LEGACY_IDS, RECORDS, Store, StoreError, head_value, split_slot};
use crate::ledger::Ledger;

/// What `check_and_repair` found and did.
#[derive(Debug, Default, Serialize)]
pub struct CheckReport {
    pub records: u64,
    pub labs: usize,
    /// Records that fail strict decoding or validation, with the reason.
    pub invalid: Vec<String>,
    /// Head rows that were missing, stale or wrong and have been rewritten.
    pub repaired_heads: u64,
    /// Whether a legacy `ids` table (no longer kept, see `store`) was found and dropped.
    pub dropped_legacy_ids: bool,
}

/// Verifies every record and rewrites `heads` where it differs from the records.
pub fn check_and_repair(store: &Store) -> Result<CheckReport, StoreError> {
    let mut report = CheckReport::default();
    let genesis = store.genesis()?.ok_or_else(|| StoreError::Corrupt {
        what: "meta".into(),
        why: "no genesis".into(),
    })?;
    let mut ledger = Ledger::new(&genesis).map_err(|e| StoreError::Corrupt {
        what: "meta/genesis".into(),
        why: e.to_string(),
    })?;

    // Recompute the heads from the records, verifying each feed in order.
    let mut want_heads: BTreeMap<LabId, (u64, RecordId)> = BTreeMap::new();
    {
        let txn = store.db().begin_read()?;
        let t = txn.open_table(RECORDS)?;
        report.records = t.len()?;
        for row in t.iter()? {
            let (k, v) = row?;
            let Some((lab, seq)) = split_slot(k.value()) else {
                report
                    .invalid
                    .push("a records row with a malformed key".into());
                continue;
            };
            match ledger.replay_strict(v.value()) {
                Ok(rec) if rec.header().lab == lab && rec.header().seq == seq => {
                    want_heads.insert(lab, (seq, rec.id()));
                }
                Ok(_) => report.invalid.push(format!(
                    "{}/{seq}: stored under the wrong slot",
                    lab.short()
                )),
                Err(e) => report.invalid.push(format!("{}/{seq}: {e}", lab.short())),
            }
        }
    }
    report.labs = want_heads.len();

    let txn = store.db().begin_write()?;
    {
        let mut heads = txn.open_table(HEADS)?;
        let mut stale = Vec::new();
        for row in heads.iter()? {
            let (k, _) = row?;
            let lab: [u8; 32] = k.value().try_into().unwrap_or([0; 32]);
            if !want_heads.contains_key(&LabId(lab)) {
                stale.push(k.value().to_vec());
            }
        }
        for k in &stale {
            heads.remove(&k[..])?;
        }
        report.repaired_heads += stale.len() as u64;
        for (lab, (seq, id)) in &want_heads {
            let want = head_value(*seq, id);
            if heads.get(&lab.as_bytes()[..])?.map(|v| v.value().to_vec()) != Some(want.to_vec()) {
                heads.insert(&lab.as_bytes()[..], &want[..])?;
                report.repaired_heads += 1;
            }
        }
    }
    report.dropped_legacy_ids = txn.delete_table(LEGACY_IDS)?;
    txn.commit()?;
    Ok(report)
}

#[cfg(test)]
pub(super) mod tests {
    use rb2_protocol::body::Body;
    use rb2_protocol::record::SignedRecord;
    use rb2_protocol::sample::{SampleFederation, T0, method};

    use super::*;

    /// A store holding lab 10's certificate and `n` method registrations (in `recs`, the
    /// certificate first), ingested through the ledger.
    pub(crate) fn store_with_feed(n: u64) -> (tempfile::TempDir, Store, LabId, Vec<SignedRecord>) {
        let dir = tempfile::tempdir().unwrap();
        let store = Store::open(&dir.path().join("s.redb")).unwrap();
        let fed = SampleFederation::new();
        store.init_genesis(&fed.genesis_record).unwrap();
        let mut ledger = Ledger::new(&fed.genesis_record).unwrap();
        let (mut a, cert) = fed.lab(10, "org-a");
        let mut recs = vec![cert];
        for i in 0..n {
            let m = method(&format!("m{i}"));
            recs.push(
                a.append(Body::MethodRegister(m), T0 + 2000 + 1000 * i)
                    .unwrap(),
            );
        }
        let report = ledger
            .ingest(&store, recs.iter().map(|r| r.bytes().to_vec()).collect())
            .unwrap();
        assert_eq!(report.appended.len(), recs.len());
        (dir, store, a.lab(), recs)
    }

    /// A store file altered outside redb (seeded bit flips anywhere in it: bit rot, a bad
    /// disk, a half-copied backup) never makes opening or checking it panic: it is refused
    /// as damaged, by name, or it opens and `rb2 store check` reports on it (flips in free
    /// space or in what redb can repair).
    #[test]
    fn a_damaged_store_file_is_refused_by_name_and_never_panics() {
        use rand::{Rng, SeedableRng};
        let (dir, store, _, _) = store_with_feed(200);
        drop(store);
        let path = dir.path().join("s.redb");
        let clean = std::fs::read(&path).unwrap();
        let mut rng = rand::rngs::StdRng::seed_from_u64(7);
        let mut damaged = 0;
        for round in 0..40 {
            let mut bytes = clean.clone();
            let at = rng.gen_range(0..bytes.len());
            let len = rng.gen_range(1..64).min(bytes.len() - at);
            for b in &mut bytes[at..at + len] {
                *b ^= 0xa5;
            }
            std::fs::write(&path, &bytes).unwrap();
            let outcome = std::panic::catch_unwind(|| match Store::open(&path) {
                Err(StoreError::Damaged { why, .. }) => {
                    assert!(!why.is_empty());
                    true
                }
                Err(_) => false,
                Ok(s) => {
                    let _ = check_and_repair(&s);
                    false
                }
            });
            match outcome {
                Ok(was_damaged) => damaged += usize::from(was_damaged),
                Err(_) => panic!("round {round}: {len} bytes flipped at {at} made the store panic"),
            }
        }
        assert!(damaged > 0, "no flip was caught as damage");
    }

    #[test]
    fn damaged_heads_are_rebuilt_from_the_records() {
        let (_dir, store, lab, recs) = store_with_feed(2);
        let cert = &recs[0];
        let heads = store.heads().unwrap();

        // Damage: point the head at seq 0, add a bogus head, and leave a legacy ids table.
        let txn = store.db().begin_write().unwrap();
        {
            let mut h = txn.open_table(HEADS).unwrap();
            h.insert(&lab.as_bytes()[..], &head_value(0, &cert.id())[..])
                .unwrap();
            h.insert(&[7u8; 32][..], &head_value(3, &cert.id())[..])
                .unwrap();
            let mut ids = txn.open_table(LEGACY_IDS).unwrap();
            ids.insert(&[7u8; 32][..], &[0u8; 40][..]).unwrap();
        }
        txn.commit().unwrap();

        let report = check_and_repair(&store).unwrap();
        assert!(report.invalid.is_empty(), "{:?}", report.invalid);
        assert_eq!(report.repaired_heads, 2);
        assert!(report.dropped_legacy_ids);
        assert_eq!(store.heads().unwrap(), heads);
        // A second check finds nothing left to repair.
        let again = check_and_repair(&store).unwrap();
        assert_eq!((again.repaired_heads, again.dropped_legacy_ids), (0, false));
    }

    #[test]
    fn records_are_found_by_id_from_the_records_alone() {
        let (_dir, store, lab, recs) = store_with_feed(1);
        let (cert, r1) = (&recs[0], &recs[1]);
        assert_eq!(store.locate(&r1.id()).unwrap(), Some((lab, 1)));
        assert_eq!(
            store.locate(&rb2_protocol::ids::RecordId([7; 32])).unwrap(),
            None
        );
        let index = store.id_index().unwrap();
        assert_eq!(index.len(), 2);
        assert_eq!(index[&cert.id()], (lab, 0));
    }
}
