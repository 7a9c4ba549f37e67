//! MOReL's exploration data: the expert with Gaussian action noise, and random interaction.
//!
//! MOReL learns a dynamics model from whatever the robot did; demonstrations alone cover a
//! thin tube of the state space, so RB2 adds the same demonstrations replayed with Gaussian
//! noise at several levels and random interaction. Both are [`Policy`] wrappers, seeded from
//! the episode seed, so a collection is reproducible episode by episode; both datasets carry
//! success-step labels ([`super::labels`]).

use std::path::Path;

use rand_chacha::ChaCha8Rng;
use rand_core::{RngCore, SeedableRng};
use rb2_protocol::results::MethodIdentity;
use rb2_protocol::task::{Split, Task, TaskInstance};

use super::labels::{self, SuccessLabel};
use crate::campaign::{CampaignError, CollectSummary, EpisodeSink, episode_seed, run_episode};
use crate::env::{Action, EnvConfig, Observation, SimEnv};
use crate::episode::EpisodeMeta;
use crate::franka::{self, DOF};
use crate::policy::{EpisodeContext, ExpertPolicy, Policy, PolicyError, builtin_identity};
use crate::profile::LabProfile;

/// A standard normal draw (Box–Muller on two uniform doubles).
pub fn gaussian(rng: &mut ChaCha8Rng) -> f64 {
    let u = |r: &mut ChaCha8Rng| ((r.next_u64() >> 11) as f64 + 0.5) * (1.0 / (1u64 << 53) as f64);
    let (a, b) = (u(rng), u(rng));
    (-2.0 * a.ln()).sqrt() * (std::f64::consts::TAU * b).cos()
}

fn noise_rng(seed: u64, stream: u64) -> ChaCha8Rng {
    let mut rng = ChaCha8Rng::seed_from_u64(seed);
    rng.set_stream(stream);
    rng
}

/// `inner`'s actions plus independent N(0, std²) noise on every joint (rad), clamped to the
/// joint limits.
pub struct NoisyPolicy<P: Policy> {
    inner: P,
    std: f64,
    name: String,
    rng: ChaCha8Rng,
}

impl<P: Policy> NoisyPolicy<P> {
    pub fn new(inner: P, std: f64) -> NoisyPolicy<P> {
        let name = format!("{}+noise{std}", inner.name());
        NoisyPolicy {
            inner,
            std,
            name,
            rng: noise_rng(0, 7),
        }
    }
}

impl<P: Policy> Policy for NoisyPolicy<P> {
    fn name(&self) -> &str {
        &self.name
    }
    fn privileged(&self) -> bool {
        self.inner.privileged()
    }
    fn reset(&mut self, ctx: &EpisodeContext<'_>) -> Result<(), PolicyError> {
        self.rng = noise_rng(ctx.seed, 7);
        self.inner.reset(ctx)
    }
    fn act(&mut self, obs: &Observation) -> Result<Action, PolicyError> {
        let mut a = self.inner.act(obs)?;
        for q in a.joint_targets.iter_mut() {
            *q += self.std * gaussian(&mut self.rng);
        }
        a.joint_targets = franka::clamp_to_limits(&a.joint_targets);
        Ok(a)
    }
    fn identity(&self) -> MethodIdentity {
        // The wrapped policy's code and config, plus the noise level; its weights.
        let inner = self.inner.identity();
        builtin_identity(
            "noise",
            &format!("{} {} std {}", inner.code_hash, inner.config_hash, self.std),
            Some(inner.weights_hash),
        )
    }
}

/// Random interaction: a smooth random walk of joint targets that starts at the start pose,
/// moves by N(0, `step_std`²) per joint and step, and is pulled back into a box of
/// ±`spread` around the start pose (a reflecting boundary), so it explores near the task
/// rather than flailing the arm across the cell.
pub struct RandomPolicy {
    pub step_std: f64,
    pub spread: f64,
    rng: ChaCha8Rng,
    centre: [f64; DOF],
    current: [f64; DOF],
}

impl RandomPolicy {
    pub fn new(step_std: f64, spread: f64) -> RandomPolicy {
        RandomPolicy {
            step_std,
            spread,
            rng: noise_rng(0, 8),
            centre: franka::HOME,
            current: franka::HOME,
        }
    }
}

