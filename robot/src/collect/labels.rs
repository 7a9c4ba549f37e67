//! Success-step labels beside an episode dataset: `DIR/meta/success_steps.jsonl`, one
//! [`SuccessLabel`] per episode in episode order.
//!
//! MOReL's reward is 0 before the first step k at which the task metric meets its success
//! threshold and 1 from k on; the episode format records only the final metric, so the
//! collect modes that feed MOReL read the metric after every step and write k here. The
//! reader is strict: unknown fields, a count that disagrees with the dataset's index, or an
//! episode out of order are errors.

use std::fs;
use std::io::Write;
use std::path::{Path, PathBuf};

use serde::{Deserialize, Serialize};

use crate::episode::{EpisodeError, read_dataset_index};

/// The first successful step of one episode.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct SuccessLabel {
    pub episode_index: u32,
    /// Actions taken (1..=H) when the metric first met the success threshold; None if it
    /// never did.
    pub success_step: Option<u32>,
}

/// Path of the label file of dataset `dir`.
pub fn labels_path(dir: &Path) -> PathBuf {
    dir.join("meta/success_steps.jsonl")
}

fn io(path: &Path) -> impl FnOnce(std::io::Error) -> EpisodeError + '_ {
    move |source| EpisodeError::Io {
        path: path.to_path_buf(),
        source,
    }
}

/// Starts an empty label file (truncating any old one).
pub(crate) fn create(dir: &Path) -> Result<(), EpisodeError> {
    let p = labels_path(dir);
    fs::write(&p, b"").map_err(io(&p))
}

/// Appends one label.
pub(crate) fn append(dir: &Path, label: SuccessLabel) -> Result<(), EpisodeError> {
    let p = labels_path(dir);
    let mut line = serde_json::to_vec(&label).map_err(|e| EpisodeError::Meta(e.to_string()))?;
    line.push(b'\n');
    let mut f = fs::OpenOptions::new()
        .append(true)
        .open(&p)
        .map_err(io(&p))?;
    f.write_all(&line).map_err(io(&p))
}

/// The labels of dataset `dir`, or None when it has no label file (a plain `rb2 collect`
/// dataset).
pub fn read_success_labels(dir: &Path) -> Result<Option<Vec<SuccessLabel>>, EpisodeError> {
    let p = labels_path(dir);
    let text = match fs::read_to_string(&p) {
        Ok(t) => t,
        Err(e) if e.kind() == std::io::ErrorKind::NotFound => return Ok(None),
        Err(e) => return Err(io(&p)(e)),
    };
    let (info, _) = read_dataset_index(dir)?;
    let labels = text
        .lines()
        .filter(|l| !l.trim().is_empty())
        .enumerate()
        .map(|(i, l)| {
            let label: SuccessLabel = serde_json::from_str(l)
                .map_err(|e| EpisodeError::Meta(format!("{} line {}: {e}", p.display(), i + 1)))?;
            if label.episode_index as usize != i {
                return Err(EpisodeError::Inconsistent(format!(
                    "{} line {} labels episode {}",
                    p.display(),
                    i + 1,
                    label.episode_index
                )));
            }
            if label
                .success_step
                .is_some_and(|k| k == 0 || k > info.horizon)
            {
                return Err(EpisodeError::Inconsistent(format!(
                    "{} line {}: success step outside 1..={}",
                    p.display(),
                    i + 1,
                    info.horizon
                )));
            }
            Ok(label)
        })
        .collect::<Result<Vec<_>, _>>()?;
    if labels.len() != info.total_episodes as usize {
        return Err(EpisodeError::Inconsistent(format!(
            "{} labels for {} episodes",
            labels.len(),
            info.total_episodes
        )));
    }
    Ok(Some(labels))
}
