//! The board as data: what `derive` returns, what the node serves and what peers compare.
//!
//! Every collection is a `Vec` in a documented order or a `BTreeMap`, never a hash map, and
//! every float that could be non-finite is an `Option`, so `serde_json` writes exactly one
//! byte string per board: those bytes are the board's canonical form and their BLAKE3 digest
//! is what `rb2 leaderboard` compares across peers.

use rb2_protocol::ids::{FederationId, LabId, MethodId, RecordId};
use rb2_protocol::task::Task;
use serde::{Deserialize, Serialize};
use std::collections::BTreeMap;

/// A derived leaderboard (DESIGN §6, §7).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Board {
    /// Ranking version that derived the board: the genesis's `ranking_version`, one of
    /// `board::SUPPORTED_VERSIONS` (`crate::version`).
    pub algorithm_version: u16,
    pub federation: FederationId,
    pub federation_name: String,
    /// Family-wise level of every local and global test (from the genesis).
    pub alpha: f64,
    pub cut: Cut,
    pub counts: Counts,
    /// Every lab seen (certified or not), by lab id.
    pub labs: Vec<LabSummary>,
    /// Every registered method (the genesis baselines first, then by registration), with its
    /// verification state and the reasons it is not (yet) on the board.
    pub methods: Vec<MethodStatus>,
    /// One board per task that has any counted result, in `Task::ALL` order.
    pub tasks: Vec<TaskBoard>,
    /// Plackett-Luce over the (eligible parts of the) local rankings of every task.
    pub overall: ScopeBoard,
}

/// The records the board is derived from: one head per lab feed, sorted by lab id.
#[derive(Debug, Clone, PartialEq, Eq, Serialize, Deserialize)]
pub struct Cut {
    pub heads: Vec<CutHead>,
    /// Labs the board treats as equivocating, and from which seq (ranking version 3; absent
    /// when none): the board depends on proofs as much as on feeds, so they are part of
    /// what two nodes must hold alike, and a node that lacks a proof shows another cut.
    #[serde(default, skip_serializing_if = "Vec::is_empty")]
    pub equivocations: Vec<CutEquivocation>,
    /// BLAKE3 (hex) of the domain-tagged heads (and equivocations); the bootstrap seed is
    /// derived from it.
    pub digest: String,
}

#[derive(Debug, Clone, Copy, PartialEq, Eq, PartialOrd, Ord, Serialize, Deserialize)]
pub struct CutEquivocation {
    pub lab: LabId,
    /// The lowest seq at which the lab signed two records.
    pub seq: u64,
}

#[derive(Debug, Clone, Copy, PartialEq, Eq, PartialOrd, Ord, Serialize, Deserialize)]
pub struct CutHead {
    pub lab: LabId,
    pub seq: u64,
    pub id: RecordId,
}

/// What went in and what was left out, and why.
#[derive(Debug, Clone, PartialEq, Eq, Default, Serialize, Deserialize)]
pub struct Counts {
    /// Records given to `derive` (after removing duplicates of the same id).
    pub records: u64,
    /// EvalRuns that count towards the rankings.
    pub eval_runs: u64,
    /// Test-split trials in those runs.
    pub test_trials: u64,
    /// Records left out, by reason (e.g. "EvalRun of an unregistered method").
    pub excluded: BTreeMap<String, u64>,
}

#[derive(Debug, Clone, PartialEq, Eq, Serialize, Deserialize)]
pub struct LabSummary {
    pub lab: LabId,
    /// From the lab's first valid certificate; empty when it has none.
    pub name: String,
    pub org: String,
    pub robot: String,
    /// Has a certificate with k valid root signatures.
    pub certified: bool,
    /// Lowest sequence number at which the lab is known to have equivocated.
    pub equivocated_at: Option<u64>,
    /// EvalRuns of this lab that count.
    pub eval_runs: u64,
}

/// A method's place in the trust rules.
#[derive(Debug, Clone, Copy, PartialEq, Eq, PartialOrd, Ord, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum MethodState {
    /// One of the federation's baselines: registered by the genesis, verified by fiat.
    Baseline,
    /// Independently verified by labs of at least two orgs other than the proposer's (or by
    /// one, when it does not take the top of the board from the incumbent).
    Verified,
    /// Verified by labs of one other org only, and it would take the top of the board from the
    /// incumbent: listed below the incumbent until a lab of a second org confirms it.
    AwaitingSecondLab,
    /// Not (yet) independently verified; not on the global board.
    Pending,
}

