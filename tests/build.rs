//! The integration tests' build: libtorch's rpath for `rb2-under-test`, as the `rb2` binary
//! sets it (`../rb2/build.rs`, included as a module), and whether a Chromium is installed.
//!
//! Why at build time: the page story drives a headless Chromium, and a test can only be
//! reported as skipped (not as passed) if it is marked ignored when compiled. Where no
//! `chromium` (or `chromium-browser`, or `$RB2_CHROMIUM`) is found, the cfg `rb2_no_chromium`
//! marks that story ignored, with the reason; `scripts/setup.sh` installs Debian's
//! `chromium` where it is missing, so `scripts/test` runs it. Likewise `rb2_no_mount` marks
//! the full-disk story ignored where it cannot mount a tmpfs (not root, no `mount`).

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

fn main() {
    rb2_build::main();
    println!("cargo::rustc-check-cfg=cfg(rb2_no_mount)");
    if !can_mount() {
        println!("cargo:rustc-cfg=rb2_no_mount");
    }
    println!("cargo::rustc-check-cfg=cfg(rb2_no_chromium)");
    println!("cargo:rerun-if-env-changed=RB2_CHROMIUM");
    println!("cargo:rerun-if-env-changed=PATH");
    match chromium() {
        Some(p) => println!("cargo:rerun-if-changed={}", p.display()),
        None => {
            println!("cargo:rustc-cfg=rb2_no_chromium");
            // Where Debian installs it: an install there runs this script again.
            println!("cargo:rerun-if-changed=/usr/bin");
        }
    }
}
