//! Seeding a new node from an export: `rb2 import` brings every record in, verified, and the
//! seeded store derives the same board as the node that exported it.

use rb2_protocol::task::Task;
use rb2_tests::{federation, results};

#[test]
fn an_imported_log_rebuilds_the_same_board() {
    let tmp = tempfile::tempdir().unwrap();
    let labs = federation(tmp.path(), 3, 1000);
    // Lab 1 signs results offline (no daemon), then exports its store.
    let (store, mut st) = rb2_store::lab::open_lab(&labs[0]).unwrap().into_state();
    for (i, m) in ["BC-Open", "NDP", "MOReL"].iter().enumerate() {
        let r = results(Task::Zipping, m, 0.8 - 0.3 * i as f64, i as u64, "c1");
        let bodies = rb2_store::submit::bodies_for(&r, &st.ledger).unwrap();
        st.author(&store, bodies).unwrap();
    }
    let export = rb2_store::export::snapshot(&store, &st.ledger).unwrap();
    drop(st);
    drop(store);
    let file = tmp.path().join("log.rb2");
    std::fs::write(&file, export.to_bytes()).unwrap();

    // Lab 2 has never run: import seeds its store.
    rb2::cmd::node::export::import(
        rb2::cmd::node::export::ImportArgs {
            dir: labs[1].0.clone(),
            file: file.clone(),
        },
        false,
    )
    .unwrap();
    let store2 = rb2_store::db::Store::open(&labs[1].store()).unwrap();
    assert_eq!(store2.len().unwrap(), export.records.len() as u64);
    let report = rb2_store::db::check_and_repair(&store2).unwrap();
    assert!(report.invalid.is_empty(), "{:?}", report.invalid);
    let genesis = store2.genesis().unwrap().unwrap();
    let ledger2 = rb2_store::ledger::Ledger::load(&store2, &genesis).unwrap();
    let again = rb2_store::export::snapshot(&store2, &ledger2).unwrap();
    assert_eq!(
        again.digest, export.digest,
        "the imported store derives a different board"
    );

    // A damaged export is refused with a reason, and lab 3's store gets nothing from it.
    let mut bytes = export.to_bytes();
    let n = bytes.len();
    bytes[n / 2] ^= 0xff;
    std::fs::write(&file, &bytes).unwrap();
    let r = rb2::cmd::node::export::import(
        rb2::cmd::node::export::ImportArgs {
            dir: labs[2].0.clone(),
            file,
        },
        false,
    );
    assert!(r.is_err(), "a damaged export was imported");
    assert!(
        !labs[2].store().exists()
            || rb2_store::db::Store::open(&labs[2].store())
                .unwrap()
                .is_empty()
                .unwrap()
    );
}
