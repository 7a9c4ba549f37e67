//! `rb2 sim`: the bundled simulator from the command line.
//!
//! `render` builds one task instance under a lab profile and writes the first observation as a
//! PNG, so a person can check what a policy sees (camera pose, lighting, objects) before
//! collecting data or evaluating under that profile.

pub mod campaign;
pub mod collect;
pub mod dataset;
pub mod eval;
#[cfg(feature = "torch")]
pub mod train;

use std::path::PathBuf;

use anyhow::Context;

use clap::{Args, Subcommand};
use rb2_protocol::task::{Split, Task};
use rb2_robot::env::{Env, EnvConfig, RecipeEnv};
use rb2_robot::profile::LabProfile;

#[derive(Debug, Subcommand)]
pub enum SimCommand {
    /// Render the first camera frame of a task instance as a PNG.
    Render(RenderArgs),
    /// Run a policy on the task's test instances and write the results file for `rb2 submit`.
    Eval(eval::EvalArgs),
}

#[derive(Debug, Args)]
pub struct RenderArgs {
    /// Task: pouring, scooping, zipping or insertion.
    #[arg(long)]
    pub task: Task,
    /// Lab profile: lab-a, lab-b, lab-c, neutral, random:<seed>, or a profile JSON file.
    #[arg(long, default_value = "lab-a")]
    pub profile: String,
    /// Output PNG file.
    #[arg(long)]
    pub out: PathBuf,
    /// Seed of the instance sampler and of the simulator.
    #[arg(long, default_value_t = 0)]
    pub seed: u64,
    /// Which split's instances to pick from.
    #[arg(long, value_enum, default_value = "train")]
    pub split: SplitArg,
    /// Index of the instance within the split (object-major order).
    #[arg(long, default_value_t = 0)]
    pub instance: usize,
    #[command(flatten)]
    pub image: ImageArgs,
}

/// The camera image size every simulator command takes.
#[derive(Debug, Clone, Copy, Args)]
pub struct ImageArgs {
    /// Image width in pixels.
    #[arg(long, default_value_t = rb2_robot::render::DEFAULT_WIDTH)]
    pub width: u32,
    /// Image height in pixels.
    #[arg(long, default_value_t = rb2_robot::render::DEFAULT_HEIGHT)]
    pub height: u32,
}

impl ImageArgs {
    /// The environment recipe at this size, with the protocol's horizon.
    pub fn env_config(&self) -> EnvConfig {
        EnvConfig {
            width: self.width,
            height: self.height,
            horizon: None,
        }
    }
}

#[derive(Debug, Clone, Copy, clap::ValueEnum)]
pub enum SplitArg {
    Train,
    Test,
}

impl From<SplitArg> for Split {
    fn from(s: SplitArg) -> Split {
        match s {
            SplitArg::Train => Split::Train,
            SplitArg::Test => Split::Test,
        }
    }
}

pub fn run(cmd: SimCommand) -> anyhow::Result<()> {
    match cmd {
        SimCommand::Render(args) => render(args),
        SimCommand::Eval(args) => eval::run(args),
    }
}

/// A built-in profile by name, or a JSON profile file when the argument names one.
pub fn load_profile(arg: &str) -> anyhow::Result<LabProfile> {
    let path = std::path::Path::new(arg);
    if arg.ends_with(".json") || path.is_file() {
        let text = std::fs::read_to_string(path).with_context(|| format!("reading {arg}"))?;
        return Ok(LabProfile::from_json(&text)?);
    }
    Ok(LabProfile::named(arg)?)
}

fn render(args: RenderArgs) -> anyhow::Result<()> {
    let profile = load_profile(&args.profile)?;
    let hash = profile.hash_hex();
    let instances = args.task.protocol().instances(args.split.into(), args.seed);
    let instance = instances.get(args.instance).with_context(|| {
        format!(
            "instance {} out of range: the {} {:?} split has {} instances",
            args.instance,
            args.task,
            args.split,
            instances.len()
        )
    })?;
    let config = args.image.env_config();
    let mut env = RecipeEnv::sim(profile, config)?;
    let obs = env.reset(instance, args.seed)?;
    let png = obs.image.to_png()?;
    std::fs::write(&args.out, png).with_context(|| format!("writing {}", args.out.display()))?;
    outln!(
        "wrote {} ({}x{}): {} {} at position {} under {} (profile hash {hash})",
        args.out.display(),
        obs.image.width,
        obs.image.height,
        instance.task,
        instance.object.name,
        instance.position.id,
        args.profile,
    );
    Ok(())
}
