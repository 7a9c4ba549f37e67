//! What an operator sees when a node starts normally: `rb2 node` with its default log
//! filter, its peers not up yet (the first lab of a federation to start), stderr not a
//! terminal. The log must hold no warning and no ANSI colour codes.

use std::io::Read;
use std::process::{Command, Stdio};
use std::time::{Duration, Instant};

use rb2_tests::federation;

#[test]
fn a_normal_node_start_logs_no_warning_and_no_colour() {
    let tmp = tempfile::tempdir().unwrap();
    let labs = federation(tmp.path(), 2, 1000);
    let addr = labs[0].load_config().unwrap().http.listen.unwrap();
    let mut child = Command::new(env!("CARGO_BIN_EXE_rb2-under-test"))
        .args(["node", "--dir", labs[0].0.to_str().unwrap()])
        .env_remove("RB2_LOG")
        .env_remove("RUST_LOG")
        .env_remove("NO_COLOR")
        .stdout(Stdio::null())
        .stderr(Stdio::piped())
        .spawn()
        .unwrap();
    let end = Instant::now() + Duration::from_secs(30);
    while std::net::TcpStream::connect(&addr).is_err() {
        assert!(Instant::now() < end, "the node did not start");
        std::thread::sleep(Duration::from_millis(50));
    }
    // Past zenoh's scouting delay, where the spurious warning used to appear.
    std::thread::sleep(Duration::from_millis(1500));
    child.kill().unwrap();
    let mut log = String::new();
    child
        .stderr
        .take()
        .unwrap()
        .read_to_string(&mut log)
        .unwrap();
    child.wait().unwrap();
    assert!(log.contains("node started"), "{log}");
    assert!(!log.contains("WARN"), "a normal start warned:\n{log}");
    assert!(
        !log.contains('\x1b'),
        "colour codes in a log that is not a terminal:\n{log}"
    );
}
