//! `rb2 study validity`: the ranking validity study, from training to the report.
//!
//! The pipeline is the one labs and `rb2 demo` run, only organised as a study:
//! 1. per task, the data and the methods' training under the neutral profile
//!    (`cmd::sim::campaign::LabSuite`, as `rb2 campaign plan --train` and the demo), once:
//!    every lab evaluates the same checkpoints, so the only thing that differs between labs
//!    is the room (the profile), and "the true order" is that of these very policies;
//! 2. per task, each lab's campaign under its profile on the federation's (reduced) test
//!    set, and a many-episode campaign under the neutral profile — `CampaignPlan` and
//!    `run_plan`, journaled, so a killed study resumes where it stopped;
//! 3. the analysis, `rb2_store::validity` (a seeded federation, the board, τ, shifts, the
//!    power analysis), then the report (`super::report`) and the charts
//!    (`rb2_node::web::plots::study_plots`).
//!
//! Everything is cached under `OUT/cache/` (ignored by git through `OUT/.gitignore`):
//! training data and checkpoints per (seed, data size), campaign files and journals per
//! (seed, size). A cached campaign file that differs from the plan this run would make is an
//! error rather than silently reused.

use std::path::PathBuf;

use anyhow::bail;
use clap::Args;
use rb2_protocol::task::Task;

/// Where the report goes by default (relative to the working directory: run it from the
/// repository root).
pub const DEFAULT_OUT: &str = "docs/study";

#[derive(Debug, Args)]
pub struct ValidityArgs {
    /// The folder the report, its JSON, the export and the SVGs are written to (the cache of
    /// data, checkpoints and campaign journals goes under OUT/cache).
    #[arg(long, default_value = DEFAULT_OUT)]
    pub out: PathBuf,
    /// A smaller study: half a test position per lab campaign and two test positions of
    /// neutral episodes, with the same training (minutes, not an hour, on two cores).
    #[arg(long, conflicts_with = "tiny")]
    pub quick: bool,
    /// The test suite's size: three methods (the scripted expert among them) trained on
    /// three demos, two trials per lab and four neutral episodes. Its figures mean nothing;
    /// it checks that the pipeline runs.
    #[arg(long)]
    pub tiny: bool,
    /// Seed of the data, training, episodes, schedules, keys and the power simulation.
    #[arg(long, default_value_t = 0)]
    pub seed: u64,
    /// Tasks to study, comma-separated.
    #[arg(long, value_delimiter = ',', default_value = "pouring")]
    pub tasks: Vec<Task>,
    /// Parallel training and campaign jobs (default: 2, or 1 on a single core).
    #[arg(long)]
    pub jobs: Option<usize>,
}

/// The study's size.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Size {
    Full,
    Quick,
    Tiny,
}

impl Size {
    pub fn of(args: &ValidityArgs) -> Size {
        if args.tiny {
            Size::Tiny
        } else if args.quick {
            Size::Quick
        } else {
            Size::Full
        }
    }

    pub fn name(self) -> &'static str {
        match self {
            Size::Full => "full",
            Size::Quick => "quick",
            Size::Tiny => "tiny",
        }
    }

    /// The flag that selects it.
    pub fn flag(self) -> &'static str {
        match self {
            Size::Full => "",
            Size::Quick => " --quick",
            Size::Tiny => " --tiny",
        }
    }

    /// Test instances of a lab's campaign on `task` (the federation's reduced test set): one
    /// test position (every object once), as `rb2 demo` runs; half of it for `quick`.
    pub fn lab_trials(self, task: Task) -> u32 {
        let objects = task.protocol().all_objects().count() as u32;
        match self {
            Size::Full => objects,
            Size::Quick => objects.div_ceil(2),
            Size::Tiny => 2,
        }
    }

    /// Neutral episodes per method: the whole test set (every test position), two test
    /// positions for `quick`.
    pub fn neutral_trials(self, task: Task) -> usize {
        let p = task.protocol();
        let objects = p.all_objects().count();
        match self {
            Size::Full => usize::from(p.test_positions) * objects,
            Size::Quick => 2 * objects,
            Size::Tiny => 4,
        }
    }

    /// Simulated boards per point of the labs-needed power analysis, and its labs axis.
    pub fn power(self) -> (usize, Vec<usize>) {
        match self {
            Size::Full => (200, vec![0, 1, 2, 3, 4, 6, 8, 12, 16, 24, 32]),
            Size::Quick => (100, vec![0, 1, 2, 3, 4, 6, 8, 12, 16, 24, 32]),
            Size::Tiny => (10, vec![0, 1, 2]),
        }
    }
}

