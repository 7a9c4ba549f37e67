//! `rb2 node --dir LABDIR`: the lab node daemon.

pub mod export;
pub mod leaderboard;
pub mod network;
pub mod store;

use std::path::PathBuf;

use anyhow::Context;

use clap::Args;

use crate::cmd::node::network::NetworkArgs;
use rb2_node::daemon::NodeHandle;
use rb2_store::lab::LabDir;

#[derive(Debug, Args)]
pub struct NodeArgs {
    /// The lab directory (rb2.toml, lab.key, genesis.rec, cert.rec, store.redb).
    #[arg(long)]
    pub dir: PathBuf,
    /// Overrides of rb2.toml.
    #[command(flatten)]
    pub network: NetworkArgs,
}

pub fn run(args: NodeArgs) -> anyhow::Result<()> {
    crate::logging::init();
    let dir = LabDir(args.dir.clone());
    let mut cfg = dir.load_config()?;
    args.network.apply(&mut cfg);
    let rt = tokio::runtime::Builder::new_multi_thread()
        .enable_all()
        .build()
        .context("starting the runtime")?;
    rt.block_on(async move {
        let node = NodeHandle::start(&dir, &cfg).await?;
        if let Some(addr) = node.http_addr() {
            outln!("rb2 node {} serving http://{addr}/", cfg.lab_name);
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
