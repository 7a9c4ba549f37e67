//! What an operator sees when a node starts normally: `rb2 node` with its default log
//! filter, its peers not up yet (the first lab of a federation to start), stderr not a
//! terminal. The log must hold no warning and no ANSI colour codes.

use std::time::Duration;

use rb2_tests::federation;

#[test]
fn a_normal_node_start_logs_no_warning_and_no_colour() {
    let tmp = tempfile::tempdir().unwrap();
    let labs = federation(tmp.path(), 2, 1000);
    let child = crate::node_with_log(&labs[0]);
    // Past zenoh's scouting delay, where the spurious warning used to appear.
    std::thread::sleep(Duration::from_millis(1500));
    let log = crate::kill_and_read_log(child);
    assert!(log.contains("node started"), "{log}");
    assert!(!log.contains("WARN"), "a normal start warned:\n{log}");
    assert!(
        !log.contains('\x1b'),
        "colour codes in a log that is not a terminal:\n{log}"
    );
}
