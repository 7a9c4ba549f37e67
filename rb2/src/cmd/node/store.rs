//! `rb2 store check`: verify every stored record strictly and repair the derived heads index.

use std::path::PathBuf;

use clap::{Args, Subcommand};

use rb2_store::db::{Store, check_and_repair};
use rb2_store::lab::LabDir;

#[derive(Debug, Subcommand)]
pub enum StoreCommand {
    /// Verify every record (strict signatures) and repair the derived heads index.
    Check(CheckArgs),
}

#[derive(Debug, Args)]
pub struct CheckArgs {
    #[arg(long)]
    pub dir: PathBuf,
    /// Set from the global `--json`.
    #[arg(skip)]
    pub json: bool,
}

pub fn run(cmd: StoreCommand, json: bool) -> anyhow::Result<()> {
    let StoreCommand::Check(mut args) = cmd;
    args.json |= json;
    let dir = LabDir(args.dir);
    let store = Store::open(&dir.store())?;
    let report = check_and_repair(&store)?;
    if args.json {
        crate::cmd::print_json(&report)?;
    } else {
        outln!("{} records in {} feeds", report.records, report.labs);
        outln!("repaired {} heads", report.repaired_heads);
        if report.dropped_legacy_ids {
            outln!("dropped the legacy ids table (no longer kept)");
        }
        for i in &report.invalid {
            outln!("INVALID {i}");
        }
    }
    if !report.invalid.is_empty() {
        anyhow::bail!("{} invalid record(s)", report.invalid.len());
    }
    Ok(())
}
