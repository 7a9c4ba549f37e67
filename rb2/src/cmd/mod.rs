//! The `rb2` subcommands, nested by area: `rank/` and `stats/` (statistics on your own data),
//! `sim/` (the bundled simulator, feature `sim`; `rb2 train`, feature `torch`), `lab/` (a lab's keys, admission, submit,
//! publish), `federation/` (root operations, records, the dev federation and the demo),
//! `node/` (the daemon, leaderboard, export/import/reproduce, influence, plot, store
//! maintenance), `robot` (a real Franka, feature `robot`: `rb2 robot check`), `study/` (studies of RB2 itself written as reports: `rb2 study validity`). Each module parses its arguments and calls the libraries; `run` dispatches.

use clap::{Parser, Subcommand};

/// `println!` for command output: a closed stdout (`rb2 … | head`) is an error the command
/// returns, not a panic; `main` then exits quietly.
macro_rules! outln {
    ($($arg:tt)*) => {{
        use std::io::Write as _;
        writeln!(std::io::stdout().lock(), $($arg)*)?
    }};
}

/// `print!` for command output (see `outln!`).
macro_rules! out {
    ($($arg:tt)*) => {{
        use std::io::Write as _;
        write!(std::io::stdout().lock(), $($arg)*)?
    }};
}

pub mod federation;
pub mod lab;
pub mod node;
pub mod rank;
#[cfg(feature = "robot")]
pub mod robot;
#[cfg(feature = "sim")]
pub mod sim;
pub mod stats;
pub mod study;

#[derive(Debug, Parser)]
#[command(
    name = "rb2",
    version,
    about = "RB2 federation: signed, gossiped, re-derivable robot-learning rankings"
)]
pub struct Cli {
    /// Print results as JSON (for scripts), wherever a command has a result to print.
    #[arg(long, global = true)]
    pub json: bool,
    #[command(subcommand)]
    pub command: Command,
}

