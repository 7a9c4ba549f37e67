//! The demonstration format: what `rb2 collect` writes and the baselines train on.
//!
//! Why a format of our own: episodes are written by the simulator and by the real robot and
//! read by the baselines, and they must be reproducible bit for bit (same seed → same bytes),
//! self-describing (instance, lab profile and its hash, seed, metric travel with the data)
//! and cheap to write at 30 Hz. It is laid out so that an exporter to LeRobot's dataset
//! layout is a loop, not a redesign (see `robot/EPISODES.md` for the field mapping).
//!
//! A dataset directory holds
//!
//! ```text
//! DIR/meta/info.json         dataset-wide facts (DatasetInfo): fps, shapes, task, profile
//! DIR/meta/episodes.jsonl    one EpisodeMeta per line, in episode order
//! DIR/data/episode_000000.rb2ep   one file per episode (binary, below)
//! ```
//!
//! An episode of horizon H has H+1 observations (t = 0..=H) and H actions (action t is
//! applied after observation t). An `.rb2ep` file is little-endian:
//!
//! ```text
//! magic "RB2EPIS\0" | version u32 | meta_len u32 | meta (EpisodeMeta as JSON, UTF-8)
//! | n_obs u32 | n_act u32 | height u32 | width u32
//! | joint_pos f64[n_obs][7] | joint_vel f64[n_obs][7] | actions f64[n_act][7]
//! | frames u8[n_obs][height][width][3]   (RGB, row-major, top row first)
//! ```
//!
//! The reader is strict: wrong magic, version, lengths or trailing bytes are typed errors.

use std::fs;
use std::io::Write;
use std::path::{Path, PathBuf};

use rb2_protocol::task::{Task, TaskInstance};
use serde::{Deserialize, Serialize};

/// Version of the `.rb2ep` layout and of the JSON metadata below.
pub const EPISODE_FORMAT_VERSION: u32 = 1;
const MAGIC: &[u8; 8] = b"RB2EPIS\0";
/// Joints of the Franka Panda arm (the action and proprioception width).
pub const DOF: usize = 7;

/// Per-episode metadata, stored in the episode file and in `meta/episodes.jsonl`.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct EpisodeMeta {
    pub format_version: u32,
    pub episode_index: u32,
    pub task: Task,
    pub instance: TaskInstance,
    /// Lab profile name and the hex BLAKE3 of its canonical JSON.
    pub profile: String,
    pub profile_hash: String,
    /// The simulator seed of this episode.
    pub seed: u64,
    /// Who produced the actions (`expert`, `replay`, a method name).
    pub policy: String,
    pub fps: u32,
    /// The task's normalised metric at the end of the episode, and its success flag.
    pub metric: f64,
    pub success: bool,
}

/// One recorded episode.
#[derive(Debug, Clone, PartialEq)]
pub struct Episode {
    pub meta: EpisodeMeta,
    pub joint_pos: Vec<[f64; DOF]>,
    pub joint_vel: Vec<[f64; DOF]>,
    pub actions: Vec<[f64; DOF]>,
    pub height: u32,
    pub width: u32,
    /// `joint_pos.len()` RGB frames of `height × width × 3` bytes, concatenated.
    pub frames: Vec<u8>,
}

/// Dataset-wide facts, `meta/info.json`.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct DatasetInfo {
    pub format: String,
    pub format_version: u32,
    pub robot: String,
    pub task: Task,
    pub profile: String,
    pub profile_hash: String,
    pub fps: u32,
    pub horizon: u32,
    pub image_height: u32,
    pub image_width: u32,
    pub state_names: Vec<String>,
    pub action_names: Vec<String>,
    pub total_episodes: u32,
}

impl DatasetInfo {
    /// Facts for a new dataset; `total_episodes` is kept up to date by [`DatasetWriter`].
    pub fn new(
        task: Task,
        profile: &str,
        profile_hash: &str,
        (image_height, image_width): (u32, u32),
    ) -> DatasetInfo {
        let protocol = task.protocol();
        let joints = |prefix: &str| (1..=DOF).map(|j| format!("{prefix}{j}")).collect();
        let mut state_names: Vec<String> = joints("joint_pos_");
        state_names.extend(joints("joint_vel_"));
        DatasetInfo {
            format: "rb2-episodes".into(),
            format_version: EPISODE_FORMAT_VERSION,
            robot: "franka_panda".into(),
            task,
            profile: profile.into(),
            profile_hash: profile_hash.into(),
            fps: protocol.control_hz,
            horizon: protocol.horizon,
            image_height,
            image_width,
            state_names,
            action_names: joints("joint_target_"),
            total_episodes: 0,
        }
    }
}

