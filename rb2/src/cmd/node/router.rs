//! `rb2 router`: a federation's Zenoh router (`rb2_node::router`), until Ctrl-C or SIGTERM.

use anyhow::Context;
use clap::Args;
use rb2_node::router::{Router, router_config};

use crate::cmd::node::network::LinkTlsArgs;

#[derive(Debug, Args)]
pub struct RouterArgs {
    /// Endpoint to listen on, e.g. tls/0.0.0.0:7447 (repeatable).
    #[arg(long, required = true)]
    pub listen: Vec<String>,
    /// Another router to connect to (repeatable).
    #[arg(long)]
    pub connect: Vec<String>,
    /// Mutual TLS on every link.
    #[command(flatten)]
    pub tls: LinkTlsArgs,
}

pub fn run(args: RouterArgs) -> anyhow::Result<()> {
    crate::logging::init();
    let tls = args.tls.section();
    let mutual = tls.is_some();
    let config = router_config(&args.listen, &args.connect, tls)?;
    let rt = tokio::runtime::Builder::new_multi_thread()
        .enable_all()
        .build()
        .context("starting the runtime")?;
    rt.block_on(async move {
        let router = Router::start(config).await?;
        outln!(
            "rb2 router listening on {}{}",
            args.listen.join(", "),
            if mutual { " (mutual TLS)" } else { "" }
        );
        crate::cmd::node::wait_for_signal().await;
        router.close().await;
        anyhow::Ok(())
    })
}