#[derive(Debug, Subcommand)]
pub enum Command {
    /// Generate an ed25519 key file.
    Keygen(lab::keygen::KeygenArgs),
    /// Federation root operations.
    #[command(subcommand)]
    Federation(federation::FederationCommand),
    /// Lab side of admission: create a lab directory, install its certificate.
    #[command(subcommand)]
    Lab(lab::LabCommand),
    /// Record files.
    #[command(subcommand)]
    Record(federation::record::RecordCommand),
    /// A local multi-lab federation, end to end: sign, gossip, rank, agree, reproduce.
    Demo(federation::demo::DemoArgs),
    /// Run the lab node daemon.
    Node(node::NodeArgs),
    /// Create a whole local federation (root + N labs on 127.0.0.1) for development.
    DevFederation(federation::dev::DevFederationArgs),
    /// Sign a results file into the lab's feed.
    Submit(lab::submit::SubmitArgs),
    /// Hand signed records (e.g. a root's revocation) to the lab's node for checking and gossip.
    Publish(lab::publish::PublishArgs),
    /// Ask several peers for the leaderboard and check that they agree.
    ///
    /// Each ranked method shows two things. Its rank: 1 + the number of methods significantly
    /// better (Holm-adjusted Wald tests on the Plackett-Luce worths), with a bootstrap
    /// interval. And its position by worth: 1 + the number of methods with a larger estimated
    /// worth, with a bootstrap interval over labs (resampled with replacement). The rank says
    /// what is significant; the position interval says how firmly the data place the method.
    /// A wide position interval next to "rank 1 [1, 1]" means the data cannot yet tell the
    /// method from its neighbours: more labs or trials are needed, not that it is first.
    Leaderboard(node::leaderboard::LeaderboardArgs),
    /// Export the lab's signed log (for offline reproduction or seeding a node).
    Export(node::export::ExportArgs),
    /// Seed a lab's store from an export file.
    Import(node::export::ImportArgs),
    /// A public mirror: sync every feed with no lab key, re-derive the board, and serve the
    /// read-only web page and API (how a federation publishes its board).
    Mirror(node::sync_client::MirrorArgs),
    /// Which labs and campaigns an export's board hangs on: the board refitted with each lab,
    /// and each campaign, left out, and the scopes whose top or ranks change.
    Influence(node::influence::InfluenceArgs),
    /// Power analysis of an export's board: how many more test trials per lab and how many
    /// more labs would separate method A from method B (seeded simulation).
    Plan(node::plan::PlanArgs),
    /// The board's plots as SVG files, from an export: global ranks with their intervals,
    /// win probabilities, metric distributions and local vs global rank (names in --help).
    Plot(node::plot::PlotArgs),
    /// Pull a federation's whole signed log from any reachable peers (no lab key needed),
    /// verify it as a node would, and write an export for `rb2 reproduce`; incremental.
    Sync(node::sync_client::SyncArgs),
    /// Verify an export and rebuild its board offline; prints the digest.
    ///
    /// The board is printed as `rb2 leaderboard` prints it (see its --help for what the rank
    /// and the position by worth, with their bootstrap intervals, each say).
    Reproduce(node::export::ReproduceArgs),
    /// What the lab's running node sees: peers, each feed's head and lag, the board, the
    /// unverified input it holds and the last rejections (the node's `GET /api/status`).
    Status(node::status::StatusArgs),
    /// A federation's Zenoh router (no store, no key): labs behind NAT connect to it; mutual
    /// TLS on every link with --tls-ca/--tls-cert/--tls-key (deploy/README.md).
    Router(node::router::RouterArgs),
    /// Store maintenance.
    #[command(subcommand)]
    Store(node::store::StoreCommand),
    /// The deterministic simulation of sync over many seeds (lost, duplicated, delayed and
    /// reordered messages, partitions, crashes, an equivocating lab): each failing seed is
    /// printed with the command that replays it.
    #[cfg(feature = "fault-sim")]
    FaultSweep(node::fault_sweep::FaultSweepArgs),
    /// Statistics (JSON in, JSON out): Plackett-Luce, Tukey HSD, studentized range.
    #[command(subcommand)]
    Stats(stats::StatsCommand),
    /// RB2 rankings for your own data: local (Tukey HSD) and global (Plackett-Luce).
    #[command(subcommand)]
    Rank(rank::RankCommand),
    /// The bundled simulator: render task scenes, evaluate policies.
    #[cfg(feature = "sim")]
    #[command(subcommand)]
    Sim(sim::SimCommand),
    /// Record training data: expert demos, noisy demos, random interaction or pose pairs.
    #[cfg(feature = "sim")]
    Collect(sim::collect::CollectArgs),
    /// Episode datasets in other formats: `export|import --format lerobot` (LeRobot v3.0).
    #[cfg(feature = "sim")]
    #[command(subcommand)]
    Dataset(sim::dataset::DatasetCommand),
    /// A lab's campaign: plan, run (resumable), status, submit.
    #[cfg(feature = "sim")]
    #[command(subcommand)]
    Campaign(sim::campaign::CampaignCommand),
    /// Train a baseline (or the pose pre-training) on collected data.
    #[cfg(feature = "torch")]
    Train(sim::train::TrainArgs),
    /// A real Franka: `check` (connectivity, limits, a slow home move, one camera frame).
    #[cfg(feature = "robot")]
    #[command(subcommand)]
    Robot(robot::RobotCommand),
    /// Studies of RB2 itself, written as reports: `validity` (do rankings transfer between
    /// labs where raw scores do not?).
    #[command(subcommand)]
    Study(study::StudyCommand),
}

