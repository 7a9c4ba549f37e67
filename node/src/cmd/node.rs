//! `rb2 node --dir LABDIR`: the lab node daemon.

use std::path::PathBuf;

use anyhow::Context;
use clap::Args;

use crate::config::LabDir;
use crate::daemon::NodeHandle;

#[derive(Debug, Args)]
pub struct NodeArgs {
    /// The lab directory (rb2.toml, lab.key, genesis.rec, cert.rec, store.redb).
    #[arg(long)]
    pub dir: PathBuf,
    /// Zenoh mode: peer or client (overrides rb2.toml).
    #[arg(long)]
    pub mode: Option<String>,
    /// Zenoh listen endpoint (repeatable; replaces rb2.toml's list).
    #[arg(long)]
    pub listen: Vec<String>,
    /// Zenoh connect endpoint (repeatable; replaces rb2.toml's list).
    #[arg(long)]
    pub connect: Vec<String>,
    /// HTTP address of the leaderboard and API, e.g. 127.0.0.1:8080.
    #[arg(long)]
    pub http: Option<String>,
    /// Period of the pull round, in milliseconds.
    #[arg(long)]
    pub sync_interval_ms: Option<u64>,
}

pub fn run(args: NodeArgs) -> anyhow::Result<()> {
    crate::logging::init();
    let dir = LabDir(args.dir.clone());
    let mut cfg = dir.load_config()?;
    if let Some(m) = args.mode {
        cfg.zenoh.mode = m;
    }
    if !args.listen.is_empty() {
        cfg.zenoh.listen = args.listen;
    }
    if !args.connect.is_empty() {
        cfg.zenoh.connect = args.connect;
    }
    if let Some(h) = args.http {
        cfg.http.listen = Some(h);
    }
    if let Some(i) = args.sync_interval_ms {
        cfg.sync.interval_ms = i;
    }
    let rt = tokio::runtime::Builder::new_multi_thread()
        .enable_all()
        .build()
        .context("starting the runtime")?;
    rt.block_on(async move {
        let node = NodeHandle::start(&dir, &cfg).await?;
        if let Some(addr) = node.http_addr() {
            println!("rb2 node {} serving http://{addr}/", cfg.lab_name);
        }
        wait_for_signal().await;
        tracing::info!("shutting down");
        node.shutdown().await;
        Ok(())
    })
}

async fn wait_for_signal() {
    #[cfg(unix)]
    {
        use tokio::signal::unix::{SignalKind, signal};
        let mut term = match signal(SignalKind::terminate()) {
            Ok(s) => s,
            Err(_) => {
                let _ = tokio::signal::ctrl_c().await;
                return;
            }
        };
        tokio::select! {
            _ = tokio::signal::ctrl_c() => {}
            _ = term.recv() => {}
        }
    }
    #[cfg(not(unix))]
    {
        let _ = tokio::signal::ctrl_c().await;
    }
}
