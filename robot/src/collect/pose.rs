//! The pose pre-training set: (image, object position) pairs from the simulator's privileged
//! state (RB2: 1,200 per environment).
//!
//! Each pair places one training object of the task uniformly anywhere in the protocol's
//! workspace (position and yaw), drives the arm from its start pose towards a random joint
//! configuration around it for a few control steps — so the hand, and the tool it holds, are
//! at a randomised pose, reached physically rather than teleported (a teleported cup would
//! leave its grains in the air) — and records the camera frame, the joints and the object's
//! position in the robot frame as the scene reports it. The simulated tools are held
//! throughout and the gripper is never commanded (BASELINES.md), so there is no gripper
//! state to randomise.
//!
//! A pair file (`.rb2pose`, little-endian) is
//!
//! ```text
//! magic "RB2POSE\0" | version u32 | header_len u32 | PoseHeader JSON (UTF-8)
//! | pairs × ( object u32 | position f64[3] | joints f64[7] | frame u8[height][width][3] )
//! ```
//!
//! The header names the task, profile (+ hash), seed, the privileged pose regressed, image
//! size and the pair count; the decoder is strict (magic, version, unknown header fields,
//! exact length, finite numbers) like the episode format's.

use std::fs;
use std::path::Path;

use rand_chacha::ChaCha8Rng;
use rand_core::{RngCore, SeedableRng};
use rb2_protocol::task::{Position, Split, Task, TaskInstance};
use serde::{Deserialize, Serialize};

use crate::campaign::{CampaignError, episode_seed};
use crate::env::{Action, Env, EnvConfig, SimEnv};
use crate::episode::EpisodeError;
use crate::franka::{self, DOF};
use crate::profile::LabProfile;

/// Version of the `.rb2pose` layout.
pub const POSE_FORMAT_VERSION: u32 = 1;
/// The pose-pair file's name inside a training data directory (`rb2 collect --mode pose`).
pub const POSE_FILE: &str = "poses.rb2pose";
const MAGIC: &[u8; 8] = b"RB2POSE\0";
/// Per-joint half-width of the random hand-pose box around the start pose (rad).
pub const HAND_SPREAD: [f64; DOF] = [0.35, 0.25, 0.35, 0.3, 0.35, 0.3, 0.5];
/// Control steps spent moving towards the random configuration before the frame is taken.
pub const MOVE_STEPS: u32 = 8;

/// The privileged pose whose position is regressed for `task`: the object the protocol
/// places (target cup, bowl, lunchbox, shape sorter).
pub fn pose_target_name(task: Task) -> &'static str {
    match task {
        Task::Pouring => "target_cup",
        Task::Scooping => "bowl",
        Task::Zipping => "lunchbox",
        Task::Insertion => "sorter",
    }
}

/// What a pair file holds.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct PoseHeader {
    pub format_version: u32,
    pub task: Task,
    pub profile: String,
    pub profile_hash: String,
    pub seed: u64,
    /// The privileged pose name the positions are of ([`pose_target_name`]).
    pub target: String,
    pub height: u32,
    pub width: u32,
    pub count: u32,
}

/// One pair.
#[derive(Debug, Clone, PartialEq)]
pub struct PosePair {
    /// The placed object's id.
    pub object: u32,
    /// Its position in the robot base frame (m).
    pub position: [f64; 3],
    /// The arm's joints when the frame was taken.
    pub joints: [f64; DOF],
    /// RGB, `height × width × 3`.
    pub frame: Vec<u8>,
}

/// A whole pair file.
#[derive(Debug, Clone, PartialEq)]
pub struct PoseDataset {
    pub header: PoseHeader,
    pub pairs: Vec<PosePair>,
}

impl PoseDataset {
    fn frame_len(&self) -> usize {
        self.header.height as usize * self.header.width as usize * 3
    }

    /// The canonical bytes.
    pub fn encode(&self) -> Result<Vec<u8>, EpisodeError> {
        if self.pairs.len() != self.header.count as usize {
            return Err(EpisodeError::Inconsistent(format!(
                "header counts {} pairs, {} present",
                self.header.count,
                self.pairs.len()
            )));
        }
        let header =
            serde_json::to_vec(&self.header).map_err(|e| EpisodeError::Meta(e.to_string()))?;
        let mut out = Vec::new();
        out.extend_from_slice(MAGIC);
        out.extend_from_slice(&POSE_FORMAT_VERSION.to_le_bytes());
        out.extend_from_slice(&(header.len() as u32).to_le_bytes());
        out.extend_from_slice(&header);
        for p in &self.pairs {
            if p.frame.len() != self.frame_len() {
                return Err(EpisodeError::Inconsistent(format!(
                    "a frame of {} bytes in a {}x{} set",
                    p.frame.len(),
                    self.header.width,
                    self.header.height
                )));
            }
            out.extend_from_slice(&p.object.to_le_bytes());
            for x in p.position.iter().chain(&p.joints) {
                out.extend_from_slice(&x.to_le_bytes());
            }
            out.extend_from_slice(&p.frame);
        }
        Ok(out)
    }

