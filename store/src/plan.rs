//! How many more trials and labs a board needs to separate two methods (`rb2 plan`): the
//! board's own counted test trials of one task, as the ledger sees a verified log, handed to
//! the ranker's power simulation (`rb2_ranker::power`, whose module docs say what is
//! simulated and why), with the board's ranked methods, alpha and ranking version.
//!
//! Why here: like `influence`, it reads a verified log the way the board derivation does
//! (`board::board_input`, the same trust rules and cut), and names methods and labs as the
//! board does; the statistics stay in the ranker.

use std::collections::{BTreeMap, BTreeSet};

use rb2_protocol::record::SignedRecord;
use rb2_protocol::task::Task;
use rb2_ranker::board::{Board, BoardError, counted_trials};
use rb2_ranker::local::MethodTrials;
use rb2_ranker::power::{PowerError, PowerGroup, PowerInput, PowerOptions, PowerPlan};
use rb2_ranker::version::RankingVersion;
use serde::Serialize;
use thiserror::Error;

use crate::board::board_input;
use crate::ledger::Ledger;

/// What to plan: separate `a` from `b` (board labels) on `task`.
#[derive(Debug, Clone, PartialEq)]
pub struct PlanRequest {
    pub task: Task,
    pub a: String,
    pub b: String,
    /// The level of the local and global tests; None: the federation's (the board's alpha).
    pub alpha: Option<f64>,
    pub options: PowerOptions,
}

/// Why there is no plan.
#[derive(Debug, Clone, PartialEq, Error)]
pub enum PlanError {
    #[error("the board has no {0} results")]
    NoTaskBoard(String),
    #[error("the {task} board ranks no methods: {why}")]
    NoRanking { task: String, why: String },
    #[error("method {method:?} is not on the board (the {task} board ranks: {ranked})")]
    UnknownMethod {
        method: String,
        task: String,
        ranked: String,
    },
    #[error(
        "method {method:?} is not ranked on the {task} board ({state}); the board ranks: {ranked}"
    )]
    NotRanked {
        method: String,
        task: String,
        state: String,
        ranked: String,
    },
    #[error("the board's ranking version {0} is not one this build derives")]
    Version(u16),
    #[error(transparent)]
    Board(#[from] BoardError),
    #[error(transparent)]
    Power(#[from] PowerError),
}

/// The plan, with methods and labs named as on the board.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct Plan {
    /// The power analysis; its method names are board labels, its templates' labs lab names.
    #[serde(flatten)]
    pub plan: PowerPlan,
    /// Test trials per method of each group now, by lab name / campaign, for A and B.
    pub trials_now: Vec<GroupTrials>,
}

/// How many test trials A and B have in one (lab, campaign) group now.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct GroupTrials {
    pub lab: String,
    pub campaign: String,
    pub a: usize,
    pub b: usize,
}

/// The power analysis of `req` on the board of `records` (a verified log, as `ledger` sees
/// it; `board` is its derived board).
pub fn plan(
    ledger: &Ledger,
    records: &[SignedRecord],
    board: &Board,
    req: &PlanRequest,
) -> Result<Plan, PlanError> {
    let task = req.task.name().to_string();
    let tb = board
        .task(req.task)
        .ok_or_else(|| PlanError::NoTaskBoard(task.clone()))?;
    let ranking = tb
        .board
        .ranking
        .as_ref()
        .ok_or_else(|| PlanError::NoRanking {
            task: task.clone(),
            why: tb
                .board
                .error
                .clone()
                .unwrap_or_else(|| "no local ranking compares two verified methods".into()),
        })?;
    let ranked_labels = ranking
        .entries
        .iter()
        .map(|e| e.label.as_str())
        .collect::<Vec<_>>()
        .join(", ");
    let find = |label: &str| -> Result<String, PlanError> {
        if let Some(e) = ranking.entries.iter().find(|e| e.label == label) {
            return Ok(e.method.to_hex());
        }
        match board.methods.iter().find(|m| m.label == label) {
            Some(m) => {
                let on_task = m.tasks.iter().find(|t| t.task == req.task);
                let state = match on_task {
                    Some(t) => match &t.reason {
                        Some(r) => format!("{}: {r}", t.state.as_str()),
                        None => t.state.as_str().to_string(),
                    },
                    None => format!("no counted {task} results"),
                };
                Err(PlanError::NotRanked {
                    method: label.to_string(),
                    task: task.clone(),
                    state,
                    ranked: ranked_labels.clone(),
                })
            }
            None => Err(PlanError::UnknownMethod {
                method: label.to_string(),
                task: task.clone(),
                ranked: ranked_labels.clone(),
            }),
        }
    };
    let (a, b) = (find(&req.a)?, find(&req.b)?);
    let version = RankingVersion::from_number(board.algorithm_version)
        .ok_or(PlanError::Version(board.algorithm_version))?;
    let lab_name = |lab: &rb2_protocol::ids::LabId| {
        board
            .lab(lab)
            .map(|l| l.name.clone())
            .filter(|n| !n.is_empty())
            .unwrap_or_else(|| lab.short())
    };

    let input = board_input(ledger, records.to_vec());
    let groups: Vec<_> = counted_trials(&input)?
        .into_iter()
        .filter(|g| g.task == req.task)
        .collect();
    // Hex ids inside the simulation (as the board ranks), names outside.
    let mut lab_names: BTreeMap<String, String> = BTreeMap::new();
    let mut trials_now = Vec::new();
    let power_groups: Vec<PowerGroup> = groups
        .iter()
        .map(|g| {
            lab_names.insert(g.lab.to_hex(), lab_name(&g.lab));
            let count = |m: &str| {
                g.methods
                    .iter()
                    .find(|(id, _)| id.to_hex() == m)
                    .map_or(0, |(_, v)| v.len())
            };
            let (na, nb) = (count(&a), count(&b));
            if na + nb > 0 {
                trials_now.push(GroupTrials {
                    lab: lab_name(&g.lab),
                    campaign: g.campaign.clone(),
                    a: na,
                    b: nb,
                });
            }
            PowerGroup {
                lab: g.lab.to_hex(),
                campaign: g.campaign.clone(),
                methods: g
                    .methods
                    .iter()
                    .map(|(m, v)| MethodTrials::new(m.to_hex(), v.clone()))
                    .collect(),
            }
        })
        .collect();
    let ranked: BTreeSet<String> = ranking.entries.iter().map(|e| e.method.to_hex()).collect();
    let power_input = PowerInput {
        task: task.clone(),
        groups: power_groups,
        ranked,
        a: a.clone(),
        b: b.clone(),
        alpha: req.alpha.unwrap_or(board.alpha),
        version,
    };
    let mut out = rb2_ranker::power::plan(&power_input, &req.options)?;
    let label = |hex: &str| {
        if hex == a {
            req.a.clone()
        } else if hex == b {
            req.b.clone()
        } else {
            hex.to_string()
        }
    };
    out.a = label(&out.a);
    out.b = label(&out.b);
    out.current.ahead = out.current.ahead.as_deref().map(label);
    for (lab, _) in &mut out.templates {
        if let Some(n) = lab_names.get(lab.as_str()) {
            *lab = n.clone();
        }
    }
    Ok(Plan {
        plan: out,
        trials_now,
    })
}
