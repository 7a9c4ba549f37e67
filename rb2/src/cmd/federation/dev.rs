//! `rb2 dev-federation`: a whole federation on one machine, for the quickstart and tests.
//!
//! Creates `D/root` (three root keys, threshold 2, the genesis) and `D/lab1..labN`, each
//! with its own key, a root-approved certificate (distinct orgs) and an `rb2.toml` whose
//! Zenoh endpoints are on 127.0.0.1 with multicast scouting off, every lab connecting to
//! every other.

use std::path::PathBuf;

use anyhow::bail;
use clap::Args;
use rb2_protocol::author::{BaselinePreset, CertRequest, genesis_body};
use rb2_protocol::keys::PublicKey;
use rb2_protocol::record::SignedRecord;
use rb2_store::keyfile::generate as generate_signing_key;

use rb2_protocol::admission::Request;
use rb2_store::lab::{Config, HttpSection, LabDir, SyncSection, ZenohSection};
use rb2_store::{fsutil, keyfile};

#[derive(Debug, Args)]
pub struct DevFederationArgs {
    /// Number of labs.
    #[arg(long, default_value_t = 3)]
    pub labs: u16,
    /// Directory to create.
    #[arg(long)]
    pub dir: PathBuf,
    /// First Zenoh port; lab i listens on base+i-1 and serves HTTP on base+100+i-1.
    #[arg(long, default_value_t = 17447)]
    pub base_port: u16,
    /// Pull-round period written into each config.
    #[arg(long, default_value_t = 1000)]
    pub sync_interval_ms: u64,
    /// The genesis baselines' recipe (the two-core `cpu` one by default).
    #[arg(long, default_value = "cpu")]
    pub baseline_preset: BaselinePreset,
    #[command(flatten)]
    pub rules: super::GenesisRules,
    /// Set from the global `--json`.
    #[arg(skip)]
    pub json: bool,
}

impl DevFederationArgs {
    /// `labs` labs under `dir` with the defaults of `rb2 dev-federation`.
    pub fn local(labs: u16, dir: PathBuf, sync_interval_ms: u64) -> DevFederationArgs {
        DevFederationArgs {
            labs,
            dir,
            base_port: 20_000,
            sync_interval_ms,
            baseline_preset: BaselinePreset::Cpu,
            rules: super::GenesisRules::default(),
            json: false,
        }
    }
}

/// One created lab.
#[derive(Debug, Clone, serde::Serialize)]
pub struct DevLab {
    pub name: String,
    pub dir: PathBuf,
    pub lab_id: String,
    pub org: String,
    pub zenoh: String,
    pub http: String,
}

pub fn run(mut args: DevFederationArgs, json: bool) -> anyhow::Result<()> {
    args.json |= json;
    let labs = create(&args)?;
    if args.json {
        crate::cmd::print_json(&labs)?;
    } else {
        for l in &labs {
            outln!(
                "{}  {}  org {}  zenoh {}  http {}",
                l.name,
                l.dir.display(),
                l.org,
                l.zenoh,
                l.http
            );
        }
    }
    Ok(())
}

