//! The ranking validity study's analysis (`rb2 study validity`): does the board's order of
//! methods, pooled from labs whose raw scores differ, recover the order the methods have
//! under neutral conditions?
//!
//! Input: each lab's results (its campaign: every method on the lab's test set under the
//! lab's profile) and the *neutral* results (the same methods under the neutral profile with
//! many more episodes: the "true" scores). The labs' results are signed into a seeded
//! federation ([`crate::seeded`]) and its board derived by the code every node runs
//! ([`crate::export::reproduce`]: local Tukey HSD rankings per lab, Plackett-Luce over them),
//! so "the board's order" is the order a real federation of these labs would publish.
//!
//! Per task it measures:
//! - **score shifts**: each lab's mean metric of each method against the neutral mean
//!   (relative change), and the spread between labs, `(max − min) / max` over the labs'
//!   means — RB2's "the same method's score swings ~20 % between labs";
//! - **Kendall τ-b** ([`rb2_ranker::kendall`]) between the true order (neutral means) and (a)
//!   the board's order by estimated worth (log-worths equal to [`WORTH_DECIMALS`] decimals are
//!   ties), (b) the board's significance ranks (ties where it cannot separate), (c) each lab's
//!   own raw-score order;
//! - **labs needed**: the board's power analysis ([`crate::plan`], the `rb2 plan` code) for the
//!   true top method against the true runner-up, with no added trials and more labs: the
//!   fewest labs at which the board separates them, the true top ahead, with power 0.8.
//!
//! Everything here is a pure function of its input (the power analysis is seeded), so one
//! input gives one [`Validity`], bit for bit.

use std::collections::{BTreeMap, BTreeSet};

use rb2_protocol::export::Export;
use rb2_protocol::results::EvalResults;
use rb2_protocol::task::Task;
use rb2_ranker::kendall;
use rb2_ranker::local::{MethodTrials, local_ranking};
use rb2_ranker::power::PowerOptions;
use serde::Serialize;
use thiserror::Error;

use crate::plan::{PlanRequest, plan};
use crate::seeded::{SeededError, SeededSpec, federation};

/// Log-worths are compared at this many decimals (the fit's precision is far finer; methods
/// with the same local ranks everywhere get the same worth up to rounding).
pub const WORTH_DECIMALS: i32 = 6;
/// A method "scores" at a lab when its mean metric there is at least this (5 % of the metric's
/// range): relative changes of smaller means are noise, and are reported but not counted.
pub const SCORING: f64 = 0.05;
/// The size of a shift RB2 reports between labs.
pub const SHIFT_OF_NOTE: f64 = 0.2;

/// The power analysis of "labs needed".
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct PowerSettings {
    pub simulations: usize,
    /// Added labs to try (0 is the board as it is).
    pub added_labs: Vec<usize>,
    pub seed: u64,
}

/// What the study analyses.
#[derive(Debug, Clone, PartialEq)]
pub struct ValidityInput {
    /// The labs and their campaigns' results, signed in this order.
    pub federation: SeededSpec,
    /// The neutral-profile results (any number per task and method; pooled).
    pub neutral: Vec<EvalResults>,
    pub power: PowerSettings,
}

#[derive(Debug, Clone, PartialEq, Error)]
pub enum ValidityError {
    #[error(transparent)]
    Federation(#[from] SeededError),
    #[error("the labs' federation does not verify: {0}")]
    Reproduce(String),
    #[error("the labs' board did not derive: {0}")]
    Board(String),
    #[error("no neutral results for {0}")]
    NoNeutral(String),
    #[error("{task}: lab {lab} ran no {method}, which the neutral runs have")]
    Missing {
        task: String,
        lab: String,
        method: String,
    },
    #[error("{task}: the neutral results of {method} have no trials")]
    Empty { task: String, method: String },
    #[error("{task}: the neutral scores cannot be ranked: {why}")]
    NeutralRanking { task: String, why: String },
}

/// A Kendall τ-b, or why it is undefined.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct Tau {
    pub value: Option<f64>,
    pub undefined: Option<String>,
    /// Methods compared.
    pub n: usize,
    /// The two scorings τ was computed from, in the order of the task's `methods`
    /// (higher is better in both), so anyone can recompute it.
    pub x: Vec<f64>,
    pub y: Vec<f64>,
}

impl Tau {
    fn of(x: Vec<f64>, y: Vec<f64>) -> Tau {
        let (value, undefined) = match kendall::tau_b(&x, &y) {
            Ok(t) => (Some(t), None),
            Err(e) => (None, Some(e.to_string())),
        };
        Tau {
            value,
            undefined,
            n: x.len(),
            x,
            y,
        }
    }
}

