//! Deterministic simulation of sync (`rb2 fault-sweep`): the daemon's own pull rounds, live
//! ingest and proof forwarding, run against a seeded network ([`net`]) that drops,
//! duplicates, delays and reorders messages, partitions and heals groups of nodes, and
//! crashes nodes (their in-memory state dropped mid-round, their redb file reopened on
//! restart). The nodes are real: redb stores in a temporary directory, the ledger's full
//! verification, ed25519 signing; only the network and the clock are simulated.
//!
//! Why: the multi-node tests (`tests/tests/it`) run real Zenoh on loopback, which never
//! loses a message and cannot be made to lose one on purpose at a chosen moment. Here one
//! seed is one fault schedule, the same bit for bit on every run (one thread, tokio's
//! paused clock, one RNG), so a failing seed is a replayable bug report.
//!
//! After the last heal every node is restarted, the network stops losing messages, and the
//! run goes on until the nodes agree and stay agreed (or a deadline passes). Then
//! [`check`]: one board digest everywhere; every record an author acknowledged is held by
//! every node (and by its author right after each restart); every store passes strict
//! offline reproduction to the same digest; every equivocation proof is everywhere; the
//! budgets for unverified bytes never passed their limits and hold nothing at the end.

pub mod check;
pub mod net;
pub mod rng;
mod scenario;

pub use scenario::{Scenario, Step};

use std::path::Path;
use std::sync::{Arc, Mutex, RwLock};
use std::time::Duration;

use ed25519_dalek::SigningKey;
use rb2_protocol::author::{Author, BaselinePreset, CertRequest, genesis_body};
use rb2_protocol::body::{Body, Genesis};
use rb2_protocol::ids::{LabId, RecordId};
use rb2_protocol::keys::PublicKey;
use rb2_protocol::record::SignedRecord;
use rb2_store::board::DerivedBoard;
use rb2_store::budget::ByteBudget;
use rb2_store::db::Store;
use rb2_store::lab::State;
use rb2_store::ledger::Ledger;
use tokio::sync::Notify;

use crate::daemon::{KeyExprs, Shared};
use net::{Faults, Net, Sim, World};
use rng::Rng;

/// The virtual wall clock at the start of a run (the certificates' validity begins here).
pub const T0_MS: u64 = 1_700_000_000_000;
const YEAR_MS: u64 = 365 * 24 * 3600 * 1000;
/// Each node's budget for unverified bytes: small, so it binds (a reply chunk of a
/// simulated feed still fits the half the fetches get).
pub const BUDGET_BYTES: usize = 48 << 10;
/// How long after the last heal the nodes have to agree (virtual time); longer than a
/// demotion, so a peer demoted for a reply the network cut short is asked again.
const SETTLE_DEADLINE: Duration = Duration::from_secs(240);
/// Agreement must hold this many checks (one a second) in a row.
const SETTLED_CHECKS: u32 = 5;

/// What one seed's run did and what its checks found.
#[derive(Debug, Clone, serde::Serialize)]
pub struct Outcome {
    pub seed: u64,
    /// Each failed check, one line each; empty when the run passed.
    pub failures: Vec<String>,
    pub nodes: usize,
    pub records: u64,
    pub equivocation: bool,
    /// Equivocation proofs node 0 holds at the end.
    pub proofs: usize,
    pub crashes: usize,
    pub partitions: usize,
    pub delivered: u64,
    pub lost: u64,
    /// Virtual seconds from the last heal until the nodes agreed.
    pub settle_s: f64,
    /// The highest fraction of a budget for unverified bytes held at once, in permille.
    pub budget_peak_permille: u64,
    /// A hash of every delivery and the final state: equal for equal runs.
    pub trace: u64,
}

impl Outcome {
    pub fn passed(&self) -> bool {
        self.failures.is_empty()
    }
}

/// The command that replays `seed`.
pub fn replay_command(seed: u64) -> String {
    format!("rb2 fault-sweep --seed {seed}")
}

/// A signing key drawn from `rng`.
fn key(rng: &mut Rng) -> SigningKey {
    let mut b = [0u8; 32];
    for c in b.chunks_mut(8) {
        c.copy_from_slice(&rng.next_u64().to_le_bytes());
    }
    SigningKey::from_bytes(&b)
}

/// A federation of the seed's own keys: genesis, and each lab's key and certificate.
pub struct Federation {
    pub genesis: Genesis,
    pub genesis_record: SignedRecord,
    pub roots: Vec<SigningKey>,
    pub labs: Vec<(SigningKey, SignedRecord)>,
}

