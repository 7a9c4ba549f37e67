//! The federation's multi-node integration tests, one module per story, linked into one test
//! binary: each module needs the whole node (Zenoh, redb, the robot layer), and one link of
//! that instead of nine keeps a cold CI build short. nextest still runs every test in its own
//! process, so the stories stay isolated from each other.

#![allow(clippy::unwrap_used, clippy::expect_used)] // tests and benches may panic on a broken fixture

mod admission_story;
mod adversary;
mod catchup;
mod crash;
mod eclipse;
mod export_ingest;
mod federation;
mod flood;
mod forged_board;
mod full_disk;
mod http_limits;
mod import;
mod influence;
mod log_flood;
mod names;
mod netns;
mod ops;
mod plots;
mod registration_cap;
mod revocation;
mod rotation;
mod signing_surface;
mod startup;
mod store_lock;
mod strangers;
mod sync_client;
mod tls;

/// `rb2 node` for `lab` as an operator starts it (the default log filter, stderr piped so a
/// test can read the log), once its HTTP port answers.
fn node_with_log(lab: &rb2_store::lab::LabDir) -> std::process::Child {
    use std::process::{Command, Stdio};
    use std::time::{Duration, Instant};
    let addr = lab.load_config().unwrap().http.listen.unwrap();
    let child = Command::new(env!("CARGO_BIN_EXE_rb2-under-test"))
        .args(["node", "--dir", lab.0.to_str().unwrap()])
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
    child
}

/// Stops `child` (SIGKILL) and returns all it wrote to stderr.
fn kill_and_read_log(mut child: std::process::Child) -> String {
    use std::io::Read;
    child.kill().unwrap();
    let mut log = String::new();
    child
        .stderr
        .take()
        .unwrap()
        .read_to_string(&mut log)
        .unwrap();
    child.wait().unwrap();
    log
}
