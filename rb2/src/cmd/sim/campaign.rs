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

// Parsed once per process: the size of its largest variant costs nothing.
#[allow(clippy::large_enum_variant)]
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
    /// Lab profile of the simulator backend: lab-a, lab-b, lab-c, neutral or random:<seed>
    /// (on a real robot: the simulator's pictures of each intended placement).
    #[arg(long, default_value = "lab-a")]
    pub profile: String,
    /// Where the trials run: `sim` (the bundled simulator), or a real Franka through `ros2`
    /// (franka_ros2 over Zenoh) with an operator at the robot (`rb2 campaign run --connect`).
    #[arg(long, default_value = "sim", value_parser = ["sim", "ros2"])]
    pub backend: String,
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

/// Trains the suite for `args` and returns its five baselines as `(name, --policy)`.
#[cfg(feature = "torch")]
fn train_suite(
    args: &PlanArgs,
    genesis: &rb2_protocol::body::Genesis,
) -> anyhow::Result<Vec<(String, String)>> {
    let preset: rb2_baselines::Preset = args.train.preset.parse()?;
    let config = preset.config();
    let size = (
        u32::try_from(config.encoder.width)?,
        u32::try_from(config.encoder.height)?,
    );
    let suite = LabSuite {
        task: args.task,
        profile: super::load_profile(&args.profile)?,
        root: args
            .dir
            .join("baselines")
            .join(format!("{}-{}", args.task, preset.name())),
        image: size,
        data: rb2_baselines::suite::SuiteData {
            demos: args.train.demos,
            pose_pairs: args.train.pose_pairs,
            random_episodes: args.train.random_episodes,
            ..Default::default()
        },
        device: args.device.parse()?,
        seed: args.seed,
    };
    // Progress goes to stderr, beside the bars: stdout is the command's result.
    suite.collect(&mut |part| eprintln!("  collected {part}"))?;
    let bar = super::collect::progress_bar(0, "train");
    let trained = suite.train_baselines(preset, genesis, &mut |m, p| {
        bar.set_length(p.total_epochs as u64);
        bar.set_position(p.epoch as u64);
        bar.set_message(format!("{m} {} loss {:.4}", p.stage, p.loss));
    })?;
    bar.finish_and_clear();
    for (name, _, seconds) in &trained {
        outln!("  trained {name} ({seconds:.0} s)");
    }
    Ok(trained.into_iter().map(|(n, p, _)| (n, p)).collect())
}

/// A lab's training data and baselines for one task, on its simulated robot: what
/// `rb2 campaign plan --train` and `rb2 demo` both run.
#[cfg(feature = "torch")]
pub struct LabSuite {
    pub task: Task,
    pub profile: rb2_robot::profile::LabProfile,
    /// Data under `root/data`, checkpoints under `root/<method>`.
    pub root: PathBuf,
    /// Camera size (width, height) the data is recorded at; each preset resizes it.
    pub image: (u32, u32),
    pub data: rb2_baselines::suite::SuiteData,
    pub device: rb2_baselines::DeviceChoice,
    pub seed: u64,
}

#[cfg(feature = "torch")]
impl LabSuite {
    /// Collects the data once (a finished collection is kept).
    pub fn collect(&self, progress: &mut dyn FnMut(&str)) -> anyhow::Result<()> {
        let env = rb2_robot::env::EnvConfig {
            width: self.image.0,
            height: self.image.1,
            horizon: None,
        };
        rb2_baselines::suite::collect_data(
            self.task,
            &self.profile,
            &self.root,
            env,
            &self.data,
            progress,
        )?;
        Ok(())
    }

    fn options(&self) -> rb2_baselines::TrainOptions {
        rb2_baselines::TrainOptions {
            device: self.device,
            seed: self.seed,
            ..Default::default()
        }
    }

    /// Trains the pose pre-training and the five baselines at `preset` and returns each
    /// baseline as `(name, --policy, seconds)`: named as the genesis baseline when it is the
    /// federation's recipe, else `NAME/PRESET` (another recipe is another method, never
    /// counted as the baseline).
    pub fn train_baselines(
        &self,
        preset: rb2_baselines::Preset,
        genesis: &rb2_protocol::body::Genesis,
        progress: &mut dyn FnMut(rb2_baselines::Method, &rb2_baselines::Progress),
    ) -> anyhow::Result<Vec<(String, String, f64)>> {
        self.train_baselines_only(preset, genesis, &rb2_baselines::Method::ALL, progress)
    }