impl Federation {
    fn new(rng: &mut Rng, labs: usize) -> Result<Federation, String> {
        let roots: Vec<SigningKey> = (0..3).map(|_| key(rng)).collect();
        let pubs: Vec<PublicKey> = roots.iter().map(PublicKey::from).collect();
        let genesis = genesis_body("rb2-sim", &pubs, 2, BaselinePreset::Cpu);
        let root0 = roots.first().ok_or("no root")?;
        let genesis_record = SignedRecord::genesis(genesis.clone(), root0, T0_MS)
            .map_err(|e| format!("genesis: {e}"))?;
        let fed = genesis_record.federation();
        let mut out = Vec::new();
        for i in 0..labs {
            let k = key(rng);
            let req = CertRequest {
                lab_key: PublicKey::from(&k),
                lab_name: format!("sim-lab-{i}"),
                org: format!("org-{i}"),
                robot: "simulated".into(),
                valid_from_ms: T0_MS,
                valid_until_ms: T0_MS + YEAR_MS,
            };
            let signers: Vec<&SigningKey> = roots.iter().take(2).collect();
            let cert = req.admit(&fed, &genesis, &signers);
            let rec = Author::new(fed, k.clone())
                .append(Body::LabCert(cert), T0_MS + 1000)
                .map_err(|e| format!("cert: {e}"))?;
            out.push((k, rec));
        }
        Ok(Federation {
            genesis,
            genesis_record,
            roots,
            labs: out,
        })
    }
}

/// Opens node `i`'s store (creating it on first start) and its state, as the daemon does.
fn open_node(
    fed: &Federation,
    dir: &Path,
    i: usize,
    net: &Net,
) -> Result<(Arc<Shared<Sim>>, Arc<ByteBudget>), String> {
    let (key, cert) = fed.labs.get(i).ok_or("no such lab")?;
    let lab = cert.header().lab;
    let path = dir.join(format!("node-{i}.redb"));
    let store = Store::open(&path).map_err(|e| format!("node {i}: {e}"))?;
    store
        .init_genesis(&fed.genesis_record)
        .map_err(|e| format!("node {i}: {e}"))?;
    let mut ledger =
        Ledger::load(&store, &fed.genesis_record).map_err(|e| format!("node {i}: {e}"))?;
    let gap_budget = ByteBudget::new(BUDGET_BYTES - BUDGET_BYTES / 2);
    ledger.set_budget(gap_budget.clone());
    if ledger.feed(&lab).and_then(|f| f.head()).is_none() {
        ledger
            .ingest(&store, vec![cert.bytes().to_vec()])
            .map_err(|e| format!("node {i}: {e}"))?;
    }
    let shared = Arc::new(Shared {
        store,
        budget: ByteBudget::new(BUDGET_BYTES / 2),
        state: Mutex::new(State::new(ledger, key.clone(), lab)),
        board: RwLock::new(Arc::new(DerivedBoard::deriving())),
        influence: RwLock::new(Default::default()),
        board_cache: Mutex::new(Default::default()),
        board_records: Mutex::new(Default::default()),
        board_dirty: Notify::new(),
        sync_now: Notify::new(),
        demoted: Mutex::new(Default::default()),
        keys: KeyExprs::new(&fed.genesis_record.federation()),
        me: lab,
        transport: Sim {
            net: net.clone(),
            me: i,
        },
        campaigns: Default::default(),
        rejections: Default::default(),
        ops: Default::default(),
        failure: tokio::sync::watch::Sender::new(None),
    });
    Ok((shared, gap_budget))
}

/// A node's sync loop, as the daemon's: a pull round (proofs and records side by side)
/// every interval (with jitter), or sooner when ingest asks for one.
async fn node_loop(shared: Arc<Shared<Sim>>, interval: Duration) {
    loop {
        let jitter = Duration::from_millis(
            shared
                .transport
                .net
                .world()
                .rng
                .below(interval.as_millis() as u64 / 2),
        );
        tokio::select! {
            biased;
            _ = shared.sync_now.notified() => {}
            _ = tokio::time::sleep(interval + jitter) => {}
        }
        // At least a tick between rounds, so virtual time always moves.
        tokio::time::sleep(Duration::from_millis(1)).await;
        let _ = tokio::join!(
            crate::daemon::pull_proofs(&shared),
            crate::daemon::pull_round(&shared)
        );
    }
}

