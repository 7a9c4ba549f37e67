//! `rb2 demo`: several labs on this machine, end to end, in one command.
//!
//! It creates a local federation (root + N labs on 127.0.0.1, multicast scouting off),
//! starts every lab's node in this process, has each lab sign and gossip trial results, waits
//! until every node holds every record, then checks that all boards have the same digest and
//! that an offline reproduction of an export gives it too.
//!
//! The trial results come from a seeded per-lab, per-method skill model
//! (`synthetic_results`), not from robot runs: the tch baselines that would produce real
//! simulator results are a later milestone. The model is honest about what it is: a
//! method's skill plus a lab offset (RB2's "absolute scores do not transfer") plus noise.

use std::path::PathBuf;
use std::time::{Duration, Instant};

use anyhow::{Context, bail};
use rand::{Rng, SeedableRng};
use rb2_protocol::author::{BASELINES, BaselinePreset, baseline_descriptor};
use rb2_protocol::ids::Digest;
use rb2_protocol::results::{EvalResults, MethodIdentity, MethodInfo, TrialResult};
use rb2_protocol::task::{MetricKind, Split, Task};

use crate::cmd::federation::dev::{DevFederationArgs, create, use_free_ports};
use rb2_node::daemon::NodeHandle;

/// Trial results of `method` at one lab: the protocol's full test set, each trial's metric
/// drawn around `skill` with a deterministic pseudo-random wobble from `seed`.
pub fn synthetic_results(
    task: Task,
    method: &str,
    skill: f64,
    seed: u64,
    campaign: &str,
) -> EvalResults {
    let protocol = task.protocol();
    let threshold = f64::from(protocol.metric.success_threshold_ppm) / 1e6;
    let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(seed);
    let mut uniform = move || rng.r#gen::<f64>();
    let trials = protocol
        .instances(Split::Test, seed)
        .iter()
        .map(|inst| {
            let raw = (skill + (uniform() - 0.5) * 0.4).clamp(0.0, 1.0);
            let metric = match protocol.metric.kind {
                MetricKind::Binary => f64::from(u8::from(uniform() < raw)),
                MetricKind::Fraction => (raw * 1e4).round() / 1e4,
            };
            TrialResult {
                object: inst.object.id,
                position: inst.position.id,
                split: Split::Test,
                metric,
                success: metric >= threshold,
            }
        })
        .collect();
    EvalResults {
        task,
        protocol_version: protocol.version,
        method: MethodInfo::new(method, "1.0.0", synthetic_identity(method)),
        campaign: campaign.into(),
        profile: "lab-a".into(),
        seed,
        trials,
    }
}

/// The identity the model's results claim: for a baseline's name, the dev federation's
/// genesis baseline (the `cpu` recipe; the model stands in for it until the demo trains the
/// real baselines), otherwise hashes derived from the name.
fn synthetic_identity(method: &str) -> MethodIdentity {
    if let Some(b) = baseline_descriptor(method, BaselinePreset::Cpu) {
        return MethodIdentity {
            code_hash: b.code_hash,
            config_hash: b.config_hash,
            weights_hash: Digest(*blake3::hash(format!("rb2-demo/{method}").as_bytes()).as_bytes()),
        };
    }
    let d = |what: &str| {
        Digest(*blake3::hash(format!("rb2-demo/{what}/{method}").as_bytes()).as_bytes())
    };
    MethodIdentity {
        code_hash: d("code"),
        config_hash: d("config"),
        weights_hash: d("weights"),
    }
}

/// Skill of each method in the model: the RB2 paper's ordering, and a new method that beats it.
fn skill(method: &str, task: Task) -> f64 {
    let base = match method {
        "BC-Open" => 0.78,
        "NDP" => 0.62,
        "BC-Closed" => 0.55,
        "BC-LSTM" => 0.47,
        "MOReL" => 0.20,
        _ => 0.86,
    };
    match task {
        Task::Insertion => base * 0.9,
        _ => base,
    }
}

#[derive(Debug, clap::Args)]
pub struct DemoArgs {
    /// Number of labs.
    #[arg(long, default_value_t = 3)]
    pub labs: u16,
    /// Where to create the federation (default: a new directory under the system temp dir).
    #[arg(long)]
    pub dir: Option<PathBuf>,
    /// Keep the nodes running (and their HTML leaderboards served) until Ctrl-C.
    #[arg(long)]
    pub serve: bool,
}

