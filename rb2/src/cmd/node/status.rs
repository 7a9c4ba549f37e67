//! `rb2 status --dir LAB`: what the lab's running node sees — its peers, each feed's head
//! and lag behind what the peers claim, the board, the unverified bytes it holds, and the
//! last rejections — from the node's admin `GET /api/status` (`rb2_node::ops`).

use std::fmt::Write as _;
use std::path::PathBuf;

use anyhow::{Context, bail};
use clap::Args;
use rb2_node::ops::Status;
use rb2_store::lab::LabDir;

#[derive(Debug, Args)]
pub struct StatusArgs {
    /// The lab directory of the running node.
    #[arg(long)]
    pub dir: PathBuf,
}

pub fn run(args: StatusArgs, json: bool) -> anyhow::Result<()> {
    let dir = LabDir(args.dir.clone());
    let Some(api) = crate::client::NodeApi::find(&dir)? else {
        bail!(
            "no node is running for {} (nothing answers at the address in its node.admin): \
             start it with `rb2 node --dir {}`",
            args.dir.display(),
            args.dir.display()
        );
    };
    let bytes = api.get("/api/status")?;
    if json {
        let v: serde_json::Value =
            serde_json::from_slice(&bytes).context("the node's status is not JSON")?;
        return crate::cmd::print_json(&v);
    }
    let status: Status =
        serde_json::from_slice(&bytes).context("the node's status is not a status")?;
    out!("{}", render(&status, rb2_store::clock::now_ms()));
    Ok(())
}

fn short(hex: &str) -> &str {
    hex.get(..8).unwrap_or(hex)
}

fn seq(s: Option<u64>) -> String {
    s.map_or_else(|| "-".to_string(), |s| s.to_string())
}

fn bytes(n: u64) -> String {
    match n {
        n if n >= 1 << 30 => format!("{:.1} GiB", n as f64 / (1u64 << 30) as f64),
        n if n >= 1 << 20 => format!("{:.1} MiB", n as f64 / (1u64 << 20) as f64),
        n if n >= 1 << 10 => format!("{:.1} KiB", n as f64 / 1024.0),
        n => format!("{n} B"),
    }
}

/// The status as the terminal shows it (`now_ms` for "ago").
pub fn render(s: &Status, now_ms: u64) -> String {
    let mut o = String::new();
    let board = match (&s.board.digest, s.board.ready) {
        (Some(d), true) => format!(
            "board {} (derived {} times, the last in {:.1} ms)",
            short(d),
            s.board.derivations,
            s.board.last_derivation_ms
        ),
        _ => "board: deriving its first".to_string(),
    };
    let _ = writeln!(o, "node {}  {} records  {board}", short(&s.lab), s.records);
    let seen = s.peers_seen_ms_ago.map_or_else(
        || "no heads round yet".to_string(),
        |ms| format!("last heads round {:.1} s ago", ms as f64 / 1e3),
    );
    let _ = writeln!(
        o,
        "\npeers: {} answered ({seen}); {} zenoh link(s)",
        s.peers.len(),
        s.zenoh_links
    );
    for p in &s.peers {
        let who = if p.admitted {
            "admitted lab"
        } else {
            "not a lab of this federation"
        };
        let _ = writeln!(
            o,
            "  {}  {who}, claims {} feed(s)",
            short(&p.node),
            p.feeds_claimed
        );
    }
    let _ = writeln!(
        o,
        "\n{:<10} {:<20} {:>7} {:>8} {:>10} {:>6}",
        "feed", "name", "head", "counted", "peers' head", "lag"
    );
    for f in &s.feeds {
        let name = f.name.as_deref().unwrap_or("(root)");
        let name: String = name.chars().take(20).collect();
        let frozen = if f.frozen {
            "  FROZEN (equivocation)"
        } else {
            ""
        };
        let _ = writeln!(
            o,
            "{:<10} {:<20} {:>7} {:>8} {:>10} {:>6}{frozen}",
            short(&f.lab),
            name,
            seq(f.head),
            seq(f.counted_head),
            seq(f.peer_head),
            f.lag
        );
    }
    let _ = writeln!(
        o,
        "\nunverified input held: {} of {}",
        bytes(s.unverified_bytes),
        bytes(s.unverified_budget_bytes)
    );
    if s.rejections.is_empty() {
        let _ = writeln!(o, "rejections since start: none");
    } else {
        let by: Vec<String> = s
            .rejections
            .iter()
            .map(|(k, n)| format!("{k} ×{n}"))
            .collect();
        let _ = writeln!(o, "rejections since start: {}", by.join(", "));
        let _ = writeln!(o, "last rejections (newest last):");
        for r in &s.recent_rejections {
            let ago = now_ms.saturating_sub(r.time_ms) as f64 / 1e3;
            let at = match (&r.lab, r.seq) {
                (Some(l), Some(q)) => format!("lab {} seq {q}", short(l)),
                (Some(l), None) => format!("lab {}", short(l)),
                _ => "an unreadable record".to_string(),
            };
            let _ = writeln!(o, "  {ago:.0} s ago  from {}  {at}: {}", r.origin, r.reason);
        }
    }
    o
}
