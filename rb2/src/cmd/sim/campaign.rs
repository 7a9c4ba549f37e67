//! `rb2 campaign plan|run|status|submit`: a lab's campaign on its backend (the simulator
//! under the lab's profile today), from a plan file to signed EvalRuns.
//!
//! `plan` loads every method once to record its identity and writes the campaign file;
//! `run` executes the unfinished trials, journaling each one durably (`CAMPAIGN.journal`
//! beside the file), so kill -9 loses at most the trial in progress and running again
//! resumes; `status` counts; `submit` signs each finished method's results through the
//! lab's node (or its store when no node runs). Submitting again signs the same EvalRun,
//! which the board counts once. The logic is `rb2_robot::lab_campaign`; this adds argument
//! parsing, policy loading and a progress bar.

use std::path::{Path, PathBuf};

use anyhow::{Context, bail};
use clap::{Args, Subcommand};

use rb2_protocol::task::Task;
use rb2_robot::lab_campaign::journal::Journal;
use rb2_robot::lab_campaign::plan::{CampaignPlan, PlannedMethod};
use rb2_robot::lab_campaign::{results, run as run_campaign, status};
use rb2_store::lab::LabDir;

use super::ImageArgs;
use super::eval::{load_spec, parse_policy};

#[derive(Debug, Subcommand)]
pub enum CampaignCommand {
    /// Write a campaign file: the test instances × methods in a seeded interleaved order.
    Plan(PlanArgs),
    /// Run (or resume) a campaign's unfinished trials on the lab's backend.
    Run(RunArgs),
    /// Show how many trials of each method have finished.
    Status(StatusArgs),
    /// Sign each finished method's results into the lab's feed.
    Submit(SubmitArgs),
}

#[derive(Debug, Args)]
pub struct PlanArgs {
    /// The lab directory.
    #[arg(long)]
    pub dir: PathBuf,
    /// Task: pouring, scooping, zipping or insertion.
    #[arg(long)]
    pub task: Task,
    /// Comma-separated methods, each `NAME=POLICY` or `POLICY` (named after the policy):
    /// e.g. `BC-Closed=ckpt:ckpt/bc-closed,expert,MyMethod=torchscript:m.pt`. Optional with
    /// `--train`, which adds the five baselines it trains.
    #[arg(long, default_value = "")]
    pub methods: String,
    /// First train the five baselines for this lab on the simulator (expert demos, pose
    /// pairs, noisy demos, random interaction under `--profile`; then the pose pre-training
    /// and each baseline), into LAB/baselines/TASK-PRESET; resumes if interrupted.
    #[cfg(feature = "torch")]
    #[command(flatten)]
    pub train: TrainStage,
    /// Version recorded for every method.
    #[arg(long, default_value = env!("CARGO_PKG_VERSION"))]
    pub method_version: String,
    /// Campaign id (trials of one campaign are ranked together); default: LAB-TASK-SEED.
    #[arg(long)]
    pub campaign: Option<String>,
    /// Lab profile of the simulator backend: lab-a, lab-b, lab-c or random:<seed>.
    #[arg(long, default_value = "lab-a")]
    pub profile: String,
    /// Seed of the instance sampler, the episode seeds and the schedule.
    #[arg(long, default_value_t = 0)]
    pub seed: u64,
    /// Run only the first N test instances (the full protocol when absent).
    #[arg(long)]
    pub limit: Option<usize>,
    /// Device for learned policies: auto, cpu or cuda.
    #[arg(long, default_value = "auto", value_parser = ["auto", "cpu", "cuda"])]
    pub device: String,
    #[command(flatten)]
    pub image: ImageArgs,
    /// The campaign file to write (default: LAB/campaigns/CAMPAIGN.json).
    #[arg(long)]
    pub out: Option<PathBuf>,
}

