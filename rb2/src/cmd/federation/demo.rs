//! `rb2 demo`: a whole federation on this machine, in one command, every number on its board
//! from simulator episodes.
//!
//! Three labs (the simulator under three lab profiles: lighting, camera and robot offsets
//! differ) found a *demo federation*: its genesis declares the `tiny` baseline recipe and a
//! reduced, clearly labelled test set on two tasks (pouring and zipping), because RB2's full
//! test sets times six methods times three labs are thousands of episodes. Each lab then
//! does what an RB2 lab does, with the same library code as `rb2 campaign`:
//!
//! 1. collects its own expert demos, pose pairs, noisy demos and random interaction on its
//!    own simulated robot, and trains the five baselines on them;
//! 2. trains the new method, BC-Open at the `cpu` recipe (a bigger encoder on the 64×48
//!    frames): lab1 proposes it, lab2 and lab3 retrain it with their own data and re-run it,
//!    as verifiers do;
//! 3. runs a campaign per task (every method on the test set, in a seeded interleaved order,
//!    journaled) and signs each method's results through its node.
//!
//! Lab1 signs first, so the new method is on the board as *pending*; the other two labs'
//! re-runs then verify it (pending → verified; state of the art only if its numbers are the
//! best). Finally every node must derive the same board digest, and an offline reproduction
//! of an export must give it too. `--full` uses RB2's protocol and the paper-scale data with
//! the `cpu` baselines and BC-Open at the `rb2` recipe (hours on two cores); `--quick` is the
//! CI smoke run (a handful of demos and test instances).

use std::path::PathBuf;
#[cfg(feature = "torch")]
use std::{
    path::Path,
    time::{Duration, Instant},
};

#[cfg(feature = "torch")]
use anyhow::Context;
use anyhow::bail;
#[cfg(feature = "torch")]
use rb2_protocol::body::ReducedTestSet;
use rb2_protocol::task::Task;

#[cfg(feature = "torch")]
use crate::cmd::federation::dev::{DevFederationArgs, create, use_free_ports};

#[derive(Debug, clap::Args)]
pub struct DemoArgs {
    /// Number of labs (lab1 proposes the new method; every other lab re-runs it).
    #[arg(long, default_value_t = 3)]
    pub labs: u16,
    /// Where to create the federation (default: a new directory under the system temp dir).
    #[arg(long)]
    pub dir: Option<PathBuf>,
    /// Keep the nodes running (and their HTML leaderboards served) until Ctrl-C.
    #[arg(long)]
    pub serve: bool,
    /// RB2's full protocol and data budgets (the `cpu` baselines, BC-Open at the `rb2`
    /// recipe as the new method, 160×120 frames): many hours on two cores.
    #[arg(long, conflicts_with = "quick")]
    pub full: bool,
    /// A smoke run for CI: three demos per task and four test instances.
    #[arg(long)]
    pub quick: bool,
    /// Parallel training and campaign jobs (default: 2, or 1 on a single core).
    #[arg(long)]
    pub jobs: Option<usize>,
}

/// The two tasks every lab runs.
pub const DEMO_TASKS: [Task; 2] = [Task::Pouring, Task::Zipping];

pub fn run(args: DemoArgs) -> anyhow::Result<()> {
    crate::logging::init();
    if args.labs < 2 {
        bail!("the demo needs at least 2 labs (one proposes, another re-runs)");
    }
    #[cfg(feature = "torch")]
    {
        real::run(args)
    }
    #[cfg(not(feature = "torch"))]
    {
        bail!("rb2 demo trains the baselines: this rb2 was built without the `torch` feature")
    }
}

#[cfg(feature = "torch")]
/// How big the demo is.
#[derive(Debug, Clone)]
pub struct Scale {
    /// The genesis baselines' recipe.
    pub baselines: rb2_baselines::Preset,
    /// The recipe of the new method (BC-Open at another recipe).
    pub variant: rb2_baselines::Preset,
    /// Camera (width, height) the data and the campaigns use; each recipe resizes it.
    pub image: (u32, u32),
    pub demos: Option<usize>,
    pub pose_pairs: u32,
    pub noise: Vec<f64>,
    pub random_episodes: usize,
    /// The demo federation's reduced test sets (empty: RB2's full protocol).
    pub reduced: Vec<ReducedTestSet>,
}

