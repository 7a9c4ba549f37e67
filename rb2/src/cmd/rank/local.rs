//! `rb2 rank local`: RB2 local rankings (Tukey-Kramer HSD, rank = 1 + the number of methods
//! significantly better) for a researcher's own trials CSV, one per (lab, task, campaign).
//! `--json` prints `{"local_rankings": [...]}`, exactly what `rb2 rank global --local` reads.

use std::fmt::Write as _;
use std::path::PathBuf;

use anyhow::Context;
use clap::Args;
use rb2_ranker::local::{DEFAULT_ALPHA, LocalRanking, MethodTrials, local_ranking};
use serde::Serialize;

#[derive(Debug, Args)]
pub struct RankLocalArgs {
    /// CSV with header columns lab,task,method,split,metric (optional campaign); only
    /// split = test rows are ranked.
    #[arg(long)]
    pub trials: PathBuf,
    /// Set from the global `--json`.
    #[arg(skip)]
    pub json: bool,
    /// Family-wise significance level of the HSD comparisons.
    #[arg(long, default_value_t = DEFAULT_ALPHA)]
    pub alpha: f64,
}

#[derive(Debug, Serialize)]
struct LocalFile<'a> {
    local_rankings: &'a [LocalRanking],
}

/// All local rankings of a trials CSV text, in (lab, task, campaign) order.
pub fn rank_csv(text: &str, alpha: f64) -> anyhow::Result<Vec<LocalRanking>> {
    let trials = rb2_store::trials_csv::parse(text)?;
    trials
        .iter()
        .map(|((lab, task, campaign), methods)| {
            let methods: Vec<MethodTrials> = methods
                .iter()
                .map(|(m, v)| MethodTrials::new(m.clone(), v.clone()))
                .collect();
            local_ranking(lab, task, campaign, &methods, alpha).with_context(|| {
                format!("local ranking of lab {lab:?}, task {task:?}, campaign {campaign:?}")
            })
        })
        .collect()
}

/// Aligned plain-text tables, one per local ranking.
pub fn render_tables(rankings: &[LocalRanking]) -> String {
    let mut out = String::new();
    for (i, r) in rankings.iter().enumerate() {
        if i > 0 {
            out.push('\n');
        }
        let level = format!("{:.4}", 100.0 * (1.0 - r.alpha));
        let level = level.trim_end_matches('0').trim_end_matches('.');
        let _ = writeln!(
            out,
            "lab {}  task {}  campaign {}  (Tukey-Kramer HSD, alpha {})",
            r.lab, r.task, r.campaign, r.alpha
        );
        let ci_head = format!("{level}% CI");
        let rows: Vec<[String; 6]> = r
            .entries
            .iter()
            .map(|e| {
                [
                    e.rank.to_string(),
                    e.method.clone(),
                    e.n.to_string(),
                    format!("{:.4}", e.mean),
                    format!("[{:.4}, {:.4}]", e.ci_lower, e.ci_upper),
                    e.letters.clone(),
                ]
            })
            .collect();
        let head = ["rank", "method", "n", "mean", ci_head.as_str(), "letters"];
        let mut widths: Vec<usize> = head.iter().map(|h| h.chars().count()).collect();
        for row in &rows {
            for (w, cell) in widths.iter_mut().zip(row) {
                *w = (*w).max(cell.chars().count());
            }
        }
        let line = |cells: Vec<&str>| -> String {
            let mut s = String::new();
            for (j, (cell, w)) in cells.iter().zip(&widths).enumerate() {
                let pad = w - cell.chars().count();
                // Numbers right-aligned, text left-aligned.
                if matches!(j, 0 | 2 | 3) {
                    s.push_str(&" ".repeat(pad));
                    s.push_str(cell);
                } else {
                    s.push_str(cell);
                    s.push_str(&" ".repeat(pad));
                }
                s.push_str("  ");
            }
            s.trim_end().to_string()
        };
        let _ = writeln!(out, "{}", line(head.to_vec()));
        for row in &rows {
            let _ = writeln!(out, "{}", line(row.iter().map(String::as_str).collect()));
        }
    }
    out
}

pub fn run(mut args: RankLocalArgs, json: bool) -> anyhow::Result<()> {
    args.json |= json;
    let text = std::fs::read_to_string(&args.trials)
        .with_context(|| format!("reading {}", args.trials.display()))?;
    let rankings =
        rank_csv(&text, args.alpha).with_context(|| format!("in {}", args.trials.display()))?;
    if args.json {
        let file = LocalFile {
            local_rankings: &rankings,
        };
        crate::cmd::print_json(&file)?;
    } else {
        out!("{}", render_tables(&rankings));
    }
    Ok(())
}