/// One lab's raw score of one method.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct LabScore {
    pub lab: String,
    pub trials: usize,
    pub mean: f64,
    /// (lab − neutral) / neutral; None when the neutral mean is 0.
    pub change_vs_neutral: Option<f64>,
}

/// One method of a task.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct MethodRow {
    pub method: String,
    /// Its label on the board (None: the board does not rank it on this task).
    pub label: Option<String>,
    pub neutral_trials: usize,
    pub neutral_mean: f64,
    pub neutral_ci: (f64, f64),
    /// Tukey HSD rank of the neutral runs (1 + methods significantly better).
    pub neutral_rank: u32,
    pub labs: Vec<LabScore>,
    /// (max − min) / max over the labs' means; None when every lab scores 0.
    pub lab_spread: Option<f64>,
    pub lab_range: (f64, f64),
    pub board_rank: Option<u32>,
    pub board_position: Option<u32>,
    pub board_log_worth: Option<f64>,
}

/// One point of the labs-needed power analysis.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct PowerRow {
    /// Labs on the simulated boards (the current ones and the added copies).
    pub labs: usize,
    /// Share of simulated boards that separate the two methods, either way round.
    pub separated: f64,
    /// Share that separate them with the true top method ahead: the power that counts.
    pub top_ahead: f64,
    /// Monte-Carlo standard error of `top_ahead`.
    pub mc_se: f64,
    pub simulations: usize,
}

/// The true top method against the true runner-up: does the board separate them, and how
/// many labs would it take?
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct LabsNeeded {
    /// The true order's first two methods (neutral means).
    pub top: String,
    pub runner_up: String,
    /// The two share a neutral HSD rank: even the neutral runs do not separate them.
    pub true_tie: bool,
    /// The board's first method(s) by worth (more than one when tied).
    pub board_top: Vec<String>,
    pub labs_now: usize,
    /// The board now separates the two (Holm-Wald), and which is ahead on it (None: equal
    /// worths).
    pub separated_now: bool,
    pub ahead_now: Option<String>,
    /// Fewest labs at which the board separates them with the true top ahead with power
    /// [`TARGET_POWER`] (None: not within the grid).
    pub labs_needed: Option<usize>,
    /// Ascending in labs.
    pub power: Vec<PowerRow>,
    pub alpha: f64,
}

/// The power the labs-needed figure asks for.
pub const TARGET_POWER: f64 = 0.8;

/// A task's findings.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct TaskValidity {
    pub task: Task,
    /// By neutral mean, best first (ties by name).
    pub methods: Vec<MethodRow>,
    pub tau_board_worth: Tau,
    pub tau_board_rank: Tau,
    /// One per lab, in the labs' order.
    pub tau_labs: Vec<(String, Tau)>,
    /// Methods that score ([`SCORING`]) at some lab, and of those how many differ by at least
    /// [`SHIFT_OF_NOTE`] between two labs.
    pub scoring_methods: usize,
    pub shifted_methods: usize,
    /// The largest lab spread of a scoring method.
    pub max_spread: Option<f64>,
    /// The labs-needed figure, or why there is none.
    pub labs_needed: Option<LabsNeeded>,
    pub labs_needed_error: Option<String>,
    /// Methods the board does not rank on this task, with the reason it gives.
    pub not_ranked: Vec<(String, String)>,
}

/// The study's findings.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct Validity {
    pub board_digest: String,
    pub labs: Vec<String>,
    pub tasks: Vec<TaskValidity>,
}

/// The metric a board counts: parts per million, as a fraction.
fn metric(t: &rb2_protocol::results::TrialResult) -> f64 {
    f64::from(t.metric_ppm()) / 1e6
}

fn mean(v: &[f64]) -> f64 {
    if v.is_empty() {
        0.0
    } else {
        v.iter().sum::<f64>() / v.len() as f64
    }
}

fn round_to(v: f64, decimals: i32) -> f64 {
    let s = 10f64.powi(decimals);
    let r = (v * s).round() / s;
    if r == 0.0 { 0.0 } else { r }
}

/// Metrics by (task, method) of `results`, pooled.
fn pooled<'a>(
    results: impl Iterator<Item = &'a EvalResults>,
) -> BTreeMap<(Task, String), Vec<f64>> {
    let mut out: BTreeMap<(Task, String), Vec<f64>> = BTreeMap::new();
    for r in results {
        out.entry((r.task, r.method.name.clone()))
            .or_default()
            .extend(r.trials.iter().map(metric));
    }
    out
}

/// Runs the analysis: signs the labs' federation, then [`analyse_export`].
pub fn analyse(input: &ValidityInput) -> Result<Validity, ValidityError> {
    analyse_export(input, &federation(&input.federation)?)
}

