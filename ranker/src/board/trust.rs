//! The federation's trust rules (DESIGN §6, issue 5) as pure functions of the ledger.
//!
//! Why they exist: a global ranking is only worth believing if no lab can rank its own method
//! onto it and no one can mint fake "independent" labs. Every peer applies these rules to the
//! signed records alone; any verdict text in an `Attestation` is ignored.
//!
//! **Independence.** Lab B independently verifies method M proposed by lab A on task T when
//! 1. B ≠ A, and B shares no certified org with A;
//! 2. B was admitted before M was registered: some valid certificate of B has
//!    `valid_from_ms <= registered_ms` *and* its LabCert record's author time `<=
//!    registered_ms` (the root-signed validity stops a lab from backdating its admission; the
//!    record time stops a cert issued with an early `valid_from` after the fact);
//! 3. B's counted EvalRuns of M on T (same method id, hence the same code and config hashes:
//!    `rb2 submit` maps a re-run with B's own weights to M and records those weights in the
//!    run's `weights_hash` param; each run inside B's certificate validity, unrevoked) hold at least
//!    the federation's `min_test_trials` of T (`Genesis::protocol`) test-split trials in total;
//! 4. neither A nor B has equivocated (at any point of the records).
//!
//! Verification is per task: M is listed on task T's board once verified on T. Its overall
//! state is the worst of its task states, so a method verified on pouring that nobody else ran
//! on zipping is listed on pouring and is pending overall, with the reason naming zipping.
//!
//! **Promotion.** A method verified by labs of only one org (other than the proposer's) that
//! would be listed first, ahead of the incumbent (the best-placed baseline or method verified
//! by two or more orgs), is "verified, awaiting second lab" and is listed right below the
//! incumbent, its board rank no better than the incumbent's. The genesis baselines are
//! verified by fiat.

use std::collections::{BTreeMap, BTreeSet};

use rb2_protocol::ids::{LabId, MethodId};
use rb2_protocol::task::Task;

use super::facts::{LabFacts, MethodFacts, TrustFacts};
use super::types::MethodState;

/// Why lab B does not count as independent of the proposer of a method.
#[derive(Debug, Clone, PartialEq, Eq, thiserror::Error)]
pub enum NotIndependent {
    #[error("it is the proposer")]
    SameLab,
    #[error("it belongs to the proposer's org {0}")]
    SameOrg(String),
    #[error("it has no valid certificate")]
    Uncertified,
    #[error("it was admitted after the method was registered")]
    AdmittedAfterRegistration,
    #[error("it equivocated (seq {0})")]
    VerifierEquivocated(u64),
    #[error("the proposer equivocated (seq {0})")]
    ProposerEquivocated(u64),
}

/// Rules 1, 2 and 4 for verifier `b` of a method proposed by `a` at `registered_ms`.
pub(crate) fn independent(
    a: (&LabId, &LabFacts),
    b: (&LabId, &LabFacts),
    registered_ms: u64,
) -> Result<(), NotIndependent> {
    let ((a_id, a), (b_id, b)) = (a, b);
    if a_id == b_id {
        return Err(NotIndependent::SameLab);
    }
    if !b.certified() {
        return Err(NotIndependent::Uncertified);
    }
    if let Some(org) = a.orgs.intersection(&b.orgs).next() {
        return Err(NotIndependent::SameOrg(org.clone()));
    }
    if let Some(seq) = a.equivocated_at {
        return Err(NotIndependent::ProposerEquivocated(seq));
    }
    if let Some(seq) = b.equivocated_at {
        return Err(NotIndependent::VerifierEquivocated(seq));
    }
    let admitted_before = b
        .certs
        .iter()
        .any(|c| c.cert.valid_from_ms <= registered_ms && c.record_ms <= registered_ms);
    if !admitted_before {
        return Err(NotIndependent::AdmittedAfterRegistration);
    }
    Ok(())
}

/// A method's verification on one task, before promotion.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct TaskVerification {
    pub baseline: bool,
    pub verified_by: Vec<LabId>,
    /// Distinct orgs of `verified_by`.
    pub orgs: BTreeSet<String>,
    /// Why it is not verified (None when verified or a baseline).
    pub reason: Option<String>,
}

impl TaskVerification {
    pub fn verified(&self) -> bool {
        self.baseline || !self.verified_by.is_empty()
    }
    /// Baseline, or verified by labs of at least two orgs: may take the top of a board.
    pub fn established(&self) -> bool {
        self.baseline || self.orgs.len() >= 2
    }
}

