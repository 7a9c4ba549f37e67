//! The pose pairs (`rb2_robot::collect::pose`) as tensors for pre-training.

use std::path::{Path, PathBuf};

use rb2_protocol::task::Task;
use rb2_robot::collect::PoseDataset;
use tch::{Kind, Tensor};

use super::image::{frames_u8, resize_u8};
use crate::config::EncoderConfig;
use crate::error::BaselineError;

/// The file name `rb2 collect` gives a pair set inside a data directory.
pub use rb2_robot::collect::pose::POSE_FILE;

/// Pairs ready for training.
#[derive(Debug)]
pub struct PoseTensors {
    /// `u8 [N, 3, H, W]` at the encoder's input size.
    pub frames: Tensor,
    /// `f32 [N, 3]` object positions (m).
    pub targets: Tensor,
    pub digest: String,
}

/// The pair file of `data`: `data` itself if it is a file, else `data/poses.rb2pose`.
pub fn pose_file(data: &Path) -> PathBuf {
    if data.is_file() {
        data.to_path_buf()
    } else {
        data.join(POSE_FILE)
    }
}

/// Loads the pairs of `path` for `task`, resized for `enc`.
pub fn load(path: &Path, task: Task, enc: &EncoderConfig) -> Result<PoseTensors, BaselineError> {
    let bytes = std::fs::read(path).map_err(crate::error::io(path))?;
    let set = PoseDataset::decode(&bytes)?;
    if set.header.task != task {
        return Err(BaselineError::DatasetTask {
            path: path.to_path_buf(),
            found: set.header.task,
            expected: task,
        });
    }
    if set.pairs.is_empty() {
        return Err(BaselineError::NoData(format!(
            "{} has no pairs",
            path.display()
        )));
    }
    let (h, w) = (i64::from(set.header.height), i64::from(set.header.width));
    let n = set.pairs.len() as i64;
    let mut rgb = Vec::with_capacity(set.pairs.len() * (h * w * 3) as usize);
    let mut xyz = Vec::with_capacity(set.pairs.len() * 3);
    for p in &set.pairs {
        rgb.extend_from_slice(&p.frame);
        xyz.extend(p.position.iter().map(|v| *v as f32));
    }
    Ok(PoseTensors {
        frames: resize_u8(&frames_u8(&rgb, n, h, w), enc.height, enc.width),
        targets: Tensor::from_slice(&xyz)
            .reshape([n, 3])
            .to_kind(Kind::Float),
        digest: blake3::hash(&bytes).to_hex().to_string(),
    })
}
