//! `rb2 sim eval`: run a policy on a task's test instances and write the results file.
//!
//! The output is the JSON that `rb2 submit` signs (`rb2_robot::results::EvalResults`): one
//! trial per test instance (P_t × (O_t + O_tr), or the first `--limit`), each with its object
//! id, position id, split, metric in [0, 1] and success flag. `--policy` is `expert`,
//! `replay:DIR`, and with the `torch` feature `ckpt:DIR` (a baseline `rb2 train` made) or
//! `torchscript:FILE` (an external method; the I/O contract is in baselines/README.md).

use std::path::PathBuf;

use anyhow::Context;
use clap::Args;

use super::ImageArgs;
use rb2_protocol::task::Task;
use rb2_robot::campaign::evaluate_policy;

/// `--policy`: its form checked when the command line is parsed; loaded once the task and
/// image size are known.
#[derive(Debug, Clone, PartialEq, Eq)]
pub enum PolicyArg {
    Expert,
    Replay(PathBuf),
    Checkpoint(PathBuf),
    TorchScript(PathBuf),
}

pub(crate) fn parse_policy(s: &str) -> Result<PolicyArg, String> {
    let path = |rest: &str, form: &str| {
        if rest.is_empty() {
            Err(format!("{form} needs a path after the colon"))
        } else {
            Ok(PathBuf::from(rest))
        }
    };
    if s == "expert" {
        Ok(PolicyArg::Expert)
    } else if let Some(rest) = s.strip_prefix("replay:") {
        path(rest, "replay:DIR").map(PolicyArg::Replay)
    } else if let Some(rest) = s.strip_prefix("ckpt:") {
        path(rest, "ckpt:DIR").map(PolicyArg::Checkpoint)
    } else if let Some(rest) = s.strip_prefix("torchscript:") {
        path(rest, "torchscript:FILE").map(PolicyArg::TorchScript)
    } else {
        Err(format!(
            "expected expert, replay:DIR, ckpt:DIR or torchscript:FILE, not {s:?}"
        ))
    }
}

impl PolicyArg {
    pub(crate) fn name(&self) -> &'static str {
        match self {
            PolicyArg::Expert => "expert",
            PolicyArg::Replay(_) => "replay",
            PolicyArg::Checkpoint(_) => "checkpoint",
            PolicyArg::TorchScript(_) => "torchscript",
        }
    }

    fn spec(&self) -> String {
        match self {
            PolicyArg::Expert => "expert".into(),
            PolicyArg::Replay(p) => format!("replay:{}", p.display()),
            PolicyArg::Checkpoint(p) => format!("ckpt:{}", p.display()),
            PolicyArg::TorchScript(p) => format!("torchscript:{}", p.display()),
        }
    }
}

/// The policy `arg` names, ready for episodes of `task` at `size` (height, width).
fn load(
    arg: &PolicyArg,
    task: Task,
    device: &str,
    size: (u32, u32),
) -> anyhow::Result<Box<dyn rb2_robot::policy::Policy>> {
    load_spec(&arg.spec(), task, device, size)
}

/// The policy a `--policy` string names (`rb2 sim eval`, `rb2 campaign`).
#[cfg(feature = "torch")]
pub(crate) fn load_spec(
    spec: &str,
    task: Task,
    device: &str,
    size: (u32, u32),
) -> anyhow::Result<Box<dyn rb2_robot::policy::Policy>> {
    parse_policy(spec).map_err(anyhow::Error::msg)?;
    let device: rb2_baselines::DeviceChoice = device.parse()?;
    Ok(rb2_baselines::parse_policy(spec, task, device, size)?)
}

/// The policy a `--policy` string names (without libtorch: the built-in policies only).
#[cfg(not(feature = "torch"))]
pub(crate) fn load_spec(
    spec: &str,
    task: Task,
    _device: &str,
    _size: (u32, u32),
) -> anyhow::Result<Box<dyn rb2_robot::policy::Policy>> {
    if let PolicyArg::Checkpoint(_) | PolicyArg::TorchScript(_) =
        parse_policy(spec).map_err(anyhow::Error::msg)?
    {
        anyhow::bail!(
            "--policy {spec} needs the baselines: this rb2 was built without the `torch` feature"
        );
    }
    let built = rb2_robot::campaign::PolicySpec::parse(spec)
        .with_context(|| format!("unknown policy {spec}"))?;
    Ok(built.build(task)?)
}

#[derive(Debug, Args)]
pub struct EvalArgs {
    /// Task: pouring, scooping, zipping or insertion.
    #[arg(long)]
    pub task: Task,
    /// Lab profile: lab-a, lab-b, lab-c, neutral or random:<seed>.
    #[arg(long, default_value = "lab-a")]
    pub profile: String,
    /// Policy: `expert`, `replay:DIR` (open-loop replay of a dataset from `rb2 collect`),
    /// `ckpt:DIR` (a baseline trained by `rb2 train`) or `torchscript:FILE`.
    #[arg(long, default_value = "expert", value_parser = parse_policy)]
    pub policy: PolicyArg,
    /// Device for learned policies: auto (CUDA when present), cpu or cuda.
    #[arg(long, default_value = "auto", value_parser = ["auto", "cpu", "cuda"])]
    pub device: String,
    /// Seed of the instance sampler and of the per-episode simulator seeds.
    #[arg(long, default_value_t = 0)]
    pub seed: u64,
    /// Method name recorded in the results (defaults to the policy's name). A label: the
    /// results also carry the policy's code, config and weights hashes, and `rb2 submit`
    /// counts a run as a genesis baseline only when those are the baseline's.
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
    #[command(flatten)]
    pub image: ImageArgs,
    /// Output results file (JSON).
    #[arg(long)]
    pub out: PathBuf,
}

pub fn run(args: EvalArgs) -> anyhow::Result<()> {
    let profile = super::load_profile(&args.profile)?;
    let mut policy = load(
        &args.policy,
        args.task,
        &args.device,
        (args.image.height, args.image.width),
    )?;
    let config = args.image.env_config();
    let name = args
        .method
        .clone()
        .unwrap_or_else(|| args.policy.name().to_owned());
    let total = args
        .limit
        .unwrap_or(usize::MAX)
        .min(args.task.protocol().test_trials());
    let bar = super::collect::progress_bar(total, "eval");
    let results = evaluate_policy(
        args.task,
        &profile,
        &mut *policy,
        args.seed,
        (&name, &args.method_version),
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
