//! Makes every binary of this package (unit tests, integration tests, benches, examples)
//! find libtorch at run time and keep libtorch_cuda linked.
//!
//! torch-sys (a direct dependency for exactly this reason) tells its dependents where the
//! libtorch it linked lives, as `DEP_TCH_LIBTORCH_LIB`. A binary has no RUNPATH by default, and
//! the linker's `--as-needed` drops libtorch_cuda (nothing references it by symbol), after
//! which `Cuda::is_available()` is false on GPU machines. `cargo:rustc-link-arg` applies to
//! this package's own linked targets only; a binary crate that depends on rb2-baselines (the
//! `rb2` CLI) must print the same three lines from its own build.rs (see the crate docs).
//!
//! It also hashes this crate's sources into `RB2_BASELINES_SOURCE_HASH`, the implementation
//! part of a method's code hash.

use std::path::Path;

fn hash_dir(dir: &Path, hasher: &mut fnv128::Hasher) {
    let mut entries: Vec<_> = match std::fs::read_dir(dir) {
        Ok(rd) => rd.filter_map(Result::ok).map(|e| e.path()).collect(),
        Err(_) => return,
    };
    entries.sort();
    for p in entries {
        if p.is_dir() {
            hash_dir(&p, hasher);
        } else if p.extension().is_some_and(|e| e == "rs")
            && let Ok(bytes) = std::fs::read(&p)
        {
            let rel = p.strip_prefix(env!("CARGO_MANIFEST_DIR")).unwrap_or(&p);
            hasher.update(rel.to_string_lossy().as_bytes());
            hasher.update(&(bytes.len() as u64).to_le_bytes());
            hasher.update(&bytes);
        }
    }
}

/// FNV-1a, 128 bits as two 64-bit lanes: enough to tell source trees apart, without a
/// build dependency.
mod fnv128 {
    pub struct Hasher(u64, u64);
    impl Hasher {
        pub fn new() -> Hasher {
            Hasher(0xcbf2_9ce4_8422_2325, 0x6c62_272e_07bb_0142)
        }
        pub fn update(&mut self, bytes: &[u8]) {
            for &b in bytes {
                self.0 = (self.0 ^ u64::from(b)).wrapping_mul(0x0000_0100_0000_01b3);
                self.1 = (self.1 ^ u64::from(b))
                    .wrapping_mul(0x0000_0100_0000_01b3)
                    .rotate_left(5);
            }
        }
        pub fn hex(&self) -> String {
            format!("{:016x}{:016x}", self.0, self.1)
        }
    }
}

fn main() {
    println!("cargo:rerun-if-env-changed=DEP_TCH_LIBTORCH_LIB");
    println!("cargo:rerun-if-changed=src");
    if let Ok(lib) = std::env::var("DEP_TCH_LIBTORCH_LIB") {
        println!("cargo:rustc-link-arg=-Wl,-rpath={lib}");
        println!("cargo:rustc-link-arg=-Wl,--no-as-needed");
        println!("cargo:rustc-link-arg=-ltorch");
    }
    let mut h = fnv128::Hasher::new();
    hash_dir(&Path::new(env!("CARGO_MANIFEST_DIR")).join("src"), &mut h);
    println!("cargo:rustc-env=RB2_BASELINES_SOURCE_HASH={}", h.hex());
}