/// Test trials per (method, task, lab) in the counted runs.
pub(crate) fn tallies(ledger: &TrustFacts) -> BTreeMap<(MethodId, Task, LabId), u64> {
    let mut t = BTreeMap::new();
    for r in &ledger.runs {
        *t.entry((r.method, r.task, r.lab)).or_insert(0) += r.test_values.len() as u64;
    }
    t
}

/// Short display name of a lab.
pub(crate) fn lab_name(ledger: &TrustFacts, lab: &LabId) -> String {
    ledger
        .labs
        .get(lab)
        .and_then(|l| l.first_cert())
        .map(|c| c.lab_name.clone())
        .unwrap_or_else(|| format!("lab {}", lab.short()))
}

/// Verification of `method` on `task` (rules 1–4) and, when unverified, the reason.
pub(crate) fn verify_on_task(
    ledger: &TrustFacts,
    tallies: &BTreeMap<(MethodId, Task, LabId), u64>,
    method: &MethodId,
    facts: &MethodFacts,
    task: Task,
) -> TaskVerification {
    let Some(proposer) = facts.proposer else {
        return TaskVerification {
            baseline: true,
            verified_by: Vec::new(),
            orgs: BTreeSet::new(),
            reason: None,
        };
    };
    let empty = LabFacts::default();
    let a = ledger.labs.get(&proposer).unwrap_or(&empty);
    let min = ledger.protocol(task).min_test_trials;
    let mut verified_by = Vec::new();
    let mut orgs = BTreeSet::new();
    let mut notes: Vec<String> = Vec::new();
    let mut other_org_ran = false;
    for ((m, t, lab), &n) in tallies.range((*method, task, LabId::ZERO)..) {
        if m != method || *t != task {
            break;
        }
        let b = ledger.labs.get(lab).unwrap_or(&empty);
        match independent((&proposer, a), (lab, b), facts.registered_ms) {
            Ok(()) => {
                other_org_ran = true;
                if n >= u64::from(min) {
                    verified_by.push(*lab);
                    orgs.extend(b.orgs.iter().cloned());
                } else {
                    notes.push(format!(
                        "{} has {n} of the {min} test trials needed",
                        lab_name(ledger, lab)
                    ));
                }
            }
            Err(NotIndependent::SameLab) => {}
            Err(e) => {
                if !matches!(e, NotIndependent::SameOrg(_)) {
                    other_org_ran = true;
                }
                notes.push(format!("{} does not count: {e}", lab_name(ledger, lab)));
            }
        }
    }
    let reason = if !verified_by.is_empty() {
        None
    } else if let Some(seq) = a.equivocated_at {
        Some(format!(
            "its proposer {} equivocated (seq {seq}): its methods cannot be verified",
            lab_name(ledger, &proposer)
        ))
    } else {
        let head = if other_org_ran {
            format!("no independent lab has run it on {task} with at least {min} test trials")
        } else {
            format!("no lab of another org has run it on {task}")
        };
        Some(if notes.is_empty() {
            head
        } else {
            format!("{head} ({})", notes.join("; "))
        })
    };
    TaskVerification {
        baseline: false,
        verified_by,
        orgs,
        reason,
    }
}

/// Board order after promotion: `rows` are (method, statistical rank, established) in
/// statistical board order; returns (row index, board rank, held) in board order. Methods that
/// are not established and come before the first established one (the incumbent) are moved
/// right below it, ranked no better than it. Without an incumbent nothing moves.
pub fn promote(rows: &[(MethodId, u32, bool)]) -> Vec<(usize, u32, bool)> {
    let Some(inc) = rows.iter().position(|r| r.2) else {
        return rows
            .iter()
            .enumerate()
            .map(|(i, r)| (i, r.1, false))
            .collect();
    };
    let inc_rank = rows[inc].1;
    let mut out = vec![(inc, inc_rank, false)];
    out.extend((0..inc).map(|i| (i, rows[i].1.max(inc_rank), true)));
    out.extend((inc + 1..rows.len()).map(|i| (i, rows[i].1, false)));
    out
}

/// The state shown for a method on one scope.
pub fn task_state(v: &TaskVerification, held: bool) -> MethodState {
    if v.baseline {
        MethodState::Baseline
    } else if !v.verified() {
        MethodState::Pending
    } else if held {
        MethodState::AwaitingSecondLab
    } else {
        MethodState::Verified
    }
}
