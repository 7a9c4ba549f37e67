//! `rb2 plot LOG --out DIR [--task T]`: the board's plots as SVG files, from an export
//! verified as `rb2 reproduce` verifies it (`rb2_node::web::plots`, the same drawings the
//! leaderboard page inlines, byte for byte).

use std::path::PathBuf;

use anyhow::{Context, bail};
use clap::Args;
use rb2_protocol::task::Task;

#[derive(Debug, Args)]
#[command(
    after_help = "Files written (T is a task: pouring, scooping, zipping, insertion):
  ranks-overall.svg, ranks-T.svg   global ranks: each ranked method's rank (1 + methods
                                   significantly better) with its bootstrap interval and,
                                   from ranking version 3, its position by worth with its
                                   bootstrap interval
  wins-overall.svg, wins-T.svg     the Plackett-Luce win-probability matrix,
                                   P(row beats column) = w_row / (w_row + w_column)
  metrics-T.svg                    per lab and campaign, each method's distribution of
                                   counted test-trial metrics (histogram, mean, interval)
  agreement-T.svg                  each lab's local rank of each method against its
                                   global rank on T
A plot that cannot be drawn (no global ranking on a task yet) is listed with the reason.
The leaderboard page of a node shows the same plots."
)]
pub struct PlotArgs {
    /// An export file (`rb2 export`, `rb2 sync`).
    pub file: PathBuf,
    /// The folder to write the SVG files to (created if missing; files of the same names
    /// are replaced).
    #[arg(long)]
    pub out: PathBuf,
    /// Only this task's plots (its ranks, wins, metrics and agreement).
    #[arg(long)]
    pub task: Option<Task>,
}

pub fn run(args: PlotArgs, json: bool) -> anyhow::Result<()> {
    let r = super::export::reproduce_with_board(&args.file)?;
    let (derived, board) = (&r.derived, &*r.board);
    if let Some(t) = args.task
        && board.task(t).is_none()
    {
        bail!("the board has no counted results on {t}");
    }
    let set = rb2_node::web::plots::plots(board, derived.samples.as_deref(), args.task);
    std::fs::create_dir_all(&args.out)
        .with_context(|| format!("creating {}", args.out.display()))?;
    let mut written = Vec::new();
    for p in &set.plots {
        let path = args.out.join(p.file_name());
        std::fs::write(&path, p.file_bytes())
            .with_context(|| format!("writing {}", path.display()))?;
        written.push(path);
    }
    if json {
        return crate::cmd::print_json(&serde_json::json!({
            "digest": derived.digest,
            "written": written,
            "missing": set.missing.iter().map(|(name, why)| {
                serde_json::json!({"name": name, "why": why})
            }).collect::<Vec<_>>(),
        }));
    }
    outln!("board digest {}; {} plots", derived.digest, written.len());
    for w in &written {
        outln!("  wrote {}", w.display());
    }
    for (name, why) in &set.missing {
        outln!("  no {name}.svg: {why}");
    }
    Ok(())
}
