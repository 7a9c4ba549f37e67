//! `rb2 sync --genesis FILE --connect ENDPOINT… --out LOG`: the whole signed log of a
//! federation, for anyone (no lab key, no lab directory), verified as a node verifies it and
//! written as an export that `rb2 reproduce` reads. What it has verified stays in a store
//! beside the output (`--state`, default `LOG.sync`): a second run fetches only what is new,
//! and a run stopped with Ctrl-C resumes where it was. `--tls-ca/--tls-cert/--tls-key` reach a
//! federation whose links are mutual TLS only. The pulling is `rb2_node::sync_client`.

use std::path::PathBuf;
use std::time::Duration;

use anyhow::Context;
use clap::Args;

use crate::cmd::node::network::LinkTlsArgs;

#[derive(Debug, Args)]
pub struct SyncArgs {
    /// The federation's genesis record: every record pulled is checked against it.
    #[arg(long)]
    pub genesis: PathBuf,
    /// A peer's Zenoh endpoint to pull from, e.g. `tcp/node.lab.example.org:7447`
    /// (repeatable; any one honest peer is enough).
    #[arg(long = "connect", value_name = "ENDPOINT", required = true)]
    pub connect: Vec<String>,
    /// The export file to write.
    #[arg(long)]
    pub out: PathBuf,
    /// Where the verified log is kept between runs (default: OUT.sync).
    #[arg(long)]
    pub state: Option<PathBuf>,
    /// Mutual TLS on the links (a federation whose links are TLS only).
    #[command(flatten)]
    pub tls: LinkTlsArgs,
    /// Seconds to keep pulling at most.
    #[arg(long, default_value_t = 120)]
    pub timeout: u64,
}

pub fn run(args: SyncArgs, json: bool) -> anyhow::Result<()> {
    crate::logging::init();
    let genesis = rb2_store::lab::read_record(&args.genesis)?;
    let state = args.state.clone().unwrap_or_else(|| {
        let mut s = args.out.clone().into_os_string();
        s.push(".sync");
        PathBuf::from(s)
    });
    std::fs::create_dir_all(&state).with_context(|| format!("creating {}", state.display()))?;
    let rt = tokio::runtime::Builder::new_multi_thread()
        .enable_all()
        .build()?;
    let (report, store, ledger) = rt.block_on(rb2_node::sync_client::sync(
        &state.join("store.redb"),
        &genesis,
        &rb2_node::sync_client::client_config(&args.connect, args.tls.clone().section()),
        Duration::from_secs(args.timeout),
    ))?;
    let export = rb2_store::export::snapshot(&store, &ledger)?;
    rb2_store::fsutil::write_atomic(&args.out, &export.to_bytes())?;
    let summary = serde_json::json!({
        "out": args.out,
        "records": report.records,
        "new": report.new,
        "rounds": report.rounds,
        "caught_up": report.caught_up,
        "digest": export.digest,
    });
    if json {
        crate::cmd::print_json(&summary)?;
    } else {
        outln!(
            "{} records ({} new) in {}; board digest {}",
            report.records,
            report.new,
            args.out.display(),
            export.digest
        );
        if !report.caught_up {
            outln!("stopped at the time limit before the peers had nothing more: run it again");
        }
    }
    Ok(())
}

#[derive(Debug, Args)]
pub struct MirrorArgs {
    /// The federation's genesis record: every record pulled is checked against it.
    #[arg(long)]
    pub genesis: PathBuf,
    /// A peer's Zenoh endpoint to pull from (repeatable).
    #[arg(long = "connect", value_name = "ENDPOINT", required = true)]
    pub connect: Vec<String>,
    /// Where the public, read-only HTTP surface listens (the page, /api/board, /api/heads,
    /// /api/export), e.g. `0.0.0.0:8080`.
    #[arg(long)]
    pub http: String,
    /// Where the verified log is kept (a store of its own; resumed on restart).
    #[arg(long)]
    pub state: PathBuf,
    /// Mutual TLS on the links (a federation whose links are TLS only).
    #[command(flatten)]
    pub tls: LinkTlsArgs,
    /// Milliseconds between pull rounds.
    #[arg(long, default_value_t = 2000)]
    pub interval_ms: u64,
    /// Most leave-one-lab-out and leave-one-campaign-out refits behind the page's "what the
    /// ranking hangs on" section (run in the background once the board is still; 0: none).
    #[arg(long, default_value_t = 64)]
    pub influence_refits: usize,
}

/// `rb2 mirror`: a keyless node that syncs every feed, re-derives the board and serves the
/// read-only web page and API (`rb2_node::sync_client::mirror`), until Ctrl-C.
pub fn mirror(args: MirrorArgs) -> anyhow::Result<()> {
    crate::logging::init();
    let genesis = rb2_store::lab::read_record(&args.genesis)?;
    std::fs::create_dir_all(&args.state)
        .with_context(|| format!("creating {}", args.state.display()))?;
    let rt = tokio::runtime::Builder::new_multi_thread()
        .enable_all()
        .build()?;
    let ran = rt.block_on(async {
        let listener = tokio::net::TcpListener::bind(&args.http)
            .await
            .with_context(|| format!("listening on {}", args.http))?;
        outln!("rb2 mirror serving http://{}/", listener.local_addr()?);
        let (stop, stop_rx) = tokio::sync::watch::channel(false);
        tokio::spawn(async move {
            let _ = tokio::signal::ctrl_c().await;
            let _ = stop.send(true);
        });
        let http = rb2_store::lab::HttpSection {
            influence_refits: args.influence_refits,
            ..Default::default()
        };
        rb2_node::sync_client::mirror(
            &args.state.join("store.redb"),
            &genesis,
            &rb2_node::sync_client::client_config(&args.connect, args.tls.clone().section()),
            listener,
            Duration::from_millis(args.interval_ms.max(100)),
            &http,
            stop_rx,
        )
        .await?;
        anyhow::Ok(())
    });
    rt.shutdown_timeout(Duration::from_secs(2));
    ran
}