/// Why an episode or dataset could not be written or read.
#[derive(Debug, thiserror::Error)]
pub enum EpisodeError {
    #[error("{path}: {source}")]
    Io {
        path: PathBuf,
        #[source]
        source: std::io::Error,
    },
    #[error("not an RB2 episode file (bad magic)")]
    BadMagic,
    #[error("episode format version {0} is not supported (expected {EPISODE_FORMAT_VERSION})")]
    Version(u32),
    #[error("episode file is truncated: needed {needed} bytes at offset {offset}")]
    Truncated { offset: usize, needed: usize },
    #[error("episode file has {0} trailing bytes")]
    Trailing(usize),
    #[error("episode metadata: {0}")]
    Meta(String),
    #[error("inconsistent episode: {0}")]
    Inconsistent(String),
}

fn io_err(path: &Path) -> impl FnOnce(std::io::Error) -> EpisodeError + '_ {
    move |source| EpisodeError::Io {
        path: path.to_path_buf(),
        source,
    }
}

impl Episode {
    /// Check the array lengths agree with each other and with the image size.
    pub fn check(&self) -> Result<(), EpisodeError> {
        let n = self.joint_pos.len();
        if self.joint_vel.len() != n {
            return Err(EpisodeError::Inconsistent(format!(
                "{n} joint positions but {} joint velocities",
                self.joint_vel.len()
            )));
        }
        if n == 0 || self.actions.len() + 1 != n {
            return Err(EpisodeError::Inconsistent(format!(
                "{n} observations need {} actions, found {}",
                n.saturating_sub(1),
                self.actions.len()
            )));
        }
        let frame = self.frame_len();
        if self.frames.len() != frame * n {
            return Err(EpisodeError::Inconsistent(format!(
                "{} frame bytes, expected {n} frames of {frame}",
                self.frames.len()
            )));
        }
        Ok(())
    }

    /// Bytes in one RGB frame.
    pub fn frame_len(&self) -> usize {
        self.height as usize * self.width as usize * 3
    }

    /// Frame `t` (RGB bytes), if there is one.
    pub fn frame(&self, t: usize) -> Option<&[u8]> {
        let len = self.frame_len();
        self.frames.get(t * len..(t + 1) * len)
    }

    /// The canonical `.rb2ep` bytes.
    pub fn encode(&self) -> Result<Vec<u8>, EpisodeError> {
        self.check()?;
        let meta = serde_json::to_vec(&self.meta).map_err(|e| EpisodeError::Meta(e.to_string()))?;
        let n = self.joint_pos.len();
        let mut out = Vec::with_capacity(40 + meta.len() + n * 3 * DOF * 8 + self.frames.len());
        out.extend_from_slice(MAGIC);
        out.extend_from_slice(&EPISODE_FORMAT_VERSION.to_le_bytes());
        out.extend_from_slice(&u32::try_from(meta.len()).unwrap_or(u32::MAX).to_le_bytes());
        out.extend_from_slice(&meta);
        for v in [n, self.actions.len()] {
            out.extend_from_slice(&(v as u32).to_le_bytes());
        }
        out.extend_from_slice(&self.height.to_le_bytes());
        out.extend_from_slice(&self.width.to_le_bytes());
        for rows in [&self.joint_pos, &self.joint_vel, &self.actions] {
            for row in rows.iter() {
                for x in row {
                    out.extend_from_slice(&x.to_le_bytes());
                }
            }
        }
        out.extend_from_slice(&self.frames);
        Ok(out)
    }

    /// Decode `.rb2ep` bytes strictly.
    pub fn decode(bytes: &[u8]) -> Result<Episode, EpisodeError> {
        let mut r = Reader { bytes, pos: 0 };
        if r.take(8)? != MAGIC {
            return Err(EpisodeError::BadMagic);
        }
        let version = r.u32()?;
        if version != EPISODE_FORMAT_VERSION {
            return Err(EpisodeError::Version(version));
        }
        let meta_len = r.u32()? as usize;
        let meta: EpisodeMeta = serde_json::from_slice(r.take(meta_len)?)
            .map_err(|e| EpisodeError::Meta(e.to_string()))?;
        let n_obs = r.u32()? as usize;
        let n_act = r.u32()? as usize;
        let height = r.u32()?;
        let width = r.u32()?;
        let joint_pos = r.rows(n_obs)?;
        let joint_vel = r.rows(n_obs)?;
        let actions = r.rows(n_act)?;
        let frame_bytes = (height as usize)
            .checked_mul(width as usize)
            .and_then(|p| p.checked_mul(3 * n_obs))
            .ok_or_else(|| EpisodeError::Inconsistent("image size overflows".into()))?;
        let frames = r.take(frame_bytes)?.to_vec();
        if r.pos != bytes.len() {
            return Err(EpisodeError::Trailing(bytes.len() - r.pos));
        }
        let ep = Episode {
            meta,
            joint_pos,
            joint_vel,
            actions,
            height,
            width,
            frames,
        };
        ep.check()?;
        Ok(ep)
    }

