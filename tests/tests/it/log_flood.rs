//! Hardening #13 item 12: what an operator's log shows when a Zenoh participant with no key
//! floods a node with garbage. Each refused record used to be one WARN line (a flood of the
//! network became a flood of the log); now the first few of each window are logged with
//! where they came from, and the rest only as a count per reason when the window closes.

use std::time::Duration;

use rb2_node::daemon::rejections::{LOGGED_PER_WINDOW, WINDOW};
use rb2_node::daemon::{KeyExprs, zenoh_config};
use rb2_protocol::ids::LabId;
use rb2_tests::federation;
use zenoh::qos::CongestionControl;

const FLOOD: u64 = 300;

#[tokio::test(flavor = "multi_thread", worker_threads = 4)]
async fn a_flood_of_garbage_is_logged_as_a_few_lines_and_a_count() {
    let tmp = tempfile::tempdir().unwrap();
    let labs = federation(tmp.path(), 2, 300);
    let cfg = labs[0].load_config().unwrap();
    let child = crate::node_with_log(&labs[0]);
    let cert = rb2_store::lab::read_record(&labs[1].cert()).unwrap();
    let keys = KeyExprs::new(&cert.header().federation);
    let mut mcfg = labs[1].load_config().unwrap();
    mcfg.zenoh.listen.clear();
    mcfg.zenoh.connect = cfg.zenoh.listen.clone();
    let session = zenoh::open(zenoh_config(&mcfg).unwrap()).await.unwrap();
    tokio::time::sleep(Duration::from_millis(500)).await;
    let stranger = LabId([7; 32]);
    for seq in 0..FLOOD {
        session
            .put(keys.record(&stranger, seq), vec![0xAB; 100])
            .congestion_control(CongestionControl::Block)
            .await
            .unwrap();
    }
    // Past the window, so its count is written (the sync loop flushes it on its next tick).
    tokio::time::sleep(WINDOW + Duration::from_secs(2)).await;
    session.close().await.unwrap();
    let log = crate::kill_and_read_log(child);

    let one_by_one: Vec<&str> = log
        .lines()
        .filter(|l| l.contains("record rejected"))
        .collect();
    assert!(!one_by_one.is_empty(), "no rejection logged:\n{log}");
    assert!(
        one_by_one.len() <= 2 * LOGGED_PER_WINDOW as usize,
        "{} rejections logged one by one (the flood was {FLOOD}):\n{log}",
        one_by_one.len()
    );
    assert!(
        one_by_one
            .iter()
            .all(|l| l.contains("live push") && l.contains("undecodable")),
        "a rejection without its origin or reason:\n{log}"
    );
    // The rest are counted: every refused record is accounted for, in one line or another.
    let counted: u64 = log
        .lines()
        .filter(|l| l.contains("more records rejected than logged one by one"))
        .filter_map(|l| l.split("suppressed=").nth(1))
        .filter_map(|v| v.split_whitespace().next()?.parse::<u64>().ok())
        .sum();
    assert!(counted > 0, "no count of the suppressed rejections:\n{log}");
    assert!(
        one_by_one.len() as u64 + counted <= FLOOD,
        "more rejections than records pushed"
    );
    assert!(
        log.lines().filter(|l| l.contains("WARN")).count() <= 2 * LOGGED_PER_WINDOW as usize + 3,
        "the flood still floods the log:\n{log}"
    );
}