/// `rb2 campaign plan --train`: the lab's own baseline suite before the campaign.
#[cfg(feature = "torch")]
#[derive(Debug, Args)]
pub struct TrainStage {
    #[arg(long = "train")]
    pub enabled: bool,
    /// Training preset: rb2 (the paper's, for a GPU), cpu or tiny.
    #[arg(long, default_value = "cpu")]
    pub preset: String,
    /// Expert demos to collect (the task's whole training grid when absent).
    #[arg(long)]
    pub demos: Option<usize>,
    /// (image, pose) pairs for the encoder's pre-training.
    #[arg(long, default_value_t = 1200)]
    pub pose_pairs: u32,
    /// Random-interaction episodes for MOReL.
    #[arg(long, default_value_t = 30)]
    pub random_episodes: usize,
}

/// Trains the suite for `args` and returns its five baselines as `(name, --policy)`: named
/// as the genesis baselines when they are the federation's recipe, else `NAME/PRESET`
/// (a different recipe is a different method, never counted as the baseline).
#[cfg(feature = "torch")]
fn train_suite(
    args: &PlanArgs,
    genesis: &rb2_protocol::body::Genesis,
) -> anyhow::Result<Vec<(String, String)>> {
    use rb2_baselines::suite::{self, SuiteData};
    use rb2_baselines::{Preset, TrainOptions};
    let preset: Preset = args.train.preset.parse()?;
    let config = preset.config();
    let profile = super::load_profile(&args.profile)?;
    let root = args
        .dir
        .join("baselines")
        .join(format!("{}-{}", args.task, preset.name()));
    let env = rb2_robot::env::EnvConfig {
        width: u32::try_from(config.encoder.width)?,
        height: u32::try_from(config.encoder.height)?,
        horizon: None,
    };
    let data = SuiteData {
        demos: args.train.demos,
        pose_pairs: args.train.pose_pairs,
        random_episodes: args.train.random_episodes,
        ..SuiteData::default()
    };
    // Progress goes to stderr, beside the bars: stdout is the command's result.
    suite::collect_data(args.task, &profile, &root, env, &data, &mut |part| {
        eprintln!("  collected {part}");
    })?;
    let device: rb2_baselines::DeviceChoice = args.device.parse()?;
    let options = TrainOptions {
        device,
        seed: args.seed,
        ..TrainOptions::default()
    };
    let bar = super::collect::progress_bar(0, "train");
    let trained = suite::train(args.task, &root, &config, &options, &mut |m, p| {
        bar.set_length(p.total_epochs as u64);
        bar.set_position(p.epoch as u64);
        bar.set_message(format!("{m} {} loss {:.4}", p.stage, p.loss));
    })?;
    bar.finish_and_clear();
    let mut methods = Vec::new();
    for (method, summary) in trained.into_iter().filter(|(m, _)| m.is_policy()) {
        let base = rb2_baselines::identity::genesis_name(method).unwrap_or(method.name());
        let name = match rb2_store::submit::genesis_baseline(genesis, base, &summary.identity) {
            Ok(Some(_)) => base.to_owned(),
            _ => format!("{base}/{}", preset.name()),
        };
        outln!("  trained {name} ({:.0} s)", summary.seconds);
        methods.push((name, format!("ckpt:{}", summary.checkpoint.display())));
    }
    Ok(methods)
}

#[derive(Debug, Args)]
pub struct RunArgs {
    /// The lab directory.
    #[arg(long)]
    pub dir: PathBuf,
    /// The campaign file from `rb2 campaign plan`.
    pub campaign: PathBuf,
    /// Device for learned policies: auto, cpu or cuda.
    #[arg(long, default_value = "auto", value_parser = ["auto", "cpu", "cuda"])]
    pub device: String,
}

#[derive(Debug, Args)]
pub struct StatusArgs {
    /// The lab directory.
    #[arg(long)]
    pub dir: PathBuf,
    /// The campaign file.
    pub campaign: PathBuf,
}

#[derive(Debug, Args)]
pub struct SubmitArgs {
    /// The lab directory.
    #[arg(long)]
    pub dir: PathBuf,
    /// The campaign file.
    pub campaign: PathBuf,
}

