//! `rb2 node --dir LABDIR`: the lab node daemon.

#[cfg(feature = "sim")]
pub mod campaigns;
pub mod export;
#[cfg(feature = "fault-sim")]
pub mod fault_sweep;
pub mod influence;
pub mod leaderboard;
pub mod network;
pub mod plan;
pub mod plot;
pub mod router;
pub mod status;
pub mod store;
pub mod sync_client;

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
    /// A campaign file (`rb2 campaign plan`) to run and sign as each method finishes,
    /// besides rb2.toml's `[campaigns] run` (repeatable; each resumes from its journal).
    #[arg(long = "campaign", value_name = "FILE")]
    pub campaigns: Vec<PathBuf>,
    /// Device for the campaigns' learned policies: auto, cpu or cuda.
    #[arg(long, default_value = "auto", value_parser = ["auto", "cpu", "cuda"])]
    pub device: String,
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
    let ran = rt.block_on(async move {
        let node = NodeHandle::start(&dir, &cfg).await?;
        if let Some(addr) = node.http_addr() {
            outln!("rb2 node {} serving http://{addr}/", cfg.lab_name);
        }
        let files: Vec<PathBuf> = cfg
            .campaigns
            .run
            .iter()
            .map(|f| dir.0.join(f))
            .chain(args.campaigns.iter().cloned())
            .collect();
        start_campaigns(&node, files, &args.device)?;
        let failed = tokio::select! {
            () = wait_for_signal() => None,
            why = node.failed() => Some(why),
        };
        tracing::info!("shutting down");
        node.shutdown().await;
        match failed {
            // A non-zero exit, so systemd's Restart=on-failure starts it again.
            Some(why) => anyhow::bail!(why),
            None => Ok(()),
        }
    });
    // Everything acknowledged is on disk by now; a board derivation still running on the
    // blocking pool (minutes, on a large log) is abandoned rather than waited for.
    rt.shutdown_timeout(std::time::Duration::from_secs(2));
    ran
}

/// Registers the simulator's campaign runner and hands it `files`.
#[cfg(feature = "sim")]
fn start_campaigns(node: &NodeHandle, files: Vec<PathBuf>, device: &str) -> anyhow::Result<()> {
    let runner = campaigns::SimRunner {
        device: device.to_owned(),
        runtime: tokio::runtime::Handle::current(),
    };
    node.shared
        .campaigns
        .set_runner(std::sync::Arc::new(runner));
    for f in files {
        rb2_node::campaigns::Campaigns::start(&node.shared, f.clone())
            .map_err(anyhow::Error::msg)
            .with_context(|| format!("campaign {}", f.display()))?;
        outln!("running campaign {}", f.display());
    }
    Ok(())
}

/// Without the simulator a node runs no campaigns: naming one is an error.
#[cfg(not(feature = "sim"))]
fn start_campaigns(_: &NodeHandle, files: Vec<PathBuf>, _: &str) -> anyhow::Result<()> {
    if let Some(f) = files.first() {
        anyhow::bail!(
            "campaign {}: this rb2 was built without the simulator and runs no campaigns",
            f.display()
        );
    }
    Ok(())
}

pub(crate) async fn wait_for_signal() {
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
