//! `rb2 stats ...`: the ranker's statistics as conformance-checkable JSON commands.

use clap::Subcommand;

pub mod plackett_luce;
pub mod tukey;

#[derive(Debug, Subcommand)]
pub enum StatsCommand {
    /// Plackett-Luce fit with ties (JSON in, JSON out).
    PlackettLuce(plackett_luce::PlackettLuceArgs),
    /// Tukey-Kramer HSD with RB2 ranks and compact letters (JSON in, JSON out).
    TukeyHsd(tukey::TukeyHsdArgs),
    /// Studentized range CDF and quantiles (JSON in, JSON out).
    StudentizedRange(tukey::StudentizedRangeArgs),
}

pub fn run(cmd: StatsCommand) -> anyhow::Result<()> {
    match cmd {
        StatsCommand::PlackettLuce(args) => plackett_luce::run(args),
        StatsCommand::TukeyHsd(args) => tukey::run_tukey_hsd(args),
        StatsCommand::StudentizedRange(args) => tukey::run_studentized_range(args),
    }
}