#[cfg(feature = "torch")]
impl Scale {
    pub fn of(args: &DemoArgs) -> Scale {
        let reduced = |pouring: u32, zipping: u32| {
            vec![
                ReducedTestSet {
                    task: Task::Pouring,
                    test_instances: pouring,
                },
                ReducedTestSet {
                    task: Task::Zipping,
                    test_instances: zipping,
                },
            ]
        };
        if args.full {
            Scale {
                baselines: rb2_baselines::Preset::Cpu,
                variant: rb2_baselines::Preset::Rb2,
                image: (160, 120),
                demos: None,
                pose_pairs: 1200,
                noise: vec![0.02, 0.05],
                random_episodes: 30,
                reduced: Vec::new(),
            }
        } else if args.quick {
            Scale {
                baselines: rb2_baselines::Preset::Tiny,
                variant: rb2_baselines::Preset::Cpu,
                image: (64, 48),
                demos: Some(3),
                pose_pairs: 30,
                noise: vec![0.05],
                random_episodes: 2,
                reduced: reduced(4, 4),
            }
        } else {
            Scale {
                baselines: rb2_baselines::Preset::Tiny,
                variant: rb2_baselines::Preset::Cpu,
                image: (64, 48),
                demos: Some(15),
                pose_pairs: 200,
                noise: vec![0.02, 0.05],
                random_episodes: 5,
                // Every cup at one test position; every lunchbox at one.
                reduced: reduced(15, 9),
            }
        }
    }
}

#[cfg(feature = "torch")]
/// The simulator profile of lab `i` (0-based): the three built-in labs, then random ones.
pub fn lab_profile(i: usize) -> String {
    match i {
        0 => "lab-a".into(),
        1 => "lab-b".into(),
        2 => "lab-c".into(),
        _ => format!("random:{i}"),
    }
}

#[cfg(feature = "torch")]
/// Creates the demo federation under `dir` on free loopback ports.
pub fn federation(
    dir: &Path,
    labs: u16,
    scale: &Scale,
) -> anyhow::Result<Vec<rb2_store::lab::LabDir>> {
    let mut args = DevFederationArgs::local(labs, dir.to_path_buf(), 500);
    args.baseline_preset = scale.baselines.name().parse().map_err(anyhow::Error::msg)?;
    args.rules.reduced_test_sets = scale.reduced.clone();
    let created = create(&args)?;
    // Free ports, so the demo runs beside anything else on this machine.
    use_free_ports(&created, true)
}

#[cfg(feature = "torch")]
/// Runs `jobs` on `workers` threads, in order of submission; the first error stops the rest.
pub fn parallel<T: Send, R: Send>(
    jobs: Vec<T>,
    workers: usize,
    work: &(dyn Fn(T) -> anyhow::Result<R> + Sync),
) -> anyhow::Result<Vec<R>> {
    let n = jobs.len();
    let queue = std::sync::Mutex::new(jobs.into_iter().enumerate());
    let results = std::sync::Mutex::new(Vec::with_capacity(n));
    let failed = std::sync::atomic::AtomicBool::new(false);
    std::thread::scope(|s| {
        for _ in 0..workers.max(1) {
            s.spawn(|| {
                loop {
                    if failed.load(std::sync::atomic::Ordering::SeqCst) {
                        return;
                    }
                    let next = queue.lock().unwrap_or_else(|e| e.into_inner()).next();
                    let Some((k, job)) = next else { return };
                    let r = work(job);
                    if r.is_err() {
                        failed.store(true, std::sync::atomic::Ordering::SeqCst);
                    }
                    results
                        .lock()
                        .unwrap_or_else(|e| e.into_inner())
                        .push((k, r));
                }
            });
        }
    });
    let mut results = results.into_inner().unwrap_or_else(|e| e.into_inner());
    results.sort_by_key(|(k, _)| *k);
    results.into_iter().map(|(_, r)| r).collect()
}

#[cfg(feature = "torch")]
mod real {
    use super::*;
    use std::sync::Arc;