/// A running node: its incarnation and its sync loop.
struct Running {
    task: tokio::task::JoinHandle<()>,
    weak: std::sync::Weak<Shared<Sim>>,
    budgets: [Arc<ByteBudget>; 2],
}

/// Per-node bookkeeping across incarnations.
#[derive(Default)]
struct Book {
    /// Records the node's author acknowledged (committed and returned).
    acked: Vec<(u64, RecordId)>,
    /// The highest budget use seen of any incarnation, and the budgets' limits.
    peak: Vec<(usize, usize)>,
    authored: u64,
}

struct Run {
    fed: Federation,
    dir: tempfile::TempDir,
    net: Net,
    running: Vec<Option<Running>>,
    books: Vec<Book>,
    failures: Vec<String>,
    interval: Duration,
    crashes: usize,
    partitions: usize,
}

impl Run {
    fn start_node(&mut self, i: usize) {
        match open_node(&self.fed, self.dir.path(), i, &self.net) {
            Ok((shared, gap_budget)) => {
                // What the author acknowledged before a crash is still there.
                if let Some(book) = self.books.get(i)
                    && let Ok(st) = shared.state.lock()
                {
                    let feed = st.ledger.feed(&shared.me);
                    for (seq, id) in &book.acked {
                        if feed.and_then(|f| f.id_at(*seq)) != Some(*id) {
                            self.failures.push(format!(
                                "node {i}: acknowledged record seq {seq} lost across a restart"
                            ));
                        }
                    }
                }
                let budgets = [shared.budget.clone(), gap_budget];
                let weak = Arc::downgrade(&shared);
                self.net.world().nodes[i] = Some(shared.clone());
                let task = tokio::spawn(node_loop(shared, self.interval));
                self.running[i] = Some(Running {
                    task,
                    weak,
                    budgets,
                });
                // Coming up is a liveliness change: every peer starts a round.
                self.nudge_all();
            }
            Err(e) => self.failures.push(format!("node {i} did not open: {e}")),
        }
    }

    fn nudge_all(&self) {
        for n in self.net.world().nodes.iter().flatten() {
            n.sync_now.notify_one();
        }
    }

    /// Drops node `i`'s in-memory state wherever its tasks are, and waits until nothing
    /// holds its store any more.
    async fn crash(&mut self, i: usize) {
        let Some(r) = self.running.get_mut(i).and_then(Option::take) else {
            return;
        };
        self.crashes += 1;
        self.net.world().nodes[i] = None;
        r.task.abort();
        let _ = r.task.await;
        // Detached ingest tasks of the old incarnation finish on their next poll.
        for _ in 0..10_000 {
            if r.weak.strong_count() == 0 {
                break;
            }
            tokio::task::yield_now().await;
        }
        if r.weak.strong_count() != 0 {
            self.failures
                .push(format!("node {i}: its old incarnation never let go"));
        }
        self.note_budgets(i, &r.budgets);
        self.nudge_all();
    }

    fn note_budgets(&mut self, i: usize, budgets: &[Arc<ByteBudget>; 2]) {
        if let Some(book) = self.books.get_mut(i) {
            for b in budgets {
                book.peak.push((b.peak(), b.limit()));
            }
        }
    }

    async fn author(&mut self, i: usize, bodies: Vec<Body>) {
        let Some(shared) = self.net.world().nodes.get(i).cloned().flatten() else {
            return;
        };
        let n = bodies.len() as u64;
        if let Ok(recs) = crate::daemon::author_and_publish(&shared, bodies).await
            && let Some(book) = self.books.get_mut(i)
        {
            book.authored += n;
            book.acked
                .extend(recs.iter().map(|r| (r.header().seq, r.id())));
        }
    }

    /// Every node's heads and proofs, or `None` while some node is down.
    fn views(&self) -> Option<Vec<String>> {
        let w = self.net.world();
        w.nodes
            .iter()
            .map(|n| {
                let n = n.as_ref()?;
                let st = n.state.lock().ok()?;
                Some(format!(
                    "{:?} {:?}",
                    st.ledger.heads(),
                    st.ledger.equivocators()
                ))
            })
            .collect()
    }
}

/// Runs one seed in a temporary directory under `base`.
pub fn run(seed: u64, base: &Path) -> Outcome {
    let rt = tokio::runtime::Builder::new_current_thread()
        .enable_time()
        .start_paused(true)
        .build();
    let mut outcome = Outcome {
        seed,
        failures: Vec::new(),
        nodes: 0,
        records: 0,
        equivocation: false,
        proofs: 0,
        crashes: 0,
        partitions: 0,
        delivered: 0,
        lost: 0,
        settle_s: 0.0,
        budget_peak_permille: 0,
        trace: 0,
    };
    match rt {
        Ok(rt) => rt.block_on(run_async(seed, base, &mut outcome)),
        Err(e) => outcome.failures.push(format!("runtime: {e}")),
    }
    outcome
}

