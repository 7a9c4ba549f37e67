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

#[cfg(test)]
mod tests {
    use super::*;
    use crate::episode::{
        DatasetInfo, DatasetWriter, EPISODE_FORMAT_VERSION, Episode, EpisodeMeta,
    };
    use rb2_protocol::task::{Split, Task};

    fn episode(index: u32, n_act: usize) -> Episode {
        let instance = Task::Zipping.protocol().instances(Split::Train, 1)[index as usize].clone();
        let row = |t: usize, k: f64| std::array::from_fn(|j| ((t * DOF + j) as f64).sin() * k);
        Episode {
            meta: EpisodeMeta {
                format_version: EPISODE_FORMAT_VERSION,
                episode_index: index,
                task: Task::Zipping,
                instance,
                profile: "lab-a".into(),
                profile_hash: "00ff".into(),
                seed: 9 + u64::from(index),
                policy: "expert".into(),
                fps: 30,
                metric: 0.75,
                success: true,
            },
            joint_pos: (0..=n_act).map(|t| row(t, 0.1)).collect(),
            joint_vel: (0..=n_act).map(|t| row(t, -0.5)).collect(),
            actions: (0..n_act).map(|t| row(t, 0.2)).collect(),
            height: 2,
            width: 3,
            frames: (0..(n_act + 1) * 18).map(|i| (i * 7 % 251) as u8).collect(),
        }
    }

    use crate::episode::DOF;

    #[test]
    fn export_and_import_round_trip_and_bad_roots_are_typed_errors() {
        let dir = std::env::temp_dir().join(format!("rb2-lerobot-test-{}", std::process::id()));
        let _ = std::fs::remove_dir_all(&dir);
        let src = dir.join("src");
        let info = DatasetInfo::new(Task::Zipping, "lab-a", "00ff", (2, 3));
        let mut w = DatasetWriter::create(&src, info).unwrap();
        let eps = [episode(0, 4), episode(1, 2)];
        for e in &eps {
            w.append(e).unwrap();
        }
        let root = dir.join("root");
        let s = export(&src, &root).unwrap();
        assert_eq!((s.episodes, s.frames, s.data_files), (2, 8, 1));
        assert!(export(&src, &root).is_err(), "a non-empty root is refused");
        let back = dir.join("back");
        let r = import(&root, &back, &ImportOptions::default()).unwrap();
        assert!(r.rb2_metadata);
        for e in &eps {
            let b =
                Episode::read(&DatasetWriter::episode_path(&back, e.meta.episode_index)).unwrap();
            assert_eq!(b.meta, e.meta);
            assert_eq!(b.frames, e.frames);
            let f32s = |v: &Vec<[f64; DOF]>| -> Vec<[f64; DOF]> {
                v.iter().map(|r| r.map(|x| f64::from(x as f32))).collect()
            };
            assert_eq!(b.actions, f32s(&e.actions));
            assert_eq!(b.joint_vel, f32s(&e.joint_vel));
        }
        // A different task than the export's is refused.
        let opts = ImportOptions {
            task: Some(Task::Pouring),
            ..ImportOptions::default()
        };
        let err = import(&root, &dir.join("b2"), &opts).unwrap_err();
        assert!(err.to_string().contains("pouring"), "{err}");

        // Damaged roots: typed errors naming what is wrong, never a panic.
        let info_path = root.join("meta/info.json");
        let good_info = std::fs::read_to_string(&info_path).unwrap();
        let bad = |text: String, want: &str| {
            std::fs::write(&info_path, text).unwrap();
            let out = dir.join(format!("bad-{}", want.len()));
            let err = import(&root, &out, &ImportOptions::default()).unwrap_err();
            assert!(err.to_string().contains(want), "{err} lacks {want:?}");
        };
        bad(good_info.replace("\"v3.0\"", "\"v2.1\""), "v2.1");
        bad(
            good_info.replace("\"dtype\": \"image\"", "\"dtype\": \"video\""),
            "video",
        );
        bad(good_info.replace("\"fps\": 30", "\"fps\": 10"), "10 fps");
        bad("{".into(), "not JSON");
        std::fs::write(&info_path, &good_info).unwrap();
        let data = root.join(chunk_file("data", 0, 0));
        let bytes = std::fs::read(&data).unwrap();
        for cut in [bytes.len() / 2, bytes.len() - 3, 10] {
            std::fs::write(&data, &bytes[..cut]).unwrap();
            let out = dir.join(format!("cut-{cut}"));
            assert!(import(&root, &out, &ImportOptions::default()).is_err());
        }
        let mut flipped = bytes.clone();
        let mid = flipped.len() / 3;
        for b in &mut flipped[mid..mid + 64] {
            *b ^= 0x5a;
        }
        std::fs::write(&data, &flipped).unwrap();
        let _ = import(&root, &dir.join("flip"), &ImportOptions::default());
        std::fs::remove_dir_all(&dir).unwrap();
    }

