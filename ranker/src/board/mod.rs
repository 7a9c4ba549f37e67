//! The leaderboard as a pure function of (the verified records up to a cut, the ranking
//! version) — DESIGN §2, §6, §7.
//!
//! Why a pure function: no node trusts another node's rankings, so every peer must be able to
//! recompute the board from the signed records alone and get the same bytes; `rb2 reproduce`
//! does the same offline. `derive` sorts the records by id, reads them into facts (`facts`),
//! applies the trust rules (`trust`), ranks per (lab, task, campaign) with Tukey HSD and
//! globally with Plackett-Luce (`tables`), and assembles a `Board` (`types`) whose canonical
//! JSON bytes have a BLAKE3 digest peers compare. The bootstrap's seed is derived from the
//! cut's digest, so every peer draws the same replicates; nothing here reads a clock or an
//! entropy source. The genesis's `ranking_version` picks the arithmetic (`crate::version`:
//! version 1 is kept verbatim in `crate::v1` so old federations keep their board bytes); the
//! rules and the board's shape are the same for every version, except where a version says
//! otherwise (version 3 suggests baselines from the ranked fit).

mod facts;
mod samples;
mod tables;
pub mod trust;
mod types;

use std::collections::{BTreeMap, BTreeSet};

use rb2_protocol::body::{Genesis, Head};
use rb2_protocol::ids::{FederationId, LabId, MethodId, RecordId};
use rb2_protocol::record::SignedRecord;
use rb2_protocol::task::Task;

pub use samples::{SampleGroup, Samples};
pub use tables::{BOOTSTRAP_REPLICATES, LocalCache, OVERALL};
pub use types::*;

use facts::{MethodFacts, TrustFacts};
use tables::{LocalResult, global_fits, local_results, restrict};
use trust::{TaskVerification, promote, task_state, verify_on_task};
use types::finite;

use crate::global::GlobalRanking;
use crate::version::RankingVersion;

/// The ranking versions this build derives (a genesis's `ranking_version`; `crate::version`
/// says what each is). A genesis naming another version is refused rather than silently
/// ranked differently from its other peers.
pub const SUPPORTED_VERSIONS: [u16; RankingVersion::SUPPORTED.len()] = {
    let mut out = [0; RankingVersion::SUPPORTED.len()];
    let mut i = 0;
    while i < out.len() {
        out[i] = RankingVersion::SUPPORTED[i].number();
        i += 1;
    }
    out
};

/// The ranking version new federations get.
pub const LATEST_VERSION: u16 = RankingVersion::LATEST.number();

/// The version number in the bootstrap seed: 1 for every version, so that all versions draw
/// the same replicates from the same cut and differ only in their arithmetic.
const BOOTSTRAP_SEED_VERSION: u16 = 1;

/// How many suggested baselines each scope lists.
pub const SUGGESTED: usize = 3;

/// What the board is derived from.
#[derive(Debug, Clone)]
pub struct BoardInput {
    pub federation: FederationId,
    pub genesis: Genesis,
    /// Verified records, in any order (duplicates of one id are counted once; the genesis
    /// record may be included and is ignored).
    pub records: Vec<SignedRecord>,
    /// Equivocations the caller knows of: (lab, lowest conflicting seq). Two records in one
    /// slot among `records` and valid `EquivocationProof` records are found as well.
    pub equivocators: Vec<(LabId, u64)>,
    /// The heads the board is for. Records of labs outside it or beyond their head are left
    /// out; empty means "every record given" (the cut is then the highest record per feed).
    pub cut: Vec<Head>,
}

/// A `BoardInput` over borrowed records: a node derives from the records it keeps in memory
/// without copying them. The board is the same whichever form it is derived from.
#[derive(Debug, Clone)]
pub struct BoardRefs<'a> {
    pub federation: FederationId,
    pub genesis: Genesis,
    pub records: Vec<&'a SignedRecord>,
    pub equivocators: Vec<(LabId, u64)>,
    pub cut: Vec<Head>,
}