async fn run_async(seed: u64, base: &Path, out: &mut Outcome) {
    let mut rng = Rng::new(seed);
    let scenario = Scenario::draw(&mut rng);
    out.nodes = scenario.nodes;
    out.equivocation = scenario.equivocator;
    let labs = scenario.nodes + usize::from(scenario.equivocator);
    let fed = match Federation::new(&mut rng, labs) {
        Ok(f) => f,
        Err(e) => return out.failures.push(e),
    };
    let dir = match tempfile::Builder::new()
        .prefix(&format!("rb2-sim-{seed}-"))
        .tempdir_in(base)
    {
        Ok(d) => d,
        Err(e) => return out.failures.push(format!("temporary directory: {e}")),
    };
    let world = World {
        rng: Rng::new(seed.wrapping_mul(0x9e37_79b9_7f4a_7c15) ^ 1),
        faults: scenario.faults,
        group: vec![0; scenario.nodes],
        nodes: vec![None; scenario.nodes],
        labs: fed
            .labs
            .iter()
            .take(scenario.nodes)
            .map(|(_, c)| c.header().lab)
            .collect(),
        trace: 0,
        delivered: 0,
        lost: 0,
    };
    let net = Net::new(world, T0_MS + 10_000);
    let mut run = Run {
        fed,
        dir,
        net,
        running: (0..scenario.nodes).map(|_| None).collect(),
        books: (0..scenario.nodes).map(|_| Book::default()).collect(),
        failures: Vec::new(),
        interval: Duration::from_millis(scenario.interval_ms),
        crashes: 0,
        partitions: 0,
    };
    for i in 0..scenario.nodes {
        run.start_node(i);
    }
    let mut equivocator = scenario::Equivocator::new(&run.fed, scenario.nodes);
    for (at, step) in &scenario.steps {
        tokio::time::sleep_until(run.net.start + Duration::from_millis(*at)).await;
        match step {
            Step::Author { node, bodies } => {
                let bodies =
                    scenario::bodies(&run.fed.genesis, *node, run.books[*node].authored, *bodies);
                run.author(*node, bodies).await;
            }
            Step::Crash(i) => run.crash(*i).await,
            Step::Restart(i) => {
                if run.running.get(*i).is_some_and(Option::is_none) {
                    run.start_node(*i);
                }
            }
            Step::Partition(groups) => {
                run.partitions += 1;
                run.net.world().group.clone_from(groups);
            }
            Step::Heal => {
                run.net.world().group.fill(0);
                run.nudge_all();
            }
            Step::Equivocate(step) => {
                if let Some(e) = equivocator.as_mut() {
                    e.step(*step, &run.net, &mut rng);
                }
            }
        }
    }
    // The last heal: everyone up, one group, nothing lost any more.
    {
        let mut w = run.net.world();
        w.group.fill(0);
        let delay = w.faults.max_delay_ms;
        w.faults = Faults::calm(delay);
    }
    for i in 0..scenario.nodes {
        if run.running[i].is_none() {
            run.start_node(i);
        }
    }
    run.nudge_all();
    let healed = tokio::time::Instant::now();
    let (mut same, mut last) = (0, None);
    while same < SETTLED_CHECKS && healed.elapsed() < SETTLE_DEADLINE {
        tokio::time::sleep(Duration::from_secs(1)).await;
        let views = run.views();
        let agreed = views
            .as_ref()
            .is_some_and(|v| v.windows(2).all(|w| w.first() == w.last()));
        if agreed && views == last {
            same += 1;
        } else {
            same = 0;
            out.settle_s = healed.elapsed().as_secs_f64();
        }
        last = views;
    }
    if same < SETTLED_CHECKS {
        run.failures.push(format!(
            "nodes did not agree within {}s of the last heal (heads and frozen labs: {:?})",
            SETTLE_DEADLINE.as_secs(),
            last
        ));
    }
    // Stop everything, then check each node's store as it is on disk.
    for i in 0..scenario.nodes {
        if let Some(r) = run.running[i].take() {
            r.task.abort();
            let _ = r.task.await;
            run.note_budgets(i, &r.budgets);
        }
    }
    let nodes: Vec<Arc<Shared<Sim>>> = {
        let mut w = run.net.world();
        out.delivered = w.delivered;
        out.lost = w.lost;
        w.nodes.iter_mut().filter_map(Option::take).collect()
    };
    // Pushes still in flight find no node; let them finish.
    for _ in 0..1000 {
        tokio::task::yield_now().await;
    }
    let report = check::check(&run.fed, &nodes, &run.books_view(), equivocator.as_ref());
    run.failures.extend(report.failures);
    out.records = report.records;
    out.proofs = report.proofs;
    out.budget_peak_permille = run
        .books
        .iter()
        .flat_map(|b| b.peak.iter())
        .map(|(p, l)| (*p as u64 * 1000) / (*l).max(1) as u64)
        .max()
        .unwrap_or(0);
    out.crashes = run.crashes;
    out.partitions = run.partitions;
    out.trace = run.net.world().trace ^ report.fingerprint;
    out.failures = std::mem::take(&mut run.failures);
}

