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
    lerobot();
    println!("cargo:rerun-if-env-changed=DEP_TCH_LIBTORCH_LIB");
    if let Ok(lib) = std::env::var("DEP_TCH_LIBTORCH_LIB") {
        println!("cargo:rustc-link-arg=-Wl,-rpath={lib}");
        println!("cargo:rustc-link-arg=-Wl,--no-as-needed");
        println!("cargo:rustc-link-arg=-ltorch");
    }
}

/// The Python of `.venv-lerobot` (scripts/lerobot-venv.sh) for the LeRobot tests
/// (`tests/cli_datasets.rs`): `$RB2_LEROBOT_PYTHON`, else the workspace's venv once its
/// install finished (`rb2-ready`). Without one, the cfg `rb2_no_lerobot` compiles those
/// tests as ignored, so they are reported skipped with the reason. Only the variable is
/// watched (scripts/test sets it), never the venv's files, so this script does not rerun on
/// every build of a machine without it.
pub fn lerobot() {
    println!("cargo::rustc-check-cfg=cfg(rb2_no_lerobot)");
    println!("cargo:rerun-if-env-changed=RB2_LEROBOT_PYTHON");
    let python = std::env::var_os("RB2_LEROBOT_PYTHON")
        .map(std::path::PathBuf::from)
        .or_else(|| {
            let root = std::path::PathBuf::from(std::env::var_os("CARGO_MANIFEST_DIR")?).join("..");
            let venv = root.join(".venv-lerobot");
            venv.join("rb2-ready")
                .is_file()
                .then(|| venv.join("bin/python"))
        })
        .filter(|p| p.is_file());
    match python {
        Some(p) => println!("cargo:rustc-env=RB2_LEROBOT_PYTHON={}", p.display()),
        None => println!("cargo:rustc-cfg=rb2_no_lerobot"),
    }
}