    /// A dataset is a download from anywhere: seeded corruptions of each of its Parquet files
    /// (bytes changed, runs zeroed, the file cut) give an import or a typed error, never a
    /// panic or an allocation the file's size does not justify.
    #[test]
    fn corrupted_parquet_files_are_refused_without_a_panic() {
        use rand_chacha::ChaCha8Rng;
        use rand_core::{RngCore, SeedableRng};
        let dir = std::env::temp_dir().join(format!("rb2-lerobot-fuzz-{}", std::process::id()));
        let _ = std::fs::remove_dir_all(&dir);
        let src = dir.join("src");
        let info = DatasetInfo::new(Task::Zipping, "lab-a", "00ff", (2, 3));
        let mut w = DatasetWriter::create(&src, info).unwrap();
        for e in [episode(0, 4), episode(1, 2)] {
            w.append(&e).unwrap();
        }
        let root = dir.join("root");
        export(&src, &root).unwrap();
        let files = [
            chunk_file("data", 0, 0),
            chunk_file("meta/episodes", 0, 0),
            "meta/tasks.parquet".to_string(),
        ];
        let mut rng = ChaCha8Rng::seed_from_u64(7);
        let (mut imported, mut refused) = (0, 0);
        for file in &files {
            let path = root.join(file);
            let good = std::fs::read(&path).unwrap_or_else(|e| panic!("{file}: {e}"));
            for round in 0..150 {
                let mut bad = good.clone();
                let at = |rng: &mut ChaCha8Rng, n: usize| rng.next_u32() as usize % n.max(1);
                match round % 3 {
                    0 => {
                        for _ in 0..1 + at(&mut rng, 8) {
                            let i = at(&mut rng, bad.len());
                            bad[i] = rng.next_u32() as u8;
                        }
                    }
                    1 => {
                        // Zeroes or all-ones over a run, often in the footer's lengths.
                        let i = if round % 2 == 0 {
                            bad.len().saturating_sub(1 + at(&mut rng, 64))
                        } else {
                            at(&mut rng, bad.len())
                        };
                        let fill = if round % 4 == 1 { 0xff } else { 0 };
                        let end = (i + 1 + at(&mut rng, 8)).min(bad.len());
                        bad[i..end].fill(fill);
                    }
                    _ => bad.truncate(at(&mut rng, bad.len())),
                }
                std::fs::write(&path, &bad).unwrap();
                let out = dir.join(format!("out-{round}"));
                match import(&root, &out, &ImportOptions::default()) {
                    Ok(_) => imported += 1,
                    Err(e) => {
                        assert!(!e.to_string().is_empty());
                        refused += 1;
                    }
                }
                let _ = std::fs::remove_dir_all(&out);
            }
            std::fs::write(&path, &good).unwrap();
        }
        assert!(
            refused > 0,
            "no corruption was noticed ({imported} imported)"
        );
        std::fs::remove_dir_all(&dir).unwrap();
    }
}