impl Run {
    fn books_view(&self) -> Vec<check::NodeBook> {
        self.books
            .iter()
            .zip(&self.fed.labs)
            .map(|(b, (_, cert))| check::NodeBook {
                lab: cert.header().lab,
                acked: b.acked.clone(),
                peaks: b.peak.clone(),
            })
            .collect()
    }
}

/// The labs of `fed`'s nodes.
pub fn lab_ids(fed: &Federation) -> Vec<LabId> {
    fed.labs.iter().map(|(_, c)| c.header().lab).collect()
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Where the nodes' stores go: memory where the system has it (fsync dominates on disk).
    fn base() -> std::path::PathBuf {
        let shm = Path::new("/dev/shm");
        if shm.is_dir() {
            shm.to_path_buf()
        } else {
            std::env::temp_dir()
        }
    }

    /// Runs `seeds` on a few threads; every failure is reported with its replay command.
    fn sweep(seeds: std::ops::Range<u64>) -> Vec<Outcome> {
        let base = base();
        let seeds: Vec<u64> = seeds.collect();
        let mut outcomes: Vec<Outcome> = std::thread::scope(|s| {
            let parts: Vec<_> = seeds
                .chunks(seeds.len().div_ceil(4).max(1))
                .map(|part| {
                    let base = &base;
                    s.spawn(move || part.iter().map(|seed| run(*seed, base)).collect::<Vec<_>>())
                })
                .collect();
            parts
                .into_iter()
                .flat_map(|p| p.join().unwrap_or_default())
                .collect()
        });
        outcomes.sort_by_key(|o| o.seed);
        assert_eq!(outcomes.len(), seeds.len(), "a run panicked");
        let failed: Vec<String> = outcomes
            .iter()
            .filter(|o| !o.passed())
            .map(|o| {
                format!(
                    "seed {}: {} ({})",
                    o.seed,
                    o.failures.join("; "),
                    replay_command(o.seed)
                )
            })
            .collect();
        assert!(failed.is_empty(), "failing seeds:\n{}", failed.join("\n"));
        outcomes
    }

    /// Seed 2 is the first that found nodes holding different sides of a fork never agreeing
    /// (before a frozen lab's log ended at its fork); all 100 are regressions now.
    #[test]
    fn a_hundred_fault_schedules_converge_and_pass_every_check() {
        let outcomes = sweep(0..100);
        // The faults happened: the checks above are not about a quiet network.
        let sum = |f: fn(&Outcome) -> u64| outcomes.iter().map(f).sum::<u64>();
        assert!(sum(|o| o.lost) > 1000, "messages were lost");
        assert!(sum(|o| o.crashes as u64) > 50, "nodes crashed");
        assert!(sum(|o| o.partitions as u64) > 50, "nodes were partitioned");
        assert!(sum(|o| u64::from(o.equivocation)) > 20, "labs equivocated");
        assert!(sum(|o| o.proofs as u64) > 20, "equivocations were found");
        assert!(
            outcomes.iter().any(|o| o.budget_peak_permille > 500),
            "the budget for unverified bytes was put under pressure"
        );
    }

    #[test]
    fn a_seed_replays_bit_for_bit() {
        let (a, b) = (run(7, &base()), run(7, &base()));
        assert_eq!(a.trace, b.trace);
        assert_eq!(
            serde_json::to_string(&a).ok(),
            serde_json::to_string(&b).ok()
        );
        assert_ne!(a.trace, run(8, &base()).trace, "another seed, another run");
    }
}
