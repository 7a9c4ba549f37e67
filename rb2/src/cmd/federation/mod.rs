//! Root-side commands. `rb2 federation new`: root keys, the k-of-n threshold and the signed
//! genesis record. `rb2 federation admit`: one root key holder cosigns a lab's certificate
//! request (offline, with their own key file; see `admission`). `rb2 federation revoke`: k
//! root keys revoke a lab key from a sequence number on, as the next record of the root feed
//! (kept in `ROOT/root-feed/`; `rb2 publish` hands it to a node).

pub mod demo;
pub mod dev;
pub mod record;
pub mod synthetic;

use std::path::PathBuf;

use anyhow::{Context, bail};

use clap::{Args, Subcommand};
use ed25519_dalek::SigningKey;
use rb2_protocol::author::{Author, BaselinePreset, genesis_body, revoke};
use rb2_protocol::body::{Body, check_name};
use rb2_protocol::ids::LabId;
use rb2_protocol::keys::PublicKey;
use rb2_protocol::record::SignedRecord;
use rb2_store::keyfile::generate as generate_signing_key;

use rb2_protocol::admission::Request;
use rb2_store::keyfile;

#[derive(Debug, Subcommand)]
pub enum FederationCommand {
    /// Found a federation: root keys, threshold, genesis record.
    New(NewArgs),
    /// Cosign a lab's certificate or key-rotation request with root key(s); k cosignatures
    /// approve it.
    Admit(AdmitArgs),
    /// Revoke a lab's key from a sequence number on (k root keys; writes a root-feed record).
    Revoke(Box<RevokeArgs>),
}

#[derive(Debug, Args)]
pub struct RevokeArgs {
    /// The federation directory from `rb2 federation new` (genesis.rec, root-feed/).
    #[arg(long)]
    pub root_dir: PathBuf,
    /// Root key files (k of them; one must be the key that signed the genesis, which signs
    /// the root feed).
    #[arg(long = "root-key", required = true)]
    pub root_keys: Vec<PathBuf>,
    /// The lab whose key is revoked (lab id, hex).
    #[arg(long)]
    pub lab: LabId,
    /// The revoked public key (hex); records it signs at or after --effective-seq are rejected.
    #[arg(long)]
    pub key: PublicKey,
    /// First sequence number of the lab's feed the revocation applies to.
    #[arg(long)]
    pub effective_seq: u64,
    /// Why (shown on the board).
    #[arg(long)]
    pub reason: String,
    /// Set from the global `--json`.
    #[arg(skip)]
    pub json: bool,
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
    /// Set from the global `--json`.
    #[arg(skip)]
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
    /// Which rb2-baselines recipe the genesis names as the five baselines: `rb2` (the
    /// paper's, for labs with a GPU) or `cpu` (two cores, ~30 min per task). Every lab runs
    /// the same recipe; a baseline trained with another does not count as the baseline.
    #[arg(long, default_value = "rb2")]
    pub baseline_preset: BaselinePreset,
    #[command(flatten)]
    pub rules: GenesisRules,
    /// Set from the global `--json`.
    #[arg(skip)]
    pub json: bool,
}

pub fn run(cmd: FederationCommand, json: bool) -> anyhow::Result<()> {
    match cmd {
        FederationCommand::New(mut args) => {
            args.json |= json;
            new(args)
        }
        FederationCommand::Admit(mut args) => {
            args.json |= json;
            admit(args)
        }
        FederationCommand::Revoke(mut args) => {
            args.json |= json;
            revoke_cmd(*args)
        }
    }
}

