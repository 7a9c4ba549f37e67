//! With the `torch` feature, makes the `rb2` binary (and every other binary that links the
//! baselines through this crate's build, such as the integration tests' `rb2-under-test`)
//! find libtorch at run time and keep libtorch_cuda linked.
//!
//! torch-sys reports where the libtorch it linked lives as `DEP_TCH_LIBTORCH_LIB` to crates
//! that depend on it directly. A binary has no RUNPATH by default, and the linker's
//! `--as-needed` would drop libtorch_cuda (nothing references it by symbol), after which
//! CUDA is invisible. Link arguments do not propagate to dependents, so each package with
//! binaries that link libtorch prints these itself (`baselines/build.rs` for its own tests;
//! `tests/build.rs` includes this file as a module and calls `main`).

pub fn main() {
    println!("cargo:rerun-if-env-changed=DEP_TCH_LIBTORCH_LIB");
    if let Ok(lib) = std::env::var("DEP_TCH_LIBTORCH_LIB") {
        println!("cargo:rustc-link-arg=-Wl,-rpath={lib}");
        println!("cargo:rustc-link-arg=-Wl,--no-as-needed");
        println!("cargo:rustc-link-arg=-ltorch");
    }
}
