//! `rb2 submit --dir LABDIR RESULTS.json`: sign a results file into the lab's feed.
//!
//! With the lab's node running, the file goes to its admin surface (the daemon owns the
//! store; `LABDIR/node.admin` says where, with or without a public `[http]`);
//! otherwise the records are appended to the store directly and reach peers when the node
//! next starts. Either way the file is validated first, and nothing is half-written: both
//! records of a submission commit in one transaction.

use std::path::PathBuf;

use anyhow::Context;
use clap::Args;

use rb2_store::lab::LabDir;

#[derive(Debug, Args)]
pub struct SubmitArgs {
    /// The lab directory.
    #[arg(long)]
    pub dir: PathBuf,
    /// The results file (`rb2 sim eval` writes one).
    pub results: PathBuf,
    /// Set from the global `--json`.
    #[arg(skip)]
    pub json: bool,
}

pub fn run(mut args: SubmitArgs, json: bool) -> anyhow::Result<()> {
    args.json |= json;
    let bytes = std::fs::read(&args.results)
        .with_context(|| format!("reading {}", args.results.display()))?;
    rb2_store::submit::parse(&bytes)
        .with_context(|| format!("{} is not a valid results file", args.results.display()))?;
    let answer = sign(&LabDir(args.dir), &bytes)?;
    if args.json {
        crate::cmd::print_json(&answer)?;
    } else {
        for r in answer["records"].as_array().into_iter().flatten() {
            outln!(
                "signed {} seq {} id {}",
                r["kind"].as_str().unwrap_or("?"),
                r["seq"],
                r["id"].as_str().unwrap_or("?")
            );
        }
        if answer["offline"] == true {
            outln!(
                "(the node is not running: the records are stored and will sync when it starts)"
            );
        }
    }
    Ok(())
}

/// Signs one results file (its JSON bytes) into the lab's feed: through the running node's
/// API, or straight into the store when no node runs. Returns the records signed (the API's
/// answer, with `"offline": true` for the second way).
pub fn sign(dir: &LabDir, bytes: &[u8]) -> anyhow::Result<serde_json::Value> {
    let results = rb2_store::submit::parse(bytes)?;
    Ok(match crate::client::node_or_store(dir)? {
        crate::client::Route::Node(node) => {
            let answer = node
                .post("/api/submit", bytes, "application/json")
                .context("the node refused it")?;
            serde_json::from_slice(&answer).context("the node's answer is not JSON")?
        }
        crate::client::Route::Store(lab) => {
            let (store, mut state) = lab.into_state();
            let bodies = rb2_store::submit::bodies_for(&results, &state.ledger)?;
            let recs = state.author(&store, bodies)?;
            serde_json::json!({
                "records": recs.iter().map(|r| serde_json::json!({"id": r.id(), "seq": r.header().seq, "kind": r.kind()})).collect::<Vec<_>>(),
                "offline": true,
            })
        }
    })
}
