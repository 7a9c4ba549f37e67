//! `rb2 collect`: record scripted-expert demonstrations on a task's training grid.
//!
//! Walks O_tr × P_tr (or its first `--limit` instances) under one lab profile and writes a
//! dataset directory in the episode format of `rb2_robot::episode` (documented in
//! `robot/EPISODES.md`), with a progress bar. The work itself is `rb2_robot::campaign::collect`.

use std::path::PathBuf;

use clap::Args;
use indicatif::{ProgressBar, ProgressStyle};
use rb2_protocol::task::Task;
use rb2_robot::env::EnvConfig;

#[derive(Debug, Args)]
pub struct CollectArgs {
    /// Task: pouring, scooping, zipping or insertion.
    #[arg(long)]
    pub task: Task,
    /// Lab profile: lab-a, lab-b, lab-c or random:<seed>.
    #[arg(long, default_value = "lab-a")]
    pub profile: String,
    /// Output dataset directory (created; an existing index there is replaced).
    #[arg(long)]
    pub out: PathBuf,
    /// Seed of the instance sampler and of the per-episode simulator seeds.
    #[arg(long, default_value_t = 0)]
    pub seed: u64,
    /// Record only the first N training instances.
    #[arg(long)]
    pub limit: Option<usize>,
    /// Image width in pixels.
    #[arg(long, default_value_t = rb2_robot::render::DEFAULT_WIDTH)]
    pub width: u32,
    /// Image height in pixels.
    #[arg(long, default_value_t = rb2_robot::render::DEFAULT_HEIGHT)]
    pub height: u32,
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
    let config = EnvConfig {
        width: args.width,
        height: args.height,
        horizon: None,
    };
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