impl MethodState {
    pub fn as_str(self) -> &'static str {
        match self {
            MethodState::Baseline => "baseline",
            MethodState::Verified => "verified",
            MethodState::AwaitingSecondLab => "verified, awaiting second lab",
            MethodState::Pending => "pending",
        }
    }
}

/// A lab that independently verified a method, and on which tasks.
#[derive(Debug, Clone, PartialEq, Eq, Serialize, Deserialize)]
pub struct Verifier {
    pub lab: LabId,
    pub lab_name: String,
    pub org: String,
    pub tasks: Vec<Task>,
}

/// A method's state on one task.
#[derive(Debug, Clone, PartialEq, Eq, Serialize, Deserialize)]
pub struct TaskState {
    pub task: Task,
    pub state: MethodState,
    /// Labs that verified it on this task.
    pub verified_by: Vec<LabId>,
    /// Why it is not verified (or not promoted) on this task.
    pub reason: Option<String>,
}

#[derive(Debug, Clone, PartialEq, Eq, Serialize, Deserialize)]
pub struct MethodStatus {
    pub method: MethodId,
    pub name: String,
    pub version: String,
    /// The name, or "name version" when several registered methods share the name.
    pub label: String,
    /// The registering lab; `None` for the genesis baselines.
    pub proposer: Option<LabId>,
    pub proposer_name: String,
    pub proposer_org: String,
    /// Author time of the registration (0 for the genesis baselines).
    pub registered_ms: u64,
    pub registration: Option<RecordId>,
    /// The worst of its task states (pending if pending on any task it has results on).
    pub state: MethodState,
    pub verifiers: Vec<Verifier>,
    /// Distinct orgs of the verifiers, sorted.
    pub verifier_orgs: Vec<String>,
    /// One entry per task with counted results, in `Task::ALL` order.
    pub tasks: Vec<TaskState>,
    /// Human-readable reasons the method is pending or held (empty when it is not).
    pub reasons: Vec<String>,
}

/// One task's board.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct TaskBoard {
    pub task: Task,
    pub protocol_version: u32,
    /// Test trials an independent lab must report to verify a method on this task.
    pub min_test_trials: u32,
    /// The size of the federation's reduced test set on this task (a demo or smoke
    /// federation); absent under RB2's full protocol.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub reduced_test_set: Option<u32>,
    pub board: ScopeBoard,
    /// Local rankings, sorted by (lab, campaign).
    pub local: Vec<LocalTable>,
    /// (lab, campaign) groups whose local ranking could not be computed.
    pub local_failures: Vec<LocalFailure>,
}

/// A global ranking scope (one task, or all tasks): the ranked board, what is pending on it,
/// and the suggested baselines.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct ScopeBoard {
    pub scope: String,
    /// The Plackett-Luce ranking of the verified methods (baselines included); `None` when no
    /// local ranking compares two verified methods or the fit failed (see `error`).
    pub ranking: Option<RankingTable>,
    pub error: Option<String>,
    /// Methods with results in this scope that are not on the ranking, with the reason.
    pub pending: Vec<PendingEntry>,
    /// The top three baselines or verified methods of a fit over every method (pending
    /// ones are fitted but never listed): what a new lab should run next to its own.
    pub suggested: Vec<Suggested>,
}

#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct RankingTable {
    pub n_local_rankings: usize,
    pub labs: Vec<LabId>,
    pub npseudo: f64,
    pub loglik: Option<f64>,
    /// False when the information matrix is singular: no SEs, every method ranked 1.
    pub standard_errors: bool,
    pub bootstrap_replicates: usize,
    pub bootstrap_failed: usize,
    /// In board order: by rank, then worth; methods awaiting a second lab below the incumbent.
    pub entries: Vec<RankingRow>,
}

