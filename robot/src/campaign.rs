//! Collecting demonstrations and evaluating policies: the loops behind `rb2 collect` and
//! `rb2 sim eval`.
//!
//! Both run whole episodes through the environment recipe ([`SimEnv`]), so what is recorded
//! or scored is exactly what a learned policy would see. Collection walks the protocol's
//! training grid O_tr × P_tr; evaluation walks its test instances P_t × (O_t + O_tr) and
//! returns the results file `rb2 submit` signs. Each episode's simulator seed is derived from
//! the run seed and the instance's index, so a run is reproducible episode by episode.
//! The CLI adds only argument parsing and a progress bar (the `progress` callbacks here).

use std::path::Path;

use rb2_protocol::task::{PROTOCOL_VERSION, Split, Task, TaskInstance};

use crate::env::{Action, Env, EnvConfig, SimEnv};
use crate::episode::{
    DatasetInfo, DatasetWriter, EPISODE_FORMAT_VERSION, Episode, EpisodeError, EpisodeMeta,
    read_dataset_index,
};
use crate::error::RobotError;
use crate::franka::DOF;
use crate::profile::LabProfile;
use crate::results::{EvalResults, MethodInfo, TrialResult, is_success};

/// Why a collection or evaluation run failed.
#[derive(Debug, thiserror::Error)]
pub enum CampaignError {
    #[error(transparent)]
    Robot(#[from] RobotError),
    #[error(transparent)]
    Episode(#[from] EpisodeError),
    #[error("replay dataset is for task {found}, not {expected}")]
    ReplayTask { found: Task, expected: Task },
    #[error("replay dataset has no episode of object {object}")]
    ReplayMissing { object: u16 },
}

/// Which policy `evaluate` runs.
#[derive(Debug, Clone, PartialEq)]
pub enum PolicySpec {
    /// The scripted expert (privileged state).
    Expert,
    /// Open-loop replay of recorded demonstrations (a dataset directory): for each instance,
    /// the actions of the recorded episode of the same object whose position is nearest (of
    /// any object, for objects the dataset lacks).
    Replay(std::path::PathBuf),
}

impl PolicySpec {
    /// `expert` or `replay:DIR`.
    pub fn parse(s: &str) -> Option<PolicySpec> {
        if s == "expert" {
            Some(PolicySpec::Expert)
        } else {
            s.strip_prefix("replay:")
                .filter(|d| !d.is_empty())
                .map(|d| PolicySpec::Replay(d.into()))
        }
    }

    pub fn name(&self) -> &'static str {
        match self {
            PolicySpec::Expert => "expert",
            PolicySpec::Replay(_) => "replay",
        }
    }
}

/// The simulator seed of episode `index` of a run seeded with `seed`.
pub fn episode_seed(seed: u64, index: usize) -> u64 {
    seed.wrapping_mul(0x9E37_79B9_7F4A_7C15)
        .wrapping_add(index as u64)
        .rotate_left(17)
}

/// Runs one episode of `instance` with joint targets from `actions` (called with the step
/// and the last observation's joint positions), recording everything.
pub fn record_episode(
    env: &mut SimEnv,
    instance: &TaskInstance,
    seed: u64,
    actions: &mut dyn FnMut(u32, &[f64; DOF]) -> [f64; DOF],
) -> Result<(Episode, f64), RobotError> {
    let obs = env.reset(instance, seed)?;
    let (width, height) = (obs.image.width, obs.image.height);
    let mut joint_pos = vec![obs.joint_positions];
    let mut joint_vel = vec![obs.joint_velocities];
    let mut frames = obs.image.rgb.clone();
    let mut acts = Vec::with_capacity(env.horizon() as usize);
    let mut last = obs.joint_positions;
    for k in 0..env.horizon() {
        let a = actions(k, &last);
        let out = env.step(&Action { joint_targets: a })?;
        acts.push(a);
        last = out.observation.joint_positions;
        joint_pos.push(out.observation.joint_positions);
        joint_vel.push(out.observation.joint_velocities);
        frames.extend_from_slice(&out.observation.image.rgb);
    }
    let metric = env.metric();
    let meta = EpisodeMeta {
        format_version: EPISODE_FORMAT_VERSION,
        episode_index: 0,
        task: instance.task,
        instance: instance.clone(),
        profile: String::new(),
        profile_hash: String::new(),
        seed,
        policy: String::new(),
        fps: instance.task.protocol().control_hz,
        metric,
        success: is_success(instance.task, metric),
    };
    Ok((
        Episode {
            meta,
            joint_pos,
            joint_vel,
            actions: acts,
            height,
            width,
            frames,
        },
        metric,
    ))
}

/// The expert's action source for an episode that has just been reset.
fn expert_actions(
    env: &SimEnv,
    instance: &TaskInstance,
) -> Result<crate::expert::TrajectoryPolicy, RobotError> {
    let privileged = env
        .privileged()
        .ok_or(RobotError::EpisodeNotRunning("no privileged state"))?;
    let q0 = crate::tasks::start_configuration(instance.task);
    Ok(crate::expert::TrajectoryPolicy {
        trajectory: crate::expert::plan(instance, &privileged, &q0)?,
    })
}

/// Runs the expert on one instance and returns the recorded episode.
pub fn expert_episode(
    env: &mut SimEnv,
    instance: &TaskInstance,
    seed: u64,
) -> Result<Episode, RobotError> {
    env.reset(instance, seed)?;
    let policy = expert_actions(env, instance)?;
    let (mut ep, _) = record_episode(env, instance, seed, &mut |k, q| policy.act(k as usize, q))?;
    ep.meta.policy = "expert".into();
    Ok(ep)
}

/// Summary of a collection run.
#[derive(Debug, Clone, PartialEq)]
pub struct CollectSummary {
    pub episodes: usize,
    pub successes: usize,
    pub mean_metric: f64,
}

/// Records expert demonstrations on the training grid (the first `limit` instances, all by
/// default) into the dataset directory `out`.
pub fn collect(
    task: Task,
    profile: &LabProfile,
    out: &Path,
    seed: u64,
    limit: Option<usize>,
    config: EnvConfig,
    progress: &mut dyn FnMut(usize, usize, &EpisodeMeta),
) -> Result<CollectSummary, CampaignError> {
    let mut instances = task.protocol().instances(Split::Train, seed);
    instances.truncate(limit.unwrap_or(usize::MAX));
    let mut env = SimEnv::sim(profile.clone(), config)?;
    let hash = profile.hash_hex();
    let info = DatasetInfo::new(task, &profile.name, &hash, (config.height, config.width));
    let mut writer = DatasetWriter::create(out, info)?;
    let mut summary = CollectSummary {
        episodes: 0,
        successes: 0,
        mean_metric: 0.0,
    };
    let total = instances.len();
    for (i, instance) in instances.iter().enumerate() {
        let mut ep = expert_episode(&mut env, instance, episode_seed(seed, i))?;
        ep.meta.episode_index = i as u32;
        ep.meta.profile = profile.name.clone();
        ep.meta.profile_hash = hash.clone();
        writer.append(&ep)?;
        summary.episodes += 1;
        summary.successes += usize::from(ep.meta.success);
        summary.mean_metric += ep.meta.metric;
        progress(i + 1, total, &ep.meta);
    }
    if summary.episodes > 0 {
        summary.mean_metric /= summary.episodes as f64;
    }
    Ok(summary)
}

/// Recorded action sequences of a replay dataset, by object.
struct ReplaySource {
    episodes: Vec<(EpisodeMeta, std::path::PathBuf)>,
}

impl ReplaySource {
    fn open(dir: &Path, task: Task) -> Result<ReplaySource, CampaignError> {
        let (info, metas) = read_dataset_index(dir)?;
        if info.task != task {
            return Err(CampaignError::ReplayTask {
                found: info.task,
                expected: task,
            });
        }
        let episodes = metas
            .into_iter()
            .map(|m| {
                let p = DatasetWriter::episode_path(dir, m.episode_index);
                (m, p)
            })
            .collect();
        Ok(ReplaySource { episodes })
    }

