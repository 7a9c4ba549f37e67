//! `rb2-baselines`: the RB2 baselines on tch/libtorch (DESIGN §9, BASELINES.md).
//!
//! - [`train()`] / [`train::train_with`]: pose pre-training, BC-Open, NDP, BC-Closed,
//!   BC-LSTM and MOReL on `rb2 collect` data, with the `rb2`, `cpu` and `tiny` presets
//!   ([`config`]), resumable checkpoints ([`checkpoint`]).
//! - [`load_checkpoint_policy`] (`--policy ckpt:DIR`) and [`TorchScriptPolicy`]
//!   (`--policy torchscript:FILE`): [`rb2_robot::policy::Policy`]s for `rb2 sim eval`;
//!   [`parse_policy`] handles every `--policy` form.
//! - [`identity`]: code, config and weights hashes of what ran.
//!
//! # Linking libtorch
//! Build with `LIBTORCH_USE_PYTORCH=1` and a `python` on `PATH` that has torch 2.11 (the
//! workspace's `.venv`), or `LIBTORCH=<site-packages>/torch`. This crate's build.rs makes its
//! own tests, benches and examples find libtorch at run time. A **binary crate that depends
//! on rb2-baselines** (the `rb2` CLI) must do the same in its own build.rs, because link
//! arguments do not propagate to dependents: add `torch-sys = "0.24"` to its dependencies
//! and print
//!
//! ```text
//! cargo:rustc-link-arg=-Wl,-rpath=$DEP_TCH_LIBTORCH_LIB
//! cargo:rustc-link-arg=-Wl,--no-as-needed
//! cargo:rustc-link-arg=-ltorch
//! ```
//!
//! (reading `DEP_TCH_LIBTORCH_LIB` from the environment); without `--no-as-needed` the
//! linker drops libtorch_cuda and CUDA is invisible.
//!
//! # Panics
//! Library code returns [`BaselineError`]; tensor shapes are fixed by the spec and checked
//! at every boundary (checkpoint load, TorchScript probe), so tch's panicking tensor ops
//! inside the networks see only shapes they were built for.

pub mod checkpoint;
pub mod config;
pub mod data;
pub mod device;
pub mod error;
pub mod identity;
pub mod method;
pub mod model;
pub mod nn;
pub mod planner;
pub mod policy;
pub mod spec;
pub mod suite;
pub mod torchscript;
pub mod train;

pub use config::{Preset, TrainConfig};
pub use device::DeviceChoice;
pub use error::BaselineError;
pub use identity::{MethodIdentity, checkpoint_identity, torchscript_identity};
pub use method::Method;
pub use policy::{CheckpointPolicy, load_checkpoint_policy};
pub use spec::parse_policy;
pub use torchscript::TorchScriptPolicy;
pub use train::{Progress, TrainOptions, TrainSummary, train, train_with};
