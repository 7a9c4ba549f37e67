//! Collecting demonstrations and evaluating policies: the loops behind `rb2 collect` and
//! `rb2 sim eval`.
//!
//! Both run whole episodes of a [`Policy`] through the environment recipe ([`SimEnv`]), so
//! what is recorded or scored is exactly what a learned policy would see. Collection walks
//! the protocol's training grid O_tr × P_tr; evaluation walks its test instances
//! P_t × (O_t + O_tr) and returns the results file `rb2 submit` signs. Each episode's
//! simulator seed is derived from the run seed and the instance's index, so a run is
//! reproducible episode by episode. The CLI adds only argument parsing and a progress bar
//! (the `progress` callbacks here).
//!
//! [`evaluate`] and [`collect`] take the built-in policies by name ([`PolicySpec`]);
//! [`evaluate_policy`] and [`collect_policy`] run any `&mut dyn Policy` (a learned baseline,
//! a TorchScript module) and are what they delegate to.

use std::path::Path;

use rb2_protocol::task::{PROTOCOL_VERSION, Split, Task, TaskInstance};

use crate::env::{Action, Env, EnvConfig, SimEnv};
use crate::episode::{
    DatasetInfo, DatasetWriter, EPISODE_FORMAT_VERSION, Episode, EpisodeError, EpisodeMeta,
    read_dataset_index,
};
use crate::error::RobotError;
use crate::franka::DOF;
use crate::policy::{
    EpisodeContext, ExpertPolicy, PlanPlayer, Policy, PolicyError, builtin_identity, check_action,
};
use crate::profile::LabProfile;
use crate::results::{EvalResults, MethodIdentity, MethodInfo, TrialResult, is_success};

/// Why a collection or evaluation run failed.
#[derive(Debug, thiserror::Error)]
pub enum CampaignError {
    #[error(transparent)]
    Robot(#[from] RobotError),
    #[error(transparent)]
    Episode(#[from] EpisodeError),
    #[error(transparent)]
    Policy(#[from] PolicyError),
    #[error("replay dataset is for task {found}, not {expected}")]
    ReplayTask { found: Task, expected: Task },
    #[error("replay dataset has no episode of object {object}")]
    ReplayMissing { object: u16 },
    #[error("invalid collection settings: {0}")]
    Settings(String),
    #[error(
        "method {method} is not what was planned: its code, config or weights hash changed since `rb2 campaign plan` (plan a new campaign)"
    )]
    IdentityChanged { method: String },
    #[error(transparent)]
    Journal(#[from] crate::lab_campaign::journal::JournalError),
}

/// Which built-in policy `evaluate` runs.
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

    /// The policy for episodes of `task` (a replay dataset of another task is an error).
    pub fn build(&self, task: Task) -> Result<Box<dyn Policy>, CampaignError> {
        Ok(match self {
            PolicySpec::Expert => Box::new(ExpertPolicy::new()),
            PolicySpec::Replay(dir) => Box::new(ReplayPolicy::open(dir, task)?),
        })
    }
}

/// The simulator seed of episode `index` of a run seeded with `seed`.
pub fn episode_seed(seed: u64, index: usize) -> u64 {
    seed.wrapping_mul(0x9E37_79B9_7F4A_7C15)
        .wrapping_add(index as u64)
        .rotate_left(17)
}

/// One episode run by [`run_episode`].
#[derive(Debug, Clone, PartialEq)]
pub struct EpisodeRun {
    /// Everything observed and sent (`meta.policy` is the policy's name; index, profile and
    /// its hash are the caller's to fill in).
    pub episode: Episode,
    /// The first step count k (1..=H) after which the task metric met its success
    /// threshold, when `label_success` was asked for and it ever did.
    pub success_step: Option<u32>,
}

/// Runs one episode of `instance` with `policy` (simulator seed `seed`), recording every
/// observation and action. With `label_success`, the metric is read after every step to find
/// the first successful step (MOReL's reward label); that costs a metric evaluation per step.
pub fn run_episode(
    env: &mut dyn Env,
    policy: &mut dyn Policy,
    instance: &TaskInstance,
    seed: u64,
    label_success: bool,
) -> Result<EpisodeRun, CampaignError> {
    let obs = env.reset(instance, seed)?;
    let privileged = if policy.privileged() {
        env.privileged()
    } else {
        None
    };
    let protocol = instance.task.protocol();
    policy.reset(&EpisodeContext {
        instance,
        seed,
        horizon: env.horizon(),
        control_hz: protocol.control_hz,
        start_joints: obs.joint_positions,
        privileged: privileged.as_ref(),
    })?;
    let (width, height) = (obs.image.width, obs.image.height);
    let mut joint_pos = vec![obs.joint_positions];
    let mut joint_vel = vec![obs.joint_velocities];
    let mut frames = obs.image.rgb.clone();
    let mut acts = Vec::with_capacity(env.horizon() as usize);
    let mut success_step = None;
    let mut last = obs;
    for k in 0..env.horizon() {
        let a = policy.act(&last)?;
        check_action(policy, k, &a)?;
        let out = env.step(&a)?;
        acts.push(a.joint_targets);
        joint_pos.push(out.observation.joint_positions);
        joint_vel.push(out.observation.joint_velocities);
        frames.extend_from_slice(&out.observation.image.rgb);
        if label_success && success_step.is_none() && is_success(instance.task, env.metric()) {
            success_step = Some(k + 1);
        }
        last = out.observation;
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
        policy: policy.name().to_owned(),
        fps: protocol.control_hz,
        metric,
        success: is_success(instance.task, metric),
    };
    Ok(EpisodeRun {
        episode: Episode {
            meta,
            joint_pos,
            joint_vel,
            actions: acts,
            height,
            width,
            frames,
        },
        success_step,
    })
}

/// Adapts a closure `(step, last joints) → targets` into a [`Policy`] (for [`record_episode`]).
struct FnPolicy<'a> {
    f: &'a mut dyn FnMut(u32, &[f64; DOF]) -> [f64; DOF],
}

