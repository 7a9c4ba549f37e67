//! The integration tests' build: libtorch's rpath for `rb2-under-test`, as the `rb2` binary
//! sets it (`../rb2/build.rs`, included as a module), and what the stories that need more
//! than a Rust toolchain find on this machine.
//!
//! Why at build time: a test can only be reported as skipped (not as passed) if it is marked
//! ignored when compiled. Each cfg below marks its stories ignored, with the reason:
//! - `rb2_no_chromium`: no `chromium` (or `chromium-browser`, or `$RB2_CHROMIUM`), which the
//!   page story drives headless; `scripts/test` installs Debian's where it is missing.
//! - `rb2_no_openssl`: no `openssl`, which `deploy/tls/*.sh` need (the TLS stories).
//! - `rb2_no_netns`: no Linux network namespaces (not root, no iproute2 `ip`, or an
//!   `ip netns add` that fails, as in most unprivileged containers): the multi-host story.
//!   The probe adds a namespace and deletes it at once.
//! - `rb2_no_mount`: the full-disk story cannot mount a tmpfs (not root, no `mount`).

#[path = "../rb2/build.rs"]
mod rb2_build;

use std::path::PathBuf;

/// The browser the page story runs: `$RB2_CHROMIUM`, else `chromium` or `chromium-browser`
/// on `PATH` (the same lookup as the story's, `it::page_in_browser::chromium`).
fn chromium() -> Option<PathBuf> {
    if let Some(p) = std::env::var_os("RB2_CHROMIUM") {
        return Some(PathBuf::from(p)).filter(|p| p.is_file());
    }
    let path = std::env::var_os("PATH")?;
    std::env::split_paths(&path)
        .flat_map(|d| ["chromium", "chromium-browser"].map(|n| d.join(n)))
        .find(|p| p.is_file())
}

/// Whether the disk-fault story can mount a small tmpfs: root, and `mount` installed.
fn can_mount() -> bool {
    use std::os::unix::fs::MetadataExt;
    let root = std::fs::metadata("/proc/self").is_ok_and(|m| m.uid() == 0);
    root && ["/usr/bin/mount", "/bin/mount"]
        .iter()
        .any(|p| std::path::Path::new(p).is_file())
}

/// `name` on `PATH`.
fn on_path(name: &str) -> Option<PathBuf> {
    let path = std::env::var_os("PATH")?;
    std::env::split_paths(&path)
        .map(|d| d.join(name))
        .find(|p| p.is_file())
}

/// Whether this build runs as root and `ip netns add` works (the same probe as
/// `rb2_tests::netns::unavailable`).
fn netns_available() -> bool {
    let root = std::fs::read_to_string("/proc/self/status").is_ok_and(|s| {
        s.lines()
            .find_map(|l| l.strip_prefix("Uid:"))
            .and_then(|l| l.split_whitespace().nth(1).map(|u| u == "0"))
            .unwrap_or(false)
    });
    if !root {
        return false;
    }
    let probe = format!("rb2-build-probe-{}", std::process::id());
    let ip = |args: &[&str]| {
        std::process::Command::new("ip")
            .args(args)
            .output()
            .is_ok_and(|o| o.status.success())
    };
    let added = ip(&["netns", "add", &probe]);
    if added {
        ip(&["netns", "del", &probe]);
    }
    added
}

fn main() {
    rb2_build::main();
    println!("cargo::rustc-check-cfg=cfg(rb2_no_mount)");
    if !can_mount() {
        println!("cargo:rustc-cfg=rb2_no_mount");
    }
    println!("cargo::rustc-check-cfg=cfg(rb2_no_chromium)");
    println!("cargo:rerun-if-env-changed=RB2_CHROMIUM");
    println!("cargo:rerun-if-env-changed=PATH");
    println!("cargo::rustc-check-cfg=cfg(rb2_no_openssl)");
    println!("cargo::rustc-check-cfg=cfg(rb2_no_netns)");
    match on_path("openssl") {
        Some(p) => println!("cargo:rerun-if-changed={}", p.display()),
        None => {
            println!("cargo:rustc-cfg=rb2_no_openssl");
            println!("cargo:rerun-if-changed=/usr/bin");
        }
    }
    match on_path("ip") {
        Some(p) => println!("cargo:rerun-if-changed={}", p.display()),
        None => println!("cargo:rerun-if-changed=/usr/sbin"),
    }
    if !netns_available() {
        println!("cargo:rustc-cfg=rb2_no_netns");
    }
    match chromium() {
        Some(p) => println!("cargo:rerun-if-changed={}", p.display()),
        None => {
            println!("cargo:rustc-cfg=rb2_no_chromium");
            // Where Debian installs it: an install there runs this script again.
            println!("cargo:rerun-if-changed=/usr/bin");
        }
    }
}
