//! Root-side commands. `rb2 federation new`: root keys, the k-of-n threshold and the signed
//! genesis record. `rb2 federation admit`: one root key holder cosigns a lab's certificate
//! request (offline, with their own key file; see `admission`).

use std::path::PathBuf;

use anyhow::{Context, bail};
use clap::{Args, Subcommand};
use ed25519_dalek::SigningKey;
use rb2_protocol::author::genesis_body;
use rb2_protocol::keys::{PublicKey, generate_signing_key};
use rb2_protocol::record::SignedRecord;

use crate::admission::Request;
use crate::keyfile;

#[derive(Debug, Subcommand)]
pub enum FederationCommand {
    /// Found a federation: root keys, threshold, genesis record.
    New(NewArgs),
    /// Cosign a lab's certificate request with root key(s); k cosignatures admit the lab.
    Admit(AdmitArgs),
}

#[derive(Debug, Args)]
pub struct AdmitArgs {
    /// The lab's request (from `rb2 lab init`), possibly already cosigned by other roots.
    pub request: PathBuf,
    /// The federation's genesis record.
    #[arg(long)]
    pub genesis: PathBuf,
    /// Root key file(s) to sign with (repeat the flag).
    #[arg(long = "root-key", required = true)]
    pub root_keys: Vec<PathBuf>,
    /// Where to write the cosigned request (default: replace REQUEST).
    #[arg(long)]
    pub out: Option<PathBuf>,
    /// Print the result as JSON.
    #[arg(long)]
    pub json: bool,
}

#[derive(Debug, Args)]
pub struct NewArgs {
    /// Federation name.
    #[arg(long)]
    pub name: String,
    /// Directory to create (root key files, genesis.rec, federation.json).
    #[arg(long)]
    pub out: PathBuf,
    /// Number of root keys to generate (ignored with --root-key).
    #[arg(long, default_value_t = 3)]
    pub roots: u8,
    /// Existing root key files, one per root holder (repeat the flag). The first signs the genesis.
    #[arg(long = "root-key")]
    pub root_keys: Vec<PathBuf>,
    /// k: root signatures needed to admit a lab, rotate or revoke a key.
    #[arg(long, default_value_t = 2)]
    pub threshold: u8,
    /// Significance level of local and global rankings.
    #[arg(long, default_value_t = 0.05)]
    pub alpha: f64,
    /// Print the result as JSON.
    #[arg(long)]
    pub json: bool,
}

pub fn run(cmd: FederationCommand) -> anyhow::Result<()> {
    match cmd {
        FederationCommand::New(args) => new(args),
        FederationCommand::Admit(args) => admit(args),
    }
}

fn admit(args: AdmitArgs) -> anyhow::Result<()> {
    let text = std::fs::read_to_string(&args.request)
        .with_context(|| format!("reading {}", args.request.display()))?;
    let mut request =
        Request::from_json(&text).with_context(|| format!("{}", args.request.display()))?;
    let genesis = crate::daemon::read_record(&args.genesis)?;
    let keys: Vec<SigningKey> = args
        .root_keys
        .iter()
        .map(|p| keyfile::read(p))
        .collect::<anyhow::Result<_>>()?;
    let approval = request
        .admit(&genesis, &keys)
        .with_context(|| format!("{}", args.request.display()))?;
    let out = args.out.as_ref().unwrap_or(&args.request);
    crate::fsutil::write_atomic(out, request.to_json().as_bytes())?;
    if args.json {
        println!("{}", serde_json::to_string_pretty(&approval)?);
    } else {
        println!(
            "lab {} ({}) of org {:?}, robot {:?}",
            approval.lab_name, approval.lab_id, approval.org, approval.robot
        );
        println!(
            "root signatures {:?}: {} of the {} required (of {} root keys){}",
            approval.signed_by,
            approval.signed_by.len(),
            approval.threshold,
            approval.root_keys,
            if approval.complete {
                "; the lab can install its certificate"
            } else {
                "; pass the file to another root key holder"
            }
        );
        println!("wrote {}", out.display());
    }
    Ok(())
}

fn new(args: NewArgs) -> anyhow::Result<()> {
    if args.out.exists() && std::fs::read_dir(&args.out)?.next().is_some() {
        bail!("{} exists and is not empty", args.out.display());
    }
    if !(args.alpha > 0.0 && args.alpha < 1.0) {
        bail!("--alpha must be in (0, 1), got {}", args.alpha);
    }
    std::fs::create_dir_all(&args.out)
        .with_context(|| format!("creating {}", args.out.display()))?;
    let keys: Vec<SigningKey> = if args.root_keys.is_empty() {
        if args.roots == 0 {
            bail!("--roots must be at least 1");
        }
        (1..=args.roots)
            .map(|i| {
                let k = generate_signing_key();
                keyfile::write_new(&args.out.join(format!("root-{i}.key")), &k)?;
                Ok(k)
            })
            .collect::<anyhow::Result<_>>()?
    } else {
        args.root_keys
            .iter()
            .map(|p| keyfile::read(p))
            .collect::<anyhow::Result<_>>()?
    };
    let pubs: Vec<PublicKey> = keys.iter().map(PublicKey::from).collect();
    if args.threshold == 0 || usize::from(args.threshold) > pubs.len() {
        bail!(
            "--threshold {} is impossible with {} root keys",
            args.threshold,
            pubs.len()
        );
    }
    let mut genesis = genesis_body(&args.name, &pubs, args.threshold);
    genesis.alpha_ppm = (args.alpha * 1e6).round() as u32;
    let rec = SignedRecord::genesis(genesis.clone(), &keys[0], crate::clock::now_ms())?;
    crate::fsutil::write_atomic(&args.out.join("genesis.rec"), rec.bytes())?;
    let summary = serde_json::json!({
        "federation_id": rec.federation(),
        "name": genesis.name,
        "threshold": genesis.threshold,
        "root_keys": genesis.root_keys,
        "alpha": genesis.alpha(),
        "baselines": genesis.baselines.iter().map(|m| serde_json::json!({"name": m.name, "method_id": m.id()})).collect::<Vec<_>>(),
        "genesis": "genesis.rec",
    });
    crate::fsutil::write_atomic(
        &args.out.join("federation.json"),
        (serde_json::to_string_pretty(&summary)? + "\n").as_bytes(),
    )?;
    if args.json {
        println!("{}", serde_json::to_string_pretty(&summary)?);
    } else {
        println!("federation {} ({})", genesis.name, rec.federation());
        println!(
            "{} of {} root keys, alpha {}",
            genesis.threshold,
            genesis.root_keys.len(),
            genesis.alpha()
        );
        println!("wrote {}", args.out.display());
    }
    Ok(())
}