impl BoardInput {
    /// This input over borrowed records.
    pub fn refs(&self) -> BoardRefs<'_> {
        BoardRefs {
            federation: self.federation,
            genesis: self.genesis.clone(),
            records: self.records.iter().collect(),
            equivocators: self.equivocators.clone(),
            cut: self.cut.clone(),
        }
    }
}

/// Why no board could be derived.
#[derive(Debug, Clone, PartialEq, Eq, thiserror::Error)]
pub enum BoardError {
    #[error(
        "the genesis asks for ranking algorithm version {genesis}; this build derives versions {supported:?}"
    )]
    UnsupportedVersion {
        genesis: u16,
        supported: &'static [u16],
    },
    #[error("alpha {0} ppm is not in (0, 1)")]
    BadAlpha(u32),
    #[error("record {id} belongs to federation {got}, not {expected}")]
    ForeignRecord {
        id: RecordId,
        got: FederationId,
        expected: FederationId,
    },
}

/// Whether this build can derive boards for `genesis` (its ranking version and alpha), and
/// with which version's arithmetic: what a node checks before it starts.
pub fn check_genesis(genesis: &Genesis) -> Result<RankingVersion, BoardError> {
    let Some(version) = RankingVersion::from_number(genesis.ranking_version) else {
        return Err(BoardError::UnsupportedVersion {
            genesis: genesis.ranking_version,
            supported: &SUPPORTED_VERSIONS,
        });
    };
    if genesis.alpha_ppm == 0 || genesis.alpha_ppm >= 1_000_000 {
        return Err(BoardError::BadAlpha(genesis.alpha_ppm));
    }
    Ok(version)
}

/// The counted test trials of `input`, grouped as the board's local rankings read them (in
/// (task, lab, campaign) order): the same trust rules, cut and exclusions as `derive`, for
/// analyses that re-rank the board's own data (`rb2 plan`).
pub fn counted_trials(input: &BoardInput) -> Result<Vec<SampleGroup>, BoardError> {
    check_genesis(&input.genesis)?;
    let ledger = facts::ledger(&input.refs())?;
    Ok(samples::samples(&ledger).groups)
}

/// Derives the board. Deterministic: the same records (in any order) give the same bytes.
pub fn derive(input: &BoardInput) -> Result<Board, BoardError> {
    derive_with_cache(input, &mut LocalCache::default())
}

/// `derive`, reusing the local rankings of groups unchanged since the last call with `cache`
/// (a node re-deriving after each record). Same result as `derive`, byte for byte.
pub fn derive_with_cache(input: &BoardInput, cache: &mut LocalCache) -> Result<Board, BoardError> {
    let genesis = &input.genesis;
    let version = check_genesis(genesis)?;
    let alpha = genesis.alpha();
    let ledger = facts::ledger(&input.refs())?;
    let samples = samples::samples(&ledger);
    let ctx = Context::new(&ledger, &samples, version, alpha, cache);
    Ok(ctx.board(genesis))
}

/// `derive_with_cache`, with the counted test trials each local ranking was computed from
/// (`Samples`, for plots of the metric distributions): read from the same facts as the
/// board, so they are exactly the trials it ranked. The board is the same bytes.
pub fn derive_with_samples(
    input: &BoardInput,
    cache: &mut LocalCache,
) -> Result<(Board, Samples), BoardError> {
    derive_refs_with_samples(&input.refs(), cache)
}

/// `derive_with_samples` over borrowed records.
pub fn derive_refs_with_samples(
    input: &BoardRefs,
    cache: &mut LocalCache,
) -> Result<(Board, Samples), BoardError> {
    let genesis = &input.genesis;
    let version = check_genesis(genesis)?;
    let alpha = genesis.alpha();
    let ledger = facts::ledger(input)?;
    let samples = samples::samples(&ledger);
    let board = Context::new(&ledger, &samples, version, alpha, cache).board(genesis);
    Ok((board, samples))
}