pub fn run(cmd: CampaignCommand, json: bool) -> anyhow::Result<()> {
    match cmd {
        CampaignCommand::Plan(a) => plan(a, json),
        CampaignCommand::Run(a) => run_cmd(a, json),
        CampaignCommand::Status(a) => status_cmd(a, json),
        CampaignCommand::Submit(a) => submit(a, json),
    }
}

/// `NAME=POLICY` or `POLICY`, each POLICY checked as `--policy` is.
fn parse_methods(list: &str) -> anyhow::Result<Vec<(String, String)>> {
    let mut out = Vec::new();
    for item in list.split(',').map(str::trim).filter(|s| !s.is_empty()) {
        let (name, spec) = match item.split_once('=') {
            Some((n, p)) => (n.trim().to_owned(), p.trim().to_owned()),
            None => {
                let arg = parse_policy(item).map_err(anyhow::Error::msg)?;
                (arg.name().to_owned(), item.to_owned())
            }
        };
        parse_policy(&spec).map_err(|e| anyhow::anyhow!("method {name}: {e}"))?;
        rb2_protocol::body::check_name(&name)
            .map_err(|why| anyhow::anyhow!("method name {name:?}: {why}"))?;
        out.push((name, spec));
    }
    if out.is_empty() {
        bail!("--methods names no method");
    }
    Ok(out)
}

fn journal_path(campaign: &Path) -> PathBuf {
    let mut p = campaign.as_os_str().to_owned();
    p.push(".journal");
    PathBuf::from(p)
}

fn read_plan(path: &Path) -> anyhow::Result<CampaignPlan> {
    let bytes = std::fs::read(path).with_context(|| format!("reading {}", path.display()))?;
    CampaignPlan::from_json(&bytes).with_context(|| format!("{} is not a campaign", path.display()))
}

fn plan(args: PlanArgs, json: bool) -> anyhow::Result<()> {
    let dir = LabDir(args.dir.clone());
    let cfg = dir.load_config()?;
    super::load_profile(&args.profile)?;
    let genesis_rec = rb2_store::lab::read_record(&dir.genesis())?;
    let rb2_protocol::body::Body::Genesis(genesis) = genesis_rec.body() else {
        bail!("{} is not a genesis record", dir.genesis().display());
    };
    let size = (args.image.height, args.image.width);
    let mut named: Vec<(String, String)> = Vec::new();
    #[cfg(feature = "torch")]
    if args.train.enabled {
        named.extend(train_suite(&args, genesis)?);
    }
    if !args.methods.trim().is_empty() || named.is_empty() {
        named.extend(parse_methods(&args.methods)?);
    }
    let mut methods = Vec::new();
    for (name, spec) in named {
        let policy = load_spec(&spec, args.task, &args.device, size)
            .with_context(|| format!("loading method {name} ({spec})"))?;
        if policy.privileged() && name != "expert" {
            bail!("method {name} ({spec}) reads ground truth: only the scripted expert may");
        }
        // Refused now rather than at submit, after the robot time is spent.
        rb2_store::submit::genesis_baseline(genesis, &name, &policy.identity())?;
        methods.push(PlannedMethod {
            name,
            version: args.method_version.clone(),
            policy: spec,
            identity: policy.identity(),
        });
    }
    let campaign = args
        .campaign
        .unwrap_or_else(|| format!("{}-{}-{}", cfg.lab_name, args.task, args.seed));
    rb2_protocol::body::check_name(&campaign)
        .map_err(|why| anyhow::anyhow!("campaign {campaign:?}: {why}"))?;
    let plan = CampaignPlan::new(
        args.task,
        &campaign,
        &args.profile,
        args.seed,
        (args.image.width, args.image.height),
        methods,
        args.limit,
    )?;
    let out = args
        .out
        .unwrap_or_else(|| args.dir.join("campaigns").join(format!("{campaign}.json")));
    if out.exists() {
        bail!(
            "{} exists: a campaign file is not overwritten (its journal may hold trials)",
            out.display()
        );
    }
    if let Some(parent) = out.parent() {
        std::fs::create_dir_all(parent)?;
    }
    rb2_store::fsutil::write_atomic(&out, plan.to_json().as_bytes())?;
    if json {
        crate::cmd::print_json(&serde_json::json!({
            "campaign": out, "trials": plan.schedule.len(), "methods": plan.methods.len(),
        }))?;
    } else {
        outln!(
            "planned {} trials ({} methods × {} test instances of {}) in {}",
            plan.schedule.len(),
            plan.methods.len(),
            plan.instances,
            plan.task,
            out.display()
        );
    }
    Ok(())
}