    /// Decodes a pair file strictly.
    pub fn decode(bytes: &[u8]) -> Result<PoseDataset, EpisodeError> {
        let mut pos = 0usize;
        let mut take = |n: usize| -> Result<&[u8], EpisodeError> {
            let end = pos.checked_add(n).filter(|&e| e <= bytes.len()).ok_or(
                EpisodeError::Truncated {
                    offset: pos,
                    needed: n,
                },
            )?;
            let s = &bytes[pos..end];
            pos = end;
            Ok(s)
        };
        if take(8)? != MAGIC {
            return Err(EpisodeError::BadMagic);
        }
        let u32_at = |b: &[u8]| u32::from_le_bytes([b[0], b[1], b[2], b[3]]);
        let version = u32_at(take(4)?);
        if version != POSE_FORMAT_VERSION {
            return Err(EpisodeError::Version(version));
        }
        let header_len = u32_at(take(4)?) as usize;
        let header: PoseHeader = serde_json::from_slice(take(header_len)?)
            .map_err(|e| EpisodeError::Meta(e.to_string()))?;
        if header.format_version != POSE_FORMAT_VERSION {
            return Err(EpisodeError::Version(header.format_version));
        }
        let frame = (header.height as usize)
            .checked_mul(header.width as usize * 3)
            .filter(|&f| f > 0)
            .ok_or_else(|| EpisodeError::Inconsistent("empty or overflowing image".into()))?;
        let mut pairs = Vec::new();
        for _ in 0..header.count {
            let object = u32_at(take(4)?);
            let mut nums = [0.0f64; 3 + DOF];
            for (i, x) in nums.iter_mut().enumerate() {
                let b = take(8)?;
                let mut a = [0u8; 8];
                a.copy_from_slice(b);
                *x = f64::from_le_bytes(a);
                if !x.is_finite() {
                    return Err(EpisodeError::Inconsistent(format!(
                        "pair {} number {i} is not finite",
                        pairs.len()
                    )));
                }
            }
            let frame = take(frame)?.to_vec();
            let mut position = [0.0; 3];
            position.copy_from_slice(&nums[..3]);
            let mut joints = [0.0; DOF];
            joints.copy_from_slice(&nums[3..]);
            pairs.push(PosePair {
                object,
                position,
                joints,
                frame,
            });
        }
        if pos != bytes.len() {
            return Err(EpisodeError::Trailing(bytes.len() - pos));
        }
        Ok(PoseDataset { header, pairs })
    }

    pub fn write(&self, path: &Path) -> Result<(), EpisodeError> {
        fs::write(path, self.encode()?).map_err(|source| EpisodeError::Io {
            path: path.to_path_buf(),
            source,
        })
    }

    pub fn read(path: &Path) -> Result<PoseDataset, EpisodeError> {
        let bytes = fs::read(path).map_err(|source| EpisodeError::Io {
            path: path.to_path_buf(),
            source,
        })?;
        PoseDataset::decode(&bytes)
    }
}

fn uniform(rng: &mut ChaCha8Rng, (lo, hi): (i32, i32)) -> i32 {
    if hi <= lo {
        return lo;
    }
    let span = (i64::from(hi) - i64::from(lo) + 1) as u64;
    (i64::from(lo) + (rng.next_u64() % span) as i64) as i32
}

fn unit(rng: &mut ChaCha8Rng) -> f64 {
    (rng.next_u64() >> 11) as f64 * (1.0 / (1u64 << 53) as f64)
}