    use rb2_node::daemon::NodeHandle;
    use rb2_protocol::ids::MethodId;
    use rb2_protocol::results::EvalResults;
    use rb2_ranker::board::{Board, MethodState};
    use rb2_robot::lab_campaign::plan::CampaignPlan;
    use rb2_store::lab::LabDir;

    use crate::cmd::sim::campaign::{LabSuite, finished_results, plan_methods, run_plan};

    /// One lab's methods for one task: `(name, --policy)`.
    type Methods = Vec<(String, String)>;

    pub fn run(args: DemoArgs) -> anyhow::Result<()> {
        let started = Instant::now();
        let scale = Scale::of(&args);
        let dir = match &args.dir {
            Some(d) => d.clone(),
            None => std::env::temp_dir().join(format!("rb2-demo-{}", rb2_store::clock::now_ms())),
        };
        let labs = federation(&dir, args.labs, &scale)?;
        let genesis_rec = rb2_store::lab::read_record(&labs[0].genesis())?;
        let rb2_protocol::body::Body::Genesis(genesis) = genesis_rec.body().clone() else {
            bail!("{} is not a genesis record", labs[0].genesis().display());
        };
        let workers = args
            .jobs
            .unwrap_or_else(|| std::thread::available_parallelism().map_or(1, |n| n.get().min(2)));
        outln!(
            "rb2 demo: {} labs in {}, {} baselines, test sets: {}",
            labs.len(),
            dir.display(),
            scale.baselines.name(),
            test_sets(&genesis)
        );

        // 1. Data and training: each lab on its own simulated robot.
        let jobs: Vec<(usize, Task)> = (0..labs.len())
            .flat_map(|i| DEMO_TASKS.map(|t| (i, t)))
            .collect();
        let trained: Vec<Methods> = parallel(jobs.clone(), workers, &|(i, task)| {
            train(&labs[i], i, task, &scale, &genesis)
        })?;
        let new_method = trained
            .first()
            .and_then(|m| m.last())
            .map(|(n, _)| n.clone())
            .context("nothing trained")?;
        outln!(
            "  trained: {:.0} s since the start",
            started.elapsed().as_secs_f64()
        );

        // 2. Campaigns: every method on the federation's test set, journaled.
        let campaign_jobs: Vec<(usize, Task, Methods)> = jobs
            .iter()
            .zip(trained)
            .map(|((i, t), m)| (*i, *t, m))
            .collect();
        let results: Vec<Vec<EvalResults>> =
            parallel(campaign_jobs, workers, &|(i, task, methods)| {
                campaign(&labs[i], i, task, &scale, &genesis, methods)
            })?;
        outln!(
            "  campaigns run: {:.0} s since the start",
            started.elapsed().as_secs_f64()
        );

        // 3. Sign and gossip: the proposer first, then the re-runs.
        let rt = tokio::runtime::Builder::new_multi_thread()
            .enable_all()
            .build()?;
        rt.block_on(async move {
            let mut nodes = Vec::new();
            for d in &labs {
                nodes.push(NodeHandle::start(d, &d.load_config()?).await?);
            }
            let by_lab: Vec<Vec<EvalResults>> = (0..labs.len())
                .map(|i| {
                    jobs.iter()
                        .zip(&results)
                        .filter(|((l, _), _)| *l == i)
                        .flat_map(|(_, r)| r.iter().cloned())
                        .collect()
                })
                .collect();
            let mut total = nodes.len() as u64;
            total += sign(&nodes[0], &by_lab[0]).await?;
            let board = converged(&nodes, total).await?;
            let m = method_id(&board, &new_method)?;
            outln!(
                "  lab1 proposed {new_method}: {} on the board",
                state_of(&board, &m)
            );
            for (node, results) in nodes.iter().zip(&by_lab).skip(1) {
                total += sign(node, results).await?;
            }
            let board = converged(&nodes, total).await?;
            out!("{}", rb2_node::web::render_text(&board));
            outln!();
            outln!(
                "  after {} re-runs, {new_method} is {}{}",
                labs.len() - 1,
                state_of(&board, &m),
                sota(&board, &m)
            );
            for (i, n) in nodes.iter().enumerate() {
                outln!(
                    "  lab{} board digest {}  http://{}/",
                    i + 1,
                    n.shared
                        .board
                        .read()
                        .map(|b| b.digest.clone())
                        .unwrap_or_default(),
                    n.http_addr().map(|a| a.to_string()).unwrap_or_default()
                );
            }
            outln!("  every node derived the same board");
            let digest = nodes[0]
                .shared
                .board
                .read()
                .map_err(|_| anyhow::anyhow!("poisoned"))?
                .digest
                .clone();
            reproduce(&nodes[0], &dir, &digest)?;
            outln!(
                "rb2 demo: done in {:.0} s ({} records, every number from simulator episodes)",
                started.elapsed().as_secs_f64(),
                total
            );
            if args.serve {
                outln!("serving the leaderboards; Ctrl-C to stop");
                tokio::signal::ctrl_c()
                    .await
                    .context("waiting for Ctrl-C")?;
            }
            for n in nodes {
                n.shutdown().await;
            }
            Ok(())
        })
    }