/// The three labs: (name, org, profile).
pub const LABS: [(&str, &str, &str); 3] = [
    ("lab-a", "org-a", "lab-a"),
    ("lab-b", "org-b", "lab-b"),
    ("lab-c", "org-c", "lab-c"),
];

pub fn run(args: ValidityArgs, json: bool) -> anyhow::Result<()> {
    crate::logging::init();
    if args.tasks.is_empty() {
        bail!("--tasks names no task");
    }
    let mut seen = std::collections::BTreeSet::new();
    if let Some(t) = args.tasks.iter().find(|t| !seen.insert(**t)) {
        bail!("--tasks names {t} twice");
    }
    if args.jobs == Some(0) {
        bail!("--jobs must be at least 1");
    }
    #[cfg(feature = "torch")]
    {
        real::run(args, json)
    }
    #[cfg(not(feature = "torch"))]
    {
        let _ = json;
        bail!(
            "rb2 study validity trains the baselines: this rb2 was built without the `torch` feature"
        )
    }
}

#[cfg(feature = "torch")]
mod real {
    use super::*;
    use std::path::Path;
    use std::time::Instant;

    use anyhow::Context;
    use rb2_baselines::Method;
    use rb2_protocol::author::BaselinePreset;
    use rb2_protocol::body::ReducedTestSet;
    use rb2_protocol::results::EvalResults;
    use rb2_robot::lab_campaign::plan::CampaignPlan;
    use rb2_store::seeded::{SeededLab, SeededSpec};
    use rb2_store::validity::{PowerSettings, ValidityInput, analyse};

    use crate::cmd::federation::demo::parallel;
    use crate::cmd::sim::campaign::{
        LabSuite, finished_results, journal_path, plan_methods, read_plan, run_plan,
    };

    /// The frames every method sees (the `tiny` and `cpu` recipes resize from it).
    const IMAGE: (u32, u32) = (64, 48);
    /// The genesis baselines' recipe (`rb2 demo`'s).
    const PRESET: BaselinePreset = BaselinePreset::Tiny;

    /// One lab's methods for one task: `(name, --policy)`.
    type Methods = Vec<(String, String)>;

    /// What is trained, on how much data.
    struct Training {
        baselines: Vec<Method>,
        /// BC-Open at the `cpu` recipe: the lab's own method, as in `rb2 demo`.
        variant: bool,
        /// The scripted expert (reads ground truth) as a reference method.
        expert: bool,
        data: rb2_baselines::suite::SuiteData,
        /// Cache key of the data and checkpoints.
        key: &'static str,
    }

    fn training(size: Size) -> Training {
        match size {
            Size::Full | Size::Quick => Training {
                baselines: Method::ALL.into_iter().filter(|m| m.is_policy()).collect(),
                variant: true,
                expert: false,
                // `rb2 demo`'s default data.
                data: rb2_baselines::suite::SuiteData {
                    demos: Some(15),
                    pose_pairs: 200,
                    noise: vec![0.02, 0.05],
                    random_episodes: 5,
                },
                key: "demo-data",
            },
            Size::Tiny => Training {
                baselines: vec![Method::BcOpen, Method::Ndp],
                variant: false,
                expert: true,
                data: rb2_baselines::suite::SuiteData {
                    demos: Some(3),
                    pose_pairs: 30,
                    noise: vec![0.05],
                    random_episodes: 2,
                },
                key: "tiny-data",
            },
        }
    }

    /// What this run did, for the report's "Run" line.
    pub struct RunFacts {
        pub seconds: f64,
        pub trained_now: usize,
        pub episodes_now: usize,
        pub episodes: usize,
    }

