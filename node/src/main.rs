//! `rb2`: the RB2 federation's command-line tool and lab node daemon.
//!
//! Each subcommand lives in its own module under `rb2_node::cmd`; this file only parses and
//! dispatches.

use clap::Parser;
use rb2_node::cmd;

fn main() -> std::process::ExitCode {
    let cli = cmd::Cli::parse();
    match cmd::run(cli) {
        Ok(()) => std::process::ExitCode::SUCCESS,
        Err(err) => {
            eprintln!("error: {err:#}");
            std::process::ExitCode::FAILURE
        }
    }
}
