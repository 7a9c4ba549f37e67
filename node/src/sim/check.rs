//! The checks after a run, each on the nodes' stores as they are on disk: one board digest
//! everywhere, nothing acknowledged lost, strict offline reproduction of every store, every
//! equivocation proof everywhere, budgets within their limits and empty at the end.

use std::sync::Arc;

use rb2_protocol::ids::{LabId, RecordId};
use rb2_store::export::{reproduce, snapshot};

use super::Federation;
use super::net::Sim;
use super::scenario::Equivocator;
use crate::daemon::Shared;

/// What a node's author acknowledged, and its budgets' high-water marks and limits.
pub struct NodeBook {
    pub lab: LabId,
    pub acked: Vec<(u64, RecordId)>,
    pub peaks: Vec<(usize, usize)>,
}

pub struct Report {
    pub failures: Vec<String>,
    /// Records node 0 holds.
    pub records: u64,
    /// Equivocation proofs node 0 holds.
    pub proofs: usize,
    /// A hash of the agreed digests, for the determinism check.
    pub fingerprint: u64,
}

pub fn check(
    _fed: &Federation,
    nodes: &[Arc<Shared<Sim>>],
    books: &[NodeBook],
    equivocator: Option<&Equivocator>,
) -> Report {
    let mut failures = Vec::new();
    let mut digests = Vec::new();
    let fork = equivocator.and_then(|e| e.fork);
    let found_anywhere = fork.is_some_and(|f| {
        nodes.iter().any(|m| {
            m.state
                .lock()
                .is_ok_and(|s| s.ledger.equivocators().contains(&f))
        })
    });
    for (i, n) in nodes.iter().enumerate() {
        let Ok(st) = n.state.lock() else {
            failures.push(format!("node {i}: state poisoned"));
            continue;
        };
        // Strict offline reproduction of what the node holds, to the same board.
        match snapshot(&n.store, &st.ledger) {
            Ok(export) => {
                match reproduce(&export) {
                    Ok((_, board)) if board.digest == export.digest => {}
                    Ok((_, board)) => failures.push(format!(
                        "node {i}: strict reproduction derives {} but the node {}",
                        board.digest, export.digest
                    )),
                    Err(e) => failures.push(format!("node {i}: strict reproduction rejects: {e}")),
                }
                digests.push(export.digest);
            }
            Err(e) => failures.push(format!("node {i}: export: {e}")),
        }
        // Nothing any author acknowledged is missing.
        for b in books {
            let feed = st.ledger.feed(&b.lab);
            for (seq, id) in &b.acked {
                if feed.and_then(|f| f.id_at(*seq)) != Some(*id) {
                    failures.push(format!(
                        "node {i}: lacks acknowledged record {}/{seq}",
                        b.lab.short()
                    ));
                }
            }
        }
        // Every proof everywhere: if any node found the fork, every node holds its proof.
        if let Some((lab, seq)) = fork {
            let here = st.ledger.equivocators().contains(&(lab, seq));
            let proof = n
                .store
                .proofs()
                .is_ok_and(|ps| ps.iter().any(|p| p.slot() == Some((lab, seq))));
            // A proof reaches a node on the proof channel (stored) or inside a record of
            // another lab's feed (bound by the ledger): either freezes the lab here.
            if found_anywhere && !here {
                failures.push(format!(
                    "node {i}: no equivocation proof of {}/{seq} (proof stored: {proof})",
                    lab.short()
                ));
            }
        }
        // Unverified bytes: within the budget at every moment, none held once idle.
        if n.budget.used() != 0 {
            failures.push(format!(
                "node {i}: {} bytes still held in the budget for unverified input",
                n.budget.used()
            ));
        }
        if st.ledger.pending_bytes() != 0 {
            failures.push(format!(
                "node {i}: {} bytes still buffered behind gaps",
                st.ledger.pending_bytes()
            ));
        }
    }
    for (i, b) in books.iter().enumerate() {
        for (peak, limit) in &b.peaks {
            if peak > limit {
                failures.push(format!(
                    "node {i}: held {peak} unverified bytes, over {limit}"
                ));
            }
        }
    }
    if digests.windows(2).any(|w| w.first() != w.last()) {
        failures.push(format!("nodes disagree on the board digest: {digests:?}"));
    }
    let records = nodes.first().and_then(|n| n.store.len().ok()).unwrap_or(0);
    let proofs = nodes
        .first()
        .and_then(|n| n.store.proofs().ok())
        .map_or(0, |p| p.len());
    let fingerprint = digests
        .iter()
        .flat_map(|d| d.bytes())
        .fold(0xcbf2_9ce4_8422_2325_u64, |h, b| {
            (h ^ u64::from(b)).wrapping_mul(0x0100_0000_01b3)
        });
    Report {
        failures,
        records,
        proofs,
        fingerprint,
    }
}
