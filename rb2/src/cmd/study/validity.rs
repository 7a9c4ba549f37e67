//! `rb2 study validity`: the ranking validity study, from training to the report.
//!
//! The pipeline is the one labs and `rb2 demo` run, only organised as a study:
//! 1. per task, the data and the methods' training in four rooms: the neutral profile and
//!    each lab's (`cmd::sim::campaign::LabSuite`, as `rb2 campaign plan --train` and the
//!    demo);
//! 2. per task, a many-episode campaign of the neutral room's checkpoints under the neutral
//!    profile (the true scores), and each lab's campaign on the federation's (reduced) test
//!    set under its profile, in two designs: `own` (RB2's protocol: the lab's own
//!    checkpoints) and `shared` (the neutral room's checkpoints, so only the room differs) —
//!    `CampaignPlan` and `run_plan`, journaled, so a killed study resumes where it stopped;
//! 3. per design, the analysis (`rb2_store::validity`: a seeded federation, its board, τ,
//!    shifts, the power analysis), then the report (`super::report`) and the charts
//!    (`rb2_node::web::plots::study_plots`).
//!
//! Everything is cached under `OUT/cache/` (ignored by git through `OUT/.gitignore`):
//! training data and checkpoints per (seed, data size, room), campaign files and journals per
//! (seed, size, design). A cached campaign file that differs from the plan this run would
//! make is an error rather than silently reused.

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
    /// A smaller study: two test positions per lab campaign (every object twice) and four
    /// of neutral episodes, with the same training: half the episodes (the full study took
    /// 14 minutes on two cores, BENCHMARKS.md).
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

    /// Test instances of a lab's campaign on `task` (the federation's reduced test set,
    /// position by position): four test positions of every object; two for `quick`.
    pub fn lab_trials(self, task: Task) -> u32 {
        let objects = task.protocol().all_objects().count() as u32;
        match self {
            Size::Full => 4 * objects,
            Size::Quick => 2 * objects,
            Size::Tiny => 2,
        }
    }

    /// Neutral episodes per method, position by position: the whole test set (every test
    /// position of every object), four test positions for `quick`; always twice a lab's.
    pub fn neutral_trials(self, task: Task) -> usize {
        let p = task.protocol();
        let objects = p.all_objects().count();
        match self {
            Size::Full => usize::from(p.test_positions) * objects,
            Size::Quick => 4 * objects,
            Size::Tiny => 4,
        }
    }

    /// The neutral runs' protocol: the first `neutral_trials` test instances position by
    /// position (the order a lab's reduced test set takes them in), or the whole test set.
    pub fn neutral_protocol(self, task: Task) -> rb2_protocol::task::TaskProtocol {
        let n = self.neutral_trials(task);
        let full = task.protocol();
        match u32::try_from(n) {
            Ok(n) if (n as usize) < full.test_trials() => full.clone().reduced(n).unwrap_or(full),
            _ => full,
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

/// The two ways the labs get their methods; the study runs both.
#[derive(Debug, Clone, Copy, PartialEq, Eq, PartialOrd, Ord)]
pub enum Design {
    /// RB2's protocol: each lab trains the methods on data from its own room.
    Own,
    /// One training under the neutral profile; every lab evaluates those checkpoints.
    Shared,
}

impl Design {
    pub const ALL: [Design; 2] = [Design::Own, Design::Shared];

    pub fn name(self) -> &'static str {
        match self {
            Design::Own => "own",
            Design::Shared => "shared",
        }
    }
}

#[cfg(feature = "torch")]
mod real {
    use super::*;
    use std::collections::BTreeMap;
    use std::path::Path;
    use std::time::Instant;

    use anyhow::Context;
    use rb2_baselines::Method;
    use rb2_protocol::author::BaselinePreset;
    use rb2_protocol::body::ReducedTestSet;
    use rb2_protocol::results::EvalResults;
    use rb2_robot::lab_campaign::plan::CampaignPlan;
    use rb2_robot::profile::{LabProfile, NEUTRAL};
    use rb2_store::seeded::{SeededLab, SeededSpec};
    use rb2_store::validity::{PowerSettings, Validity, ValidityInput, analyse_export};

    use super::super::report;
    use crate::cmd::federation::demo::parallel;
    use crate::cmd::sim::campaign::{
        LabSuite, finished_results, journal_path, plan_methods, read_plan, run_plan,
    };

    /// The frames every method sees (the `tiny` and `cpu` recipes resize from it).
    const IMAGE: (u32, u32) = (64, 48);
    /// The genesis baselines' recipe (`rb2 demo`'s).
    const PRESET: BaselinePreset = BaselinePreset::Tiny;

    /// One trainer's methods for one task: `(name, --policy)`.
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

    /// Who trains: the neutral room (None) or lab i.
    type Trainer = Option<usize>;

    /// One campaign: the neutral runs, or lab i under `design`.
    #[derive(Debug, Clone, Copy)]
    enum Job {
        Neutral,
        Lab(usize, Design),
    }

    fn profile_of(trainer: Trainer) -> &'static str {
        trainer.map_or(NEUTRAL, |i| LABS[i].2)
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
        let base = SeededSpec {
            name: "rb2-validity-study".into(),
            seed: args.seed,
            preset: PRESET,
            reduced,
            labs: Vec::new(),
        };
        let genesis = rb2_store::seeded::genesis(&base)?;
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

        // 1. Training per task: the neutral room, and each lab in its own room.
        let trainers: Vec<(Task, Trainer)> = args
            .tasks
            .iter()
            .flat_map(|t| {
                std::iter::once((*t, None)).chain((0..LABS.len()).map(move |i| (*t, Some(i))))
            })
            .collect();
        let trained_before = count_checkpoints(&cache);
        let trained: Vec<Methods> = parallel(trainers.clone(), workers, &|(task, trainer)| {
            train_task(&cache, task, trainer, &train, args.seed, &genesis)
        })?;
        let trained_now = count_checkpoints(&cache).saturating_sub(trained_before);
        outln!(
            "  trained: {:.0} s since the start",
            started.elapsed().as_secs_f64()
        );
        let trained: BTreeMap<(Task, Trainer), Methods> =
            trainers.into_iter().zip(trained).collect();
        let methods_of = |task: Task, trainer: Trainer| -> Methods {
            trained.get(&(task, trainer)).cloned().unwrap_or_default()
        };

        // 2. Campaigns: the neutral runs (the longest, first), then each lab under each design.
        let mut jobs: Vec<(Task, Job, Methods)> = Vec::new();
        for task in &args.tasks {
            jobs.push((*task, Job::Neutral, methods_of(*task, None)));
            for design in Design::ALL {
                for i in 0..LABS.len() {
                    let trainer = match design {
                        Design::Own => Some(i),
                        Design::Shared => None,
                    };
                    jobs.push((*task, Job::Lab(i, design), methods_of(*task, trainer)));
                }
            }
        }
        let ran: Vec<(Vec<EvalResults>, usize, usize)> =
            parallel(jobs.clone(), workers, &|(task, job, methods)| {
                campaign(&cache, size, args.seed, &genesis, task, job, methods)
            })?;
        let episodes_now: usize = ran.iter().map(|r| r.1).sum();
        let episodes: usize = ran.iter().map(|r| r.2).sum();
        outln!(
            "  campaigns run ({episodes_now} episodes now, {episodes} in all): {:.0} s since the start",
            started.elapsed().as_secs_f64()
        );

        // 3. The analysis, once per design, against the same neutral runs.
        let mut neutral = Vec::new();
        let mut by_lab: BTreeMap<(Design, usize), Vec<EvalResults>> = BTreeMap::new();
        for ((_, job, _), (results, _, _)) in jobs.iter().zip(ran) {
            match job {
                Job::Neutral => neutral.extend(results),
                Job::Lab(i, d) => by_lab.entry((*d, *i)).or_default().extend(results),
            }
        }
        let (simulations, added_labs) = size.power();
        let mut designs: Vec<(Design, Validity, rb2_protocol::export::Export)> = Vec::new();
        for design in Design::ALL {
            let mut spec = base.clone();
            spec.labs = LABS
                .iter()
                .enumerate()
                .map(|(i, (name, org, _))| SeededLab {
                    name: (*name).into(),
                    org: (*org).into(),
                    results: by_lab.remove(&(design, i)).unwrap_or_default(),
                })
                .collect();
            let input = ValidityInput {
                federation: spec,
                neutral: neutral.clone(),
                power: PowerSettings {
                    simulations,
                    added_labs: added_labs.clone(),
                    seed: args.seed,
                },
            };
            let export = rb2_store::seeded::federation(&input.federation)?;
            let validity = analyse_export(&input, &export)
                .with_context(|| format!("analysing the {} design", design.name()))?;
            designs.push((design, validity, export));
        }
        let facts = report::RunFacts {
            seconds: started.elapsed().as_secs_f64(),
            trained_now,
            episodes_now,
            episodes,
        };
        let meta = meta(&args, size, &train);
        let written = write_outputs(&out, &meta, &designs, &facts)?;
        if json {
            return crate::cmd::print_json(&serde_json::json!({
                "size": size.name(),
                "seed": args.seed,
                "written": written,
                "designs": designs.iter().map(|(d, v, _)| serde_json::json!({
                    "design": d.name(), "validity": v,
                })).collect::<Vec<_>>(),
            }));
        }
        for (design, v, _) in &designs {
            for t in &v.tasks {
                let tau =
                    |v: Option<f64>| v.map_or_else(|| "undefined".into(), |x| format!("{x:.3}"));
                outln!(
                    "  {} ({}): τ-b(true, board) {}; τ-b(true, lab raw) {}; {} of {} scoring methods shift ≥ 20 %; labs needed: {}",
                    t.task,
                    design.name(),
                    tau(t.tau_board_worth.value),
                    t.tau_labs
                        .iter()
                        .map(|(l, x)| format!("{l} {}", tau(x.value)))
                        .collect::<Vec<_>>()
                        .join(", "),
                    t.shifted_methods,
                    t.scoring_methods,
                    t.labs_needed.as_ref().map_or_else(
                        || "no figure".to_string(),
                        |l| format!(
                            "{} over {}: {}",
                            l.top,
                            l.runner_up,
                            l.labs_needed
                                .map_or_else(|| "not within the grid".into(), |n| n.to_string())
                        )
                    )
                );
            }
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

    /// The study's settings for the report and the JSON.
    fn meta(args: &ValidityArgs, size: Size, t: &Training) -> report::Meta {
        report::Meta {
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
                    profile_hash: LabProfile::named(profile)
                        .map(|p| p.hash_hex())
                        .unwrap_or_default(),
                })
                .collect(),
            neutral_profile_hash: LabProfile::neutral().hash_hex(),
            training: report::Training {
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
            },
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

    /// The task's data and methods, trained in `trainer`'s room (or found trained).
    fn train_task(
        cache: &Path,
        task: Task,
        trainer: Trainer,
        train: &Training,
        seed: u64,
        genesis: &rb2_protocol::body::Genesis,
    ) -> anyhow::Result<Methods> {
        let t = Instant::now();
        let profile = profile_of(trainer);
        let dir = match trainer {
            None => task.name().to_string(),
            Some(i) => format!("{task}-{}", LABS[i].0),
        };
        let suite = LabSuite {
            task,
            profile: LabProfile::named(profile)?,
            root: cache.join(format!("seed-{seed}")).join(train.key).join(dir),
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
            "  {task}, trained under {profile}: data and {} methods ready in {:.0} s",
            methods.len(),
            t.elapsed().as_secs_f64()
        );
        Ok(methods)
    }

    /// Plans (or finds planned) and runs one campaign. Returns the results, the episodes run
    /// now and in all.
    fn campaign(
        cache: &Path,
        size: Size,
        seed: u64,
        genesis: &rb2_protocol::body::Genesis,
        task: Task,
        job: Job,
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
        // Every campaign samples the test positions with the study's seed, so the labs run
        // the same instances (the room, and under `own` the room's training, is all that
        // differs between them) and the neutral runs cover those and more: the first
        // instances position by position are the same in both.
        let dir = cache.join(format!("seed-{seed}")).join(size.name());
        let (name, profile, protocol, file) = match job {
            Job::Lab(i, design) => {
                let (lab, _, profile) = LABS[i];
                let name = format!("{lab}-{task}");
                let file = dir.join(design.name()).join(format!("{name}.json"));
                (name, profile, genesis.protocol(task), file)
            }
            Job::Neutral => {
                let name = format!("neutral-{task}");
                let file = dir.join(format!("{name}.json"));
                (name, NEUTRAL, size.neutral_protocol(task), file)
            }
        };
        let plan = CampaignPlan::new(&protocol, &name, profile, seed, IMAGE, planned, None)?;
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
        let label = match job {
            Job::Neutral => name.clone(),
            Job::Lab(_, d) => format!("{name} ({})", d.name()),
        };
        outln!(
            "  {label}: {} trials ({} now) in {:.0} s; mean metric {}",
            st.total,
            st.done.saturating_sub(before),
            t.elapsed().as_secs_f64(),
            summary.join(", ")
        );
        Ok((results, st.done.saturating_sub(before), st.total))
    }

    /// Writes the JSON, the exports, the SVGs and the report; returns the files written.
    fn write_outputs(
        out: &Path,
        meta: &report::Meta,
        designs: &[(Design, Validity, rb2_protocol::export::Export)],
        facts: &report::RunFacts,
    ) -> anyhow::Result<Vec<PathBuf>> {
        let mut written = Vec::new();
        let mut write = |name: &str, bytes: &[u8]| -> anyhow::Result<()> {
            let path = out.join(name);
            rb2_store::fsutil::write_atomic(&path, bytes)
                .with_context(|| format!("writing {}", path.display()))?;
            written.push(path);
            Ok(())
        };
        let json = serde_json::json!({
            "meta": meta,
            "designs": designs.iter().map(|(d, v, _)| serde_json::json!({
                "design": d.name(),
                "export": format!("validity-{}.rb2", d.name()),
                "validity": v,
            })).collect::<Vec<_>>(),
        });
        write(
            "validity.json",
            format!("{}\n", serde_json::to_string_pretty(&json)?).as_bytes(),
        )?;
        let mut sections = Vec::new();
        for (design, validity, export) in designs {
            write(
                &format!("validity-{}.rb2", design.name()),
                &export.to_bytes(),
            )?;
            let plots = rb2_node::web::plots::study_plots(validity, design.name());
            for p in &plots.plots {
                write(&p.file_name(), &p.file_bytes())?;
            }
            sections.push((*design, validity, plots));
        }
        let md = report::markdown(meta, &sections, &report::RunLine::now(facts));
        write("validity.md", md.as_bytes())?;
        Ok(written)
    }
}