/// The analysis of `export`, the federation [`federation`] signed from
/// `input.federation` (for a caller that also writes the export, so it is signed once).
pub fn analyse_export(input: &ValidityInput, export: &Export) -> Result<Validity, ValidityError> {
    let (ledger, derived) =
        crate::export::reproduce(export).map_err(|e| ValidityError::Reproduce(e.to_string()))?;
    let board = derived
        .board
        .clone()
        .ok_or_else(|| ValidityError::Board(derived.error.clone().unwrap_or_default()))?;
    let labs: Vec<String> = input
        .federation
        .labs
        .iter()
        .map(|l| l.name.clone())
        .collect();
    let neutral = pooled(input.neutral.iter());
    let per_lab: Vec<BTreeMap<(Task, String), Vec<f64>>> = input
        .federation
        .labs
        .iter()
        .map(|l| pooled(l.results.iter()))
        .collect();
    let tasks: BTreeSet<Task> = neutral.keys().map(|(t, _)| *t).collect();
    if tasks.is_empty() {
        return Err(ValidityError::NoNeutral("any task".into()));
    }
    let mut out = Vec::new();
    for task in tasks {
        let tname = task.name().to_string();
        // The true scores and their HSD ranks.
        let trials: Vec<MethodTrials> = neutral
            .iter()
            .filter(|((t, _), _)| *t == task)
            .map(|((_, m), v)| MethodTrials::new(m.clone(), v.clone()))
            .collect();
        if let Some(m) = trials.iter().find(|m| m.values.is_empty()) {
            return Err(ValidityError::Empty {
                task: tname,
                method: m.method.clone(),
            });
        }
        let alpha = board.alpha;
        let truth = local_ranking("neutral", &tname, "neutral", &trials, alpha).map_err(|e| {
            ValidityError::NeutralRanking {
                task: tname.clone(),
                why: e.to_string(),
            }
        })?;
        let tb = board.task(task);
        let ranking = tb.and_then(|t| t.board.ranking.as_ref());
        let name_of = |id: &rb2_protocol::ids::MethodId| {
            board
                .method(id)
                .map_or_else(|| id.to_hex(), |m| m.name.clone())
        };
        let mut methods = Vec::new();
        for e in &truth.entries {
            let mut scores = Vec::new();
            for (lab, data) in labs.iter().zip(&per_lab) {
                let v =
                    data.get(&(task, e.method.clone()))
                        .ok_or_else(|| ValidityError::Missing {
                            task: tname.clone(),
                            lab: lab.clone(),
                            method: e.method.clone(),
                        })?;
                let m = mean(v);
                scores.push(LabScore {
                    lab: lab.clone(),
                    trials: v.len(),
                    mean: m,
                    change_vs_neutral: (e.mean > 0.0).then(|| (m - e.mean) / e.mean),
                });
            }
            let lo = scores.iter().map(|s| s.mean).fold(f64::INFINITY, f64::min);
            let hi = scores.iter().map(|s| s.mean).fold(0.0, f64::max);
            let row =
                ranking.and_then(|r| r.entries.iter().find(|x| name_of(&x.method) == e.method));
            methods.push(MethodRow {
                method: e.method.clone(),
                label: row.map(|r| r.label.clone()),
                neutral_trials: e.n,
                neutral_mean: e.mean,
                neutral_ci: (e.ci_lower, e.ci_upper),
                neutral_rank: e.rank,
                labs: scores,
                lab_spread: (hi > 0.0).then(|| (hi - lo) / hi),
                lab_range: (lo, hi),
                board_rank: row.map(|r| r.rank),
                board_position: row.and_then(|r| r.position),
                board_log_worth: row
                    .and_then(|r| r.log_worth)
                    .map(|w| round_to(w, WORTH_DECIMALS)),
            });
        }
        // Best first by the true score, ties by name (the HSD ranking's order is by rank).
        methods.sort_by(|a, b| {
            b.neutral_mean
                .total_cmp(&a.neutral_mean)
                .then_with(|| a.method.cmp(&b.method))
        });

        let not_ranked: Vec<(String, String)> = methods
            .iter()
            .filter(|m| m.board_log_worth.is_none())
            .map(|m| {
                let why = board
                    .methods
                    .iter()
                    .find(|s| s.name == m.method)
                    .and_then(|s| s.tasks.iter().find(|t| t.task == task))
                    .map_or_else(
                        || "no counted results".to_string(),
                        |t| {
                            t.reason
                                .clone()
                                .unwrap_or_else(|| t.state.as_str().to_string())
                        },
                    );
                (m.method.clone(), why)
            })
            .collect();
        let ranked: Vec<&MethodRow> = methods
            .iter()
            .filter(|m| m.board_log_worth.is_some())
            .collect();
        let truth_of = |rows: &[&MethodRow]| rows.iter().map(|m| m.neutral_mean).collect();
        let tau_board_worth = Tau::of(
            truth_of(&ranked),
            ranked
                .iter()
                .map(|m| m.board_log_worth.unwrap_or(0.0))
                .collect(),
        );
        let tau_board_rank = Tau::of(
            truth_of(&ranked),
            ranked
                .iter()
                .map(|m| -f64::from(m.board_rank.unwrap_or(0)))
                .collect(),
        );
        let all: Vec<&MethodRow> = methods.iter().collect();
        let tau_labs = labs
            .iter()
            .enumerate()
            .map(|(k, lab)| {
                let y = methods
                    .iter()
                    .map(|m| m.labs.get(k).map_or(0.0, |s| s.mean))
                    .collect();
                (lab.clone(), Tau::of(truth_of(&all), y))
            })
            .collect();
        let scoring: Vec<&MethodRow> = methods
            .iter()
            .filter(|m| m.lab_range.1 >= SCORING)
            .collect();
        let shifted = scoring
            .iter()
            .filter(|m| m.lab_spread.is_some_and(|s| s >= SHIFT_OF_NOTE))
            .count();
        let max_spread = scoring
            .iter()
            .filter_map(|m| m.lab_spread)
            .fold(None, |acc: Option<f64>, s| {
                Some(acc.map_or(s, |a| a.max(s)))
            });

        let labs_needed = labs_needed(
            &ledger,
            &export.records,
            &board,
            task,
            &methods,
            labs.len(),
            &input.power,
        );
        let scoring_methods = scoring.len();
        out.push(TaskValidity {
            task,
            methods,
            tau_board_worth,
            tau_board_rank,
            tau_labs,
            scoring_methods,
            shifted_methods: shifted,
            max_spread,
            labs_needed_error: labs_needed.as_ref().err().cloned(),
            labs_needed: labs_needed.ok(),
            not_ranked,
        });
    }
    Ok(Validity {
        board_digest: derived.digest.clone(),
        labs,
        tasks: out,
    })
}