    /// [`Self::train_baselines`] for those of `methods` only (the pose pre-training always).
    pub fn train_baselines_only(
        &self,
        preset: rb2_baselines::Preset,
        genesis: &rb2_protocol::body::Genesis,
        methods: &[rb2_baselines::Method],
        progress: &mut dyn FnMut(rb2_baselines::Method, &rb2_baselines::Progress),
    ) -> anyhow::Result<Vec<(String, String, f64)>> {
        let trained = rb2_baselines::suite::train_only(
            self.task,
            &self.root,
            &preset.config(),
            &self.options(),
            methods,
            progress,
        )?;
        Ok(trained
            .into_iter()
            .filter(|(m, _)| m.is_policy())
            .map(|(method, summary)| {
                let name = baseline_name(method, preset, genesis, &summary.identity);
                let spec = format!("ckpt:{}", summary.checkpoint.display());
                (name, spec, summary.seconds)
            })
            .collect())
    }

    /// Trains one baseline at another recipe on the same data (its own pose pre-training
    /// first, under `root/PRESET/`): a lab's variant of a baseline, `NAME/PRESET`.
    pub fn train_variant(
        &self,
        method: rb2_baselines::Method,
        preset: rb2_baselines::Preset,
        genesis: &rb2_protocol::body::Genesis,
        progress: &mut dyn FnMut(rb2_baselines::Method, &rb2_baselines::Progress),
    ) -> anyhow::Result<(String, String, f64)> {
        use rb2_baselines::Method;
        let data = rb2_baselines::suite::data_dir(&self.root);
        let dir = self.root.join(preset.name());
        let pose = rb2_baselines::suite::checkpoint_dir(&dir, Method::Pose);
        let mut seconds = 0.0;
        let mut last = None;
        for m in [Method::Pose, method] {
            let options = rb2_baselines::TrainOptions {
                encoder_from: (m != Method::Pose).then(|| pose.clone()),
                ..self.options()
            };
            let s = rb2_baselines::train_with(
                m,
                self.task,
                &data,
                &rb2_baselines::suite::checkpoint_dir(&dir, m),
                preset.config(),
                &options,
                &mut |p| progress(m, p),
            )?;
            seconds += s.seconds;
            last = Some(s);
        }
        let s = last.ok_or_else(|| anyhow::anyhow!("nothing trained"))?;
        let name = baseline_name(method, preset, genesis, &s.identity);
        Ok((name, format!("ckpt:{}", s.checkpoint.display()), seconds))
    }
}