    pub fn run(args: ValidityArgs, json: bool) -> anyhow::Result<()> {
        let started = Instant::now();
        let size = Size::of(&args);
        let train = training(size);
        let workers = args
            .jobs
            .unwrap_or_else(|| std::thread::available_parallelism().map_or(1, |n| n.get().min(2)));
        let out = args.out.clone();
        let cache = out.join("cache");
        std::fs::create_dir_all(&cache).with_context(|| format!("creating {}", cache.display()))?;
        // The cache never goes into the repository.
        rb2_store::fsutil::write_atomic(
            &out.join(".gitignore"),
            b"# rb2 study validity: data, checkpoints and campaign journals\ncache/\n",
        )?;
        let reduced: Vec<ReducedTestSet> = args
            .tasks
            .iter()
            .map(|t| ReducedTestSet {
                task: *t,
                test_instances: size.lab_trials(*t),
            })
            .collect();
        let mut spec = SeededSpec {
            name: "rb2-validity-study".into(),
            seed: args.seed,
            preset: PRESET,
            reduced,
            labs: Vec::new(),
        };
        let genesis = rb2_store::seeded::genesis(&spec)?;
        outln!(
            "rb2 study validity ({} size, seed {}): tasks {}, labs {}, {} worker(s); cache {}",
            size.name(),
            args.seed,
            args.tasks
                .iter()
                .map(|t| t.name())
                .collect::<Vec<_>>()
                .join(", "),
            LABS.map(|l| l.0).join(", "),
            workers,
            cache.display()
        );

        // 1. Training, once per task, under the neutral profile.
        let trained_before = count_checkpoints(&cache);
        let trained: Vec<Methods> = parallel(args.tasks.clone(), workers, &|task| {
            train_task(&cache, task, &train, args.seed, &genesis)
        })?;
        let trained_now = count_checkpoints(&cache).saturating_sub(trained_before);
        outln!(
            "  trained: {:.0} s since the start",
            started.elapsed().as_secs_f64()
        );

        // 2. Campaigns: each lab, and the neutral runs.
        let mut jobs: Vec<(Task, Option<usize>, Methods)> = Vec::new();
        for (task, methods) in args.tasks.iter().zip(&trained) {
            // The neutral campaign first: it is the longest.
            jobs.push((*task, None, methods.clone()));
            for lab in 0..LABS.len() {
                jobs.push((*task, Some(lab), methods.clone()));
            }
        }
        let ran: Vec<(Vec<EvalResults>, usize, usize)> =
            parallel(jobs.clone(), workers, &|(task, lab, methods)| {
                campaign(&cache, size, args.seed, &genesis, task, lab, methods)
            })?;
        let episodes_now: usize = ran.iter().map(|r| r.1).sum();
        let episodes: usize = ran.iter().map(|r| r.2).sum();
        outln!(
            "  campaigns run ({episodes_now} episodes now, {episodes} in all): {:.0} s since the start",
            started.elapsed().as_secs_f64()
        );

        // 3. The analysis.
        let mut neutral = Vec::new();
        let mut by_lab: Vec<Vec<EvalResults>> = vec![Vec::new(); LABS.len()];
        for ((_, lab, _), (results, _, _)) in jobs.iter().zip(ran) {
            match lab {
                None => neutral.extend(results),
                Some(i) => by_lab[*i].extend(results),
            }
        }
        spec.labs = LABS
            .iter()
            .zip(by_lab)
            .map(|((name, org, _), results)| SeededLab {
                name: (*name).into(),
                org: (*org).into(),
                results,
            })
            .collect();
        let (simulations, added_labs) = size.power();
        let input = ValidityInput {
            federation: spec,
            neutral,
            power: PowerSettings {
                simulations,
                added_labs,
                seed: args.seed,
            },
        };
        let validity = analyse(&input)?;
        let export = rb2_store::seeded::federation(&input.federation)?;
        let facts = RunFacts {
            seconds: started.elapsed().as_secs_f64(),
            trained_now,
            episodes_now,
            episodes,
        };
        let written = write_outputs(
            &out,
            &args,
            size,
            &train_summary(&train),
            &validity,
            &export,
            &facts,
        )?;
        if json {
            return crate::cmd::print_json(&serde_json::json!({
                "size": size.name(),
                "seed": args.seed,
                "written": written,
                "validity": validity,
            }));
        }
        for t in &validity.tasks {
            let tau = |v: Option<f64>| v.map_or_else(|| "undefined".into(), |x| format!("{x:.3}"));
            outln!(
                "  {}: τ-b(true, board) {}; τ-b(true, lab raw) {}; {} of {} scoring methods shift ≥ 20 %; labs needed for the top method: {}",
                t.task,
                tau(t.tau_board_worth.value),
                t.tau_labs
                    .iter()
                    .map(|(l, x)| format!("{l} {}", tau(x.value)))
                    .collect::<Vec<_>>()
                    .join(", "),
                t.shifted_methods,
                t.scoring_methods,
                t.labs_needed
                    .as_ref()
                    .and_then(|l| l.labs_needed)
                    .map_or_else(|| "not within the grid".into(), |n| n.to_string())
            );
        }
        for w in &written {
            outln!("  wrote {}", w.display());
        }
        outln!(
            "rb2 study validity: done in {:.0} s",
            started.elapsed().as_secs_f64()
        );
        Ok(())
    }

