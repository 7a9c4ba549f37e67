//! Which labs and campaigns a board hangs on (`rb2 influence`): the board of a log refitted
//! with one lab's records left out, and with one campaign's EvalRuns left out, each compared
//! with the full board scope by scope — does the top of the ranking change, does any ranked
//! method's statistical rank change (or the method drop off the board).
//!
//! Why here: it is the board derivation run again on subsets of a verified log, as the
//! ledger sees it (`board::board_input`, `board::derive_input`); nothing is ranked
//! differently from the real board. A node runs the same refits in the background for its
//! board page (`rb2_node::influence`).

use std::collections::BTreeMap;

use rb2_protocol::body::Body;
use rb2_protocol::ids::LabId;
use rb2_protocol::record::SignedRecord;
use rb2_ranker::board::{Board, BoardInput, LocalCache, ScopeBoard};
use serde::Serialize;

use crate::board::{board_input, derive_input};
use crate::ledger::Ledger;

/// What was left out.
#[derive(Debug, Clone, PartialEq, Eq, PartialOrd, Ord, Serialize)]
#[serde(tag = "kind", rename_all = "snake_case")]
pub enum LeftOut {
    /// Every record of one lab's feed.
    Lab { lab: LabId, name: String },
    /// The EvalRuns one lab signed under one campaign name.
    Campaign {
        lab: LabId,
        name: String,
        campaign: String,
    },
}

/// One method whose statistical rank moves (`None`: not ranked).
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct RankChange {
    pub method: String,
    pub before: Option<u32>,
    pub after: Option<u32>,
}

/// How one scope's ranking moves when something is left out.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct ScopeChange {
    pub scope: String,
    /// The rank-1 methods before and after (labels, sorted).
    pub top_before: Vec<String>,
    pub top_after: Vec<String>,
    pub rank_changes: Vec<RankChange>,
}

impl ScopeChange {
    pub fn top_changed(&self) -> bool {
        self.top_before != self.top_after
    }
}

/// One refit: what was left out, and every scope whose ranking moved.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct Influence {
    pub left_out: LeftOut,
    /// The refitted board's digest (or its error).
    pub digest: String,
    pub changes: Vec<ScopeChange>,
}

impl Influence {
    /// Whether leaving this out changes any scope's top.
    pub fn changes_top(&self) -> bool {
        self.changes.iter().any(ScopeChange::top_changed)
    }
}

/// Statistical ranks by label of one scope's ranking.
fn ranks(scope: &ScopeBoard) -> BTreeMap<String, u32> {
    scope
        .ranking
        .iter()
        .flat_map(|r| r.entries.iter())
        .map(|e| (e.label.clone(), e.statistical_rank))
        .collect()
}

fn scopes(board: &Board) -> BTreeMap<String, &ScopeBoard> {
    std::iter::once(&board.overall)
        .chain(board.tasks.iter().map(|t| &t.board))
        .map(|s| (s.scope.clone(), s))
        .collect()
}

fn top(ranks: &BTreeMap<String, u32>) -> Vec<String> {
    ranks
        .iter()
        .filter(|(_, r)| **r == 1)
        .map(|(m, _)| m.clone())
        .collect()
}

/// The scope-by-scope differences between `full` and `refit`.
pub fn compare(full: &Board, refit: &Board) -> Vec<ScopeChange> {
    let (before, after) = (scopes(full), scopes(refit));
    let mut names: Vec<&String> = before.keys().chain(after.keys()).collect();
    names.sort();
    names.dedup();
    names
        .into_iter()
        .filter_map(|scope| {
            let b = before.get(scope).map(|s| ranks(s)).unwrap_or_default();
            let a = after.get(scope).map(|s| ranks(s)).unwrap_or_default();
            let mut methods: Vec<&String> = b.keys().chain(a.keys()).collect();
            methods.sort();
            methods.dedup();
            let rank_changes: Vec<RankChange> = methods
                .into_iter()
                .filter_map(|m| {
                    let (x, y) = (b.get(m).copied(), a.get(m).copied());
                    (x != y).then(|| RankChange {
                        method: m.clone(),
                        before: x,
                        after: y,
                    })
                })
                .collect();
            let change = ScopeChange {
                scope: scope.clone(),
                top_before: top(&b),
                top_after: top(&a),
                rank_changes,
            };
            (change.top_changed() || !change.rank_changes.is_empty()).then_some(change)
        })
        .collect()
}

/// What the refits leave out, in the order they are reported: each lab that ran an
/// EvalRun, then each (lab, campaign) of the EvalRuns in `records`.
pub fn units(records: &[SignedRecord], full: &Board) -> Vec<LeftOut> {
    let name_of = |lab: &LabId| {
        full.lab(lab)
            .map(|l| l.name.clone())
            .filter(|n| !n.is_empty())
            .unwrap_or_else(|| lab.short())
    };
    let mut units: Vec<LeftOut> = Vec::new();
    for l in &full.labs {
        if l.eval_runs > 0 {
            units.push(LeftOut::Lab {
                lab: l.lab,
                name: name_of(&l.lab),
            });
        }
    }
    let mut campaigns: Vec<(LabId, String)> = records
        .iter()
        .filter_map(|r| match r.body() {
            Body::EvalRun(run) => Some((r.header().lab, run.campaign.clone())),
            _ => None,
        })
        .collect();
    campaigns.sort();
    campaigns.dedup();
    units.extend(
        campaigns
            .into_iter()
            .map(|(lab, campaign)| LeftOut::Campaign {
                lab,
                name: name_of(&lab),
                campaign,
            }),
    );
    units
}

/// The records of `records` that a refit without `unit` keeps.
pub fn kept(records: &[SignedRecord], unit: &LeftOut) -> Vec<SignedRecord> {
    records
        .iter()
        .filter(|r| match (unit, r.body()) {
            (LeftOut::Lab { lab, .. }, _) => r.header().lab != *lab,
            (LeftOut::Campaign { lab, campaign, .. }, Body::EvalRun(run)) => {
                !(r.header().lab == *lab && run.campaign == *campaign)
            }
            _ => true,
        })
        .cloned()
        .collect()
}

/// The board refitted from `input` (the ranker's input of the records `kept` without
/// `unit`, as `board::board_input` makes it), compared with `full`. `cache` carries the
/// local rankings from one refit to the next (the same board with or without it).
pub fn refit(input: &BoardInput, full: &Board, unit: LeftOut, cache: &mut LocalCache) -> Influence {
    let refitted = derive_input(input, cache);
    let changes = refitted
        .board
        .as_deref()
        .map(|b| compare(full, b))
        .unwrap_or_default();
    Influence {
        left_out: unit,
        digest: refitted.error.unwrap_or(refitted.digest),
        changes,
    }
}

/// Leave-one-lab-out and leave-one-campaign-out refits of the board of `records` (a verified
/// log, as `ledger` sees it), each compared with `full`.
pub fn influence(ledger: &Ledger, records: &[SignedRecord], full: &Board) -> Vec<Influence> {
    let mut cache = LocalCache::default();
    units(records, full)
        .into_iter()
        .map(|unit| {
            let input = board_input(ledger, kept(records, &unit));
            refit(&input, full, unit, &mut cache)
        })
        .collect()
}