/// The genesis name when `identity` is that baseline's, else `NAME/PRESET`.
#[cfg(feature = "torch")]
fn baseline_name(
    method: rb2_baselines::Method,
    preset: rb2_baselines::Preset,
    genesis: &rb2_protocol::body::Genesis,
    identity: &rb2_protocol::results::MethodIdentity,
) -> String {
    let base = rb2_baselines::identity::genesis_name(method).unwrap_or(method.name());
    match rb2_store::submit::genesis_baseline(genesis, base, identity) {
        Ok(Some(_)) => base.to_owned(),
        _ => format!("{base}/{}", preset.name()),
    }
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
    /// Hand the campaign to the lab's running node instead (`POST /api/campaigns`): it runs
    /// there, its page shows the progress, and each method is signed as it finishes.
    #[arg(long)]
    pub on_node: bool,
    /// How to reach the robot, for a campaign planned with `--backend ros2`.
    #[cfg(feature = "robot")]
    #[command(flatten)]
    pub robot: crate::cmd::robot::RobotArgs,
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

pub fn journal_path(campaign: &Path) -> PathBuf {
    let mut p = campaign.as_os_str().to_owned();
    p.push(".journal");
    PathBuf::from(p)
}

pub fn read_plan(path: &Path) -> anyhow::Result<CampaignPlan> {
    use rb2_robot::lab_campaign::plan::MAX_PLAN_BYTES;
    use std::io::Read;
    let mut bytes = Vec::new();
    std::fs::File::open(path)
        .and_then(|f| f.take(MAX_PLAN_BYTES + 1).read_to_end(&mut bytes))
        .with_context(|| format!("reading {}", path.display()))?;
    if bytes.len() as u64 > MAX_PLAN_BYTES {
        bail!(
            "{} is larger than a campaign file can be ({MAX_PLAN_BYTES} bytes)",
            path.display()
        );
    }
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
    let methods = plan_methods(
        named,
        args.task,
        &args.device,
        size,
        genesis,
        &args.method_version,
    )?;
    let campaign = args
        .campaign
        .unwrap_or_else(|| format!("{}-{}-{}", cfg.lab_name, args.task, args.seed));
    rb2_protocol::body::check_name(&campaign)
        .map_err(|why| anyhow::anyhow!("campaign {campaign:?}: {why}"))?;
    if args.backend != "sim"
        && let Some(m) = methods.iter().find(|m| m.policy == "expert")
    {
        bail!(
            "method {}: the scripted expert reads the simulator's ground truth, which a real \
             robot does not have",
            m.name
        );
    }
    let mut plan = CampaignPlan::new(
        &genesis.protocol(args.task),
        &campaign,
        &args.profile,
        args.seed,
        (args.image.width, args.image.height),
        methods,
        args.limit,
    )?;
    plan.backend = args.backend.clone();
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

/// Loads each `(name, --policy)` once to record what it is (`size` is (height, width)),
/// refusing a genesis baseline's name with another recipe and any method but the scripted
/// expert that reads ground truth — now, rather than at submit after the robot time is spent.
pub fn plan_methods(
    named: Vec<(String, String)>,
    task: Task,
    device: &str,
    size: (u32, u32),
    genesis: &rb2_protocol::body::Genesis,
    version: &str,
) -> anyhow::Result<Vec<PlannedMethod>> {
    let mut methods = Vec::new();
    for (name, spec) in named {
        let policy = load_spec(&spec, task, device, size)
            .with_context(|| format!("loading method {name} ({spec})"))?;
        if policy.privileged() && name != "expert" {
            bail!("method {name} ({spec}) reads ground truth: only the scripted expert may");
        }
        rb2_store::submit::genesis_baseline(genesis, &name, &policy.identity())?;
        methods.push(PlannedMethod {
            name,
            version: version.to_owned(),
            policy: spec,
            identity: policy.identity(),
        });
    }
    Ok(methods)
}

/// Runs (or resumes) `plan`'s unfinished trials, journaled beside `file`; `progress` gets
/// (done, total, the finished trial's method and metric).
pub fn run_plan(
    plan: &CampaignPlan,
    file: &Path,
    device: &str,
    progress: &mut dyn FnMut(usize, usize, &str, f64),
) -> anyhow::Result<rb2_robot::lab_campaign::Status> {
    if plan.backend != "sim" {
        bail!("backend {:?} is not available in this build", plan.backend);
    }
    let profile = super::load_profile(&plan.profile)?;
    let (width, height) = plan.image;
    let mut policies = plan
        .methods
        .iter()
        .map(|m| {
            load_spec(&m.policy, plan.task, device, (height, width))
                .with_context(|| format!("loading method {} ({})", m.name, m.policy))
        })
        .collect::<anyhow::Result<Vec<_>>>()?;
    let mut journal = Journal::open(&journal_path(file), plan)?;
    let total = plan.schedule.len();
    Ok(run_campaign(
        plan,
        &mut journal,
        &mut policies,
        &profile,
        &mut |done, _, e| progress(done, total, &e.method, e.metric),
    )?)
}

/// The results of every method of `plan` that has finished all its trials.
pub fn finished_results(
    plan: &CampaignPlan,
    file: &Path,
) -> anyhow::Result<Vec<rb2_protocol::results::EvalResults>> {
    Ok(results(plan, &Journal::read(&journal_path(file), plan)?))
}

fn run_cmd(args: RunArgs, json: bool) -> anyhow::Result<()> {
    // The lab the campaign runs for must exist (its config names the lab).
    let lab = LabDir(args.dir.clone());
    lab.load_config()?;
    let plan = read_plan(&args.campaign)?;
    if args.on_node {
        let api = crate::client::NodeApi::find(&lab)?
            .with_context(|| format!("no node is running for {}", lab.0.display()))?;
        let file = std::fs::canonicalize(&args.campaign)?;
        let body = serde_json::to_vec(&serde_json::json!({ "file": file }))?;
        let answer = api.post("/api/campaigns", &body, "application/json")?;
        if json {
            crate::cmd::print_json(&serde_json::from_slice::<serde_json::Value>(&answer)?)?;
        } else {
            outln!(
                "{}: handed to the running node; its page shows the progress",
                plan.campaign
            );
        }
        return Ok(());
    }
    if plan.backend != "sim" {
        return run_on_robot(&args, &plan, json);
    }
    let before = Journal::read(&journal_path(&args.campaign), &plan)?.len();
    let bar = super::collect::progress_bar(plan.schedule.len(), "campaign");
    bar.set_position(before as u64);
    let st = run_plan(
        &plan,
        &args.campaign,
        &args.device,
        &mut |done, _, m, metric| {
            bar.set_position(done as u64);
            bar.set_message(format!("{m} metric {metric:.3}"));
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
    let st = status(&plan, &Journal::read(&journal_path(&args.campaign), &plan)?);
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
    let finished = finished_results(&plan, &args.campaign)?;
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

/// Where a real-robot campaign's operator log is: beside its journal.
pub fn operator_log_path(campaign: &Path) -> PathBuf {
    let mut p = campaign.as_os_str().to_owned();
    p.push(".operator.jsonl");
    PathBuf::from(p)
}

/// `rb2 campaign run` of a campaign planned for a real robot: the operator at the terminal
/// places each object and reads off each metric (`cmd::robot::operator`).
#[cfg(feature = "robot")]
fn run_on_robot(args: &RunArgs, plan: &CampaignPlan, json: bool) -> anyhow::Result<()> {
    use rb2_robot::env::{Env as _, EnvConfig, RecipeEnv, SimEnv};
    use rb2_robot::lab_campaign::attended::{OperatorLog, run_attended};

    if args.on_node {
        bail!("a campaign on a real robot runs at the robot, with its operator: drop --on-node");
    }
    if plan.backend != "ros2" {
        bail!("backend {:?} is not available in this build", plan.backend);
    }
    let (width, height) = plan.image;
    let mut policies = plan
        .methods
        .iter()
        .map(|m| {
            load_spec(&m.policy, plan.task, &args.device, (height, width))
                .with_context(|| format!("loading method {} ({})", m.name, m.policy))
        })
        .collect::<anyhow::Result<Vec<_>>>()?;
    let mut journal = Journal::open(&journal_path(&args.campaign), plan)?;
    let mut log = OperatorLog::open(&operator_log_path(&args.campaign))?;
    // The simulator's picture of each intended placement, under the plan's profile.
    let pictures = {
        let mut p = args.campaign.as_os_str().to_owned();
        p.push(".placements");
        PathBuf::from(p)
    };
    std::fs::create_dir_all(&pictures)?;
    let mut sim = SimEnv::sim(
        super::load_profile(&plan.profile)?,
        EnvConfig {
            width: 320,
            height: 240,
            horizon: Some(1),
        },
    )?;
    let mut picture = |instance: &rb2_protocol::task::TaskInstance| {
        let obs = sim.reset(instance, 0).ok()?;
        let path = pictures.join(format!(
            "object-{}-position-{}.png",
            instance.object.id, instance.position.id
        ));
        std::fs::write(&path, obs.image.to_png().ok()?).ok()?;
        Some(path)
    };
    if args.robot.camera.is_none() {
        bail!("the policies see the camera: give its image topic with --camera");
    }
    let backend = args.robot.ros2((width, height))?;
    crate::cmd::robot::stop_on_ctrl_c(&backend)?;
    let mut env = RecipeEnv::new(
        backend,
        EnvConfig {
            width,
            height,
            horizon: None,
        },
    )?;
    let mut operator = crate::cmd::robot::operator::TerminalOperator {
        input: std::io::stdin().lock(),
        out: std::io::stdout(),
    };
    let out = run_attended(
        plan,
        &mut journal,
        &mut log,
        &mut policies,
        &mut env,
        &mut operator,
        &mut picture,
        &mut |done, total, e| {
            println!(
                "  journaled: {} metric {} ({done} of {total} done)",
                e.method, e.metric
            );
        },
    )?;
    if json {
        crate::cmd::print_json(&out)?;
    } else {
        outln!(
            "{} of {} trials done; {} skipped for a later run{}",
            out.status.done,
            out.status.total,
            out.skipped,
            out.aborted
                .as_ref()
                .map(|r| format!("; aborted: {r}"))
                .unwrap_or_default()
        );
    }
    Ok(())
}

#[cfg(not(feature = "robot"))]
fn run_on_robot(_args: &RunArgs, plan: &CampaignPlan, _json: bool) -> anyhow::Result<()> {
    bail!(
        "backend {:?} needs a real-robot build of rb2 (feature `robot`)",
        plan.backend
    )
}