/// Everything computed once and shared by the scopes.
struct Context<'a> {
    ledger: &'a TrustFacts,
    version: RankingVersion,
    alpha: f64,
    labels: BTreeMap<MethodId, String>,
    /// Tasks each method has counted results on.
    method_tasks: BTreeMap<MethodId, BTreeSet<Task>>,
    verification: BTreeMap<(MethodId, Task), TaskVerification>,
    locals: Vec<LocalResult>,
    /// Fits of the verified methods, and (versions 1 and 2) of every method, for the
    /// suggested baselines.
    ranked: BTreeMap<String, Result<GlobalRanking, String>>,
    all: BTreeMap<String, Result<GlobalRanking, String>>,
    /// Per scope: held method -> the incumbent it is held below.
    held: BTreeMap<String, BTreeMap<MethodId, MethodId>>,
}

impl<'a> Context<'a> {
    fn new(
        ledger: &'a TrustFacts,
        samples: &Samples,
        version: RankingVersion,
        alpha: f64,
        cache: &mut LocalCache,
    ) -> Context<'a> {
        let labels = labels(&ledger.methods);
        let mut method_tasks: BTreeMap<MethodId, BTreeSet<Task>> = BTreeMap::new();
        for r in &ledger.runs {
            method_tasks.entry(r.method).or_default().insert(r.task);
        }
        let tallies = trust::tallies(ledger);
        let mut verification = BTreeMap::new();
        for (m, tasks) in &method_tasks {
            if let Some(f) = ledger.methods.get(m) {
                for t in tasks {
                    verification.insert((*m, *t), verify_on_task(ledger, &tallies, m, f, *t));
                }
            }
        }
        let locals = local_results(samples, version, alpha, cache);
        let seed = *blake3::hash(
            format!(
                "RB2BOARD-BOOTSTRAP\0{BOOTSTRAP_SEED_VERSION}\0{}",
                ledger.cut.digest
            )
            .as_bytes(),
        )
        .as_bytes();
        let ok: Vec<(&LocalResult, &crate::local::LocalRanking)> = locals
            .iter()
            .filter_map(|l| l.ranking.as_ref().ok().map(|r| (l, r)))
            .collect();
        let eligible: Vec<crate::local::LocalRanking> = ok
            .iter()
            .map(|(l, r)| {
                restrict(r, |m| {
                    verification
                        .get(&(*m, l.task))
                        .is_some_and(TaskVerification::verified)
                })
            })
            .collect();
        // Overall, a method counts only once verified on every task it has results on.
        let verified_everywhere = |m: &MethodId| {
            method_tasks.get(m).is_some_and(|ts| {
                ts.iter().all(|t| {
                    verification
                        .get(&(*m, *t))
                        .is_some_and(TaskVerification::verified)
                })
            })
        };
        let eligible_overall: Vec<crate::local::LocalRanking> = eligible
            .iter()
            .map(|r| restrict(r, verified_everywhere))
            .collect();
        let mut ranked = global_fits(version, &eligible, alpha, BOOTSTRAP_REPLICATES, &seed);
        if eligible_overall != eligible {
            let overall = global_fits(
                version,
                &eligible_overall,
                alpha,
                BOOTSTRAP_REPLICATES,
                &seed,
            );
            match overall.get(OVERALL) {
                Some(r) => ranked.insert(OVERALL.to_string(), r.clone()),
                None => ranked.remove(OVERALL),
            };
        }
        let all = if version.suggests_from_every_method() {
            let every: Vec<crate::local::LocalRanking> =
                ok.iter().map(|(_, r)| (*r).clone()).collect();
            global_fits(version, &every, alpha, 0, &seed)
        } else {
            BTreeMap::new()
        };
        let mut ctx = Context {
            ledger,
            version,
            alpha,
            labels,
            method_tasks,
            verification,
            locals,
            ranked,
            all,
            held: BTreeMap::new(),
        };
        ctx.held = ctx.compute_held();
        ctx
    }

    fn label(&self, m: &MethodId) -> String {
        self.labels
            .get(m)
            .cloned()
            .unwrap_or_else(|| format!("method {}", m.short()))
    }

    /// Baseline, or verified by two orgs: on a task, on that task; overall, over all tasks.
    fn established(&self, scope: &str, m: &MethodId) -> bool {
        match scope.parse::<Task>() {
            Ok(t) => self
                .verification
                .get(&(*m, t))
                .is_some_and(TaskVerification::established),
            Err(_) => {
                let vs: Vec<&TaskVerification> = self.task_verifications(m).collect();
                vs.iter().any(|v| v.baseline)
                    || vs
                        .iter()
                        .flat_map(|v| v.orgs.iter())
                        .collect::<BTreeSet<_>>()
                        .len()
                        >= 2
            }
        }
    }

    fn task_verifications(&self, m: &MethodId) -> impl Iterator<Item = &TaskVerification> {
        self.verification
            .range((*m, Task::ALL[0])..)
            .take_while(move |((x, _), _)| x == m)
            .map(|(_, v)| v)
    }

    fn compute_held(&self) -> BTreeMap<String, BTreeMap<MethodId, MethodId>> {
        let mut out = BTreeMap::new();
        for (scope, fit) in &self.ranked {
            let Ok(g) = fit else { continue };
            let rows = self.rows_in(scope, g);
            let mut held = BTreeMap::new();
            let order = promote(&rows);
            if let Some(&(inc, _, _)) = order.first() {
                for &(i, _, h) in &order {
                    if h {
                        held.insert(rows[i].0, rows[inc].0);
                    }
                }
            }
            out.insert(scope.clone(), held);
        }
        out
    }

    fn rows_in(&self, scope: &str, g: &GlobalRanking) -> Vec<(MethodId, u32, bool)> {
        g.entries
            .iter()
            .filter_map(|e| e.method.parse::<MethodId>().ok().map(|m| (m, e.rank)))
            .map(|(m, rank)| (m, rank, self.established(scope, &m)))
            .collect()
    }

    fn held_in(&self, scope: &str, m: &MethodId) -> Option<&MethodId> {
        self.held.get(scope).and_then(|h| h.get(m))
    }

    fn state_on(&self, m: &MethodId, task: Task) -> MethodState {
        match self.verification.get(&(*m, task)) {
            Some(v) => task_state(v, self.held_in(task.name(), m).is_some()),
            None => MethodState::Pending,
        }
    }

    fn method_state(&self, m: &MethodId) -> MethodState {
        let f = self.ledger.methods.get(m);
        let base = if f.is_some_and(|f| f.proposer.is_none()) {
            MethodState::Baseline
        } else {
            MethodState::Pending
        };
        let tasks = self.method_tasks.get(m);
        let Some(tasks) = tasks.filter(|t| !t.is_empty()) else {
            return base;
        };
        let mut state = tasks
            .iter()
            .map(|t| self.state_on(m, *t))
            .max()
            .unwrap_or(base);
        if self.held_in(OVERALL, m).is_some() {
            state = state.max(MethodState::AwaitingSecondLab);
        }
        state
    }

    fn held_reason(&self, scope: &str, m: &MethodId, incumbent: &MethodId) -> String {
        let orgs: BTreeSet<String> = match scope.parse::<Task>() {
            Ok(t) => self
                .verification
                .get(&(*m, t))
                .map(|v| v.orgs.clone())
                .unwrap_or_default(),
            Err(_) => self
                .task_verifications(m)
                .flat_map(|v| v.orgs.iter().cloned())
                .collect(),
        };
        let board = if scope == OVERALL {
            "the overall board".to_string()
        } else {
            format!("the {scope} board")
        };
        format!(
            "verified only by labs of {}; it would take the top of {board} from {}, which needs labs of two orgs other than the proposer's",
            orgs.into_iter().collect::<Vec<_>>().join(", "),
            self.label(incumbent)
        )
    }

    fn board(&self, genesis: &Genesis) -> Board {
        let tasks: Vec<TaskBoard> = Task::ALL
            .iter()
            .filter(|t| self.ledger.runs.iter().any(|r| r.task == **t))
            .map(|t| self.task_board(*t))
            .collect();
        Board {
            algorithm_version: self.version.number(),
            federation: self.ledger.federation,
            federation_name: genesis.name.clone(),
            alpha: self.alpha,
            cut: self.ledger.cut.clone(),
            counts: self.ledger.counts.clone(),
            labs: self.lab_summaries(),
            methods: self.method_statuses(),
            tasks,
            overall: self.scope_board(OVERALL),
        }
    }

    fn lab_summaries(&self) -> Vec<LabSummary> {
        self.ledger
            .labs
            .iter()
            .filter(|(_, l)| l.listed)
            .map(|(id, l)| {
                let c = l.first_cert();
                LabSummary {
                    lab: *id,
                    name: c.map(|c| c.lab_name.clone()).unwrap_or_default(),
                    org: c.map(|c| c.org.clone()).unwrap_or_default(),
                    robot: c.map(|c| c.robot.clone()).unwrap_or_default(),
                    certified: l.certified(),
                    equivocated_at: l.equivocated_at,
                    eval_runs: l.eval_runs,
                }
            })
            .collect()
    }

    fn method_statuses(&self) -> Vec<MethodStatus> {
        let mut ids: Vec<(&MethodId, &MethodFacts)> = self.ledger.methods.iter().collect();
        ids.sort_by_key(|(id, f)| (f.proposer.is_some(), f.registered_ms, **id));
        ids.into_iter()
            .map(|(m, f)| self.method_status(m, f))
            .collect()
    }

    fn method_status(&self, m: &MethodId, f: &MethodFacts) -> MethodStatus {
        let mut verifiers: BTreeMap<LabId, Vec<Task>> = BTreeMap::new();
        let mut tasks = Vec::new();
        let mut reasons = Vec::new();
        for t in self.method_tasks.get(m).into_iter().flatten() {
            let Some(v) = self.verification.get(&(*m, *t)) else {
                continue;
            };
            for lab in &v.verified_by {
                verifiers.entry(*lab).or_default().push(*t);
            }
            let reason = match self.held_in(t.name(), m) {
                Some(inc) => Some(self.held_reason(t.name(), m, inc)),
                None => v.reason.clone(),
            };
            if let Some(r) = &reason {
                reasons.push(format!("{t}: {r}"));
            }
            tasks.push(TaskState {
                task: *t,
                state: self.state_on(m, *t),
                verified_by: v.verified_by.clone(),
                reason,
            });
        }
        if let Some(inc) = self.held_in(OVERALL, m) {
            reasons.push(format!("overall: {}", self.held_reason(OVERALL, m, inc)));
        }
        if tasks.is_empty() && f.proposer.is_some() {
            reasons.push("no counted results on any task yet".to_string());
        }
        let verifiers: Vec<Verifier> = verifiers
            .into_iter()
            .map(|(lab, tasks)| {
                let l = self.ledger.labs.get(&lab);
                Verifier {
                    lab,
                    lab_name: trust::lab_name(self.ledger, &lab),
                    org: l
                        .and_then(|l| l.first_cert())
                        .map(|c| c.org.clone())
                        .unwrap_or_default(),
                    tasks,
                }
            })
            .collect();
        let verifier_orgs: BTreeSet<String> = self
            .task_verifications(m)
            .flat_map(|v| v.orgs.iter().cloned())
            .collect();
        let proposer_cert = f
            .proposer
            .and_then(|p| self.ledger.labs.get(&p))
            .and_then(|l| l.first_cert());
        MethodStatus {
            method: *m,
            name: f.descriptor.name.clone(),
            version: f.descriptor.version.clone(),
            label: self.label(m),
            proposer: f.proposer,
            proposer_name: match f.proposer {
                Some(p) => trust::lab_name(self.ledger, &p),
                None => "genesis".to_string(),
            },
            proposer_org: proposer_cert.map(|c| c.org.clone()).unwrap_or_default(),
            registered_ms: f.registered_ms,
            registration: f.registration,
            state: self.method_state(m),
            verifiers,
            verifier_orgs: verifier_orgs.into_iter().collect(),
            tasks,
            reasons,
        }
    }

    fn task_board(&self, task: Task) -> TaskBoard {
        let protocol = self.ledger.protocol(task);
        let mut local = Vec::new();
        let mut local_failures = Vec::new();
        for l in self.locals.iter().filter(|l| l.task == task) {
            match &l.ranking {
                Ok(r) => local.push(self.local_table(l, r)),
                Err(e) => local_failures.push(LocalFailure {
                    lab: l.lab,
                    campaign: l.campaign.clone(),
                    error: e.clone(),
                }),
            }
        }
        TaskBoard {
            task,
            protocol_version: protocol.version,
            min_test_trials: protocol.min_test_trials,
            reduced_test_set: protocol.reduced_test_set,
            board: self.scope_board(task.name()),
            local,
            local_failures,
        }
    }

    fn local_table(&self, l: &LocalResult, r: &crate::local::LocalRanking) -> LocalTable {
        let mut entries: Vec<LocalRow> = r
            .entries
            .iter()
            .filter_map(|e| {
                let m = e.method.parse::<MethodId>().ok()?;
                Some(LocalRow {
                    method: m,
                    label: self.label(&m),
                    state: self.state_on(&m, l.task),
                    n: e.n,
                    mean: e.mean,
                    ci_lower: finite(e.ci_lower),
                    ci_upper: finite(e.ci_upper),
                    rank: e.rank,
                    letters: e.letters.clone(),
                })
            })
            .collect();
        entries.sort_by(|a, b| (a.rank, &a.label, a.method).cmp(&(b.rank, &b.label, b.method)));
        LocalTable {
            lab: l.lab,
            lab_name: trust::lab_name(self.ledger, &l.lab),
            campaign: l.campaign.clone(),
            entries,
        }
    }

    fn scope_state(&self, scope: &str, m: &MethodId) -> MethodState {
        match scope.parse::<Task>() {
            Ok(t) => self.state_on(m, t),
            Err(_) => self.method_state(m),
        }
    }

    fn scope_board(&self, scope: &str) -> ScopeBoard {
        let (ranking, error) = match self.ranked.get(scope) {
            Some(Ok(g)) => (Some(self.ranking_table(scope, g)), None),
            Some(Err(e)) => (None, Some(e.clone())),
            None => (None, None),
        };
        let ranked: BTreeSet<MethodId> = ranking
            .iter()
            .flat_map(|r| r.entries.iter().map(|e| e.method))
            .collect();
        let task = scope.parse::<Task>().ok();
        let mut pending: Vec<PendingEntry> = self
            .method_tasks
            .iter()
            .filter(|(m, ts)| !ranked.contains(m) && task.is_none_or(|t| ts.contains(&t)))
            .filter_map(|(m, _)| {
                let state = self.scope_state(scope, m);
                let reason = match task {
                    Some(t) => self
                        .verification
                        .get(&(*m, t))
                        .and_then(|v| v.reason.clone())
                        .unwrap_or_else(|| {
                            format!(
                                "no local ranking on {t} compares it with another verified method"
                            )
                        }),
                    None => {
                        if state != MethodState::Pending && ranked.is_empty() {
                            "no local ranking compares two verified methods".to_string()
                        } else if state != MethodState::Pending {
                            return None;
                        } else {
                            self.method_status_reasons(m).join("; ")
                        }
                    }
                };
                Some(PendingEntry {
                    method: *m,
                    label: self.label(m),
                    state,
                    reason,
                })
            })
            .collect();
        pending.sort_by(|a, b| (&a.label, a.method).cmp(&(&b.label, b.method)));
        let suggested_from = if self.version.suggests_from_every_method() {
            &self.all
        } else {
            &self.ranked
        };
        let suggested = match suggested_from.get(scope) {
            Some(Ok(g)) => g
                .entries
                .iter()
                .filter_map(|e| {
                    let m = e.method.parse::<MethodId>().ok()?;
                    Some(Suggested {
                        method: m,
                        label: self.label(&m),
                        state: self.scope_state(scope, &m),
                        rank: e.rank,
                        worth: finite(e.worth),
                    })
                })
                // Only baselines and verified methods: a pending method's name and results
                // are whatever its proposer chose, and this list tells new labs what to run.
                .filter(|s| s.state != MethodState::Pending)
                .take(SUGGESTED)
                .collect(),
            _ => Vec::new(),
        };
        ScopeBoard {
            scope: scope.to_string(),
            ranking,
            error,
            pending,
            suggested,
        }
    }

    fn method_status_reasons(&self, m: &MethodId) -> Vec<String> {
        self.method_tasks
            .get(m)
            .into_iter()
            .flatten()
            .filter_map(|t| {
                let v = self.verification.get(&(*m, *t))?;
                v.reason.as_ref().map(|r| format!("{t}: {r}"))
            })
            .collect()
    }

    fn ranking_table(&self, scope: &str, g: &GlobalRanking) -> RankingTable {
        let rows = self.rows_in(scope, g);
        let by_id: BTreeMap<MethodId, &crate::global::GlobalEntry> = g
            .entries
            .iter()
            .filter_map(|e| e.method.parse::<MethodId>().ok().map(|m| (m, e)))
            .collect();
        let positions = self.version.shows_positions();
        let entries = promote(&rows)
            .into_iter()
            .filter_map(|(i, rank, held)| {
                let m = rows[i].0;
                let e = by_id.get(&m)?;
                let state = if held {
                    MethodState::AwaitingSecondLab
                } else if self
                    .ledger
                    .methods
                    .get(&m)
                    .is_some_and(|f| f.proposer.is_none())
                {
                    MethodState::Baseline
                } else {
                    MethodState::Verified
                };
                Some(RankingRow {
                    method: m,
                    label: self.label(&m),
                    state,
                    rank,
                    statistical_rank: e.rank,
                    rank_lower: e.rank_lower,
                    rank_upper: e.rank_upper,
                    position: positions.then_some(e.position),
                    position_lower: e.position_lower.filter(|_| positions),
                    position_upper: e.position_upper.filter(|_| positions),
                    bootstrap_n: e.bootstrap_n,
                    log_worth: finite(e.log_worth),
                    log_worth_se: e.log_worth_se.and_then(finite),
                    quasi_se: e.quasi_se.and_then(finite),
                    worth: finite(e.worth),
                    n_local_rankings: e.n_local_rankings,
                })
            })
            .collect();
        RankingTable {
            n_local_rankings: g.n_local_rankings,
            labs: g.labs.iter().filter_map(|l| l.parse().ok()).collect(),
            npseudo: g.npseudo,
            loglik: finite(g.loglik),
            standard_errors: g.standard_errors,
            bootstrap_replicates: g.bootstrap_replicates,
            bootstrap_failed: g.bootstrap_failed,
            entries,
        }
    }
}

/// Display labels: the name, or "name version" (then "name version #id") where names repeat.
fn labels(methods: &BTreeMap<MethodId, MethodFacts>) -> BTreeMap<MethodId, String> {
    let mut by_name: BTreeMap<&str, usize> = BTreeMap::new();
    let mut by_nv: BTreeMap<(&str, &str), usize> = BTreeMap::new();
    for f in methods.values() {
        *by_name.entry(f.descriptor.name.as_str()).or_insert(0) += 1;
        *by_nv
            .entry((f.descriptor.name.as_str(), f.descriptor.version.as_str()))
            .or_insert(0) += 1;
    }
    methods
        .iter()
        .map(|(id, f)| {
            let (n, v) = (f.descriptor.name.as_str(), f.descriptor.version.as_str());
            let label = if by_name[n] == 1 {
                n.to_string()
            } else if by_nv[&(n, v)] == 1 {
                format!("{n} {v}")
            } else {
                format!("{n} {v} #{}", &id.to_hex()[..8])
            };
            (*id, label)
        })
        .collect()
}
