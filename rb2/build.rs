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
    franka_sim();
    tmux();
    println!("cargo:rerun-if-env-changed=DEP_TCH_LIBTORCH_LIB");
    if let Ok(lib) = std::env::var("DEP_TCH_LIBTORCH_LIB") {
        println!("cargo:rustc-link-arg=-Wl,-rpath={lib}");
        println!("cargo:rustc-link-arg=-Wl,--no-as-needed");
        println!("cargo:rustc-link-arg=-ltorch");
    }
}

/// The Python of `.venv-lerobot` (scripts/lerobot-venv.sh) for the LeRobot tests
/// (`tests/cli_datasets.rs`); without it, the cfg `rb2_no_lerobot`.
pub fn lerobot() {
    venv_python("RB2_LEROBOT_PYTHON", ".venv-lerobot", "rb2_no_lerobot");
}

/// The Python of `.venv-franka-sim` (scripts/franka-sim-venv.sh) for the tests that drive
/// PyPI's franka-sim (`franka/tests/fci_sim.rs`, `rb2 robot check --backend fci` in
/// `tests/cli_robot.rs`); without it, the cfg `rb2_no_franka_sim`. `franka/build.rs`
/// includes this file for it.
pub fn franka_sim() {
    venv_python(
        "RB2_FRANKA_SIM_PYTHON",
        ".venv-franka-sim",
        "rb2_no_franka_sim",
    );
}

/// `tmux`, in which `tests/cli_operator.rs` runs a campaign as an operator would (scripts/test
/// installs Debian's where it is missing): `$RB2_TMUX`, else the usual install places, passed
/// on as `RB2_TMUX`; without it, the cfg `rb2_no_tmux`. Not a `PATH` search: watching `PATH`
/// would rerun this script, and rebuild the crate, whenever a shell's `PATH` differs.
pub fn tmux() {
    println!("cargo::rustc-check-cfg=cfg(rb2_no_tmux)");
    println!("cargo:rerun-if-env-changed=RB2_TMUX");
    let found = std::env::var_os("RB2_TMUX")
        .map(std::path::PathBuf::from)
        .into_iter()
        .chain(["/usr/bin/tmux", "/usr/local/bin/tmux", "/bin/tmux"].map(Into::into))
        .find(|p| p.is_file());
    match found {
        Some(p) => println!("cargo:rustc-env=RB2_TMUX={}", p.display()),
        None => println!("cargo:rustc-cfg=rb2_no_tmux"),
    }
}

/// A project venv's Python for the tests that need it: `$VAR`, else the workspace's `VENV`
/// once its install script finished (`rb2-ready`), passed on as the env var `VAR`. Without
/// one, the cfg `CFG` compiles those tests as ignored, so they are reported skipped with the
/// reason. Only the variable is watched (scripts/test sets it), never the venv's files, so
/// this script does not rerun on every build of a machine without it.
fn venv_python(var: &str, venv: &str, cfg: &str) {
    println!("cargo::rustc-check-cfg=cfg({cfg})");
    println!("cargo:rerun-if-env-changed={var}");
    let python = std::env::var_os(var)
        .map(std::path::PathBuf::from)
        .or_else(|| {
            let root = std::path::PathBuf::from(std::env::var_os("CARGO_MANIFEST_DIR")?).join("..");
            let venv = root.join(venv);
            venv.join("rb2-ready")
                .is_file()
                .then(|| venv.join("bin/python"))
        })
        .filter(|p| p.is_file());
    match python {
        Some(p) => println!("cargo:rustc-env={var}={}", p.display()),
        None => println!("cargo:rustc-cfg={cfg}"),
    }
}
