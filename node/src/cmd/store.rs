//! `rb2 store check`: verify every stored record strictly and repair the derived heads index.

use std::path::PathBuf;

use clap::{Args, Subcommand};

use crate::config::LabDir;
use crate::store::{Store, check_and_repair};

#[derive(Debug, Subcommand)]
pub enum StoreCommand {
    /// Verify every record (strict signatures) and repair the derived heads index.
    Check(CheckArgs),
}

#[derive(Debug, Args)]
pub struct CheckArgs {
    #[arg(long)]
    pub dir: PathBuf,
    #[arg(long)]
    pub json: bool,
}

pub fn run(cmd: StoreCommand) -> anyhow::Result<()> {
    let StoreCommand::Check(args) = cmd;
    let dir = LabDir(args.dir);
    let store = Store::open(&dir.store())?;
    let report = check_and_repair(&store)?;
    if args.json {
        println!("{}", serde_json::to_string_pretty(&report)?);
    } else {
        println!("{} records in {} feeds", report.records, report.labs);
        println!("repaired {} heads", report.repaired_heads);
        if report.dropped_legacy_ids {
            println!("dropped the legacy ids table (no longer kept)");
        }
        for i in &report.invalid {
            println!("INVALID {i}");
        }
    }
    if !report.invalid.is_empty() {
        anyhow::bail!("{} invalid record(s)", report.invalid.len());
    }
    Ok(())
}
