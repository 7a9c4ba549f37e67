//! The one error type of the baselines: every failure a user can cause (a wrong file, a
//! wrong device, a checkpoint of something else) is a variant that names what was wrong.

use std::path::PathBuf;

use rb2_protocol::task::Task;

use crate::method::Method;

/// What went wrong in training, loading or running a baseline.
#[derive(Debug, thiserror::Error)]
pub enum BaselineError {
    #[error("libtorch: {0}")]
    Torch(#[from] tch::TchError),
    #[error("{path}: {source}")]
    Io {
        path: PathBuf,
        #[source]
        source: std::io::Error,
    },
    #[error(transparent)]
    Episode(#[from] rb2_robot::episode::EpisodeError),
    #[error("collecting training data: {0}")]
    Collect(Box<rb2_robot::campaign::CampaignError>),
    #[error(
        "--device cuda was asked for, but libtorch sees no CUDA device (a CPU-only machine, or \
         a binary linked without -Wl,--no-as-needed -ltorch)"
    )]
    CudaUnavailable,
    #[error("unknown device {0:?}: expected auto, cpu or cuda")]
    UnknownDevice(String),
    #[error("unknown method {0:?}: expected pose, bc-open, ndp, bc-closed, bc-lstm or morel")]
    UnknownMethod(String),
    #[error("unknown preset {0:?}: expected rb2, cpu or tiny")]
    UnknownPreset(String),
    #[error("dataset {path} is for task {found}, not {expected}")]
    DatasetTask {
        path: PathBuf,
        found: Task,
        expected: Task,
    },
    #[error("no usable training data: {0}")]
    NoData(String),
    #[error("checkpoint {path} is for task {found}, not {expected}")]
    CheckpointTask {
        path: PathBuf,
        found: Task,
        expected: Task,
    },
    #[error("checkpoint {path} holds method {found}, not {expected}")]
    CheckpointMethod {
        path: PathBuf,
        found: Method,
        expected: String,
    },
    #[error(
        "checkpoint {path}: tensor {name} has shape {found:?}, the network expects {expected:?}"
    )]
    CheckpointShape {
        path: PathBuf,
        name: String,
        found: Vec<i64>,
        expected: Vec<i64>,
    },
    #[error("checkpoint {path}: {reason}")]
    CheckpointCorrupt { path: PathBuf, reason: String },
    #[error("safetensors file {path} is malformed: {reason}")]
    Safetensors { path: PathBuf, reason: String },
    #[error("TorchScript module {path} does not follow the rb2 policy contract: {reason}")]
    TorchScriptSignature { path: PathBuf, reason: String },
    #[error(
        "{path} holds a training run with another configuration (config hash {found}, this \
         run {expected}); use a fresh output directory"
    )]
    ResumeMismatch {
        path: PathBuf,
        found: String,
        expected: String,
    },
    #[error("invalid configuration: {0}")]
    Config(String),
    #[error("training diverged in {stage}: loss became {loss}")]
    Diverged { stage: String, loss: f64 },
}

/// An I/O error about `path`.
pub(crate) fn io(path: impl Into<PathBuf>) -> impl FnOnce(std::io::Error) -> BaselineError {
    let path = path.into();
    move |source| BaselineError::Io { path, source }
}
