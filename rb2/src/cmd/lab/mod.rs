//! The lab's side of root approvals (see `admission`): joining, and replacing its key.
//!
//! `init` makes a lab directory with a fresh key, the federation's genesis, a node config and
//! the certificate request to send to the root key holders; `install-cert` takes the request
//! back once k roots have signed it and writes `cert.rec`, after which `rb2 node` can start.
//! `rotate-key` makes a new key (`lab.key.next`) and its rotation request; `install-key`, with
//! the node stopped, appends the approved `KeyRotate` (signed by the old key) and switches
//! `lab.key` to the new key, keeping the old one as `lab.key.retired-N`.

pub mod keygen;
pub mod publish;
pub mod submit;

use std::path::PathBuf;

use anyhow::{Context, bail};

use clap::{Args, Subcommand};
use rb2_protocol::author::CertRequest;
use rb2_protocol::keys::PublicKey;
use rb2_store::keyfile::generate as generate_signing_key;

use crate::cmd::node::network::NetworkArgs;
use rb2_protocol::admission::Request;
use rb2_store::lab::read_record;
use rb2_store::lab::{Config, HttpSection, LabDir, SyncSection, ZenohSection};
use rb2_store::{fsutil, keyfile};

/// File name of the certificate request inside a lab directory.
pub const REQUEST_FILE: &str = "cert-request.json";
/// File name of a key rotation request inside a lab directory.
pub const ROTATE_FILE: &str = "rotate-request.json";

const DAY_MS: u64 = 24 * 3600 * 1000;

#[derive(Debug, Subcommand)]
pub enum LabCommand {
    /// Create a lab directory: key, genesis, rb2.toml and a certificate request for the roots.
    Init(InitArgs),
    /// Install the root-approved certificate (the request signed by k roots) as cert.rec.
    InstallCert(InstallArgs),
    /// Start replacing the lab's key: a new key and a rotation request for the roots.
    RotateKey(RotateArgs),
    /// With the node stopped, install the root-approved new key (appends a KeyRotate).
    InstallKey(InstallArgs),
}

#[derive(Debug, Args)]
pub struct RotateArgs {
    /// Lab directory.
    #[arg(long)]
    pub dir: PathBuf,
    /// Set from the global `--json`.
    #[arg(skip)]
    pub json: bool,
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
    /// Network settings written into rb2.toml (defaults: peer mode, no endpoints, no HTTP).
    #[command(flatten)]
    pub network: NetworkArgs,
    /// Set from the global `--json`.
    #[arg(skip)]
    pub json: bool,
}

#[derive(Debug, Args)]
pub struct InstallArgs {
    /// Lab directory (from `rb2 lab init`).
    #[arg(long)]
    pub dir: PathBuf,
    /// The signed request (default: DIR/cert-request.json, or DIR/rotate-request.json).
    pub request: Option<PathBuf>,
    /// Set from the global `--json`.
    #[arg(skip)]
    pub json: bool,
}

pub fn run(cmd: LabCommand, json: bool) -> anyhow::Result<()> {
    match cmd {
        LabCommand::Init(mut args) => {
            args.json |= json;
            init(args)
        }
        LabCommand::InstallCert(mut args) => {
            args.json |= json;
            install(args)
        }
        LabCommand::RotateKey(mut args) => {
            args.json |= json;
            rotate(args)
        }
        LabCommand::InstallKey(mut args) => {
            args.json |= json;
            install_key(args)
        }
    }
}