    /// BLAKE3 of the canonical bytes, hex: equal digests mean bit-identical episodes.
    pub fn digest(&self) -> Result<String, EpisodeError> {
        Ok(blake3::hash(&self.encode()?).to_hex().to_string())
    }

    pub fn write(&self, path: &Path) -> Result<(), EpisodeError> {
        fs::write(path, self.encode()?).map_err(io_err(path))
    }

    pub fn read(path: &Path) -> Result<Episode, EpisodeError> {
        Episode::decode(&fs::read(path).map_err(io_err(path))?)
    }
}

struct Reader<'a> {
    bytes: &'a [u8],
    pos: usize,
}

impl<'a> Reader<'a> {
    fn take(&mut self, n: usize) -> Result<&'a [u8], EpisodeError> {
        let end = self
            .pos
            .checked_add(n)
            .filter(|&e| e <= self.bytes.len())
            .ok_or(EpisodeError::Truncated {
                offset: self.pos,
                needed: n,
            })?;
        let out = &self.bytes[self.pos..end];
        self.pos = end;
        Ok(out)
    }
    fn u32(&mut self) -> Result<u32, EpisodeError> {
        let b = self.take(4)?;
        Ok(u32::from_le_bytes([b[0], b[1], b[2], b[3]]))
    }
    fn rows(&mut self, n: usize) -> Result<Vec<[f64; DOF]>, EpisodeError> {
        let len = n.checked_mul(DOF * 8).ok_or(EpisodeError::Truncated {
            offset: self.pos,
            needed: usize::MAX,
        })?;
        let raw = self.take(len)?;
        Ok(raw
            .chunks_exact(DOF * 8)
            .map(|row| {
                let mut out = [0.0; DOF];
                for (o, c) in out.iter_mut().zip(row.chunks_exact(8)) {
                    let mut b = [0u8; 8];
                    b.copy_from_slice(c);
                    *o = f64::from_le_bytes(b);
                }
                out
            })
            .collect())
    }
}

/// Writes a dataset directory episode by episode.
pub struct DatasetWriter {
    dir: PathBuf,
    info: DatasetInfo,
}

impl DatasetWriter {
    /// Create (or reuse) `dir` with `meta/` and `data/`, truncating any episode index there.
    pub fn create(dir: &Path, info: DatasetInfo) -> Result<DatasetWriter, EpisodeError> {
        for sub in ["meta", "data"] {
            let p = dir.join(sub);
            fs::create_dir_all(&p).map_err(io_err(&p))?;
        }
        let index = dir.join("meta/episodes.jsonl");
        fs::write(&index, b"").map_err(io_err(&index))?;
        let w = DatasetWriter {
            dir: dir.to_path_buf(),
            info: DatasetInfo {
                total_episodes: 0,
                ..info
            },
        };
        w.write_info()?;
        Ok(w)
    }

    fn write_info(&self) -> Result<(), EpisodeError> {
        let p = self.dir.join("meta/info.json");
        let json =
            serde_json::to_vec_pretty(&self.info).map_err(|e| EpisodeError::Meta(e.to_string()))?;
        fs::write(&p, json).map_err(io_err(&p))
    }

    /// Path of episode `index`'s data file.
    pub fn episode_path(dir: &Path, index: u32) -> PathBuf {
        dir.join(format!("data/episode_{index:06}.rb2ep"))
    }

    /// Append one episode; its `episode_index` must be the next one.
    pub fn append(&mut self, episode: &Episode) -> Result<(), EpisodeError> {
        if episode.meta.episode_index != self.info.total_episodes {
            return Err(EpisodeError::Inconsistent(format!(
                "episode index {} appended after {} episodes",
                episode.meta.episode_index, self.info.total_episodes
            )));
        }
        if (episode.height, episode.width) != (self.info.image_height, self.info.image_width) {
            return Err(EpisodeError::Inconsistent(format!(
                "episode images are {}x{}, dataset images {}x{}",
                episode.height, episode.width, self.info.image_height, self.info.image_width
            )));
        }
        episode.write(&Self::episode_path(&self.dir, episode.meta.episode_index))?;
        let index = self.dir.join("meta/episodes.jsonl");
        let mut line =
            serde_json::to_vec(&episode.meta).map_err(|e| EpisodeError::Meta(e.to_string()))?;
        line.push(b'\n');
        let mut f = fs::OpenOptions::new()
            .append(true)
            .open(&index)
            .map_err(io_err(&index))?;
        f.write_all(&line).map_err(io_err(&index))?;
        self.info.total_episodes += 1;
        self.write_info()
    }

    pub fn info(&self) -> &DatasetInfo {
        &self.info
    }
}

