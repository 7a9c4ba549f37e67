//! `rb2`: the RB2 federation's command-line tool and lab node daemon.
//!
//! Each subcommand lives in its own module under `rb2::cmd`; this file only parses and
//! dispatches.

fn main() -> std::process::ExitCode {
    rb2::cmd::main()
}