pub fn run(args: DemoArgs) -> anyhow::Result<()> {
    crate::logging::init();
    if args.labs < 2 {
        bail!("the demo needs at least 2 labs");
    }
    let dir = match args.dir {
        Some(d) => d,
        None => std::env::temp_dir().join(format!("rb2-demo-{}", rb2_store::clock::now_ms())),
    };
    let labs = create(&DevFederationArgs {
        labs: args.labs,
        dir: dir.clone(),
        base_port: 20_000,
        sync_interval_ms: 500,
        json: false,
    })?;
    // Free ports, so the demo runs beside anything else on this machine.
    let dirs = use_free_ports(&labs, true)?;
    outln!("rb2 demo: {} labs in {}", labs.len(), dir.display());
    let rt = tokio::runtime::Builder::new_multi_thread()
        .enable_all()
        .build()?;
    rt.block_on(async move {
        let mut nodes = Vec::new();
        for d in &dirs {
            nodes.push(NodeHandle::start(d, &d.load_config()?).await?);
        }
        // Every lab runs the five baselines on pouring and insertion next to a new method
        // that lab 1 proposes; labs of two other orgs re-run it, which promotes it.
        let mut submitted = 0;
        for (i, node) in nodes.iter().enumerate() {
            let lab_offset = 0.08 * (i as f64 - 1.0);
            for task in [Task::Pouring, Task::Insertion] {
                let mut methods: Vec<&str> = BASELINES.to_vec();
                methods.push("DiffusionPolicy");
                for (k, m) in methods.iter().enumerate() {
                    let seed = 1000 * i as u64 + 10 * u64::from(task.code()) + k as u64;
                    let r = synthetic_results(
                        task,
                        m,
                        (skill(m, task) + lab_offset).clamp(0.0, 1.0),
                        seed,
                        "demo",
                    );
                    let bodies = {
                        let st = node
                            .shared
                            .state
                            .lock()
                            .map_err(|_| anyhow::anyhow!("poisoned"))?;
                        rb2_store::submit::bodies_for(&r, &st.ledger)?
                    };
                    submitted += node.author(bodies).await?.len();
                }
            }
            outln!("  lab{} signed its results", i + 1);
        }
        let total = submitted as u64 + nodes.len() as u64;
        let t = Instant::now();
        while nodes
            .iter()
            .any(|n| n.shared.store.len().unwrap_or(0) < total)
        {
            if t.elapsed() > Duration::from_secs(60) {
                bail!("records did not reach every node within 60 s");
            }
            tokio::time::sleep(Duration::from_millis(50)).await;
        }
        outln!(
            "  all {total} records reached all {} nodes in {:.2} s",
            nodes.len(),
            t.elapsed().as_secs_f64()
        );
        // Boards re-derive shortly after the last record: wait for them to agree.
        let digests = |nodes: &[NodeHandle]| {
            nodes
                .iter()
                .map(|n| {
                    n.shared
                        .board
                        .read()
                        .map(|b| {
                            (
                                b.digest.clone(),
                                b.board.as_ref().map_or(0, |b| b.counts.records),
                            )
                        })
                        .unwrap_or_default()
                })
                .collect::<Vec<_>>()
        };
        let t = Instant::now();
        loop {
            let d = digests(&nodes);
            if d.iter().all(|x| x == &d[0] && x.1 == total) {
                break;
            }
            if t.elapsed() > Duration::from_secs(60) {
                bail!("boards did not converge: {d:?}");
            }
            tokio::time::sleep(Duration::from_millis(100)).await;
        }
        let board = nodes[0]
            .shared
            .board
            .read()
            .map_err(|_| anyhow::anyhow!("poisoned"))?
            .clone();
        if let Some(b) = &board.board {
            out!("{}", rb2_node::web::render_text(b));
        }
        outln!();
        for (i, n) in nodes.iter().enumerate() {
            outln!(
                "  lab{} board digest {}  http://{}/",
                i + 1,
                digests(std::slice::from_ref(n))[0].0,
                n.http_addr().map(|a| a.to_string()).unwrap_or_default()
            );
        }
        outln!("  every node derived the same board");
        let export = {
            let st = nodes[0]
                .shared
                .state
                .lock()
                .map_err(|_| anyhow::anyhow!("poisoned"))?;
            rb2_store::export::snapshot(&nodes[0].shared.store, &st.ledger)?
        };
        let path = dir.join("export.rb2");
        rb2_store::fsutil::write_atomic(&path, &export.to_bytes())?;
        let (_, reproduced) = rb2_store::export::reproduce(
            &rb2_protocol::export::Export::from_bytes(&std::fs::read(&path)?)?,
        )?;
        if reproduced.digest != board.digest {
            bail!(
                "offline reproduction gave {} instead of {}",
                reproduced.digest,
                board.digest
            );
        }
        outln!(
            "  offline reproduction of {} gives the same digest: {}",
            path.display(),
            reproduced.digest
        );
        if args.serve {
            outln!("serving the leaderboards; Ctrl-C to stop");
            tokio::signal::ctrl_c()
                .await
                .context("waiting for Ctrl-C")?;
        }
        for n in nodes {
            n.shutdown().await;
        }
        Ok(())
    })
}
