//! `rb2 rank ...`: RB2 rankings for researchers' own data.

use clap::Subcommand;

pub mod global;
pub mod local;

#[derive(Debug, Subcommand)]
pub enum RankCommand {
    /// Local rankings per (lab, task, campaign) from a trials CSV (Tukey-Kramer HSD).
    Local(local::RankLocalArgs),
    /// Global rankings per task and overall from local rankings (Plackett-Luce).
    Global(global::RankGlobalArgs),
}

pub fn run(cmd: RankCommand, json: bool) -> anyhow::Result<()> {
    match cmd {
        RankCommand::Local(args) => local::run(args, json),
        RankCommand::Global(args) => global::run(args, json),
    }
}