    /// Actions of the episode of the same object whose position is nearest `instance`'s;
    /// for an object without recordings (a test object), the nearest episode of any object.
    fn actions_for(&self, instance: &TaskInstance) -> Result<Vec<[f64; DOF]>, CampaignError> {
        let (x, y, _) = instance.position.metres();
        let d = |m: &EpisodeMeta| {
            let (px, py, _) = m.instance.position.metres();
            (px - x).powi(2) + (py - y).powi(2)
        };
        let nearest = |same_object: bool| {
            self.episodes
                .iter()
                .filter(|(m, _)| !same_object || m.instance.object.id == instance.object.id)
                .min_by(|(a, _), (b, _)| d(a).total_cmp(&d(b)))
        };
        let best =
            nearest(true)
                .or_else(|| nearest(false))
                .ok_or(CampaignError::ReplayMissing {
                    object: instance.object.id,
                })?;
        Ok(Episode::read(&best.1)?.actions)
    }
}

/// Runs `policy` on the protocol's test instances (the first `limit`) and returns the
/// results file for `rb2 submit`.
#[allow(clippy::too_many_arguments)]
pub fn evaluate(
    task: Task,
    profile: &LabProfile,
    policy: &PolicySpec,
    seed: u64,
    method: MethodInfo,
    campaign: &str,
    limit: Option<usize>,
    config: EnvConfig,
    progress: &mut dyn FnMut(usize, usize, &TrialResult),
) -> Result<EvalResults, CampaignError> {
    let mut instances = task.protocol().instances(Split::Test, seed);
    instances.truncate(limit.unwrap_or(usize::MAX));
    let replay = match policy {
        PolicySpec::Replay(dir) => Some(ReplaySource::open(dir, task)?),
        PolicySpec::Expert => None,
    };
    let mut env = SimEnv::sim(profile.clone(), config)?;
    let total = instances.len();
    let mut trials = Vec::with_capacity(total);
    for (i, instance) in instances.iter().enumerate() {
        let s = episode_seed(seed, i);
        let metric = match &replay {
            None => expert_episode(&mut env, instance, s)?.meta.metric,
            Some(src) => {
                let actions = src.actions_for(instance)?;
                let p = crate::expert::TrajectoryPolicy {
                    trajectory: actions,
                };
                record_episode(&mut env, instance, s, &mut |k, q| p.act(k as usize, q))?.1
            }
        };
        let metric = if metric.is_finite() {
            metric.clamp(0.0, 1.0)
        } else {
            0.0
        };
        let trial = TrialResult {
            object: instance.object.id,
            position: instance.position.id,
            split: Split::Test,
            metric,
            success: is_success(task, metric),
        };
        progress(i + 1, total, &trial);
        trials.push(trial);
    }
    Ok(EvalResults {
        task,
        protocol_version: PROTOCOL_VERSION,
        method,
        campaign: campaign.to_owned(),
        profile: profile.name.clone(),
        seed,
        trials,
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    fn tiny() -> EnvConfig {
        EnvConfig {
            width: 16,
            height: 12,
            horizon: None,
        }
    }

    #[test]
    fn policy_specs_parse() {
        assert_eq!(PolicySpec::parse("expert"), Some(PolicySpec::Expert));
        assert_eq!(
            PolicySpec::parse("replay:data/x"),
            Some(PolicySpec::Replay("data/x".into()))
        );
        assert_eq!(PolicySpec::parse("replay:"), None);
        assert_eq!(PolicySpec::parse("bc"), None);
        assert_ne!(episode_seed(7, 0), episode_seed(7, 1));
    }

    #[test]
    fn collect_then_replay_evaluates_to_a_valid_results_file() {
        let dir = std::env::temp_dir().join(format!("rb2-campaign-{}", std::process::id()));
        let profile = LabProfile::lab_a();
        let mut seen = 0;
        let s = collect(
            Task::Insertion,
            &profile,
            &dir,
            3,
            Some(2),
            tiny(),
            &mut |i, n, _| {
                seen = i;
                assert_eq!(n, 2);
            },
        )
        .unwrap();
        assert_eq!((s.episodes, seen), (2, 2));
        let (info, metas) = read_dataset_index(&dir).unwrap();
        assert_eq!(info.total_episodes, 2);
        assert_eq!(metas[0].profile_hash, profile.hash_hex());
        let ep = Episode::read(&DatasetWriter::episode_path(&dir, 1)).unwrap();
        assert_eq!(ep.actions.len(), 299);
        assert_eq!(ep.frames.len(), 300 * 16 * 12 * 3);
        let method = MethodInfo {
            name: "replay".into(),
            version: "1".into(),
        };
        // Test instances are object-major: the first ones are test object 9, which the
        // dataset lacks; replay falls back to the nearest recorded episode.
        let r = evaluate(
            Task::Insertion,
            &profile,
            &PolicySpec::Replay(dir.clone()),
            3,
            method.clone(),
            "ci",
            Some(1),
            tiny(),
            &mut |_, _, _| {},
        )
        .unwrap();
        assert_eq!((r.trials.len(), r.trials[0].object), (1, 9));
        r.validate().unwrap();
        assert!(EvalResults::from_json(r.to_json().as_bytes()).is_ok());
        // A dataset of another task is a typed error.
        let err = evaluate(
            Task::Zipping,
            &profile,
            &PolicySpec::Replay(dir.clone()),
            3,
            method,
            "ci",
            Some(1),
            tiny(),
            &mut |_, _, _| {},
        );
        assert!(matches!(err, Err(CampaignError::ReplayTask { .. })));
        std::fs::remove_dir_all(&dir).unwrap();
    }
}

#[cfg(test)]
mod determinism {
    use super::*;

    #[test]
    fn same_seed_gives_a_bit_identical_episode() {
        let config = EnvConfig {
            width: 16,
            height: 12,
            horizon: None,
        };
        let inst = Task::Zipping.protocol().instances(Split::Train, 0)[4].clone();
        let mut env = SimEnv::sim(LabProfile::lab_b(), config).unwrap();
        let a = expert_episode(&mut env, &inst, 11).unwrap();
        let b = expert_episode(&mut env, &inst, 11).unwrap();
        assert_eq!(a.digest().unwrap(), b.digest().unwrap());
        let c = expert_episode(&mut env, &inst, 12).unwrap();
        assert_ne!(
            a.digest().unwrap(),
            c.digest().unwrap(),
            "sensor noise follows the seed"
        );
    }
}
