//! `rb2 fault-sweep`: the deterministic simulation of sync (`rb2_node::sim`) over a range of
//! seeds, each a fault schedule (losses, duplicates, delays, partitions, crashes, an
//! equivocating lab); prints every failing seed with the command that replays it.

use std::path::PathBuf;
use std::time::Instant;

use anyhow::Context;
use clap::Args;
use rb2_node::sim::{Outcome, replay_command, run};

#[derive(Debug, Args)]
pub struct FaultSweepArgs {
    /// How many seeds to run.
    #[arg(long, default_value_t = 100)]
    pub seeds: u64,
    /// The first seed.
    #[arg(long, default_value_t = 0)]
    pub from: u64,
    /// Run this one seed only and print what it did (a failure's replay).
    #[arg(long, conflicts_with_all = ["seeds", "from"])]
    pub seed: Option<u64>,
    /// Where the nodes' temporary stores go (default: the system's temporary directory).
    #[arg(long)]
    pub dir: Option<PathBuf>,
    /// Seeds run at once (default: the number of cores).
    #[arg(long)]
    pub jobs: Option<usize>,
}

fn line(o: &Outcome) -> String {
    format!(
        "seed {}: {} nodes, {} records, {} crashes, {} partitions, equivocation {}, \
         {} delivered / {} lost, agreed {:.0}s after the last heal, budget peak {}‰",
        o.seed,
        o.nodes,
        o.records,
        o.crashes,
        o.partitions,
        if o.equivocation { "yes" } else { "no" },
        o.delivered,
        o.lost,
        o.settle_s,
        o.budget_peak_permille,
    )
}

pub fn run_cmd(args: FaultSweepArgs, json: bool) -> anyhow::Result<()> {
    let dir = args.dir.unwrap_or_else(std::env::temp_dir);
    std::fs::create_dir_all(&dir).with_context(|| format!("creating {}", dir.display()))?;
    let seeds: Vec<u64> = match args.seed {
        Some(s) => vec![s],
        None => (args.from..args.from.saturating_add(args.seeds)).collect(),
    };
    let jobs = args
        .jobs
        .unwrap_or_else(|| std::thread::available_parallelism().map_or(1, |n| n.get()))
        .clamp(1, seeds.len().max(1));
    let started = Instant::now();
    let next = std::sync::atomic::AtomicUsize::new(0);
    let mut outcomes: Vec<Outcome> = std::thread::scope(|s| {
        let workers: Vec<_> = (0..jobs)
            .map(|_| {
                s.spawn(|| {
                    let mut mine = Vec::new();
                    loop {
                        let i = next.fetch_add(1, std::sync::atomic::Ordering::Relaxed);
                        let Some(seed) = seeds.get(i) else { break };
                        let o = run(*seed, &dir);
                        if !o.passed() {
                            eprintln!(
                                "seed {seed} FAILED: {}\n  replay: {}",
                                o.failures.join("; "),
                                replay_command(*seed)
                            );
                        }
                        mine.push(o);
                    }
                    mine
                })
            })
            .collect();
        workers
            .into_iter()
            .flat_map(|w| w.join().unwrap_or_default())
            .collect()
    });
    outcomes.sort_by_key(|o| o.seed);
    let secs = started.elapsed().as_secs_f64();
    let passed = outcomes.iter().filter(|o| o.passed()).count();
    if json {
        outln!(
            "{}",
            serde_json::json!({
                "seeds": outcomes.len(),
                "passed": passed,
                "seconds": secs,
                "outcomes": outcomes,
            })
        );
    } else {
        if args.seed.is_some() {
            for o in &outcomes {
                outln!("{}", line(o));
                for f in &o.failures {
                    outln!("  FAILED: {f}");
                }
                outln!("  trace {:016x}", o.trace);
            }
        }
        for o in outcomes.iter().filter(|o| !o.passed()) {
            outln!("FAILED seed {}: {}", o.seed, o.failures.join("; "));
            outln!("  replay: {}", replay_command(o.seed));
        }
        let equivocations = outcomes.iter().filter(|o| o.equivocation).count();
        let crashes: usize = outcomes.iter().map(|o| o.crashes).sum();
        let partitions: usize = outcomes.iter().map(|o| o.partitions).sum();
        let worst = outcomes.iter().map(|o| o.settle_s).fold(0.0, f64::max);
        outln!(
            "{passed} of {} seeds converged and passed every check in {secs:.1}s on {jobs} \
             threads ({equivocations} with an equivocating lab, {crashes} crashes, \
             {partitions} partitions; slowest agreement {worst:.0}s of virtual time after the \
             last heal)",
            outcomes.len()
        );
    }
    if passed == outcomes.len() {
        Ok(())
    } else {
        anyhow::bail!(
            "{} of {} seeds failed",
            outcomes.len() - passed,
            outcomes.len()
        )
    }
}
