//! Whether the FCI backend's tests can run here: they drive PyPI's franka-sim from the venv
//! `scripts/franka-sim-venv.sh` builds. `rb2/build.rs`'s probe (included) passes its Python
//! on as `RB2_FRANKA_SIM_PYTHON`, or sets the cfg `rb2_no_franka_sim`, under which those
//! tests are compiled as ignored and reported skipped with the reason, never passed.

#[allow(dead_code)] // this build uses the franka-sim probe only
#[path = "../rb2/build.rs"]
mod rb2_build;

fn main() {
    rb2_build::franka_sim();
}
