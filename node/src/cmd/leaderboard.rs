//! `rb2 leaderboard --dir LABDIR [--peers N|all] [--json]`: ask several peers for their
//! boards over Zenoh, print the board, and say whether their digests agree — and if not,
//! which peers differ and at which cut.

use std::path::PathBuf;
use std::time::Duration;

use anyhow::{Context, bail};
use clap::Args;
use rb2_protocol::keys::PublicKey;
use zenoh::query::ConsolidationMode;

use crate::config::LabDir;
use crate::daemon::{KeyExprs, read_record, zenoh_config};

#[derive(Debug, Args)]
pub struct LeaderboardArgs {
    /// The lab directory whose node (and its peers) to ask.
    #[arg(long)]
    pub dir: PathBuf,
    /// How many peers to ask: a number or `all`.
    #[arg(long, default_value = "all")]
    pub peers: String,
    /// Seconds to wait for answers.
    #[arg(long, default_value_t = 5)]
    pub timeout: u64,
    #[arg(long)]
    pub json: bool,
}

/// One peer's answer.
#[derive(Debug, serde::Serialize)]
pub struct PeerBoard {
    pub node: String,
    pub digest: String,
    pub cut_digest: Option<String>,
    pub cut_heads: usize,
}

pub fn run(args: LeaderboardArgs) -> anyhow::Result<()> {
    let want: Option<usize> = match args.peers.as_str() {
        "all" => None,
        n => Some(
            n.parse()
                .with_context(|| format!("--peers takes a number or `all`, not {n:?}"))?,
        ),
    };
    let dir = LabDir(args.dir.clone());
    let mut cfg = dir.load_config()?;
    let me = PublicKey::from(&crate::keyfile::read(&dir.key())?).lab_id();
    let genesis = read_record(&dir.genesis())?;
    let keys = KeyExprs::new(&genesis.federation());
    // A client session that reaches the federation through this lab's own node.
    cfg.zenoh.mode = "client".into();
    cfg.zenoh.connect = cfg.zenoh.listen.clone();
    cfg.zenoh.listen.clear();
    let rt = tokio::runtime::Builder::new_multi_thread()
        .enable_all()
        .build()?;
    let answers: Vec<(String, serde_json::Value)> = rt.block_on(async {
        let mut zc = zenoh_config(&cfg)?;
        zc.insert_json5("connect/timeout_ms", "5000")
            .map_err(|e| anyhow::anyhow!("{e}"))?;
        let session = zenoh::open(zc)
            .await
            .map_err(|e| anyhow::anyhow!("cannot reach the lab's node: {e}"))?;
        // Declarations reach a new session shortly after it connects: ask a few times.
        let mut out = Vec::new();
        for attempt in 0..4 {
            tokio::time::sleep(Duration::from_millis(if attempt == 0 { 1000 } else { 700 })).await;
            let replies = session
                .get(keys.all_boards("all"))
                .consolidation(ConsolidationMode::None)
                .timeout(Duration::from_secs(args.timeout))
                .await
                .map_err(|e| anyhow::anyhow!("{e}"))?;
            while let Ok(reply) = replies.recv_async().await {
                let Ok(sample) = reply.result() else { continue };
                let Some(node) = keys.node_of(sample.key_expr().as_str()) else {
                    continue;
                };
                if let Ok(v) =
                    serde_json::from_slice::<serde_json::Value>(&sample.payload().to_bytes())
                {
                    out.push((node.to_hex(), v));
                }
            }
            if !out.is_empty() {
                break;
            }
        }
        let _ = session.close().await;
        Ok::<_, anyhow::Error>(out)
    })?;
    if answers.is_empty() {
        bail!(
            "no node answered: is the node of {} running?",
            args.dir.display()
        );
    }
    // This lab's node first, then the others by id; keep the requested number.
    let mut answers = answers;
    answers.sort_by_key(|(n, _)| (*n != me.to_hex(), n.clone()));
    if let Some(n) = want {
        answers.truncate(n.max(1));
    }
    let peers: Vec<PeerBoard> = answers
        .iter()
        .map(|(node, v)| PeerBoard {
            node: node.clone(),
            digest: v["digest"].as_str().unwrap_or("").to_owned(),
            cut_digest: v["cut"]["digest"].as_str().map(str::to_owned),
            cut_heads: v["cut"]["heads"].as_array().map_or(0, Vec::len),
        })
        .collect();
    let reference = &peers[0].digest;
    let agree = peers.iter().all(|p| &p.digest == reference);
    let board: Option<rb2_ranker::board::Board> =
        serde_json::from_value(answers[0].1["board"].clone()).ok();
    if args.json {
        let v = serde_json::json!({"agree": agree, "digest": reference, "peers": peers, "board": answers[0].1["board"]});
        println!("{}", serde_json::to_string_pretty(&v)?);
        return Ok(());
    }
    if let Some(b) = &board {
        print!("{}", crate::web::render_text(b));
    }
    println!();
    println!(
        "{} peer(s) answered; digests {}",
        peers.len(),
        if agree { "AGREE" } else { "DIFFER" }
    );
    for p in &peers {
        let mark = if &p.digest == reference { "=" } else { "≠" };
        println!(
            "  {mark} node {}  digest {}  cut {} ({} heads)",
            &p.node[..16.min(p.node.len())],
            &p.digest[..16.min(p.digest.len())],
            p.cut_digest
                .as_deref()
                .map_or("?", |d| &d[..16.min(d.len())]),
            p.cut_heads
        );
    }
    Ok(())
}