pub fn create(args: &DevFederationArgs) -> anyhow::Result<Vec<DevLab>> {
    if args.labs == 0 {
        bail!("--labs must be at least 1");
    }
    if u32::from(args.base_port) + 100 + u32::from(args.labs) > 65_535 {
        bail!(
            "--base-port {} leaves no room for {} labs",
            args.base_port,
            args.labs
        );
    }
    if args.dir.exists() && std::fs::read_dir(&args.dir)?.next().is_some() {
        bail!("{} exists and is not empty", args.dir.display());
    }
    let root_dir = args.dir.join("root");
    let roots: Vec<_> = (0..3).map(|_| generate_signing_key()).collect();
    for (i, k) in roots.iter().enumerate() {
        keyfile::write_new(&root_dir.join(format!("root-{}.key", i + 1)), k)?;
    }
    let pubs: Vec<PublicKey> = roots.iter().map(PublicKey::from).collect();
    let mut genesis = genesis_body("rb2-dev", &pubs, 2, args.baseline_preset);
    args.rules.apply(&mut genesis)?;
    let now = rb2_store::clock::now_ms();
    let genesis_rec = SignedRecord::genesis(genesis.clone(), &roots[0], now)?;
    let federation = genesis_rec.federation();
    fsutil::write_atomic(&root_dir.join("genesis.rec"), genesis_rec.bytes())?;

    let endpoint = |i: u16| format!("tcp/127.0.0.1:{}", args.base_port + i);
    let mut out = Vec::new();
    for i in 0..args.labs {
        let name = format!("lab{}", i + 1);
        let dir = LabDir(args.dir.join(&name));
        let key = generate_signing_key();
        keyfile::write_new(&dir.key(), &key)?;
        fsutil::write_atomic(&dir.genesis(), genesis_rec.bytes())?;
        let org = format!("org-{}", i + 1);
        let req = CertRequest {
            lab_key: PublicKey::from(&key),
            lab_name: name.clone(),
            org: org.clone(),
            robot: "simulated Franka Panda (rb2-robot, rapier3d)".into(),
            valid_from_ms: now.saturating_sub(60_000),
            valid_until_ms: now + 5 * 365 * 24 * 3600 * 1000,
        };
        // The same steps as `rb2 lab init` → `rb2 federation admit` ×2 → `rb2 lab install-cert`.
        let mut request = Request::cert(federation, &req)?;
        request.admit(&genesis_rec, &roots[..2])?;
        let cert_rec = request.install_cert(&genesis_rec, &key, now)?;
        fsutil::write_atomic(&dir.cert(), cert_rec.bytes())?;
        let http = format!("127.0.0.1:{}", args.base_port + 100 + i);
        let cfg = Config {
            lab_name: name.clone(),
            zenoh: ZenohSection {
                mode: "peer".into(),
                listen: vec![endpoint(i)],
                connect: (0..args.labs).filter(|j| *j != i).map(endpoint).collect(),
                multicast_scouting: false,
                tls: None,
            },
            http: HttpSection {
                listen: Some(http.clone()),
                ..HttpSection::default()
            },
            sync: SyncSection {
                interval_ms: args.sync_interval_ms,
                ..SyncSection::default()
            },
            admin: Default::default(),
            campaigns: Default::default(),
        };
        dir.write_config(&cfg)?;
        out.push(DevLab {
            name,
            dir: dir.0.clone(),
            lab_id: PublicKey::from(&key).lab_id().to_hex(),
            org,
            zenoh: endpoint(i),
            http,
        });
    }
    Ok(out)
}

/// A free TCP port on 127.0.0.1 (bound, then released: a collision is unlikely, not impossible).
pub fn free_port() -> anyhow::Result<u16> {
    Ok(std::net::TcpListener::bind("127.0.0.1:0")?
        .local_addr()?
        .port())
}

/// Moves every lab of a federation made by [`create`] onto free loopback ports (Zenoh, and
/// HTTP when `http`), each lab connecting to every other, so the federation can run beside
/// anything else on this machine (the demo, tests, benchmarks).
pub fn use_free_ports(labs: &[DevLab], http: bool) -> anyhow::Result<Vec<LabDir>> {
    let ports: Vec<(u16, u16)> = labs
        .iter()
        .map(|_| Ok((free_port()?, free_port()?)))
        .collect::<anyhow::Result<_>>()?;
    let endpoint = |p: u16| format!("tcp/127.0.0.1:{p}");
    labs.iter()
        .enumerate()
        .map(|(i, l)| {
            let dir = LabDir(l.dir.clone());
            let mut cfg = dir.load_config()?;
            cfg.zenoh.listen = vec![endpoint(ports[i].0)];
            cfg.zenoh.connect = ports
                .iter()
                .enumerate()
                .filter(|(j, _)| *j != i)
                .map(|(_, p)| endpoint(p.0))
                .collect();
            cfg.http.listen = http.then(|| format!("127.0.0.1:{}", ports[i].1));
            dir.write_config(&cfg)?;
            Ok(dir)
        })
        .collect()
}