#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct RankingRow {
    pub method: MethodId,
    pub label: String,
    pub state: MethodState,
    /// Board rank: the statistical rank, except that a method awaiting a second lab is never
    /// ranked above the incumbent.
    pub rank: u32,
    /// 1 + the number of methods significantly better (Holm-adjusted Wald tests).
    pub statistical_rank: u32,
    /// Lab-cluster bootstrap percentile interval of the statistical rank.
    pub rank_lower: Option<u32>,
    pub rank_upper: Option<u32>,
    /// Position by worth (1 + methods with a larger worth) and its bootstrap interval: how
    /// firmly the data place the method, where the rank says what is significant (ranking
    /// version 3 on; absent before, so older boards keep their bytes).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub position: Option<u32>,
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub position_lower: Option<u32>,
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub position_upper: Option<u32>,
    pub bootstrap_n: usize,
    /// Centred log-worth and its standard errors.
    pub log_worth: Option<f64>,
    pub log_worth_se: Option<f64>,
    pub quasi_se: Option<f64>,
    /// Share of worth (sums to 1 over the ranked methods).
    pub worth: Option<f64>,
    pub n_local_rankings: usize,
}

#[derive(Debug, Clone, PartialEq, Eq, Serialize, Deserialize)]
pub struct PendingEntry {
    pub method: MethodId,
    pub label: String,
    pub state: MethodState,
    pub reason: String,
}

#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Suggested {
    pub method: MethodId,
    pub label: String,
    pub state: MethodState,
    /// Statistical rank in the fit the list is read from: over every method, pending ones
    /// included, in ranking versions 1 and 2; the board's own fit from version 3.
    pub rank: u32,
    pub worth: Option<f64>,
}

/// One lab's local ranking of one task in one campaign.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct LocalTable {
    pub lab: LabId,
    pub lab_name: String,
    pub campaign: String,
    /// Sorted by rank, then method label.
    pub entries: Vec<LocalRow>,
}

#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct LocalRow {
    pub method: MethodId,
    pub label: String,
    pub state: MethodState,
    /// Test trials.
    pub n: usize,
    pub mean: f64,
    /// Pooled-variance t interval at 1 - alpha.
    pub ci_lower: Option<f64>,
    pub ci_upper: Option<f64>,
    /// 1 + the number of methods significantly better (Tukey-Kramer HSD).
    pub rank: u32,
    /// Compact letter display.
    pub letters: String,
}

#[derive(Debug, Clone, PartialEq, Eq, Serialize, Deserialize)]
pub struct LocalFailure {
    pub lab: LabId,
    pub campaign: String,
    pub error: String,
}

/// What `GET /api/board` serves: the board and the digest of its canonical bytes.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct BoardDocument {
    /// `Board::digest()`: BLAKE3 (hex) of `Board::canonical_bytes()`.
    pub digest: String,
    pub board: Board,
}

impl Board {
    /// The board's canonical bytes: its JSON with fields in declaration order and every
    /// collection in a fixed order.
    pub fn canonical_bytes(&self) -> Vec<u8> {
        // Serialising these types cannot fail: every map key is a string and no value is a
        // non-finite float (those are `None`); an empty vector is the defined fallback.
        serde_json::to_vec(self).unwrap_or_default()
    }

    /// BLAKE3 (hex) of the canonical bytes: what peers compare.
    pub fn digest(&self) -> String {
        blake3::hash(&self.canonical_bytes()).to_hex().to_string()
    }

    /// The method's status, if it is registered.
    pub fn method(&self, id: &MethodId) -> Option<&MethodStatus> {
        self.methods.iter().find(|m| &m.method == id)
    }

    /// The board of `task`, if it has counted results.
    pub fn task(&self, task: Task) -> Option<&TaskBoard> {
        self.tasks.iter().find(|t| t.task == task)
    }

    pub fn lab(&self, id: &LabId) -> Option<&LabSummary> {
        self.labs.iter().find(|l| &l.lab == id)
    }

    /// The board document (`rb2_protocol::board`): what HTTP and Zenoh serve, built around
    /// the exact canonical bytes.
    pub fn document_bytes(&self) -> Vec<u8> {
        rb2_protocol::board::document(&self.canonical_bytes())
    }
}

/// `Some(x)` when finite.
pub(crate) fn finite(x: f64) -> Option<f64> {
    x.is_finite().then_some(x)
}
