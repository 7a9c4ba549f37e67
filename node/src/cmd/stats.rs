//! `rb2 stats ...`: the ranker's statistics as conformance-checkable JSON commands.

use clap::Subcommand;

use super::{stats_pl, stats_tukey};

#[derive(Debug, Subcommand)]
pub enum StatsCommand {
    /// Plackett-Luce fit with ties (JSON in, JSON out).
    PlackettLuce(stats_pl::PlackettLuceArgs),
    /// Tukey-Kramer HSD with RB2 ranks and compact letters (JSON in, JSON out).
    TukeyHsd(stats_tukey::TukeyHsdArgs),
    /// Studentized range CDF and quantiles (JSON in, JSON out).
    StudentizedRange(stats_tukey::StudentizedRangeArgs),
}

pub fn run(cmd: StatsCommand) -> anyhow::Result<()> {
    match cmd {
        StatsCommand::PlackettLuce(args) => stats_pl::run(args),
        StatsCommand::TukeyHsd(args) => stats_tukey::run_tukey_hsd(args),
        StatsCommand::StudentizedRange(args) => stats_tukey::run_studentized_range(args),
    }
}