    fn test_sets(genesis: &rb2_protocol::body::Genesis) -> String {
        DEMO_TASKS
            .iter()
            .map(|t| {
                let p = genesis.protocol(*t);
                match p.reduced_test_set {
                    Some(n) => format!("{t} {n} (reduced)"),
                    None => format!("{t} {} (RB2's)", p.test_trials()),
                }
            })
            .collect::<Vec<_>>()
            .join(", ")
    }

    /// Lab `i`'s data, its five baselines and its own training of the new method.
    fn train(
        lab: &LabDir,
        i: usize,
        task: Task,
        scale: &Scale,
        genesis: &rb2_protocol::body::Genesis,
    ) -> anyhow::Result<Methods> {
        let t = Instant::now();
        let suite = LabSuite {
            task,
            profile: crate::cmd::sim::load_profile(&lab_profile(i))?,
            root: lab.0.join("baselines").join(task.name()),
            image: scale.image,
            data: rb2_baselines::suite::SuiteData {
                demos: scale.demos,
                pose_pairs: scale.pose_pairs,
                noise: scale.noise.clone(),
                random_episodes: scale.random_episodes,
            },
            device: rb2_baselines::DeviceChoice::Auto,
            seed: i as u64,
        };
        suite.collect(&mut |_| {})?;
        let data_s = t.elapsed().as_secs_f64();
        let mut methods: Methods = suite
            .train_baselines(scale.baselines, genesis, &mut |_, _| {})?
            .into_iter()
            .map(|(n, p, _)| (n, p))
            .collect();
        let (name, spec, variant_s) = suite.train_variant(
            rb2_baselines::Method::BcOpen,
            scale.variant,
            genesis,
            &mut |_, _| {},
        )?;
        outln!(
            "  lab{} {task}: data {data_s:.0} s, five baselines {:.0} s, {name} {variant_s:.0} s",
            i + 1,
            t.elapsed().as_secs_f64() - data_s - variant_s
        );
        methods.push((name, spec));
        Ok(methods)
    }

    /// Plans and runs lab `i`'s campaign on `task`; returns each method's results.
    fn campaign(
        lab: &LabDir,
        i: usize,
        task: Task,
        scale: &Scale,
        genesis: &rb2_protocol::body::Genesis,
        methods: Methods,
    ) -> anyhow::Result<Vec<EvalResults>> {
        let t = Instant::now();
        let (w, h) = scale.image;
        let planned = plan_methods(
            methods,
            task,
            "auto",
            (h, w),
            genesis,
            env!("CARGO_PKG_VERSION"),
        )?;
        let name = format!("lab{}-{task}", i + 1);
        let plan = CampaignPlan::new(
            &genesis.protocol(task),
            &name,
            &lab_profile(i),
            i as u64,
            scale.image,
            planned,
            None,
        )?;
        let file = lab.0.join("campaigns").join(format!("{name}.json"));
        if let Some(parent) = file.parent() {
            std::fs::create_dir_all(parent)?;
        }
        rb2_store::fsutil::write_atomic(&file, plan.to_json().as_bytes())?;
        run_plan(&plan, &file, "auto", &mut |_, _, _, _| {})?;
        let results = finished_results(&plan, &file)?;
        let summary: Vec<String> = results
            .iter()
            .map(|r| format!("{} {:.2}", r.method.name, r.success_rate()))
            .collect();
        outln!(
            "  lab{} {task}: {} trials in {:.0} s; success {}",
            i + 1,
            plan.schedule.len(),
            t.elapsed().as_secs_f64(),
            summary.join(", ")
        );
        Ok(results)
    }