    /// A line for the report on what was trained.
    fn train_summary(t: &Training) -> super::super::report::Training {
        super::super::report::Training {
            methods: t
                .baselines
                .iter()
                .map(|m| {
                    rb2_baselines::identity::genesis_name(*m)
                        .unwrap_or(m.name())
                        .to_string()
                })
                .chain(t.variant.then(|| "BC-Open/cpu".to_string()))
                .chain(t.expert.then(|| "expert".to_string()))
                .collect(),
            demos: t.data.demos,
            pose_pairs: t.data.pose_pairs,
            noise: t.data.noise.clone(),
            random_episodes: t.data.random_episodes,
            image: IMAGE,
            preset: PRESET.name().to_string(),
            variant: t.variant,
            expert: t.expert,
        }
    }

    /// Finished checkpoints under `dir` (a `LATEST` file per trained method).
    fn count_checkpoints(dir: &Path) -> usize {
        fn walk(d: &Path, n: &mut usize) {
            let Ok(rd) = std::fs::read_dir(d) else { return };
            for e in rd.flatten() {
                let p = e.path();
                if p.is_dir() {
                    walk(&p, n);
                } else if p.file_name().is_some_and(|f| f == "LATEST") {
                    *n += 1;
                }
            }
        }
        let mut n = 0;
        walk(dir, &mut n);
        n
    }

    /// The task's data and methods, trained under the neutral profile (or found trained).
    fn train_task(
        cache: &Path,
        task: Task,
        train: &Training,
        seed: u64,
        genesis: &rb2_protocol::body::Genesis,
    ) -> anyhow::Result<Methods> {
        let t = Instant::now();
        let suite = LabSuite {
            task,
            profile: rb2_robot::profile::LabProfile::neutral(),
            root: cache
                .join(format!("seed-{seed}"))
                .join(train.key)
                .join(task.name()),
            image: IMAGE,
            data: train.data.clone(),
            device: rb2_baselines::DeviceChoice::Auto,
            seed,
        };
        suite.collect(&mut |_| {})?;
        let preset = rb2_baselines::Preset::Tiny;
        let mut methods: Methods = suite
            .train_baselines_only(preset, genesis, &train.baselines, &mut |_, _| {})?
            .into_iter()
            .map(|(n, p, _)| (n, p))
            .collect();
        if train.variant {
            let (name, spec, _) = suite.train_variant(
                Method::BcOpen,
                rb2_baselines::Preset::Cpu,
                genesis,
                &mut |_, _| {},
            )?;
            methods.push((name, spec));
        }
        if train.expert {
            methods.push(("expert".into(), "expert".into()));
        }
        outln!(
            "  {task}: data and {} methods ready in {:.0} s",
            methods.len(),
            t.elapsed().as_secs_f64()
        );
        Ok(methods)
    }

