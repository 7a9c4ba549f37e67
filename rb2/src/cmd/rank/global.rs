//! `rb2 rank global`: global rankings per task and over all tasks from local rankings
//! (the JSON that `rb2 rank local --json` prints), with a seeded lab-cluster bootstrap.

use std::path::PathBuf;

use anyhow::Context;
use clap::Args;
use rand::SeedableRng;
use rb2_ranker::global::{
    ChaCha8Rng, GlobalOptions, GlobalRanking, GlobalReport, Npseudo, global_rankings,
};
use rb2_ranker::local::LocalRanking;
use serde::Deserialize;

#[derive(Debug, Args)]
pub struct RankGlobalArgs {
    /// JSON file `{"local_rankings": [...]}`.
    #[arg(long)]
    pub local: PathBuf,
    /// Set from the global `--json`.
    #[arg(skip)]
    pub json: bool,
    /// Seed of the bootstrap RNG (ChaCha8).
    #[arg(long, default_value_t = 0)]
    pub seed: u64,
    /// Number of lab-cluster bootstrap replicates.
    #[arg(long, default_value_t = 200)]
    pub bootstrap: usize,
    /// Family-wise level of the rank tests and the bootstrap interval.
    #[arg(long, default_value_t = 0.05)]
    pub alpha: f64,
    /// Fixed pseudo-ranking weight (default: 0 if the network is strongly connected, else 0.5).
    #[arg(long)]
    pub npseudo: Option<f64>,
}

#[derive(Debug, Deserialize)]
struct LocalFile {
    local_rankings: Vec<LocalRanking>,
}

pub fn run(mut args: RankGlobalArgs, json: bool) -> anyhow::Result<()> {
    args.json |= json;
    let text = std::fs::read_to_string(&args.local)
        .with_context(|| format!("reading {}", args.local.display()))?;
    let file: LocalFile = serde_json::from_str(&text).with_context(|| {
        format!(
            "parsing {} (want {{\"local_rankings\": [...]}})",
            args.local.display()
        )
    })?;
    let opts = GlobalOptions {
        alpha: args.alpha,
        npseudo: args.npseudo.map_or(Npseudo::Auto, Npseudo::Fixed),
        bootstrap: args.bootstrap,
    };
    let mut rng = ChaCha8Rng::seed_from_u64(args.seed);
    let report = global_rankings(&file.local_rankings, &opts, &mut rng)?;
    if args.json {
        crate::cmd::print_json(&report)?;
    } else {
        out!("{}", tables(&report));
    }
    Ok(())
}

fn tables(report: &GlobalReport) -> String {
    let mut out = String::new();
    for r in report.tasks.iter().chain(std::iter::once(&report.overall)) {
        out.push_str(&table(r, report.alpha));
        out.push('\n');
    }
    out
}

fn opt(x: Option<f64>) -> String {
    x.map_or("-".to_string(), |v| format!("{v:.3}"))
}

fn table(r: &GlobalRanking, alpha: f64) -> String {
    let title = if r.scope == "all" {
        "All tasks".to_string()
    } else {
        format!("Task {}", r.scope)
    };
    let mut s = format!(
        "{title}: {} local rankings, labs {}, npseudo {}{}\n",
        r.n_local_rankings,
        r.labs.join(", "),
        r.npseudo,
        if r.standard_errors {
            ""
        } else {
            " (information singular: no SEs, no rank tests)"
        }
    );
    let width = r
        .entries
        .iter()
        .map(|e| e.method.len())
        .max()
        .unwrap_or(6)
        .max(6);
    let ci = format!("rank {:.0}% CI", 100.0 * (1.0 - alpha));
    s.push_str(&format!(
        "{:>4}  {:<width$}  {:>9}  {:>7}  {:>8}  {:>8}  {ci}\n",
        "rank", "method", "log-worth", "SE", "quasi-SE", "worth"
    ));
    for e in &r.entries {
        let interval = match (e.rank_lower, e.rank_upper) {
            (Some(a), Some(b)) => format!("[{a}, {b}]"),
            _ => "-".to_string(),
        };
        s.push_str(&format!(
            "{:>4}  {:<width$}  {:>9.3}  {:>7}  {:>8}  {:>8.4}  {interval}\n",
            e.rank,
            e.method,
            e.log_worth,
            opt(e.log_worth_se),
            opt(e.quasi_se),
            e.worth
        ));
    }
    if r.bootstrap_replicates > 0 {
        s.push_str(&format!(
            "bootstrap: {} lab-cluster replicates ({} failed fits)\n",
            r.bootstrap_replicates, r.bootstrap_failed
        ));
    }
    s
}
