//! RB2 episode datasets as LeRobot v3.0 datasets and back (`rb2 dataset export|import
//! --format lerobot`), so a lab can train LeRobot's policies on `rb2 collect` episodes and
//! the RB2 baselines on its own LeRobot demonstrations.
//!
//! Why here: the episode format is this crate's (`episode`), and LeRobot's layout is one more
//! way to lay out the same arrays. The layout (learnt from lerobot 0.4.4's loader, and
//! checked by loading our exports with the real `lerobot` package in
//! `tests/tests/it/lerobot.rs`):
//!
//! ```text
//! ROOT/meta/info.json                          codebase_version "v3.0", fps, features, paths
//! ROOT/meta/stats.json                         per-feature statistics over every frame
//! ROOT/meta/tasks.parquet                      task strings (the pandas index) → task_index
//! ROOT/meta/episodes/chunk-000/file-000.parquet  one row per episode: tasks, length, where
//!                                              its frames are, its statistics, rb2/episode
//! ROOT/data/chunk-CCC/file-FFF.parquet         one row per frame, one row group per episode
//! ```
//!
//! Frames carry `observation.state` (joint positions then velocities, float32 × 14),
//! `action` (float32 × 7), `observation.images.front` (a PNG in HF `datasets`' `Image`
//! struct, so no video decoder is needed), `timestamp`, `frame_index`, `episode_index`,
//! `index` and `task_index`. An RB2 episode of horizon H has H + 1 observations and H
//! actions: it becomes H + 1 frames, the last repeating the last action, and the import
//! drops the last frame's action again. `robot/EPISODES.md` has the whole mapping and what
//! a round trip keeps (f64 → f32 for states and actions).
//!
//! Everything read by the import is bounded (file sizes, image sizes, episode lengths) and
//! every malformed input is a typed [`LeRobotError`].

mod export;
mod import;
mod stats;
mod table;

pub use export::{ExportSummary, export};
pub use import::{ImportOptions, ImportSummary, import};
pub use stats::FeatureStats;

use std::path::{Path, PathBuf};

/// LeRobot's dataset format version this module writes and reads.
pub const CODEBASE_VERSION: &str = "v3.0";
/// The camera feature rb2 writes (and reads by default).
pub const IMAGE_KEY: &str = "observation.images.front";
/// The extra per-episode column holding the RB2 `EpisodeMeta` as JSON (what makes the round
/// trip keep instance, profile, seed and metric); lerobot ignores it.
pub const RB2_EPISODE_COLUMN: &str = "rb2/episode";
/// LeRobot's default limits: files per chunk directory and MB per data file.
pub const CHUNKS_SIZE: u64 = 1000;
pub const DATA_FILE_MB: u64 = 100;

/// Why a LeRobot dataset could not be written or read.
#[derive(Debug, thiserror::Error)]
pub enum LeRobotError {
    #[error("{path}: {source}")]
    Io {
        path: PathBuf,
        #[source]
        source: std::io::Error,
    },
    #[error("parquet: {0}")]
    Parquet(#[from] parquet::errors::ParquetError),
    #[error(transparent)]
    Episode(#[from] crate::episode::EpisodeError),
    #[error("{0}")]
    Schema(String),
    #[error("{path}: {what}")]
    Invalid { path: PathBuf, what: String },
    #[error("image: {0}")]
    Image(String),
}

impl LeRobotError {
    fn io(path: &Path) -> impl FnOnce(std::io::Error) -> LeRobotError + '_ {
        move |source| LeRobotError::Io {
            path: path.to_path_buf(),
            source,
        }
    }

    fn invalid(path: &Path, what: impl Into<String>) -> LeRobotError {
        LeRobotError::Invalid {
            path: path.to_path_buf(),
            what: what.into(),
        }
    }
}

/// `data/chunk-CCC/file-FFF.parquet` (and the same under `meta/episodes`).
fn chunk_file(prefix: &str, chunk: u64, file: u64) -> String {
    format!("{prefix}/chunk-{chunk:03}/file-{file:03}.parquet")
}
