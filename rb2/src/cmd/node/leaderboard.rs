//! `rb2 leaderboard --dir LABDIR [--peers N|all] [--json]`: ask several peers for their
//! boards over Zenoh, print the board, and say whether their digests agree — and if not,
//! which peers differ and at which cut. Without a lab directory, `--genesis FILE --connect
//! ENDPOINT…` first syncs the log (as `rb2 sync` does) to learn the federation's keys, against
//! which each peer's signed reply is checked.

use std::path::PathBuf;
use std::time::Duration;

use anyhow::bail;
use clap::Args;
use rb2_protocol::keys::PublicKey;
use rb2_store::lab::{LabDir, read_record};

use crate::cmd::node::network::LinkTlsArgs;

#[derive(Debug, Args)]
pub struct LeaderboardArgs {
    /// The lab directory whose node (and its peers) to ask.
    #[arg(long, conflicts_with_all = ["genesis", "connect"])]
    pub dir: Option<PathBuf>,
    /// Without a lab directory: the federation's genesis record ...
    #[arg(long, requires = "connect")]
    pub genesis: Option<PathBuf>,
    /// ... and a peer's Zenoh endpoint to ask through (repeatable).
    #[arg(long = "connect", value_name = "ENDPOINT", requires = "genesis")]
    pub connect: Vec<String>,
    /// Where the synced log is kept between runs without a lab directory (default: a
    /// directory per federation under the system's temporary directory).
    #[arg(long, requires = "genesis")]
    pub state: Option<PathBuf>,
    /// Without a lab directory: mutual TLS on the links (a lab's node takes `[zenoh.tls]`).
    #[command(flatten)]
    pub tls: LinkTlsArgs,
    /// How many peers to ask: a number (at least 1) or `all`.
    #[arg(long, default_value = "all", value_parser = parse_peers)]
    pub peers: PeerCount,
    /// Seconds to wait for answers.
    #[arg(long, default_value_t = 5)]
    pub timeout: u64,
    /// Set from the global `--json`.
    #[arg(skip)]
    pub json: bool,
}

/// `--peers`: every peer that answers, or at most this many.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct PeerCount(pub Option<usize>);

fn parse_peers(s: &str) -> Result<PeerCount, String> {
    match s {
        "all" => Ok(PeerCount(None)),
        n => match n.parse::<usize>() {
            Ok(n) if n >= 1 => Ok(PeerCount(Some(n))),
            _ => Err(format!(
                "expected a number of peers (at least 1) or `all`, not {n:?}"
            )),
        },
    }
}

/// One peer's answer.
#[derive(Debug, serde::Serialize)]
pub struct PeerBoard {
    pub node: String,
    pub digest: String,
    pub cut_digest: Option<String>,
    pub cut_heads: usize,
}

