//! `rb2 lab init` and `rb2 lab install-cert`: the lab's side of admission (see `admission`).
//!
//! `init` makes a lab directory with a fresh key, the federation's genesis, a node config and
//! the certificate request to send to the root key holders; `install-cert` takes the request
//! back once k roots have signed it and writes `cert.rec`, after which `rb2 node` can start.

use std::path::PathBuf;

use anyhow::{Context, bail};
use clap::{Args, Subcommand};
use rb2_protocol::author::CertRequest;
use rb2_protocol::keys::{PublicKey, generate_signing_key};

use crate::admission::Request;
use crate::config::{Config, HttpSection, LabDir, SyncSection, ZenohSection};
use crate::daemon::read_record;
use crate::{fsutil, keyfile};

/// File name of the request inside a lab directory.
pub const REQUEST_FILE: &str = "cert-request.json";

const DAY_MS: u64 = 24 * 3600 * 1000;

#[derive(Debug, Subcommand)]
pub enum LabCommand {
    /// Create a lab directory: key, genesis, rb2.toml and a certificate request for the roots.
    Init(InitArgs),
    /// Install the root-approved certificate (the request signed by k roots) as cert.rec.
    InstallCert(InstallArgs),
}

#[derive(Debug, Args)]
pub struct InitArgs {
    /// Lab directory to create.
    #[arg(long)]
    pub dir: PathBuf,
    /// The federation's genesis record (from `rb2 federation new`).
    #[arg(long)]
    pub genesis: PathBuf,
    /// The lab's name as it appears on the board.
    #[arg(long)]
    pub name: String,
    /// The institution (independent verification compares orgs; the roots check it).
    #[arg(long)]
    pub org: String,
    /// Robot description.
    #[arg(long, default_value = "Franka Emika Panda")]
    pub robot: String,
    /// Requested validity of the certificate, in days from now.
    #[arg(long, default_value_t = 730)]
    pub valid_days: u64,
    /// Zenoh mode: `peer` or `client`.
    #[arg(long, default_value = "peer")]
    pub mode: String,
    /// Zenoh endpoints to listen on (repeat).
    #[arg(long)]
    pub listen: Vec<String>,
    /// Zenoh endpoints of peers or routers (repeat).
    #[arg(long)]
    pub connect: Vec<String>,
    /// HTTP address of the leaderboard and API, e.g. 127.0.0.1:8080.
    #[arg(long)]
    pub http: Option<String>,
    /// Period of the pull round that repairs anything the live push missed.
    #[arg(long, default_value_t = SyncSection::default().interval_ms)]
    pub sync_interval_ms: u64,
    /// Print the result as JSON.
    #[arg(long)]
    pub json: bool,
}

#[derive(Debug, Args)]
pub struct InstallArgs {
    /// Lab directory (from `rb2 lab init`).
    #[arg(long)]
    pub dir: PathBuf,
    /// The signed request (default: DIR/cert-request.json).
    pub request: Option<PathBuf>,
    /// Print the result as JSON.
    #[arg(long)]
    pub json: bool,
}

pub fn run(cmd: LabCommand) -> anyhow::Result<()> {
    match cmd {
        LabCommand::Init(args) => init(args),
        LabCommand::InstallCert(args) => install(args),
    }
}

fn init(args: InitArgs) -> anyhow::Result<()> {
    let dir = LabDir(args.dir.clone());
    if dir.key().exists() {
        bail!("{} already has a lab key", args.dir.display());
    }
    if !matches!(args.mode.as_str(), "peer" | "client") {
        bail!("--mode must be peer or client, got {:?}", args.mode);
    }
    if args.sync_interval_ms == 0 {
        bail!("--sync-interval-ms must be at least 1");
    }
    if args.valid_days == 0 {
        bail!("--valid-days must be at least 1");
    }
    let genesis = read_record(&args.genesis)?;
    if !matches!(genesis.body(), rb2_protocol::body::Body::Genesis(_)) {
        bail!("{} is not a genesis record", args.genesis.display());
    }
    let key = generate_signing_key();
    let now = crate::clock::now_ms();
    let request = Request::new(
        genesis.federation(),
        &CertRequest {
            lab_key: PublicKey::from(&key),
            lab_name: args.name.clone(),
            org: args.org.clone(),
            robot: args.robot.clone(),
            valid_from_ms: now,
            valid_until_ms: now.saturating_add(args.valid_days.saturating_mul(DAY_MS)),
        },
    )?;
    keyfile::write_new(&dir.key(), &key)?;
    fsutil::write_atomic(&dir.genesis(), genesis.bytes())?;
    dir.write_config(&Config {
        lab_name: args.name.clone(),
        zenoh: ZenohSection {
            mode: args.mode,
            listen: args.listen,
            connect: args.connect,
            multicast_scouting: false,
        },
        http: HttpSection { listen: args.http },
        sync: SyncSection {
            interval_ms: args.sync_interval_ms,
        },
    })?;
    let request_path = args.dir.join(REQUEST_FILE);
    fsutil::write_atomic(&request_path, request.to_json().as_bytes())?;
    if args.json {
        let v = serde_json::json!({
            "dir": args.dir,
            "lab_id": request.lab_id(),
            "federation_id": genesis.federation(),
            "request": request_path,
        });
        println!("{}", serde_json::to_string_pretty(&v)?);
    } else {
        println!("lab {} ({})", args.name, request.lab_id());
        println!("wrote {}", args.dir.display());
        println!(
            "next: send {} to the federation's root key holders (rb2 federation admit), \
             then run rb2 lab install-cert --dir {}",
            request_path.display(),
            args.dir.display()
        );
    }
    Ok(())
}

fn install(args: InstallArgs) -> anyhow::Result<()> {
    let dir = LabDir(args.dir.clone());
    let path = args
        .request
        .clone()
        .unwrap_or_else(|| args.dir.join(REQUEST_FILE));
    let text =
        std::fs::read_to_string(&path).with_context(|| format!("reading {}", path.display()))?;
    let request = Request::from_json(&text).with_context(|| format!("{}", path.display()))?;
    let key = keyfile::read(&dir.key())?;
    let genesis = read_record(&dir.genesis())?;
    if dir.cert().exists() {
        bail!("{} already exists", dir.cert().display());
    }
    let rec = request
        .install(&genesis, &key, crate::clock::now_ms())
        .with_context(|| format!("{}", path.display()))?;
    fsutil::write_atomic(&dir.cert(), rec.bytes())?;
    if args.json {
        let v = serde_json::json!({
            "cert": dir.cert(),
            "lab_id": request.lab_id(),
            "record_id": rec.id(),
        });
        println!("{}", serde_json::to_string_pretty(&v)?);
    } else {
        println!(
            "installed the certificate of {} ({}) as {}",
            request.cert.lab_name,
            request.lab_id(),
            dir.cert().display()
        );
        println!("next: rb2 node --dir {}", args.dir.display());
    }
    Ok(())
}