impl Policy for FnPolicy<'_> {
    fn name(&self) -> &str {
        ""
    }
    fn reset(&mut self, _ctx: &EpisodeContext<'_>) -> Result<(), PolicyError> {
        Ok(())
    }
    fn act(&mut self, obs: &crate::env::Observation) -> Result<Action, PolicyError> {
        Ok(Action {
            joint_targets: (self.f)(obs.step, &obs.joint_positions),
        })
    }
    fn identity(&self) -> MethodIdentity {
        // A closure has no name worth signing: record_episode's callers never evaluate it.
        builtin_identity("closure", "", None)
    }
}

/// The robot error inside a policy-run error (the expert and closures fail only that way).
fn robot_error(e: CampaignError) -> RobotError {
    match e {
        CampaignError::Robot(e) | CampaignError::Policy(PolicyError::Robot(e)) => e,
        other => RobotError::Backend(other.to_string()),
    }
}

/// Runs one episode of `instance` with joint targets from `actions` (called with the step
/// and the last observation's joint positions), recording everything.
pub fn record_episode(
    env: &mut SimEnv,
    instance: &TaskInstance,
    seed: u64,
    actions: &mut dyn FnMut(u32, &[f64; DOF]) -> [f64; DOF],
) -> Result<(Episode, f64), RobotError> {
    let mut p = FnPolicy { f: actions };
    let run = run_episode(env, &mut p, instance, seed, false).map_err(robot_error)?;
    let metric = run.episode.meta.metric;
    Ok((run.episode, metric))
}

/// Runs the expert on one instance and returns the recorded episode.
pub fn expert_episode(
    env: &mut SimEnv,
    instance: &TaskInstance,
    seed: u64,
) -> Result<Episode, RobotError> {
    let mut expert = ExpertPolicy::new();
    Ok(run_episode(env, &mut expert, instance, seed, false)
        .map_err(robot_error)?
        .episode)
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
    let mut expert = ExpertPolicy::new();
    collect_policy(
        task,
        profile,
        &mut expert,
        out,
        seed,
        limit,
        config,
        progress,
    )
}

