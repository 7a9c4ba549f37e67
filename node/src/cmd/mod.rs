//! The `rb2` subcommands. One module per command group; `run` dispatches.

use clap::{Parser, Subcommand};

pub mod collect;
pub mod dev_federation;
pub mod export;
pub mod federation;
pub mod keygen;
pub mod lab;
pub mod leaderboard;
pub mod node;
pub mod publish;
pub mod rank;
pub mod rank_global;
pub mod rank_local;
pub mod record;
pub mod sim;
pub mod sim_eval;
pub mod stats;
pub mod stats_pl;
pub mod stats_tukey;
pub mod store;
pub mod submit;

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
    /// Lab side of admission: create a lab directory, install its certificate.
    #[command(subcommand)]
    Lab(lab::LabCommand),
    /// Record files.
    #[command(subcommand)]
    Record(record::RecordCommand),
    /// A local multi-lab federation, end to end: sign, gossip, rank, agree, reproduce.
    Demo(crate::demo::DemoArgs),
    /// Run the lab node daemon.
    Node(node::NodeArgs),
    /// Create a whole local federation (root + N labs on 127.0.0.1) for development.
    DevFederation(dev_federation::DevFederationArgs),
    /// Sign a results file into the lab's feed.
    Submit(submit::SubmitArgs),
    /// Hand signed records (e.g. a root's revocation) to the lab's node for checking and gossip.
    Publish(publish::PublishArgs),
    /// Ask several peers for the leaderboard and check that they agree.
    Leaderboard(leaderboard::LeaderboardArgs),
    /// Export the lab's signed log (for offline reproduction or seeding a node).
    Export(export::ExportArgs),
    /// Seed a lab's store from an export file.
    Import(export::ImportArgs),
    /// Verify an export and rebuild its board offline; prints the digest.
    Reproduce(export::ReproduceArgs),
    /// Store maintenance.
    #[command(subcommand)]
    Store(store::StoreCommand),
    /// Statistics (JSON in, JSON out): Plackett-Luce, Tukey HSD, studentized range.
    #[command(subcommand)]
    Stats(stats::StatsCommand),
    /// RB2 rankings for your own data: local (Tukey HSD) and global (Plackett-Luce).
    #[command(subcommand)]
    Rank(rank::RankCommand),
    /// The bundled simulator: render task scenes, evaluate policies.
    #[command(subcommand)]
    Sim(sim::SimCommand),
    /// Record scripted-expert demonstrations on a task's training grid.
    Collect(collect::CollectArgs),
}

pub fn run(cli: Cli) -> anyhow::Result<()> {
    match cli.command {
        Command::Keygen(args) => keygen::run(args),
        Command::Federation(cmd) => federation::run(cmd),
        Command::Lab(cmd) => lab::run(cmd),
        Command::Record(cmd) => record::run(cmd),
        Command::Demo(args) => crate::demo::run(args),
        Command::Node(args) => node::run(args),
        Command::DevFederation(args) => dev_federation::run(args),
        Command::Submit(args) => submit::run(args),
        Command::Publish(args) => publish::run(args),
        Command::Leaderboard(args) => leaderboard::run(args),
        Command::Export(args) => export::export(args),
        Command::Import(args) => export::import(args),
        Command::Reproduce(args) => export::reproduce_cmd(args),
        Command::Store(cmd) => store::run(cmd),
        Command::Stats(cmd) => stats::run(cmd),
        Command::Rank(cmd) => rank::run(cmd),
        Command::Sim(cmd) => sim::run(cmd),
        Command::Collect(args) => collect::run(args),
    }
}