impl Policy for RandomPolicy {
    fn name(&self) -> &str {
        "random"
    }
    fn reset(&mut self, ctx: &EpisodeContext<'_>) -> Result<(), PolicyError> {
        self.rng = noise_rng(ctx.seed, 8);
        self.centre = crate::tasks::start_configuration(ctx.instance.task);
        self.current = self.centre;
        Ok(())
    }
    fn act(&mut self, _obs: &Observation) -> Result<Action, PolicyError> {
        for j in 0..DOF {
            let mut q = self.current[j] + self.step_std * gaussian(&mut self.rng);
            let (lo, hi) = (self.centre[j] - self.spread, self.centre[j] + self.spread);
            if q > hi {
                q = 2.0 * hi - q;
            }
            if q < lo {
                q = 2.0 * lo - q;
            }
            self.current[j] = q.clamp(lo, hi);
        }
        self.current = franka::clamp_to_limits(&self.current);
        Ok(Action {
            joint_targets: self.current,
        })
    }
    fn identity(&self) -> MethodIdentity {
        builtin_identity(
            "random",
            &format!("step_std {} spread {}", self.step_std, self.spread),
            None,
        )
    }
}

/// Runs `policy` on `jobs` into a labelled dataset at `out`.
fn collect_labelled(
    task: Task,
    profile: &LabProfile,
    out: &Path,
    config: EnvConfig,
    jobs: &[(TaskInstance, u64)],
    policies: &mut dyn FnMut(usize) -> Box<dyn Policy>,
    progress: &mut dyn FnMut(usize, usize, &EpisodeMeta),
) -> Result<CollectSummary, CampaignError> {
    let mut sink = EpisodeSink::create(out, task, profile, config)?;
    labels::create(out)?;
    let mut env = SimEnv::sim(profile.clone(), config)?;
    for (i, (instance, seed)) in jobs.iter().enumerate() {
        let mut policy = policies(i);
        let run = run_episode(&mut env, &mut *policy, instance, *seed, true)?;
        let meta = sink.append(run.episode)?;
        labels::append(
            out,
            SuccessLabel {
                episode_index: meta.episode_index,
                success_step: run.success_step,
            },
        )?;
        progress(i + 1, jobs.len(), &meta);
    }
    Ok(sink.summary())
}

/// The expert on the training grid (the first `limit` instances) once per noise level in
/// `levels` (joint noise std, rad; 0 gives the clean demonstrations), into one labelled
/// dataset at `out`, level-major. `meta.policy` names the level (`expert+noise0.05`).
#[allow(clippy::too_many_arguments)]
pub fn collect_noisy_demos(
    task: Task,
    profile: &LabProfile,
    out: &Path,
    seed: u64,
    limit: Option<usize>,
    levels: &[f64],
    config: EnvConfig,
    progress: &mut dyn FnMut(usize, usize, &EpisodeMeta),
) -> Result<CollectSummary, CampaignError> {
    if levels.is_empty() || levels.iter().any(|l| !l.is_finite() || *l < 0.0) {
        return Err(CampaignError::Settings(format!(
            "noise levels must be finite and non-negative, got {levels:?}"
        )));
    }
    let mut instances = task.protocol().instances(Split::Train, seed);
    instances.truncate(limit.unwrap_or(usize::MAX));
    let n = instances.len();
    let mut jobs = Vec::with_capacity(n * levels.len());
    let mut level_of = Vec::with_capacity(n * levels.len());
    for (l, level) in levels.iter().enumerate() {
        for (i, inst) in instances.iter().enumerate() {
            // A different simulator seed per level: the noise and the sensor noise differ.
            jobs.push((inst.clone(), episode_seed(seed ^ ((l as u64 + 1) << 32), i)));
            level_of.push(*level);
        }
    }
    collect_labelled(
        task,
        profile,
        out,
        config,
        &jobs,
        &mut |i| Box::new(NoisyPolicy::new(ExpertPolicy::new(), level_of[i])),
        progress,
    )
}