/// Records episodes of any `policy` on the training grid (the first `limit` instances) into
/// the dataset directory `out`; `meta.policy` is the policy's name.
#[allow(clippy::too_many_arguments)]
pub fn collect_policy(
    task: Task,
    profile: &LabProfile,
    policy: &mut dyn Policy,
    out: &Path,
    seed: u64,
    limit: Option<usize>,
    config: EnvConfig,
    progress: &mut dyn FnMut(usize, usize, &EpisodeMeta),
) -> Result<CollectSummary, CampaignError> {
    let mut instances = task.protocol().instances(Split::Train, seed);
    instances.truncate(limit.unwrap_or(usize::MAX));
    let jobs: Vec<(TaskInstance, u64)> = instances
        .into_iter()
        .enumerate()
        .map(|(i, inst)| (inst, episode_seed(seed, i)))
        .collect();
    let mut sink = EpisodeSink::create(out, task, profile, config)?;
    let mut env = SimEnv::sim(profile.clone(), config)?;
    let total = jobs.len();
    for (i, (instance, s)) in jobs.iter().enumerate() {
        let run = run_episode(&mut env, policy, instance, *s, false)?;
        let meta = sink.append(run.episode)?;
        progress(i + 1, total, &meta);
    }
    Ok(sink.summary())
}

/// A dataset directory being written, with its running summary.
pub struct EpisodeSink {
    writer: DatasetWriter,
    profile: String,
    profile_hash: String,
    summary: CollectSummary,
}

impl EpisodeSink {
    /// Creates the dataset directory `out` for episodes of `task` under `profile`.
    pub fn create(
        out: &Path,
        task: Task,
        profile: &LabProfile,
        config: EnvConfig,
    ) -> Result<EpisodeSink, CampaignError> {
        let hash = profile.hash_hex();
        let info = DatasetInfo::new(task, &profile.name, &hash, (config.height, config.width));
        Ok(EpisodeSink {
            writer: DatasetWriter::create(out, info)?,
            profile: profile.name.clone(),
            profile_hash: hash,
            summary: CollectSummary {
                episodes: 0,
                successes: 0,
                mean_metric: 0.0,
            },
        })
    }

    /// Appends `episode` as the next one (index, profile and hash filled in here).
    pub fn append(&mut self, mut episode: Episode) -> Result<EpisodeMeta, CampaignError> {
        episode.meta.episode_index = self.writer.info().total_episodes;
        episode.meta.profile = self.profile.clone();
        episode.meta.profile_hash = self.profile_hash.clone();
        self.writer.append(&episode)?;
        self.summary.episodes += 1;
        self.summary.successes += usize::from(episode.meta.success);
        self.summary.mean_metric += episode.meta.metric;
        Ok(episode.meta)
    }

    /// Episodes written so far.
    pub fn len(&self) -> usize {
        self.summary.episodes
    }

    pub fn is_empty(&self) -> bool {
        self.summary.episodes == 0
    }

    /// The summary (mean metric over the episodes written).
    pub fn summary(&self) -> CollectSummary {
        let mut s = self.summary.clone();
        if s.episodes > 0 {
            s.mean_metric /= s.episodes as f64;
        }
        s
    }
}

/// Open-loop replay of a recorded dataset as a [`Policy`]: at each reset it picks the
/// recorded episode of the same object whose position is nearest the instance's (of any
/// object when the dataset lacks this one) and plays its actions.
pub struct ReplayPolicy {
    source: ReplaySource,
    plan: Option<PlanPlayer>,
    identity: MethodIdentity,
}

