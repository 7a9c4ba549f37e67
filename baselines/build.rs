//! Makes every binary of this package (unit tests, integration tests, benches, examples)
//! find libtorch at run time and keep libtorch_cuda linked.
//!
//! torch-sys (a direct dependency for exactly this reason) tells its dependents where the
//! libtorch it linked lives, as `DEP_TCH_LIBTORCH_LIB`. A binary has no RUNPATH by default, and
//! the linker's `--as-needed` drops libtorch_cuda (nothing references it by symbol), after
//! which `Cuda::is_available()` is false on GPU machines. `cargo:rustc-link-arg` applies to
//! this package's own linked targets only; a binary crate that depends on rb2-baselines (the
//! `rb2` CLI) must print the same three lines from its own build.rs (see the crate docs).

fn main() {
    println!("cargo:rerun-if-env-changed=DEP_TCH_LIBTORCH_LIB");
    if let Ok(lib) = std::env::var("DEP_TCH_LIBTORCH_LIB") {
        println!("cargo:rustc-link-arg=-Wl,-rpath={lib}");
        println!("cargo:rustc-link-arg=-Wl,--no-as-needed");
        println!("cargo:rustc-link-arg=-ltorch");
    }
}
