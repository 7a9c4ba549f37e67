//! Version 1's canonical form of the ranking data (the caller's `Rankings` are the current
//! module's): items sorted by name, groups sorted, rankings sorted, flattened into choice
//! events. Every float reduction of the fit runs over this one order.

use crate::plackett_luce::{PlError, Rankings};

/// One choice event: the group `members[start..start+chosen]` is picked from
/// `members[start..end]` (the chosen group and every later group of its ranking).
#[derive(Debug, Clone, Copy, PartialEq)]
pub(crate) struct Event {
    pub start: u32,
    pub end: u32,
    pub chosen: u32,
    pub weight: f64,
}

/// The canonical form: items in name order, rankings sorted, flattened into choice events.
#[derive(Debug, Clone)]
pub(crate) struct Canonical {
    /// `inv[u]` = canonical index of caller item `u`.
    pub inv: Vec<usize>,
    pub members: Vec<u32>,
    pub events: Vec<Event>,
    /// Canonical rankings (members as canonical ids, groups ordered, each group sorted) with
    /// positive weight: used for the connectivity checks.
    pub ranking_groups: Vec<Vec<Vec<u32>>>,
}

impl Canonical {
    pub fn build(set: &Rankings) -> Result<Self, PlError> {
        let n = set.n_items();
        let mut perm: Vec<usize> = (0..n).collect();
        perm.sort_by(|&a, &b| set.items()[a].as_bytes().cmp(set.items()[b].as_bytes()));
        let mut inv = vec![0usize; n];
        for (c, &u) in perm.iter().enumerate() {
            inv[u] = c;
        }
        // Canonical rankings: remap, sort within groups; keep only weight > 0 and >= 2 items.
        let mut rankings: Vec<(Vec<Vec<u32>>, f64)> = Vec::with_capacity(set.n_rankings());
        for r in 0..set.n_rankings() {
            let w = set.weight(r);
            let groups: Vec<Vec<u32>> = set
                .groups(r)
                .map(|g| {
                    let mut v: Vec<u32> = g.iter().map(|&u| inv[u as usize] as u32).collect();
                    v.sort_unstable();
                    v
                })
                .collect();
            let size: usize = groups.iter().map(Vec::len).sum();
            if w > 0.0 && size >= 2 {
                rankings.push((groups, w));
            }
        }
        rankings.sort_by(|a, b| {
            let ka = a.0.iter().map(|g| (g.len(), g.as_slice()));
            let kb = b.0.iter().map(|g| (g.len(), g.as_slice()));
            ka.cmp(kb).then(a.1.to_bits().cmp(&b.1.to_bits()))
        });
        let total: usize = rankings
            .iter()
            .map(|(g, _)| g.iter().map(Vec::len).sum::<usize>())
            .sum();
        if total >= u32::MAX as usize {
            return Err(PlError::TooLarge);
        }
        let mut members = Vec::with_capacity(total);
        let mut events = Vec::new();
        for (groups, w) in &rankings {
            let base = members.len();
            let end = base + groups.iter().map(Vec::len).sum::<usize>();
            let mut pos = base;
            for g in groups {
                // The last group is a choice only if it is a tie (more than one item).
                let is_last = pos + g.len() == end;
                if !is_last || g.len() > 1 {
                    events.push(Event {
                        start: pos as u32,
                        end: end as u32,
                        chosen: g.len() as u32,
                        weight: *w,
                    });
                }
                members.extend_from_slice(g);
                pos += g.len();
            }
        }
        Ok(Canonical {
            inv,
            members,
            events,
            ranking_groups: rankings.into_iter().map(|(g, _)| g).collect(),
        })
    }
}
