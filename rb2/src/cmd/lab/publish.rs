//! `rb2 publish --dir LABDIR FILE...`: hand signed records to the lab's node, which checks
//! them like any record from a peer and gossips what it accepts.
//!
//! This is how records made off-line enter the federation: a root's revocation
//! (`rb2 federation revoke`), or records saved from another machine. With the node stopped
//! they go into its store and sync when it starts.

use std::path::PathBuf;

use anyhow::{Context, bail};
use clap::Args;

use rb2_store::lab::LabDir;
use rb2_store::lab::read_record_bytes;

#[derive(Debug, Args)]
pub struct PublishArgs {
    /// The lab directory whose node takes the records.
    #[arg(long)]
    pub dir: PathBuf,
    /// Record files (binary or hex), in feed order.
    #[arg(required = true)]
    pub records: Vec<PathBuf>,
    /// Set from the global `--json`.
    #[arg(skip)]
    pub json: bool,
}

pub fn run(mut args: PublishArgs, json: bool) -> anyhow::Result<()> {
    args.json |= json;
    let dir = LabDir(args.dir.clone());
    let raws: Vec<Vec<u8>> = args
        .records
        .iter()
        .map(|p| read_record_bytes(p))
        .collect::<Result<_, _>>()?;
    let mut answers = Vec::new();
    let mut route = crate::client::node_or_store(&dir)?;
    let offline = matches!(route, crate::client::Route::Store(_));
    for (path, raw) in args.records.iter().zip(&raws) {
        let answer = match &mut route {
            crate::client::Route::Node(node) => serde_json::from_slice(
                &node
                    .post("/api/records", raw, "application/octet-stream")
                    .context("the node refused it")?,
            )
            .context("the node's answer is not JSON")?,
            crate::client::Route::Store(lab) => rb2_store::ledger::IngestReport::to_json(
                &lab.ledger.ingest(&lab.store, vec![raw.clone()])?,
            ),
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
        crate::cmd::print_json(&v)?;
    } else {
        for (p, a) in &answers {
            for r in a["appended"].as_array().into_iter().flatten() {
                outln!(
                    "{}: accepted {} seq {} of lab {}",
                    p.display(),
                    r["kind"].as_str().unwrap_or("?"),
                    r["seq"],
                    r["lab"].as_str().unwrap_or("?")
                );
            }
            if a["duplicates"].as_u64().unwrap_or(0) > 0 {
                outln!("{}: already known", p.display());
            }
            if a["buffered"].as_u64().unwrap_or(0) > 0 {
                outln!("{}: held until the records before it arrive", p.display());
            }
        }
        if offline {
            outln!(
                "(the node is not running: the records are stored and will sync when it starts)"
            );
        }
    }
    if !rejected.is_empty() {
        bail!("rejected:\n  {}", rejected.join("\n  "));
    }
    Ok(())
}
