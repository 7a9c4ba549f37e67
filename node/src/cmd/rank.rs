//! `rb2 rank ...`: RB2 rankings for researchers' own data.

use clap::Subcommand;

use super::{rank_global, rank_local};

#[derive(Debug, Subcommand)]
pub enum RankCommand {
    /// Local rankings per (lab, task, campaign) from a trials CSV (Tukey-Kramer HSD).
    Local(rank_local::RankLocalArgs),
    /// Global rankings per task and overall from local rankings (Plackett-Luce).
    Global(rank_global::RankGlobalArgs),
}

pub fn run(cmd: RankCommand) -> anyhow::Result<()> {
    match cmd {
        RankCommand::Local(args) => rank_local::run(args),
        RankCommand::Global(args) => rank_global::run(args),
    }
}