fn revoke_cmd(args: RevokeArgs) -> anyhow::Result<()> {
    let genesis = rb2_store::lab::read_record(&args.root_dir.join("genesis.rec"))?;
    let Body::Genesis(g) = genesis.body() else {
        bail!(
            "{}/genesis.rec is not a genesis record",
            args.root_dir.display()
        );
    };
    let key = args.key;
    check_name(&args.reason).map_err(|e| anyhow::anyhow!("--reason: {e}"))?;
    let roots: Vec<SigningKey> = args
        .root_keys
        .iter()
        .map(|p| keyfile::read(p))
        .collect::<Result<_, _>>()?;
    let root_lab = genesis.header().lab;
    let Some(signer) = roots
        .iter()
        .find(|k| PublicKey::from(*k).lab_id() == root_lab)
    else {
        bail!(
            "none of the --root-key files is the key that signed the genesis (it signs the root feed)"
        );
    };
    let refs: Vec<&SigningKey> = roots.iter().collect();
    let body = revoke(
        &genesis.federation(),
        g,
        &refs,
        args.lab,
        key,
        args.effective_seq,
        &args.reason,
    );
    body.verify(&genesis.federation(), g)
        .map_err(|e| anyhow::anyhow!("the revocation would not be accepted: {e}"))?;
    let feed_dir = args.root_dir.join("root-feed");
    let (head, last_time) = root_feed_head(&feed_dir, &genesis)?;
    let mut author = Author::resume(genesis.federation(), root_lab, signer.clone(), Some(head));
    let rec = author.append(
        Body::Revoke(body),
        rb2_store::clock::now_ms().max(last_time),
    )?;
    std::fs::create_dir_all(&feed_dir)
        .with_context(|| format!("creating {}", feed_dir.display()))?;
    let path = feed_dir.join(format!("{:06}.rec", rec.header().seq));
    rb2_store::fsutil::write_atomic(&path, rec.bytes())?;
    if args.json {
        let v = serde_json::json!({"record": path, "id": rec.id(), "seq": rec.header().seq});
        crate::cmd::print_json(&v)?;
    } else {
        outln!(
            "revoked key {} of lab {} from seq {} (root feed seq {})",
            hex::encode(args.key.as_bytes()),
            args.lab,
            args.effective_seq,
            rec.header().seq
        );
        outln!(
            "wrote {}; hand it to any node: rb2 publish --dir LABDIR {}",
            path.display(),
            path.display()
        );
    }
    Ok(())
}

/// The root feed's head and last time: the genesis, then the records in `dir`, checked to
/// form a chain.
fn root_feed_head(
    dir: &std::path::Path,
    genesis: &SignedRecord,
) -> anyhow::Result<((u64, rb2_protocol::ids::RecordId), u64)> {
    let mut head = (0, genesis.id());
    let mut time = genesis.header().time_ms;
    let mut files: Vec<PathBuf> = match std::fs::read_dir(dir) {
        Ok(rd) => rd
            .filter_map(|e| e.ok().map(|e| e.path()))
            .filter(|p| p.extension().is_some_and(|x| x == "rec"))
            .collect(),
        Err(e) if e.kind() == std::io::ErrorKind::NotFound => Vec::new(),
        Err(e) => return Err(e).with_context(|| format!("reading {}", dir.display())),
    };
    files.sort();
    for p in files {
        let rec = rb2_store::lab::read_record(&p)?;
        let h = rec.header();
        if h.lab != genesis.header().lab || h.seq != head.0 + 1 || h.prev != head.1 {
            bail!(
                "{} does not continue the root feed after seq {}",
                p.display(),
                head.0
            );
        }
        head = (h.seq, rec.id());
        time = h.time_ms;
    }
    Ok((head, time))
}