    /// Signs each results file through `node`, as `rb2 campaign submit` does; returns the
    /// number of records appended.
    async fn sign(node: &NodeHandle, results: &[EvalResults]) -> anyhow::Result<u64> {
        let mut n = 0;
        for r in results {
            let bodies = {
                let st = node
                    .shared
                    .state
                    .lock()
                    .map_err(|_| anyhow::anyhow!("poisoned"))?;
                rb2_store::submit::bodies_for(r, &st.ledger)
                    .with_context(|| format!("submitting {}", r.method.name))?
            };
            n += node.author(bodies).await?.len() as u64;
        }
        Ok(n)
    }

    /// Waits until every node's board covers `total` records and all digests agree.
    async fn converged(nodes: &[NodeHandle], total: u64) -> anyhow::Result<Arc<Board>> {
        let view = |n: &NodeHandle| {
            n.shared
                .board
                .read()
                .map(|b| {
                    (
                        b.digest.clone(),
                        b.board.as_ref().map_or(0, |b| b.counts.records),
                    )
                })
                .unwrap_or_default()
        };
        // Every node holds every record once its board counts them all, and the digests agree.
        let t = Instant::now();
        loop {
            let first = view(&nodes[0]);
            if first.1 == total && nodes.iter().all(|n| view(n) == first) {
                break;
            }
            if t.elapsed() > Duration::from_secs(60) {
                bail!("the boards did not converge on {total} records within 60 s");
            }
            tokio::time::sleep(Duration::from_millis(50)).await;
        }
        nodes[0]
            .shared
            .board
            .read()
            .map_err(|_| anyhow::anyhow!("poisoned"))?
            .board
            .clone()
            .context("no board")
    }

    fn method_id(board: &Board, name: &str) -> anyhow::Result<MethodId> {
        board
            .methods
            .iter()
            .find(|m| m.name == name)
            .map(|m| m.method)
            .with_context(|| format!("{name} is not registered on the board"))
    }

    fn state_of(board: &Board, m: &MethodId) -> &'static str {
        board.method(m).map_or("absent", |s| match s.state {
            MethodState::Pending => "pending",
            MethodState::Verified => "verified",
            MethodState::AwaitingSecondLab => "awaiting a second lab",
            MethodState::Baseline => "a baseline",
        })
    }

    /// ", the state of the art" when `m` holds rank 1 of the overall ranking alone.
    fn sota(board: &Board, m: &MethodId) -> String {
        let Some(r) = &board.overall.ranking else {
            return "; no overall ranking yet".into();
        };
        let Some(row) = r.entries.iter().find(|e| &e.method == m) else {
            return "; not on the overall ranking".into();
        };
        let firsts = r.entries.iter().filter(|e| e.rank == 1).count();
        match (row.rank, firsts) {
            (1, 1) => ", the new state of the art (rank 1 overall)".into(),
            (1, n) => format!(", ranked 1 overall, tied with {} other(s)", n - 1),
            (k, _) => format!(", ranked {k} overall: not the state of the art"),
        }
    }

    /// Exports `node`'s log and reproduces its board offline from the file.
    fn reproduce(node: &NodeHandle, dir: &Path, digest: &str) -> anyhow::Result<()> {
        let export = {
            let st = node
                .shared
                .state
                .lock()
                .map_err(|_| anyhow::anyhow!("poisoned"))?;
            rb2_store::export::snapshot(&node.shared.store, &st.ledger)?
        };
        let path = dir.join("export.rb2");
        rb2_store::fsutil::write_atomic(&path, &export.to_bytes())?;
        let (_, reproduced) = rb2_store::export::reproduce(
            &rb2_protocol::export::Export::from_bytes(&std::fs::read(&path)?)?,
        )?;
        if reproduced.digest != digest {
            bail!(
                "offline reproduction gave {} instead of {digest}",
                reproduced.digest
            );
        }
        outln!(
            "  offline reproduction of {} gives the same digest: {}",
            path.display(),
            reproduced.digest
        );
        Ok(())
    }
}