impl ReplayPolicy {
    /// Opens the dataset `dir`, which must be of `task`.
    pub fn open(dir: &Path, task: Task) -> Result<ReplayPolicy, CampaignError> {
        let source = ReplaySource::open(dir, task)?;
        // What is replayed is the recorded episodes: their bytes are this policy's weights.
        let mut h = blake3::Hasher::new();
        for (_, path) in &source.episodes {
            let io = |source| EpisodeError::Io {
                path: path.clone(),
                source,
            };
            h.update_reader(std::fs::File::open(path).map_err(io)?)
                .map_err(io)?;
        }
        let weights = rb2_protocol::ids::Digest(*h.finalize().as_bytes());
        Ok(ReplayPolicy {
            source,
            plan: None,
            identity: builtin_identity("replay", "nearest recorded position", Some(weights)),
        })
    }
}

impl Policy for ReplayPolicy {
    fn name(&self) -> &str {
        "replay"
    }

    fn reset(&mut self, ctx: &EpisodeContext<'_>) -> Result<(), PolicyError> {
        self.plan = None;
        let actions = self
            .source
            .actions_for(ctx.instance)
            .map_err(|e| PolicyError::failed("replay", e))?;
        self.plan = Some(PlanPlayer::new(actions, ctx.start_joints));
        Ok(())
    }

    fn act(&mut self, obs: &crate::env::Observation) -> Result<Action, PolicyError> {
        let plan = self
            .plan
            .as_ref()
            .ok_or_else(|| PolicyError::NotReset("replay".into()))?;
        Ok(Action {
            joint_targets: plan.at(obs.step),
        })
    }

