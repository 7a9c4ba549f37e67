//! The trials the local rankings were computed from, grouped as the board groups them: per
//! (task, lab, campaign), each method's test-split metrics in record-id order.
//!
//! Why it is not part of the board: the board document carries each local ranking's means
//! and intervals, not its trials, and its bytes (hence every federation's digests) must not
//! change. A plot of the metric distributions needs the trials themselves, and only the
//! derivation knows which EvalRuns count (certificates, revocations, equivocations, the cut,
//! duplicates, the reduced test set): so the derivation hands them out beside the board,
//! from the same facts, and a reader never has to re-implement those rules.

use std::collections::BTreeMap;

use rb2_protocol::ids::{LabId, MethodId};
use rb2_protocol::task::Task;

use super::facts::TrustFacts;

/// The counted test trials of a board, by local-ranking group.
#[derive(Debug, Clone, Default, PartialEq)]
pub struct Samples {
    /// Sorted by (task, lab, campaign): the order of `TaskBoard::local`.
    pub groups: Vec<SampleGroup>,
}

/// One (task, lab, campaign) group: the trials behind one `LocalTable` (or `LocalFailure`).
#[derive(Debug, Clone, PartialEq)]
pub struct SampleGroup {
    pub task: Task,
    pub lab: LabId,
    pub campaign: String,
    /// Each method's test metrics in [0, 1], by method id.
    pub methods: BTreeMap<MethodId, Vec<f64>>,
}

impl Samples {
    /// The group behind `lab`'s local ranking of `task` in `campaign`.
    pub fn group(&self, task: Task, lab: &LabId, campaign: &str) -> Option<&SampleGroup> {
        self.groups
            .iter()
            .find(|g| g.task == task && &g.lab == lab && g.campaign == campaign)
    }
}

/// The counted runs' test values grouped by (task, lab, campaign) and method, in record-id
/// order within a method: exactly what `tables::local_results` ranks.
fn grouped(ledger: &TrustFacts) -> BTreeMap<(Task, LabId, &str), BTreeMap<MethodId, Vec<f64>>> {
    let mut groups: BTreeMap<(Task, LabId, &str), BTreeMap<MethodId, Vec<f64>>> = BTreeMap::new();
    for r in &ledger.runs {
        groups
            .entry((r.task, r.lab, r.campaign.as_str()))
            .or_default()
            .entry(r.method)
            .or_default()
            .extend_from_slice(&r.test_values);
    }
    groups
}

pub(crate) fn samples(ledger: &TrustFacts) -> Samples {
    Samples {
        groups: grouped(ledger)
            .into_iter()
            .map(|((task, lab, campaign), methods)| SampleGroup {
                task,
                lab,
                campaign: campaign.to_string(),
                methods,
            })
            .collect(),
    }
}