    /// Plans (or finds planned) and runs one campaign: lab `lab` on the federation's test
    /// set, or (None) the neutral runs. Returns the results, the episodes run now and in all.
    fn campaign(
        cache: &Path,
        size: Size,
        seed: u64,
        genesis: &rb2_protocol::body::Genesis,
        task: Task,
        lab: Option<usize>,
        methods: Methods,
    ) -> anyhow::Result<(Vec<EvalResults>, usize, usize)> {
        let t = Instant::now();
        let (h, w) = (IMAGE.1, IMAGE.0);
        let planned = plan_methods(
            methods,
            task,
            "auto",
            (h, w),
            genesis,
            env!("CARGO_PKG_VERSION"),
        )?;
        let (name, profile, protocol, instances) = match lab {
            Some(i) => {
                let (lab, _, profile) = LABS[i];
                (
                    format!("{lab}-{task}"),
                    profile,
                    genesis.protocol(task),
                    None,
                )
            }
            None => (
                format!("neutral-{task}"),
                rb2_robot::profile::NEUTRAL,
                task.protocol(),
                Some(size.neutral_trials(task)),
            ),
        };
        let plan = CampaignPlan::new(&protocol, &name, profile, seed, IMAGE, planned, instances)?;
        let file = cache
            .join(format!("seed-{seed}"))
            .join(size.name())
            .join(format!("{name}.json"));
        if file.exists() {
            let cached = read_plan(&file)?;
            if cached != plan {
                bail!(
                    "{} holds another plan than this run makes (other methods, checkpoints or \
                     sizes); remove it, with its journal, to run the campaign again",
                    file.display()
                );
            }
        } else {
            if let Some(parent) = file.parent() {
                std::fs::create_dir_all(parent)?;
            }
            rb2_store::fsutil::write_atomic(&file, plan.to_json().as_bytes())?;
        }
        let before =
            rb2_robot::lab_campaign::journal::Journal::read(&journal_path(&file), &plan)?.len();
        let st = run_plan(&plan, &file, "auto", &mut |_, _, _, _| {})?;
        let results = finished_results(&plan, &file)?;
        if results.len() != plan.methods.len() {
            bail!(
                "{}: {} of {} methods finished",
                file.display(),
                results.len(),
                plan.methods.len()
            );
        }
        let summary: Vec<String> = results
            .iter()
            .map(|r| format!("{} {:.3}", r.method.name, r.mean_metric()))
            .collect();
        outln!(
            "  {name}: {} trials ({} now) in {:.0} s; mean metric {}",
            st.total,
            st.done.saturating_sub(before),
            t.elapsed().as_secs_f64(),
            summary.join(", ")
        );
        Ok((results, st.done.saturating_sub(before), st.total))
    }

    /// Writes the JSON, the export, the SVGs and the report; returns the files written.
    fn write_outputs(
        out: &Path,
        args: &ValidityArgs,
        size: Size,
        training: &super::super::report::Training,
        validity: &rb2_store::validity::Validity,
        export: &rb2_protocol::export::Export,
        facts: &RunFacts,
    ) -> anyhow::Result<Vec<PathBuf>> {
        use super::super::report;
        let mut written = Vec::new();
        let mut write = |name: &str, bytes: &[u8]| -> anyhow::Result<()> {
            let path = out.join(name);
            rb2_store::fsutil::write_atomic(&path, bytes)
                .with_context(|| format!("writing {}", path.display()))?;
            written.push(path);
            Ok(())
        };
        let meta = report::Meta {
            size: size.name().to_string(),
            command: format!(
                "rb2 study validity{} --seed {} --tasks {}",
                size.flag(),
                args.seed,
                args.tasks
                    .iter()
                    .map(|t| t.name())
                    .collect::<Vec<_>>()
                    .join(",")
            ),
            seed: args.seed,
            labs: LABS
                .iter()
                .map(|(name, org, profile)| report::LabMeta {
                    name: (*name).into(),
                    org: (*org).into(),
                    profile: (*profile).into(),
                    profile_hash: rb2_robot::profile::LabProfile::named(profile)
                        .map(|p| p.hash_hex())
                        .unwrap_or_default(),
                })
                .collect(),
            neutral_profile_hash: rb2_robot::profile::LabProfile::neutral().hash_hex(),
            training: training.clone(),
            lab_trials: args
                .tasks
                .iter()
                .map(|t| (t.name().to_string(), size.lab_trials(*t)))
                .collect(),
            neutral_trials: args
                .tasks
                .iter()
                .map(|t| (t.name().to_string(), size.neutral_trials(*t)))
                .collect(),
        };
        write(
            "validity.json",
            format!(
                "{}\n",
                serde_json::to_string_pretty(&serde_json::json!({
                    "meta": meta,
                    "validity": validity,
                }))?
            )
            .as_bytes(),
        )?;
        write("validity.rb2", &export.to_bytes())?;
        let plots = rb2_node::web::plots::study_plots(validity);
        for p in &plots.plots {
            write(&p.file_name(), &p.file_bytes())?;
        }
        let run = report::RunLine::now(
            facts.seconds,
            facts.trained_now,
            facts.episodes_now,
            facts.episodes,
        );
        let md = report::markdown(&meta, validity, &plots, &run);
        write("validity.md", md.as_bytes())?;
        Ok(written)
    }
}
