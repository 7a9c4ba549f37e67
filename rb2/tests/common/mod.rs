//! What the CLI tests share: running the `rb2` under test, and a two-lab dev federation
//! whose nodes are not running (so commands sign offline into a lab's store).

#![allow(clippy::unwrap_used, clippy::expect_used)] // tests may panic on a broken fixture
#![allow(dead_code)] // each test binary uses its part of the helpers

use std::path::{Path, PathBuf};
use std::process::{Command, Output};

pub fn rb2(args: &[&str]) -> Output {
    Command::new(env!("CARGO_BIN_EXE_rb2"))
        .args(args)
        .env("RB2_LOG", "warn")
        .output()
        .expect("run rb2")
}

/// Runs `rb2 args`, which must succeed; its stdout.
pub fn ok(args: &[&str]) -> String {
    let out = rb2(args);
    assert!(
        out.status.success(),
        "rb2 {args:?} failed: {}",
        String::from_utf8_lossy(&out.stderr)
    );
    String::from_utf8_lossy(&out.stdout).into_owned()
}

pub fn s(p: &Path) -> &str {
    p.to_str().unwrap()
}

/// `rb2 dev-federation --labs 2` under `dir/fed`; returns lab1's directory. No node is
/// started: the base port only has to be one nothing else is configured with.
pub fn dev_lab(dir: &Path) -> PathBuf {
    let fed = dir.join("fed");
    let port = std::net::TcpListener::bind("127.0.0.1:0")
        .unwrap()
        .local_addr()
        .unwrap()
        .port()
        .saturating_sub(200)
        .max(1024)
        .to_string();
    ok(&[
        "dev-federation",
        "--labs",
        "2",
        "--dir",
        s(&fed),
        "--base-port",
        &port,
    ]);
    fed.join("lab1")
}

/// Finished lines of a campaign journal (0 when it does not exist yet).
pub fn journal_lines(p: &Path) -> usize {
    std::fs::read(p)
        .map(|b| b.iter().filter(|&&c| c == b'\n').count())
        .unwrap_or(0)
}

/// One zipping expert demo at 16×12 under `dir/demos` (`rb2 collect`), for a `replay:` method.
pub fn zipping_demo(dir: &Path) -> PathBuf {
    let demos = dir.join("demos");
    ok(&[
        "collect",
        "--task",
        "zipping",
        "--limit",
        "1",
        "--out",
        s(&demos),
        "--width",
        "16",
        "--height",
        "12",
    ]);
    demos
}