fn admit(args: AdmitArgs) -> anyhow::Result<()> {
    let text = std::fs::read_to_string(&args.request)
        .with_context(|| format!("reading {}", args.request.display()))?;
    let mut request =
        Request::from_json(&text).with_context(|| format!("{}", args.request.display()))?;
    let genesis = rb2_store::lab::read_record(&args.genesis)?;
    let keys: Vec<SigningKey> = args
        .root_keys
        .iter()
        .map(|p| keyfile::read(p))
        .collect::<Result<_, _>>()?;
    let approval = request
        .admit(&genesis, &keys)
        .with_context(|| format!("{}", args.request.display()))?;
    let out = args.out.as_ref().unwrap_or(&args.request);
    rb2_store::fsutil::write_atomic(out, request.to_json().as_bytes())?;
    if args.json {
        crate::cmd::print_json(&approval)?;
    } else {
        outln!("{}", approval.describe());
        outln!(
            "root signatures {:?}: {} of the {} required (of {} root keys){}",
            approval.signed_by,
            approval.signed_by.len(),
            approval.threshold,
            approval.root_keys,
            if approval.complete {
                "; the lab can install it"
            } else {
                "; pass the file to another root key holder"
            }
        );
        outln!("wrote {}", out.display());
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
            .collect::<Result<_, _>>()?
    };
    let pubs: Vec<PublicKey> = keys.iter().map(PublicKey::from).collect();
    if args.threshold == 0 || usize::from(args.threshold) > pubs.len() {
        bail!(
            "--threshold {} is impossible with {} root keys",
            args.threshold,
            pubs.len()
        );
    }
    let mut genesis = genesis_body(&args.name, &pubs, args.threshold, args.baseline_preset);
    genesis.alpha_ppm = (args.alpha * 1e6).round() as u32;
    args.rules.apply(&mut genesis)?;
    let rec = SignedRecord::genesis(genesis.clone(), &keys[0], rb2_store::clock::now_ms())?;
    rb2_store::fsutil::write_atomic(&args.out.join("genesis.rec"), rec.bytes())?;
    let summary = serde_json::json!({
        "federation_id": rec.federation(),
        "name": genesis.name,
        "threshold": genesis.threshold,
        "root_keys": genesis.root_keys,
        "alpha": genesis.alpha(),
        "baselines": genesis.baselines.iter().map(|m| serde_json::json!({"name": m.name, "method_id": m.id()})).collect::<Vec<_>>(),
        "genesis": "genesis.rec",
    });
    rb2_store::fsutil::write_atomic(
        &args.out.join("federation.json"),
        (serde_json::to_string_pretty(&summary)? + "\n").as_bytes(),
    )?;
    if args.json {
        crate::cmd::print_json(&summary)?;
    } else {
        outln!("federation {} ({})", genesis.name, rec.federation());
        outln!(
            "{} of {} root keys, alpha {}",
            genesis.threshold,
            genesis.root_keys.len(),
            genesis.alpha()
        );
        outln!("wrote {}", args.out.display());
    }
    Ok(())
}

/// The genesis field from `--reduced-test-set` flags: sorted by task, one per task.
/// The genesis settings a federation may choose beyond alpha, roots and baselines (the same
/// flags on `rb2 federation new` and `rb2 dev-federation`).
#[derive(Debug, Clone, Default, clap::Args)]
pub struct GenesisRules {
    /// Cut a task's test set to its first N instances, position by position (`TASK=N`,
    /// repeatable; verification then needs N/2 test trials). For demo and smoke-test
    /// federations only: boards say the protocol is reduced. Default: RB2's full protocol.
    #[arg(long = "reduced-test-set", value_name = "TASK=N")]
    pub reduced_test_sets: Vec<rb2_protocol::body::ReducedTestSet>,
    /// At most N new method registrations per lab and period count (`N/PERIOD`: `20/day`,
    /// `5/hour`, `100/7d`; periods are fixed windows of author time). Registrations beyond
    /// it are listed as excluded, and `rb2 submit` refuses to sign them. Default: no cap.
    #[arg(long, value_name = "N/PERIOD")]
    pub registration_cap: Option<rb2_protocol::body::RegistrationCap>,
    /// The ranking version every peer derives the board with, for the federation's whole
    /// life (SPEC.md § Genesis). Default: the latest this build derives.
    #[arg(long, value_name = "N")]
    pub ranking_version: Option<u16>,
}

impl GenesisRules {
    /// Writes these settings into `genesis`, refusing a repeated task or an unknown version.
    pub fn apply(&self, genesis: &mut rb2_protocol::body::Genesis) -> anyhow::Result<()> {
        let mut v = self.reduced_test_sets.clone();
        v.sort_by_key(|r| r.task);
        if let Some(w) = v.windows(2).find(|w| w[0].task == w[1].task) {
            anyhow::bail!("--reduced-test-set names {} twice", w[0].task);
        }
        genesis.reduced_protocol = v;
        genesis.registration_cap = self.registration_cap;
        if let Some(version) = self.ranking_version {
            let supported = rb2_ranker::board::SUPPORTED_VERSIONS;
            if !supported.contains(&version) {
                anyhow::bail!(
                    "--ranking-version {version}: this build derives versions {supported:?}"
                );
            }
            genesis.ranking_version = version;
        }
        genesis.validate().map_err(anyhow::Error::msg)
    }
}
