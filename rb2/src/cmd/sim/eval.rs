//! `rb2 sim eval`: run a policy on a task's test instances and write the results file.
//!
//! The output is the JSON that `rb2 submit` signs (`rb2_robot::results::EvalResults`): one
//! trial per test instance (P_t × (O_t + O_tr), or the first `--limit`), each with its object
//! id, position id, split, metric in [0, 1] and success flag.

use std::path::PathBuf;

use anyhow::Context;
use clap::Args;
use rb2_protocol::task::Task;
use rb2_robot::campaign::{PolicySpec, evaluate};
use rb2_robot::env::EnvConfig;
use rb2_robot::results::MethodInfo;

#[derive(Debug, Args)]
pub struct EvalArgs {
    /// Task: pouring, scooping, zipping or insertion.
    #[arg(long)]
    pub task: Task,
    /// Lab profile: lab-a, lab-b, lab-c or random:<seed>.
    #[arg(long, default_value = "lab-a")]
    pub profile: String,
    /// Policy: `expert` or `replay:DIR` (open-loop replay of a dataset from `rb2 collect`).
    #[arg(long, default_value = "expert")]
    pub policy: String,
    /// Seed of the instance sampler and of the per-episode simulator seeds.
    #[arg(long, default_value_t = 0)]
    pub seed: u64,
    /// Method name recorded in the results (defaults to the policy's name).
    #[arg(long)]
    pub method: Option<String>,
    /// Method version recorded in the results.
    #[arg(long, default_value = env!("CARGO_PKG_VERSION"))]
    pub method_version: String,
    /// Campaign (setup) id: trials of one campaign are ranked together.
    #[arg(long, default_value = "sim")]
    pub campaign: String,
    /// Evaluate only the first N test instances.
    #[arg(long)]
    pub limit: Option<usize>,
    /// Image width in pixels.
    #[arg(long, default_value_t = rb2_robot::render::DEFAULT_WIDTH)]
    pub width: u32,
    /// Image height in pixels.
    #[arg(long, default_value_t = rb2_robot::render::DEFAULT_HEIGHT)]
    pub height: u32,
    /// Output results file (JSON).
    #[arg(long)]
    pub out: PathBuf,
}

pub fn run(args: EvalArgs) -> anyhow::Result<()> {
    let profile = super::load_profile(&args.profile)?;
    let policy = PolicySpec::parse(&args.policy).with_context(|| {
        format!(
            "unknown policy {:?}: expected expert or replay:DIR",
            args.policy
        )
    })?;
    let config = EnvConfig {
        width: args.width,
        height: args.height,
        horizon: None,
    };
    let method = MethodInfo {
        name: args
            .method
            .clone()
            .unwrap_or_else(|| policy.name().to_owned()),
        version: args.method_version.clone(),
    };
    let total = args
        .limit
        .unwrap_or(usize::MAX)
        .min(args.task.protocol().test_trials());
    let bar = super::collect::progress_bar(total, "eval");
    let results = evaluate(
        args.task,
        &profile,
        &policy,
        args.seed,
        method,
        &args.campaign,
        args.limit,
        config,
        &mut |done, _, trial| {
            bar.set_position(done as u64);
            bar.set_message(format!(
                "object {} metric {:.3}",
                trial.object, trial.metric
            ));
        },
    )?;
    bar.finish_and_clear();
    std::fs::write(&args.out, results.to_json())
        .with_context(|| format!("writing {}", args.out.display()))?;
    outln!(
        "{} trials of {} under {}: success rate {:.3}, mean metric {:.3}; wrote {}",
        results.trials.len(),
        args.task,
        profile.name,
        results.success_rate(),
        results.mean_metric(),
        args.out.display()
    );
    Ok(())
}
