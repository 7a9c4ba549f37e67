//! `rb2 publish --dir LABDIR FILE...`: hand signed records to the lab's node, which checks
//! them like any record from a peer and gossips what it accepts.
//!
//! This is how records made off-line enter the federation: a root's revocation
//! (`rb2 federation revoke`), or records saved from another machine. With the node stopped
//! they go into its store and sync when it starts.

use std::path::PathBuf;

use anyhow::{Context, bail};
use clap::Args;

use crate::cmd::record::read_record_bytes;
use crate::config::LabDir;
use crate::daemon::open_lab;
use crate::ledger::IngestReport;

#[derive(Debug, Args)]
pub struct PublishArgs {
    /// The lab directory whose node takes the records.
    #[arg(long)]
    pub dir: PathBuf,
    /// Record files (binary or hex), in feed order.
    #[arg(required = true)]
    pub records: Vec<PathBuf>,
    /// Print the result as JSON.
    #[arg(long)]
    pub json: bool,
}

/// The JSON answer of `POST /api/records` and of this command.
pub fn report_json(r: &IngestReport) -> serde_json::Value {
    serde_json::json!({
        "appended": r.appended.iter().map(|rec| serde_json::json!({
            "lab": rec.header().lab, "seq": rec.header().seq, "id": rec.id(), "kind": rec.kind(),
        })).collect::<Vec<_>>(),
        "duplicates": r.duplicates,
        "buffered": r.buffered,
        "rejected": r.rejected,
    })
}

pub fn run(args: PublishArgs) -> anyhow::Result<()> {
    let dir = LabDir(args.dir.clone());
    let cfg = dir.load_config()?;
    let raws: Vec<Vec<u8>> = args
        .records
        .iter()
        .map(|p| read_record_bytes(p))
        .collect::<anyhow::Result<_>>()?;
    let mut answers = Vec::new();
    let mut offline = None;
    for (path, raw) in args.records.iter().zip(&raws) {
        let answer = match crate::cmd::submit::post_to_node(&cfg, "/api/records", raw)? {
            Some(a) => a,
            None => {
                if offline.is_none() {
                    offline = Some(
                        open_lab(&dir)
                            .context("the node is not running and its store cannot be opened")?,
                    );
                }
                let lab = offline.as_mut().expect("opened above");
                report_json(&lab.ledger.ingest(&lab.store, vec![raw.clone()])?)
            }
        };
        answers.push((path, answer));
    }
    let rejected: Vec<String> = answers
        .iter()
        .flat_map(|(p, a)| {
            a["rejected"]
                .as_array()
                .into_iter()
                .flatten()
                .map(move |r| format!("{}: {}", p.display(), r["reason"].as_str().unwrap_or("?")))
        })
        .collect();
    if args.json {
        let v: Vec<_> = answers
            .iter()
            .map(|(p, a)| serde_json::json!({"file": p, "result": a}))
            .collect();
        println!("{}", serde_json::to_string_pretty(&v)?);
    } else {
        for (p, a) in &answers {
            for r in a["appended"].as_array().into_iter().flatten() {
                println!(
                    "{}: accepted {} seq {} of lab {}",
                    p.display(),
                    r["kind"].as_str().unwrap_or("?"),
                    r["seq"],
                    r["lab"].as_str().unwrap_or("?")
                );
            }
            if a["duplicates"].as_u64().unwrap_or(0) > 0 {
                println!("{}: already known", p.display());
            }
            if a["buffered"].as_u64().unwrap_or(0) > 0 {
                println!("{}: held until the records before it arrive", p.display());
            }
        }
        if offline.is_some() {
            println!(
                "(the node is not running: the records are stored and will sync when it starts)"
            );
        }
    }
    if !rejected.is_empty() {
        bail!("rejected:\n  {}", rejected.join("\n  "));
    }
    Ok(())
}