/// Runs one parsed command line.
pub fn run(cli: Cli) -> anyhow::Result<()> {
    let json = cli.json;
    match cli.command {
        Command::Keygen(args) => lab::keygen::run(args, json),
        Command::Federation(cmd) => federation::run(cmd, json),
        Command::Lab(cmd) => lab::run(cmd, json),
        Command::Record(cmd) => federation::record::run(cmd, json),
        Command::Demo(args) => federation::demo::run(args),
        Command::Node(args) => node::run(args),
        Command::DevFederation(args) => federation::dev::run(args, json),
        Command::Submit(args) => lab::submit::run(args, json),
        Command::Publish(args) => lab::publish::run(args, json),
        Command::Leaderboard(args) => node::leaderboard::run(args, json),
        Command::Export(args) => node::export::export(args, json),
        Command::Import(args) => node::export::import(args, json),
        Command::Reproduce(args) => node::export::reproduce_cmd(args, json),
        Command::Sync(args) => node::sync_client::run(args, json),
        Command::Influence(args) => node::influence::run(args, json),
        Command::Plan(args) => node::plan::run(args, json),
        Command::Plot(args) => node::plot::run(args, json),
        Command::Mirror(args) => node::sync_client::mirror(args),
        Command::Status(args) => node::status::run(args, json),
        Command::Router(args) => node::router::run(args),
        Command::Store(cmd) => node::store::run(cmd, json),
        #[cfg(feature = "fault-sim")]
        Command::FaultSweep(args) => node::fault_sweep::run_cmd(args, json),
        Command::Stats(cmd) => stats::run(cmd),
        Command::Rank(cmd) => rank::run(cmd, json),
        #[cfg(feature = "sim")]
        Command::Sim(cmd) => sim::run(cmd),
        #[cfg(feature = "sim")]
        Command::Collect(args) => sim::collect::run(args),
        #[cfg(feature = "sim")]
        Command::Dataset(cmd) => sim::dataset::run(cmd, json),
        #[cfg(feature = "sim")]
        Command::Campaign(cmd) => sim::campaign::run(cmd, json),
        #[cfg(feature = "torch")]
        Command::Train(args) => sim::train::run(args, json),
        #[cfg(feature = "robot")]
        Command::Robot(cmd) => robot::run(cmd, json),
        Command::Study(cmd) => study::run(cmd, json),
    }
}

/// Prints a JSON value, pretty, as a command's result.
pub fn print_json<T: serde::Serialize>(value: &T) -> anyhow::Result<()> {
    outln!("{}", serde_json::to_string_pretty(value)?);
    Ok(())
}

/// Whether an error is stdout closed under us (a reader such as `head` went away).
fn is_broken_pipe(err: &anyhow::Error) -> bool {
    err.chain().any(|e| {
        e.downcast_ref::<std::io::Error>()
            .is_some_and(|io| io.kind() == std::io::ErrorKind::BrokenPipe)
    })
}

/// The binary's entry point: parse, run, print an error as sentences, exit non-zero.
pub fn main() -> std::process::ExitCode {
    let cli = Cli::parse();
    match run(cli) {
        Ok(()) => std::process::ExitCode::SUCCESS,
        Err(err) if is_broken_pipe(&err) => std::process::ExitCode::SUCCESS,
        Err(err) => {
            eprintln!("error: {err:#}");
            std::process::ExitCode::FAILURE
        }
    }
}

#[cfg(test)]
mod tests {
    use clap::{CommandFactory, Parser};

    use super::{Cli, Command};

    #[test]
    fn the_command_line_definition_is_consistent() {
        Cli::command().debug_assert();
    }

    #[test]
    fn value_parsers_take_what_the_docs_say_and_refuse_the_rest() {
        let parse =
            |args: &[&str]| Cli::try_parse_from(std::iter::once("rb2").chain(args.iter().copied()));
        let Ok(Cli {
            command: Command::Leaderboard(l),
            json,
        }) = parse(&["--json", "leaderboard", "--dir", "x", "--peers", "2"])
        else {
            panic!("leaderboard --peers 2 did not parse");
        };
        assert!(json);
        assert_eq!(l.peers.0, Some(2));
        let Ok(Cli {
            command: Command::Leaderboard(l),
            ..
        }) = parse(&["leaderboard", "--dir", "x"])
        else {
            panic!("leaderboard without --peers did not parse");
        };
        assert_eq!(l.peers.0, None);
        for bad in [
            &["leaderboard", "--dir", "x", "--peers", "0"][..],
            &["leaderboard", "--dir", "x", "--peers", "some"],
            &["node", "--dir", "x", "--mode", "router"],
            &["node", "--dir", "x", "--sync-interval-ms", "0"],
        ] {
            assert!(parse(bad).is_err(), "{bad:?} parsed");
        }
        assert!(parse(&["node", "--dir", "x", "--mode", "client"]).is_ok());
    }
}
