//! `rb2 store check`: verify every stored record strictly and repair the derived heads index;
//! with `--salvage`, keep what a damaged store file still holds in a new one; with
//! `--confirm-own-feed`, let a salvaged lab sign again from the head it holds.

use std::path::PathBuf;

use anyhow::{Context, bail};
use clap::{Args, Subcommand};

use rb2_store::db::{Store, StoreError, check_and_repair, salvage};
use rb2_store::lab::{LabDir, read_record};

#[derive(Debug, Subcommand)]
pub enum StoreCommand {
    /// Verify every record (strict signatures) and repair the derived heads index.
    Check(CheckArgs),
}

#[derive(Debug, Args)]
pub struct CheckArgs {
    #[arg(long)]
    pub dir: PathBuf,
    /// The store file is damaged (the node refuses to open it): move it aside as
    /// `store.redb.damaged-UNIXTIME` and keep, in a new store, every record of it that still
    /// reads and verifies. The lab then signs nothing until its node has pulled its own feed
    /// back from a peer (its latest records may be among the lost ones).
    #[arg(long, conflicts_with = "confirm_own_feed")]
    pub salvage: bool,
    /// After a salvage: sign again from the head this store holds, without a peer's word
    /// that it holds no more of this lab's feed. Only if no peer ever held more: a record
    /// signed at a seq a peer holds forks the lab's feed and freezes the lab.
    #[arg(long)]
    pub confirm_own_feed: bool,
    /// Set from the global `--json`.
    #[arg(skip)]
    pub json: bool,
}

pub fn run(cmd: StoreCommand, json: bool) -> anyhow::Result<()> {
    let StoreCommand::Check(mut args) = cmd;
    args.json |= json;
    let dir = LabDir(args.dir.clone());
    if args.salvage {
        return salvage_store(&dir, args.json);
    }
    let store = Store::open(&dir.store())?;
    if args.confirm_own_feed {
        store.set_own_feed_unconfirmed(false)?;
        outln!("this lab signs again from the head its store holds");
    }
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
        if store.own_feed_unconfirmed()? {
            outln!(
                "this lab's own feed is unconfirmed (a salvaged store): its node signs once a \
                 peer has shown it the rest"
            );
        }
    }
    if !report.invalid.is_empty() {
        bail!("{} invalid record(s)", report.invalid.len());
    }
    Ok(())
}

fn salvage_store(dir: &LabDir, json: bool) -> anyhow::Result<()> {
    let path = dir.store();
    match Store::open(&path) {
        Err(StoreError::Damaged { .. }) => {}
        Ok(_) => bail!(
            "{} is not damaged: nothing to salvage (`rb2 store check --dir {}` verifies it)",
            path.display(),
            dir.0.display()
        ),
        Err(e) => return Err(e.into()),
    }
    let genesis = read_record(&dir.genesis())?;
    let now = std::time::SystemTime::now()
        .duration_since(std::time::UNIX_EPOCH)
        .map_or(0, |d| d.as_secs());
    let mut name = path.as_os_str().to_owned();
    name.push(format!(".damaged-{now}"));
    let aside = PathBuf::from(name);
    std::fs::rename(&path, &aside)
        .with_context(|| format!("moving {} aside to {}", path.display(), aside.display()))?;
    let report = salvage(&aside, &path, &genesis).with_context(|| {
        format!(
            "salvaging {} (the damaged file is kept there)",
            aside.display()
        )
    })?;
    if json {
        crate::cmd::print_json(&serde_json::json!({
            "damaged_file": aside,
            "report": report,
        }))?;
    } else {
        outln!("moved the damaged store to {}", aside.display());
        if let Some(n) = report.rows_claimed {
            outln!("it claimed {n} records; {} read", report.rows_read);
        } else {
            outln!("{} records read", report.rows_read);
        }
        outln!(
            "kept {} verified records in a new {}",
            report.kept,
            path.display()
        );
        for p in &report.problems {
            outln!("LOST {p}");
        }
        outln!(
            "start the node: it pulls the rest from its peers, and signs again once a peer has \
             shown it this lab's own feed"
        );
    }
    Ok(())
}