fn init(args: InitArgs) -> anyhow::Result<()> {
    let dir = LabDir(args.dir.clone());
    if dir.key().exists() {
        bail!("{} already has a lab key", args.dir.display());
    }
    if args.valid_days == 0 {
        bail!("--valid-days must be at least 1");
    }
    let mut cfg = Config {
        lab_name: args.name.clone(),
        zenoh: ZenohSection::default(),
        http: HttpSection::default(),
        sync: SyncSection::default(),
        admin: Default::default(),
        campaigns: Default::default(),
    };
    args.network.apply(&mut cfg);
    let genesis = read_record(&args.genesis)?;
    if !matches!(genesis.body(), rb2_protocol::body::Body::Genesis(_)) {
        bail!("{} is not a genesis record", args.genesis.display());
    }
    let key = generate_signing_key();
    let now = rb2_store::clock::now_ms();
    let request = Request::cert(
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
    dir.write_config(&cfg)?;
    let request_path = args.dir.join(REQUEST_FILE);
    fsutil::write_atomic(&request_path, request.to_json().as_bytes())?;
    if args.json {
        let v = serde_json::json!({
            "dir": args.dir,
            "lab_id": request.lab_id(),
            "federation_id": genesis.federation(),
            "request": request_path,
        });
        crate::cmd::print_json(&v)?;
    } else {
        outln!("lab {} ({})", args.name, request.lab_id());
        outln!("wrote {}", args.dir.display());
        outln!(
            "next: send {} to the federation's root key holders (rb2 federation admit), \
             then run rb2 lab install-cert --dir {}",
            request_path.display(),
            args.dir.display()
        );
    }
    Ok(())
}

fn read_request(args: &InstallArgs, default: &str) -> anyhow::Result<(PathBuf, Request)> {
    let path = args
        .request
        .clone()
        .unwrap_or_else(|| args.dir.join(default));
    let text =
        std::fs::read_to_string(&path).with_context(|| format!("reading {}", path.display()))?;
    let request = Request::from_json(&text).with_context(|| format!("{}", path.display()))?;
    Ok((path, request))
}

fn install(args: InstallArgs) -> anyhow::Result<()> {
    let dir = LabDir(args.dir.clone());
    let (path, request) = read_request(&args, REQUEST_FILE)?;
    let key = keyfile::read(&dir.key())?;
    let genesis = read_record(&dir.genesis())?;
    if dir.cert().exists() {
        bail!("{} already exists", dir.cert().display());
    }
    let rec = request
        .install_cert(&genesis, &key, rb2_store::clock::now_ms())
        .with_context(|| format!("{}", path.display()))?;
    fsutil::write_atomic(&dir.cert(), rec.bytes())?;
    if args.json {
        let v = serde_json::json!({
            "cert": dir.cert(),
            "lab_id": request.lab_id(),
            "record_id": rec.id(),
        });
        crate::cmd::print_json(&v)?;
    } else {
        outln!(
            "installed the certificate of lab {} as {}",
            request.lab_id(),
            dir.cert().display()
        );
        outln!("next: rb2 node --dir {}", args.dir.display());
    }
    Ok(())
}

fn rotate(args: RotateArgs) -> anyhow::Result<()> {
    let dir = LabDir(args.dir.clone());
    if dir.next_key().exists() {
        bail!(
            "a rotation is under way: install it (rb2 lab install-key) or remove {}",
            dir.next_key().display()
        );
    }
    let genesis = read_record(&dir.genesis())?;
    let lab = read_record(&dir.cert())?.header().lab;
    let key = generate_signing_key();
    let request = Request::rotation(genesis.federation(), lab, &key);
    keyfile::write_new(&dir.next_key(), &key)?;
    let path = args.dir.join(ROTATE_FILE);
    fsutil::write_atomic(&path, request.to_json().as_bytes())?;
    if args.json {
        let v = serde_json::json!({
            "lab_id": lab,
            "new_key": PublicKey::from(&key),
            "request": path,
        });
        crate::cmd::print_json(&v)?;
    } else {
        outln!(
            "new key {} for lab {lab} in {}",
            hex::encode(PublicKey::from(&key).as_bytes()),
            dir.next_key().display()
        );
        outln!(
            "next: send {} to the root key holders (rb2 federation admit), then stop the node \
             and run rb2 lab install-key --dir {}",
            path.display(),
            args.dir.display()
        );
    }
    Ok(())
}

fn install_key(args: InstallArgs) -> anyhow::Result<()> {
    let dir = LabDir(args.dir.clone());
    let (path, request) = read_request(&args, ROTATE_FILE)?;
    let opened = rb2_store::lab::open_lab(&dir)
        .context("opening the lab (stop its node first: the key changes under it)")?;
    let lab = opened.lab;
    let genesis = opened.ledger.genesis_record().clone();
    let (body, new_key) = request
        .key_rotate(&genesis, &lab)
        .with_context(|| format!("{}", path.display()))?;
    let next = keyfile::read(&dir.next_key()).context("the new key of this rotation")?;
    if PublicKey::from(&next) != new_key {
        bail!(
            "{} does not hold the key {} that the request rotates to",
            dir.next_key().display(),
            hex::encode(new_key.as_bytes())
        );
    }
    let (store, mut state) = opened.into_state();
    let rec = state
        .author(&store, vec![rb2_protocol::body::Body::KeyRotate(body)])?
        .pop()
        .context("the rotation was not recorded")?;
    drop(state);
    drop(store);
    dir.promote_next_key(rec.header().seq)?;
    if args.json {
        let v = serde_json::json!({
            "lab_id": lab,
            "seq": rec.header().seq,
            "record_id": rec.id(),
            "new_key": new_key,
        });
        crate::cmd::print_json(&v)?;
    } else {
        outln!(
            "lab {lab}: key rotated at seq {}; records from seq {} on are signed with {}",
            rec.header().seq,
            rec.header().seq + 1,
            hex::encode(new_key.as_bytes())
        );
        outln!(
            "the old key is kept as {}",
            dir.retired_key(rec.header().seq).display()
        );
    }
    Ok(())
}