/// Generates `count` pairs for `task` under `profile` at `config`'s image size and writes
/// them to the file `out`. Deterministic in `seed`.
pub fn collect_pose_pairs(
    task: Task,
    profile: &LabProfile,
    out: &Path,
    count: u32,
    seed: u64,
    config: EnvConfig,
    progress: &mut dyn FnMut(usize, usize),
) -> Result<PoseDataset, CampaignError> {
    let protocol = task.protocol();
    let env_config = EnvConfig {
        horizon: Some(MOVE_STEPS),
        ..config
    };
    let mut env = SimEnv::sim(profile.clone(), env_config)?;
    let mut rng = ChaCha8Rng::seed_from_u64(seed);
    rng.set_stream(3);
    let target = pose_target_name(task);
    let mut pairs = Vec::with_capacity(count as usize);
    let ws = protocol.workspace;
    for i in 0..count as usize {
        let object = protocol.train_objects
            [(rng.next_u64() % protocol.train_objects.len() as u64) as usize]
            .clone();
        let position = Position {
            id: (i % usize::from(u16::MAX)) as u16,
            split: Split::Train,
            x_um: uniform(&mut rng, ws.x_um),
            y_um: uniform(&mut rng, ws.y_um),
            yaw_urad: uniform(&mut rng, ws.yaw_urad),
        };
        let instance = TaskInstance {
            task,
            split: Split::Train,
            object: object.clone(),
            position,
        };
        env.reset(&instance, episode_seed(seed, i))?;
        let q0 = crate::tasks::start_configuration(task);
        let goal: [f64; DOF] = franka::clamp_to_limits(&std::array::from_fn(|j| {
            q0[j] + HAND_SPREAD[j] * (2.0 * unit(&mut rng) - 1.0)
        }));
        let mut last = None;
        for k in 1..=MOVE_STEPS {
            let a = f64::from(k) / f64::from(MOVE_STEPS);
            let q = std::array::from_fn(|j| q0[j] + a * (goal[j] - q0[j]));
            last = Some(env.step(&Action { joint_targets: q })?.observation);
        }
        let obs = last.ok_or(CampaignError::Settings("no move steps".into()))?;
        let privileged = env
            .privileged()
            .ok_or(crate::RobotError::EpisodeNotRunning("no privileged state"))?;
        let pose = privileged.pose(target).ok_or_else(|| {
            crate::tasks::scene_error(task, format!("privileged state lacks {target}"))
        })?;
        let t = pose.translation.vector;
        pairs.push(PosePair {
            object: u32::from(object.id),
            position: [t.x, t.y, t.z],
            joints: obs.joint_positions,
            frame: obs.image.rgb,
        });
        progress(i + 1, count as usize);
    }
    let set = PoseDataset {
        header: PoseHeader {
            format_version: POSE_FORMAT_VERSION,
            task,
            profile: profile.name.clone(),
            profile_hash: profile.hash_hex(),
            seed,
            target: target.into(),
            height: config.height,
            width: config.width,
            count,
        },
        pairs,
    };
    if let Some(parent) = out.parent().filter(|p| !p.as_os_str().is_empty()) {
        fs::create_dir_all(parent).map_err(|source| EpisodeError::Io {
            path: parent.to_path_buf(),
            source,
        })?;
    }
    set.write(out)?;
    Ok(set)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn pairs_cover_the_workspace_and_round_trip_strictly() {
        let path = std::env::temp_dir().join(format!("rb2-pose-{}.rb2pose", std::process::id()));
        let config = EnvConfig {
            width: 8,
            height: 6,
            horizon: None,
        };
        let set = collect_pose_pairs(
            Task::Zipping,
            &LabProfile::lab_a(),
            &path,
            6,
            4,
            config,
            &mut |_, _| {},
        )
        .unwrap();
        let ws = Task::Zipping.protocol().workspace;
        let (mut xs, mut hands) = (vec![], vec![]);
        for p in &set.pairs {
            // The reported position is the placement (the box is not pushed in 8 steps).
            assert!(p.position[0] >= f64::from(ws.x_um.0) * 1e-6 - 0.01);
            assert!(p.position[0] <= f64::from(ws.x_um.1) * 1e-6 + 0.01);
            xs.push(p.position[0]);
            hands.push(p.joints[0]);
            assert_eq!(p.frame.len(), 8 * 6 * 3);
        }
        xs.dedup();
        hands.dedup();
        assert_eq!((xs.len(), hands.len()), (6, 6), "randomised");
        let back = PoseDataset::read(&path).unwrap();
        assert_eq!(back, set);
        let bytes = set.encode().unwrap();
        assert!(matches!(
            PoseDataset::decode(&bytes[..bytes.len() - 1]),
            Err(EpisodeError::Truncated { .. })
        ));
        let mut extra = bytes.clone();
        extra.push(1);
        assert!(matches!(
            PoseDataset::decode(&extra),
            Err(EpisodeError::Trailing(1))
        ));
        let mut bad = bytes.clone();
        bad[0] = b'x';
        assert!(matches!(
            PoseDataset::decode(&bad),
            Err(EpisodeError::BadMagic)
        ));
        std::fs::remove_file(&path).unwrap();
    }
}
