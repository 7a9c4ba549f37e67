//! The `rb2` subcommands. One module per command group; `run` dispatches.

use clap::{Parser, Subcommand};

pub mod federation;
pub mod keygen;
pub mod rank;
pub mod rank_global;
pub mod record;
pub mod sim;
pub mod stats;
pub mod stats_pl;

#[derive(Debug, Parser)]
#[command(
    name = "rb2",
    version,
    about = "RB2 federation: signed, gossiped, re-derivable robot-learning rankings"
)]
pub struct Cli {
    #[command(subcommand)]
    pub command: Command,
}

#[derive(Debug, Subcommand)]
pub enum Command {
    /// Generate an ed25519 key file.
    Keygen(keygen::KeygenArgs),
    /// Federation root operations.
    #[command(subcommand)]
    Federation(federation::FederationCommand),
    /// Record files.
    #[command(subcommand)]
    Record(record::RecordCommand),
    /// Statistics (JSON in, JSON out): Plackett-Luce, Tukey HSD, studentized range.
    #[command(subcommand)]
    Stats(stats::StatsCommand),
    /// RB2 rankings for your own data: local (Tukey HSD) and global (Plackett-Luce).
    #[command(subcommand)]
    Rank(rank::RankCommand),
    /// The bundled simulator: render task scenes.
    #[command(subcommand)]
    Sim(sim::SimCommand),
}

pub fn run(cli: Cli) -> anyhow::Result<()> {
    match cli.command {
        Command::Keygen(args) => keygen::run(args),
        Command::Federation(cmd) => federation::run(cmd),
        Command::Record(cmd) => record::run(cmd),
        Command::Stats(cmd) => stats::run(cmd),
        Command::Rank(cmd) => rank::run(cmd),
        Command::Sim(cmd) => sim::run(cmd),
    }
}
