//! The `rb2` command line, built into the test package so tests can spawn and kill it.

use clap::Parser;

fn main() -> std::process::ExitCode {
    match rb2::cmd::run(rb2::cmd::Cli::parse()) {
        Ok(()) => std::process::ExitCode::SUCCESS,
        Err(e) => {
            eprintln!("error: {e:#}");
            std::process::ExitCode::FAILURE
        }
    }
}