    fn identity(&self) -> MethodIdentity {
        self.identity
    }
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

/// One evaluation trial: an episode of `policy` on `instance`, its metric clamped to [0, 1]
/// (a non-finite metric counts as 0). `evaluate_policy` and lab campaigns score with it.
pub fn run_trial(
    env: &mut dyn Env,
    policy: &mut dyn Policy,
    instance: &TaskInstance,
    seed: u64,
) -> Result<f64, CampaignError> {
    let metric = run_episode(env, policy, instance, seed, false)?
        .episode
        .meta
        .metric;
    Ok(if metric.is_finite() {
        metric.clamp(0.0, 1.0)
    } else {
        0.0
    })
}

/// Runs the built-in policy `policy` on the protocol's test instances (the first `limit`)
/// and returns the results file for `rb2 submit`.
#[allow(clippy::too_many_arguments)]
pub fn evaluate(
    task: Task,
    profile: &LabProfile,
    policy: &PolicySpec,
    seed: u64,
    method: (&str, &str),
    campaign: &str,
    limit: Option<usize>,
    config: EnvConfig,
    progress: &mut dyn FnMut(usize, usize, &TrialResult),
) -> Result<EvalResults, CampaignError> {
    let mut p = policy.build(task)?;
    evaluate_policy(
        task, profile, &mut *p, seed, method, campaign, limit, config, progress,
    )
}

/// Runs any `policy` on the protocol's test instances (the first `limit`) and returns the
/// results file for `rb2 submit`, labelled `(name, version)` and carrying the policy's own
/// identity hashes.
#[allow(clippy::too_many_arguments)]
pub fn evaluate_policy(
    task: Task,
    profile: &LabProfile,
    policy: &mut dyn Policy,
    seed: u64,
    (name, version): (&str, &str),
    campaign: &str,
    limit: Option<usize>,
    config: EnvConfig,
    progress: &mut dyn FnMut(usize, usize, &TrialResult),
) -> Result<EvalResults, CampaignError> {
    let mut instances = task.protocol().instances(Split::Test, seed);
    instances.truncate(limit.unwrap_or(usize::MAX));
    let mut env = SimEnv::sim(profile.clone(), config)?;
    let total = instances.len();
    let mut trials = Vec::with_capacity(total);
    for (i, instance) in instances.iter().enumerate() {
        let metric = run_trial(&mut env, policy, instance, episode_seed(seed, i))?;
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
        method: MethodInfo::new(name, version, policy.identity()),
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
        let method = ("replay", "1");
        // Test instances are object-major: the first ones are test object 9, which the
        // dataset lacks; replay falls back to the nearest recorded episode.
        let r = evaluate(
            Task::Insertion,
            &profile,
            &PolicySpec::Replay(dir.clone()),
            3,
            method,
            "ci",
            Some(1),
            tiny(),
            &mut |_, _, _| {},
        )
        .unwrap();
        assert_eq!((r.trials.len(), r.trials[0].object), (1, 9));
        r.validate().unwrap();
        // The results name what was replayed: the recorded episodes' bytes are its weights,
        // so another recording is another identity; the expert is a different method.
        let replay = ReplayPolicy::open(&dir, Task::Insertion).unwrap();
        assert_eq!(r.method.identity(), replay.identity());
        assert_ne!(replay.identity().weights_hash, MethodIdentity::no_weights());
        assert_ne!(
            replay.identity().code_hash,
            ExpertPolicy::new().identity().code_hash
        );
        let episode = DatasetWriter::episode_path(&dir, 1);
        let mut bytes = std::fs::read(&episode).unwrap();
        let original = bytes.clone();
        bytes[0] ^= 1;
        std::fs::write(&episode, &bytes).unwrap();
        let changed = ReplayPolicy::open(&dir, Task::Insertion)
            .unwrap()
            .identity();
        assert_ne!(changed.weights_hash, replay.identity().weights_hash);
        std::fs::write(&episode, original).unwrap();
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
mod policies {
    use super::*;
    use crate::env::Observation;

    /// Holds the first observation's joints, or sends NaN from step `nan_at` on.
    struct Hold {
        nan_at: u32,
        resets: usize,
    }

    impl Policy for Hold {
        fn name(&self) -> &str {
            "hold"
        }
        fn reset(&mut self, ctx: &EpisodeContext<'_>) -> Result<(), PolicyError> {
            assert!(
                ctx.privileged.is_none(),
                "not privileged, gets no ground truth"
            );
            self.resets += 1;
            Ok(())
        }
        fn act(&mut self, obs: &Observation) -> Result<Action, PolicyError> {
            let mut q = obs.joint_positions;
            if obs.step >= self.nan_at {
                q[0] = f64::NAN;
            }
            Ok(Action { joint_targets: q })
        }
        fn identity(&self) -> MethodIdentity {
            builtin_identity("hold", "", None)
        }
    }

    #[test]
    fn any_policy_runs_through_evaluate_and_collect() {
        let config = EnvConfig {
            width: 8,
            height: 6,
            horizon: Some(5),
        };
        let profile = LabProfile::lab_a();
        let method = ("hold", "1");
        let mut hold = Hold {
            nan_at: u32::MAX,
            resets: 0,
        };
        let r = evaluate_policy(
            Task::Zipping,
            &profile,
            &mut hold,
            0,
            method,
            "ci",
            Some(2),
            config,
            &mut |_, _, _| {},
        )
        .unwrap();
        assert_eq!((r.trials.len(), hold.resets), (2, 2));
        assert!(
            r.trials.iter().all(|t| !t.success),
            "holding still zips nothing"
        );
        let dir = std::env::temp_dir().join(format!("rb2-policy-collect-{}", std::process::id()));
        let s = collect_policy(
            Task::Zipping,
            &profile,
            &mut hold,
            &dir,
            0,
            Some(1),
            config,
            &mut |_, _, _| {},
        )
        .unwrap();
        assert_eq!(s.episodes, 1);
        let (_, metas) = read_dataset_index(&dir).unwrap();
        assert_eq!(metas[0].policy, "hold");
        std::fs::remove_dir_all(&dir).unwrap();
        let mut nan = Hold {
            nan_at: 3,
            resets: 0,
        };
        let err = evaluate_policy(
            Task::Zipping,
            &profile,
            &mut nan,
            0,
            method,
            "ci",
            Some(1),
            config,
            &mut |_, _, _| {},
        );
        assert!(matches!(
            err,
            Err(CampaignError::Policy(PolicyError::NonFinite {
                step: 3,
                ..
            }))
        ));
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
