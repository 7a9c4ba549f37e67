//! Episode datasets (`rb2 collect` output) as training data: frames, joints, actions, the
//! instance, and the success step MOReL's reward needs.
//!
//! `--data DIR` is either one dataset directory (it has `meta/info.json`) or a directory of
//! them (each immediate subdirectory with `meta/info.json`, in name order: e.g. `demos/`,
//! `noisy/`, `random/` beside `poses.rb2pose`). Imitation methods read only the clean expert
//! demonstrations (`policy == "expert"`); MOReL reads everything. A dataset of another task
//! is an error, not skipped.

use std::path::{Path, PathBuf};

use rb2_protocol::task::Task;
use rb2_robot::collect::read_success_labels;
use rb2_robot::episode::{DatasetWriter, Episode, EpisodeMeta, read_dataset_index};
use rb2_robot::franka::DOF;
use tch::Tensor;

use super::image::{frames_u8, resize_u8};
use super::norm::Affine;
use crate::config::EncoderConfig;
use crate::error::BaselineError;

/// Which episodes a method trains on.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Selection {
    /// Clean scripted-expert demonstrations only.
    Demos,
    /// Every episode (demos, noisy demos, random interaction).
    All,
}

/// One episode ready for training.
#[derive(Debug)]
pub struct EpisodeData {
    pub meta: EpisodeMeta,
    /// `u8 [T + 1, 3, H, W]` at the encoder's input size.
    pub frames: Tensor,
    pub joints: Vec<[f64; DOF]>,
    pub actions: Vec<[f64; DOF]>,
    /// Actions taken when the task first counted as solved: from the label file when there
    /// is one, else the last step of a successful episode (the only step a plain dataset
    /// vouches for).
    pub success_step: Option<u32>,
}

/// The episodes of one training run.
#[derive(Debug)]
pub struct Dataset {
    pub task: Task,
    pub episodes: Vec<EpisodeData>,
    /// BLAKE3 over the episode files read, in order.
    pub digest: String,
    pub sources: Vec<PathBuf>,
}

/// The dataset directories under `data`.
pub fn dataset_dirs(data: &Path) -> Result<Vec<PathBuf>, BaselineError> {
    if data.join("meta/info.json").is_file() {
        return Ok(vec![data.to_path_buf()]);
    }
    let rd = std::fs::read_dir(data).map_err(crate::error::io(data))?;
    let mut dirs: Vec<PathBuf> = rd
        .filter_map(Result::ok)
        .map(|e| e.path())
        .filter(|p| p.join("meta/info.json").is_file())
        .collect();
    dirs.sort();
    Ok(dirs)
}

impl Dataset {
    /// Loads the episodes of `task` under `data` chosen by `selection`, resized for `enc`.
    pub fn load(
        data: &Path,
        task: Task,
        enc: &EncoderConfig,
        selection: Selection,
    ) -> Result<Dataset, BaselineError> {
        let dirs = dataset_dirs(data)?;
        let mut hasher = blake3::Hasher::new();
        let mut episodes = Vec::new();
        for dir in &dirs {
            let (info, metas) = read_dataset_index(dir)?;
            if info.task != task {
                return Err(BaselineError::DatasetTask {
                    path: dir.clone(),
                    found: info.task,
                    expected: task,
                });
            }
            let labels = read_success_labels(dir)?;
            for (i, meta) in metas.iter().enumerate() {
                if selection == Selection::Demos && meta.policy != "expert" {
                    continue;
                }
                let path = DatasetWriter::episode_path(dir, meta.episode_index);
                let bytes = std::fs::read(&path).map_err(crate::error::io(&path))?;
                hasher.update(blake3::hash(&bytes).as_bytes());
                let ep = Episode::decode(&bytes)?;
                if ep.meta.task != task {
                    return Err(BaselineError::DatasetTask {
                        path,
                        found: ep.meta.task,
                        expected: task,
                    });
                }
                let n = ep.joint_pos.len() as i64;
                let frames = resize_u8(
                    &frames_u8(&ep.frames, n, i64::from(ep.height), i64::from(ep.width)),
                    enc.height,
                    enc.width,
                );
                let success_step = match &labels {
                    Some(l) => l.get(i).and_then(|l| l.success_step),
                    None => ep.meta.success.then_some(ep.actions.len() as u32),
                };
                episodes.push(EpisodeData {
                    meta: ep.meta,
                    frames,
                    joints: ep.joint_pos,
                    actions: ep.actions,
                    success_step,
                });
            }
        }
        if episodes.is_empty() {
            return Err(BaselineError::NoData(format!(
                "no {} episodes of {task} under {}",
                if selection == Selection::Demos {
                    "expert"
                } else {
                    ""
                },
                data.display()
            )));
        }
        Ok(Dataset {
            task,
            episodes,
            digest: hasher.finalize().to_hex().to_string(),
            sources: dirs,
        })
    }

    /// The common number of actions per episode (open-loop methods need one).
    pub fn horizon(&self) -> Result<usize, BaselineError> {
        let h = self.episodes[0].actions.len();
        match self.episodes.iter().find(|e| e.actions.len() != h) {
            Some(e) => Err(BaselineError::NoData(format!(
                "episodes of different lengths ({h} and {} actions): open-loop methods need one \
                 horizon",
                e.actions.len()
            ))),
            None if h == 0 => Err(BaselineError::NoData("episodes without actions".into())),
            None => Ok(h),
        }
    }

    /// Per-joint statistics of every action.
    pub fn action_stats(&self) -> Affine {
        let rows: Vec<Vec<f64>> = self
            .episodes
            .iter()
            .flat_map(|e| e.actions.iter().map(|a| a.to_vec()))
            .collect();
        Affine::std_of(&rows)
    }

    /// Per-joint statistics of every joint reading.
    pub fn joint_stats(&self) -> Affine {
        let rows: Vec<Vec<f64>> = self
            .episodes
            .iter()
            .flat_map(|e| e.joints.iter().map(|a| a.to_vec()))
            .collect();
        Affine::std_of(&rows)
    }

    /// `u8 [B, 3, H, W]` frames at `(episode, step)` pairs.
    pub fn frames_at(&self, at: &[(usize, usize)]) -> Tensor {
        let f: Vec<Tensor> = at
            .iter()
            .map(|&(e, t)| self.episodes[e].frames.get(t as i64))
            .collect();
        Tensor::stack(&f, 0)
    }

    /// Number of (observation, action) pairs.
    pub fn steps(&self) -> usize {
        self.episodes.iter().map(|e| e.actions.len()).sum()
    }
}