fn run_cmd(args: RunArgs, json: bool) -> anyhow::Result<()> {
    // The lab the campaign runs for must exist (its config names the lab).
    LabDir(args.dir.clone()).load_config()?;
    let plan = read_plan(&args.campaign)?;
    if plan.backend != "sim" {
        bail!("backend {:?} is not available in this build", plan.backend);
    }
    let profile = super::load_profile(&plan.profile)?;
    let (width, height) = plan.image;
    let mut policies = plan
        .methods
        .iter()
        .map(|m| {
            load_spec(&m.policy, plan.task, &args.device, (height, width))
                .with_context(|| format!("loading method {} ({})", m.name, m.policy))
        })
        .collect::<anyhow::Result<Vec<_>>>()?;
    let mut journal = Journal::open(&journal_path(&args.campaign), &plan)?;
    let before = journal.done().len();
    let bar = super::collect::progress_bar(plan.schedule.len(), "campaign");
    bar.set_position(before as u64);
    let st = run_campaign(
        &plan,
        &mut journal,
        &mut policies,
        &profile,
        &mut |done, _, e| {
            bar.set_position(done as u64);
            bar.set_message(format!("{} metric {:.3}", e.method, e.metric));
        },
    )?;
    bar.finish_and_clear();
    if json {
        crate::cmd::print_json(&st)?;
    } else {
        outln!(
            "{} of {} trials done ({} this run)",
            st.done,
            st.total,
            st.done - before
        );
    }
    Ok(())
}

fn status_cmd(args: StatusArgs, json: bool) -> anyhow::Result<()> {
    LabDir(args.dir.clone()).load_config()?;
    let plan = read_plan(&args.campaign)?;
    let journal = Journal::open(&journal_path(&args.campaign), &plan)?;
    let st = status(&plan, &journal);
    if json {
        crate::cmd::print_json(&st)?;
    } else {
        outln!("{}: {} of {} trials done", plan.campaign, st.done, st.total);
        for (m, done, total) in &st.methods {
            outln!("  {m}: {done}/{total}");
        }
    }
    Ok(())
}

fn submit(args: SubmitArgs, json: bool) -> anyhow::Result<()> {
    let plan = read_plan(&args.campaign)?;
    let journal = Journal::open(&journal_path(&args.campaign), &plan)?;
    let finished = results(&plan, &journal);
    if finished.is_empty() {
        bail!(
            "no method of {} has finished all its trials yet",
            plan.campaign
        );
    }
    let dir = LabDir(args.dir);
    let mut answers = Vec::new();
    for r in &finished {
        let answer = crate::cmd::lab::submit::sign(&dir, r.to_json().as_bytes())
            .with_context(|| format!("submitting {}", r.method.name))?;
        if !json {
            outln!(
                "{}: {} trials, success rate {:.3}, mean metric {:.3} — signed {} record(s)",
                r.method.name,
                r.trials.len(),
                r.success_rate(),
                r.mean_metric(),
                answer["records"].as_array().map_or(0, Vec::len)
            );
        }
        answers.push(serde_json::json!({"method": r.method.name, "answer": answer}));
    }
    if json {
        crate::cmd::print_json(&answers)?;
    }
    Ok(())
}