/// The true top method against the true runner-up, by the board's own power analysis.
fn labs_needed(
    ledger: &crate::Ledger,
    records: &[rb2_protocol::record::SignedRecord],
    board: &rb2_ranker::board::Board,
    task: Task,
    methods: &[MethodRow],
    labs_now: usize,
    power: &PowerSettings,
) -> Result<LabsNeeded, String> {
    let (Some(top), Some(second)) = (methods.first(), methods.get(1)) else {
        return Err(format!("fewer than two methods on {task}"));
    };
    let label = |m: &MethodRow| {
        m.label
            .clone()
            .ok_or_else(|| format!("{} is not ranked on the {task} board", m.method))
    };
    let req = PlanRequest {
        task,
        a: label(top)?,
        b: label(second)?,
        alpha: None,
        options: PowerOptions {
            power: TARGET_POWER,
            simulations: power.simulations,
            added_trials: vec![0],
            added_labs: power.added_labs.clone(),
            seed: power.seed,
        },
    };
    let p = plan(ledger, records, board, &req).map_err(|e| e.to_string())?;
    let best = methods
        .iter()
        .filter_map(|m| m.board_log_worth)
        .fold(f64::NEG_INFINITY, f64::max);
    let board_top = methods
        .iter()
        .filter(|m| m.board_log_worth == Some(best))
        .map(|m| m.method.clone())
        .collect();
    let rows: Vec<PowerRow> = p
        .plan
        .points
        .iter()
        .map(|x| {
            let n = x.simulations.max(1) as f64;
            let ahead = x.a_ahead as f64 / n;
            PowerRow {
                labs: labs_now + x.added_labs,
                separated: x.power,
                top_ahead: ahead,
                mc_se: (ahead * (1.0 - ahead) / n).sqrt(),
                simulations: x.simulations,
            }
        })
        .collect();
    let labs_needed = rows
        .iter()
        .find(|r| r.top_ahead >= TARGET_POWER)
        .map(|r| r.labs);
    let ahead_now = match top.board_log_worth.partial_cmp(&second.board_log_worth) {
        Some(std::cmp::Ordering::Greater) => Some(top.method.clone()),
        Some(std::cmp::Ordering::Less) => Some(second.method.clone()),
        _ => None,
    };
    Ok(LabsNeeded {
        top: top.method.clone(),
        runner_up: second.method.clone(),
        true_tie: top.neutral_rank == second.neutral_rank,
        board_top,
        labs_now,
        separated_now: p.plan.current.separated,
        ahead_now,
        labs_needed,
        power: rows,
        alpha: p.plan.alpha,
    })
}
