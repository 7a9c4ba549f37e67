//! `rb2 router`: a federation's Zenoh router (`rb2_node::router`), until Ctrl-C or SIGTERM.

use std::path::PathBuf;

use anyhow::Context;
use clap::Args;
use rb2_node::router::{Router, router_config};
use rb2_store::lab::TlsSection;

#[derive(Debug, Args)]
pub struct RouterArgs {
    /// Endpoint to listen on, e.g. tls/0.0.0.0:7447 (repeatable).
    #[arg(long, required = true)]
    pub listen: Vec<String>,
    /// Another router to connect to (repeatable).
    #[arg(long)]
    pub connect: Vec<String>,
    /// The federation's link CA certificate (PEM): with --tls-cert and --tls-key, mutual TLS
    /// on every link, as `[zenoh.tls]` gives a node.
    #[arg(long, requires_all = ["tls_cert", "tls_key"])]
    pub tls_ca: Option<PathBuf>,
    /// This router's link certificate (PEM).
    #[arg(long, requires = "tls_ca")]
    pub tls_cert: Option<PathBuf>,
    /// Its private key (PEM, PKCS#8).
    #[arg(long, requires = "tls_ca")]
    pub tls_key: Option<PathBuf>,
}

pub fn run(args: RouterArgs) -> anyhow::Result<()> {
    crate::logging::init();
    let tls = match (args.tls_ca, args.tls_cert, args.tls_key) {
        (Some(ca), Some(certificate), Some(key)) => Some(TlsSection {
            ca,
            certificate,
            key,
        }),
        _ => None,
    };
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