pub fn run(mut args: LeaderboardArgs, json: bool) -> anyhow::Result<()> {
    args.json |= json;
    let want = args.peers.0;
    let rt = tokio::runtime::Builder::new_multi_thread()
        .enable_all()
        .build()?;
    let (cfg, genesis, me, keys) = match (&args.dir, &args.genesis) {
        (Some(d), _) => {
            if args.tls.tls_ca.is_some() {
                bail!(
                    "--tls-ca, --tls-cert and --tls-key go with --genesis; with --dir the lab's [zenoh.tls] is used"
                );
            }
            let dir = LabDir(d.clone());
            let mut cfg = dir.load_config()?;
            let me = PublicKey::from(&rb2_store::keyfile::read(&dir.key())?).lab_id();
            let genesis = read_record(&dir.genesis())?;
            // A client session that reaches the federation through this lab's own node.
            cfg.zenoh.mode = "client".into();
            cfg.zenoh.connect = cfg.zenoh.listen.clone();
            cfg.zenoh.listen.clear();
            // The federation's keys as this lab's own node knows them (over its admin
            // surface, behind the lab directory's token).
            let Some(api) = crate::client::NodeApi::find(&dir)? else {
                bail!(
                    "the node of {} is not running (rb2 leaderboard asks the federation through it)",
                    d.display()
                );
            };
            (cfg, genesis, Some(me), lab_keys(&api.get("/api/keys")?)?)
        }
        (None, Some(g)) => {
            let genesis = read_record(g)?;
            let state = args.state.clone().unwrap_or_else(|| {
                std::env::temp_dir()
                    .join(format!("rb2-leaderboard-{}", genesis.federation().short()))
            });
            std::fs::create_dir_all(&state)?;
            let client =
                rb2_node::sync_client::client_config(&args.connect, args.tls.clone().section());
            // The keys come from a log this run verified itself.
            let (_, _, ledger) = rt.block_on(rb2_node::sync_client::sync(
                &state.join("store.redb"),
                &genesis,
                &client,
                Duration::from_secs(60),
            ))?;
            let keys = rb2_node::query::lab_keys(&ledger);
            (client, genesis, None, keys)
        }
        (None, None) => {
            bail!("rb2 leaderboard needs --dir LABDIR, or --genesis FILE with --connect ENDPOINT")
        }
    };
    let answered = rt.block_on(rb2_node::query::boards(
        &cfg,
        &genesis.federation(),
        Duration::from_secs(args.timeout),
        &keys,
    ))?;
    for (node, why) in &answered.refused {
        eprintln!("node {}: {why}; ignored", node.short());
    }
    // A peer's digest is believed only if it is the digest of the board it sent (checked
    // by the query).
    let mut answers: Vec<(String, serde_json::Value)> = answered
        .boards
        .into_iter()
        .map(|b| {
            (
                b.node.to_hex(),
                serde_json::json!({"digest": b.digest, "board": b.board}),
            )
        })
        .collect();
    if answers.is_empty() {
        match &args.dir {
            Some(d) => bail!("no node answered: is the node of {} running?", d.display()),
            None => bail!("no node answered through {}", args.connect.join(", ")),
        }
    }
    // This lab's node first, then the others by id; keep the requested number.
    let me = me.map(|m| m.to_hex());
    answers.sort_by_key(|(n, _)| (Some(n) != me.as_ref(), n.clone()));
    if let Some(n) = want {
        answers.truncate(n.max(1));
    }
    let peers: Vec<PeerBoard> = answers
        .iter()
        .map(|(node, v)| PeerBoard {
            node: node.clone(),
            digest: v["digest"].as_str().unwrap_or("").to_owned(),
            cut_digest: v["board"]["cut"]["digest"].as_str().map(str::to_owned),
            cut_heads: v["board"]["cut"]["heads"].as_array().map_or(0, Vec::len),
        })
        .collect();
    let reference = &peers[0].digest;
    let agree = peers.iter().all(|p| &p.digest == reference);
    let board: Option<rb2_ranker::board::Board> =
        serde_json::from_value(answers[0].1["board"].clone()).ok();
    if args.json {
        let v = serde_json::json!({"agree": agree, "digest": reference, "peers": peers, "board": answers[0].1["board"]});
        crate::cmd::print_json(&v)?;
        return Ok(());
    }
    if let Some(b) = &board {
        out!("{}", rb2_node::web::render_text(b));
    }
    outln!();
    outln!(
        "{} authenticated peer(s) answered; digests {}",
        peers.len(),
        if agree { "AGREE" } else { "DIFFER" }
    );
    let reference_cut = &peers[0].cut_digest;
    for p in &peers {
        let (mark, why) = if &p.digest == reference {
            ("=", "")
        } else if &p.cut_digest == reference_cut {
            ("≠", "  same cut, another board")
        } else {
            ("≠", "  another cut")
        };
        outln!(
            "  {mark} node {}  digest {}  cut {} ({} heads){why}",
            short(&p.node),
            short(&p.digest),
            p.cut_digest.as_deref().map_or("?".into(), short),
            p.cut_heads
        );
    }
    Ok(())
}

/// `GET /api/keys`'s answer: `{lab id: key}`, both hex.
fn lab_keys(
    body: &[u8],
) -> anyhow::Result<std::collections::BTreeMap<rb2_protocol::ids::LabId, PublicKey>> {
    let map: std::collections::BTreeMap<String, String> =
        serde_json::from_slice(body).map_err(|e| anyhow::anyhow!("the node's keys: {e}"))?;
    map.into_iter()
        .map(|(lab, key)| {
            Ok((
                lab.parse()
                    .map_err(|e| anyhow::anyhow!("lab id {lab:?}: {e}"))?,
                key.parse()
                    .map_err(|e| anyhow::anyhow!("key {key:?}: {e}"))?,
            ))
        })
        .collect()
}

/// The first 16 characters of a peer-supplied string (by character: a peer's board may hold
/// any text where a hex digest belongs, and a byte slice could split a character).
fn short(s: &str) -> String {
    s.chars().take(16).collect()
}
