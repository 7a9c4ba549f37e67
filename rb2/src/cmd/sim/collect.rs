//! `rb2 collect`: the data the baselines train on, under one lab profile.
//!
//! `--mode expert` (the default) walks O_tr × P_tr (or its first `--limit` instances) with the
//! scripted expert and writes a dataset directory in the episode format of
//! `rb2_robot::episode` (documented in `robot/EPISODES.md`); `noisy` replays the expert with
//! Gaussian action noise at each `--noise` level and `random` records random interaction
//! (MOReL's exploration data, with success-step labels); `pose` writes `--count` (image,
//! object position) pairs from the simulator's privileged state to `OUT/poses.rb2pose` for
//! the vision stack's pre-training. The work itself is in `rb2_robot::campaign` and
//! `rb2_robot::collect`.

use std::path::PathBuf;

use clap::Args;

use super::ImageArgs;
use indicatif::{ProgressBar, ProgressStyle};
use rb2_protocol::task::Task;
use rb2_robot::env::EnvConfig;

/// What `rb2 collect` records.
#[derive(Debug, Clone, Copy, PartialEq, Eq, clap::ValueEnum)]
pub enum Mode {
    /// Scripted-expert demonstrations on the training grid.
    Expert,
    /// The expert's demonstrations replayed with Gaussian action noise at each --noise level.
    Noisy,
    /// Random interaction (--episodes episodes).
    Random,
    /// (image, object position) pairs for pose pre-training (--count pairs).
    Pose,
}

#[derive(Debug, Args)]
pub struct CollectArgs {
    /// Task: pouring, scooping, zipping or insertion.
    #[arg(long)]
    pub task: Task,
    /// Lab profile: lab-a, lab-b, lab-c, neutral or random:<seed>.
    #[arg(long, default_value = "lab-a")]
    pub profile: String,
    /// What to record.
    #[arg(long, value_enum, default_value = "expert")]
    pub mode: Mode,
    /// Output dataset directory (created; an existing index there is replaced). With
    /// `--mode pose`, the directory that gets `poses.rb2pose`.
    #[arg(long)]
    pub out: PathBuf,
    /// Noise levels (std of the action noise, rad) for `--mode noisy`, comma-separated.
    #[arg(long, value_delimiter = ',', default_values_t = [0.02, 0.05])]
    pub noise: Vec<f64>,
    /// Episodes of random interaction for `--mode random`.
    #[arg(long, default_value_t = 30)]
    pub episodes: usize,
    /// Std of each random step's joint change (rad) for `--mode random`.
    #[arg(long, default_value_t = 0.02)]
    pub random_step_std: f64,
    /// How far (rad) random interaction may wander from the task's start pose.
    #[arg(long, default_value_t = 0.3)]
    pub random_spread: f64,
    /// Pose pairs for `--mode pose` (RB2: 1,200 per environment).
    #[arg(long, default_value_t = 1200)]
    pub count: u32,
    /// Seed of the instance sampler and of the per-episode simulator seeds.
    #[arg(long, default_value_t = 0)]
    pub seed: u64,
    /// Record only the first N training instances.
    #[arg(long)]
    pub limit: Option<usize>,
    #[command(flatten)]
    pub image: ImageArgs,
}

/// A progress bar over `total` episodes.
pub fn progress_bar(total: usize, what: &str) -> ProgressBar {
    let bar = ProgressBar::new(total as u64);
    let style = ProgressStyle::with_template(&format!(
        "{what} {{bar:40}} {{pos}}/{{len}} [{{elapsed_precise}} < {{eta_precise}}] {{msg}}"
    ))
    .unwrap_or_else(|_| ProgressStyle::default_bar());
    bar.set_style(style);
    bar
}

pub fn run(args: CollectArgs) -> anyhow::Result<()> {
    let profile = super::load_profile(&args.profile)?;
    let config = args.image.env_config();
    match args.mode {
        Mode::Expert => {}
        Mode::Pose => return pose(&args, &profile, config),
        Mode::Noisy | Mode::Random => return exploration(&args, &profile, config),
    }
    let total = args.limit.unwrap_or(usize::MAX).min(
        args.task
            .protocol()
            .instances(rb2_protocol::task::Split::Train, args.seed)
            .len(),
    );
    let bar = progress_bar(total, "collect");
    let summary = rb2_robot::campaign::collect(
        args.task,
        &profile,
        &args.out,
        args.seed,
        args.limit,
        config,
        &mut |done, _, meta| {
            bar.set_position(done as u64);
            bar.set_message(format!(
                "{} metric {:.3}",
                meta.instance.object.name, meta.metric
            ));
        },
    )?;
    bar.finish_and_clear();
    report(&args, &profile, &summary)
}

fn pose(
    args: &CollectArgs,
    profile: &rb2_robot::LabProfile,
    config: EnvConfig,
) -> anyhow::Result<()> {
    let file = args.out.join(rb2_robot::collect::pose::POSE_FILE);
    std::fs::create_dir_all(&args.out)?;
    let bar = progress_bar(args.count as usize, "pose pairs");
    let set = rb2_robot::collect::collect_pose_pairs(
        args.task,
        profile,
        &file,
        args.count,
        args.seed,
        config,
        &mut |done, _| bar.set_position(done as u64),
    )?;
    bar.finish_and_clear();
    outln!(
        "wrote {} {} pose pairs under {} to {}",
        set.pairs.len(),
        args.task,
        profile.name,
        file.display()
    );
    Ok(())
}

fn exploration(
    args: &CollectArgs,
    profile: &rb2_robot::LabProfile,
    config: EnvConfig,
) -> anyhow::Result<()> {
    let bar = progress_bar(0, "collect");
    let mut progress = |done: usize, total: usize, meta: &rb2_robot::episode::EpisodeMeta| {
        bar.set_length(total as u64);
        bar.set_position(done as u64);
        bar.set_message(format!("{} metric {:.3}", meta.policy, meta.metric));
    };
    let summary = if args.mode == Mode::Noisy {
        rb2_robot::collect::collect_noisy_demos(
            args.task,
            profile,
            &args.out,
            args.seed,
            args.limit,
            &args.noise,
            config,
            &mut progress,
        )?
    } else {
        rb2_robot::collect::collect_random_interaction(
            args.task,
            profile,
            &args.out,
            args.seed,
            args.episodes,
            args.random_step_std,
            args.random_spread,
            config,
            &mut progress,
        )?
    };
    bar.finish_and_clear();
    report(args, profile, &summary)
}

fn report(
    args: &CollectArgs,
    profile: &rb2_robot::LabProfile,
    summary: &rb2_robot::campaign::CollectSummary,
) -> anyhow::Result<()> {
    outln!(
        "recorded {} {} episodes under {} to {}: {} successes, mean metric {:.3}",
        summary.episodes,
        args.task,
        profile.name,
        args.out.display(),
        summary.successes,
        summary.mean_metric
    );
    Ok(())
}