/// `episodes` episodes of [`RandomPolicy`] (step std `step_std`, box ±`spread` rad) on
/// training instances taken round-robin from the grid, into a labelled dataset at `out`.
#[allow(clippy::too_many_arguments)]
pub fn collect_random_interaction(
    task: Task,
    profile: &LabProfile,
    out: &Path,
    seed: u64,
    episodes: usize,
    step_std: f64,
    spread: f64,
    config: EnvConfig,
    progress: &mut dyn FnMut(usize, usize, &EpisodeMeta),
) -> Result<CollectSummary, CampaignError> {
    if !(step_std.is_finite() && spread.is_finite() && step_std >= 0.0 && spread > 0.0) {
        return Err(CampaignError::Settings(format!(
            "random interaction needs step_std >= 0 and spread > 0, got {step_std} and {spread}"
        )));
    }
    let instances = task.protocol().instances(Split::Train, seed);
    let jobs: Vec<_> = (0..episodes)
        .map(|i| {
            (
                instances[i % instances.len()].clone(),
                episode_seed(seed ^ (0xA5A5 << 40), i),
            )
        })
        .collect();
    collect_labelled(
        task,
        profile,
        out,
        config,
        &jobs,
        &mut |_| Box::new(RandomPolicy::new(step_std, spread)),
        progress,
    )
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::collect::read_success_labels;
    use crate::episode::{DatasetWriter, Episode, read_dataset_index};

    fn tiny(h: u32) -> EnvConfig {
        EnvConfig {
            width: 8,
            height: 6,
            horizon: Some(h),
        }
    }

    #[test]
    fn gaussian_draws_have_unit_variance() {
        let mut rng = noise_rng(3, 0);
        let xs: Vec<f64> = (0..20_000).map(|_| gaussian(&mut rng)).collect();
        let mean = xs.iter().sum::<f64>() / xs.len() as f64;
        let var = xs.iter().map(|x| (x - mean).powi(2)).sum::<f64>() / xs.len() as f64;
        // Standard errors: 1/sqrt(n) ≈ 0.007 for the mean, sqrt(2/n) ≈ 0.01 for the variance.
        assert!(mean.abs() < 0.03, "{mean}");
        assert!((var - 1.0).abs() < 0.05, "{var}");
    }

    #[test]
    fn noisy_and_random_datasets_are_labelled_and_differ_from_the_expert() {
        let dir = std::env::temp_dir().join(format!("rb2-noise-{}", std::process::id()));
        let profile = LabProfile::lab_a();
        let s = collect_noisy_demos(
            Task::Insertion,
            &profile,
            &dir,
            1,
            Some(1),
            &[0.0, 0.05],
            tiny(20),
            &mut |_, _, _| {},
        )
        .unwrap();
        assert_eq!(s.episodes, 2);
        let (_, metas) = read_dataset_index(&dir).unwrap();
        assert_eq!(metas[1].policy, "expert+noise0.05");
        let clean = Episode::read(&DatasetWriter::episode_path(&dir, 0)).unwrap();
        let noisy = Episode::read(&DatasetWriter::episode_path(&dir, 1)).unwrap();
        let diff: f64 = clean
            .actions
            .iter()
            .zip(&noisy.actions)
            .flat_map(|(a, b)| a.iter().zip(b).map(|(x, y)| (x - y).abs()))
            .sum::<f64>()
            / (20.0 * 7.0);
        // Mean |N(0, 0.05²)| is 0.05·sqrt(2/π) ≈ 0.04.
        assert!(diff > 0.02 && diff < 0.06, "{diff}");
        assert_eq!(read_success_labels(&dir).unwrap().unwrap().len(), 2);
        assert!(
            collect_noisy_demos(
                Task::Insertion,
                &profile,
                &dir,
                1,
                Some(1),
                &[-1.0],
                tiny(2),
                &mut |_, _, _| {}
            )
            .is_err()
        );

        collect_random_interaction(
            Task::Zipping,
            &profile,
            &dir,
            2,
            2,
            0.02,
            0.3,
            tiny(15),
            &mut |_, _, _| {},
        )
        .unwrap();
        let ep = Episode::read(&DatasetWriter::episode_path(&dir, 1)).unwrap();
        let home = crate::tasks::start_configuration(Task::Zipping);
        for a in &ep.actions {
            for j in 0..DOF {
                assert!((a[j] - home[j]).abs() <= 0.3 + 1e-12);
            }
        }
        assert_ne!(ep.actions[0], ep.actions[14]);
        let labels = read_success_labels(&dir).unwrap().unwrap();
        assert_eq!(labels.len(), 2);
        // A label file that disagrees with the index is refused.
        std::fs::write(
            labels::labels_path(&dir),
            "{\"episode_index\":0,\"success_step\":null}\n",
        )
        .unwrap();
        assert!(read_success_labels(&dir).is_err());
        std::fs::remove_dir_all(&dir).unwrap();
    }
}
