//! The `rb2` subcommands. One module per command group; `run` dispatches.

use clap::{Parser, Subcommand};

#[derive(Debug, Parser)]
#[command(name = "rb2", version, about = "RB2 federation: signed, gossiped, re-derivable robot-learning rankings")]
pub struct Cli {
    #[command(subcommand)]
    pub command: Command,
}

#[derive(Debug, Subcommand)]
pub enum Command {
}

pub fn run(cli: Cli) -> anyhow::Result<()> {
    match cli.command {
    }
}