/// Read a dataset's `meta/info.json` and `meta/episodes.jsonl`.
pub fn read_dataset_index(dir: &Path) -> Result<(DatasetInfo, Vec<EpisodeMeta>), EpisodeError> {
    let p = dir.join("meta/info.json");
    let info: DatasetInfo = serde_json::from_slice(&fs::read(&p).map_err(io_err(&p))?)
        .map_err(|e| EpisodeError::Meta(format!("{}: {e}", p.display())))?;
    let p = dir.join("meta/episodes.jsonl");
    let text = fs::read_to_string(&p).map_err(io_err(&p))?;
    let metas = text
        .lines()
        .filter(|l| !l.trim().is_empty())
        .enumerate()
        .map(|(i, l)| {
            serde_json::from_str(l)
                .map_err(|e| EpisodeError::Meta(format!("{} line {}: {e}", p.display(), i + 1)))
        })
        .collect::<Result<Vec<EpisodeMeta>, _>>()?;
    if metas.len() != info.total_episodes as usize {
        return Err(EpisodeError::Inconsistent(format!(
            "info.json counts {} episodes, episodes.jsonl has {}",
            info.total_episodes,
            metas.len()
        )));
    }
    Ok((info, metas))
}

#[cfg(test)]
mod tests {
    use super::*;
    use rb2_protocol::task::Split;

    fn episode(n_act: usize) -> Episode {
        let instance = Task::Zipping.protocol().instances(Split::Train, 1)[3].clone();
        let row = |t: usize, k: f64| std::array::from_fn(|j| (t * DOF + j) as f64 * k);
        Episode {
            meta: EpisodeMeta {
                format_version: EPISODE_FORMAT_VERSION,
                episode_index: 0,
                task: Task::Zipping,
                instance,
                profile: "lab-a".into(),
                profile_hash: "00ff".into(),
                seed: 9,
                policy: "expert".into(),
                fps: 30,
                metric: 0.75,
                success: true,
            },
            joint_pos: (0..=n_act).map(|t| row(t, 0.01)).collect(),
            joint_vel: (0..=n_act).map(|t| row(t, -0.5)).collect(),
            actions: (0..n_act).map(|t| row(t, 0.02)).collect(),
            height: 2,
            width: 3,
            frames: (0..(n_act + 1) * 18).map(|i| (i % 251) as u8).collect(),
        }
    }

    #[test]
    fn encodes_and_decodes_bit_exactly() {
        let ep = episode(5);
        let bytes = ep.encode().unwrap();
        let back = Episode::decode(&bytes).unwrap();
        assert_eq!(back, ep);
        assert_eq!(back.encode().unwrap(), bytes);
        assert_eq!(back.frame(5).unwrap().len(), 18);
        assert!(back.frame(6).is_none());
    }

    #[test]
    fn strict_decoder_names_what_is_wrong() {
        let bytes = episode(3).encode().unwrap();
        assert!(matches!(
            Episode::decode(&bytes[..bytes.len() - 1]),
            Err(EpisodeError::Truncated { .. })
        ));
        let mut extra = bytes.clone();
        extra.push(0);
        assert!(matches!(
            Episode::decode(&extra),
            Err(EpisodeError::Trailing(1))
        ));
        let mut bad = bytes.clone();
        bad[0] = b'X';
        assert!(matches!(Episode::decode(&bad), Err(EpisodeError::BadMagic)));
        let mut bad = bytes.clone();
        bad[8] = 2;
        assert!(matches!(
            Episode::decode(&bad),
            Err(EpisodeError::Version(2))
        ));
        assert!(Episode::decode(&[]).is_err());
        let mut ep = episode(3);
        ep.actions.pop();
        assert!(matches!(ep.encode(), Err(EpisodeError::Inconsistent(_))));
    }

    #[test]
    fn dataset_writer_keeps_the_index_consistent() {
        let dir = std::env::temp_dir().join(format!("rb2-episode-test-{}", std::process::id()));
        let info = DatasetInfo::new(Task::Zipping, "lab-a", "00ff", (2, 3));
        let mut w = DatasetWriter::create(&dir, info).unwrap();
        let mut ep = episode(4);
        w.append(&ep).unwrap();
        assert!(w.append(&ep).is_err(), "duplicate index is refused");
        ep.meta.episode_index = 1;
        w.append(&ep).unwrap();
        let (info, metas) = read_dataset_index(&dir).unwrap();
        assert_eq!(info.total_episodes, 2);
        assert_eq!(info.state_names.len(), 14);
        assert_eq!(metas[1], ep.meta);
        let back = Episode::read(&DatasetWriter::episode_path(&dir, 1)).unwrap();
        assert_eq!(back, ep);
        fs::remove_dir_all(&dir).unwrap();
    }
}
