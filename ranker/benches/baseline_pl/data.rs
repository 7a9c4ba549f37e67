//! Ranking data: the caller-facing containers and the canonical, flattened form the solver reads.
//!
//! Canonicalisation (items sorted by name, groups sorted, rankings sorted) is what makes a fit
//! bit-identical whatever order the caller lists items or rankings in: every float reduction
//! later runs over this one order.

use super::error::PlError;
use serde::{Deserialize, Serialize};
use std::collections::HashMap;

/// Fixture / CLI input: item names, rankings as ordered tie groups (best first), optional weights.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct PlInput {
    pub items: Vec<String>,
    pub rankings: Vec<Vec<Vec<String>>>,
    #[serde(default)]
    pub weights: Option<Vec<f64>>,
}

/// Rankings over a fixed item list, stored flat (item indices refer to `items`).
#[derive(Debug, Clone, PartialEq)]
pub struct Rankings {
    items: Vec<String>,
    members: Vec<u32>,
    /// Start of each group in `members`, plus a final end marker.
    group_starts: Vec<u32>,
    /// Start of each ranking in `group_starts`, plus a final end marker.
    ranking_starts: Vec<u32>,
    weights: Vec<f64>,
    stamp: Vec<u32>,
}

impl Rankings {
    /// An empty ranking set over `items` (names must be unique and non-empty as a list).
    pub fn new(items: Vec<String>) -> Result<Self, PlError> {
        if items.is_empty() {
            return Err(PlError::NoItems);
        }
        if items.len() >= u32::MAX as usize / 2 {
            return Err(PlError::TooLarge);
        }
        let mut seen: HashMap<&str, ()> = HashMap::with_capacity(items.len());
        for name in &items {
            if seen.insert(name.as_str(), ()).is_some() {
                return Err(PlError::DuplicateItem(name.clone()));
            }
        }
        let n = items.len();
        Ok(Rankings {
            items,
            members: Vec::new(),
            group_starts: vec![0],
            ranking_starts: vec![0],
            weights: Vec::new(),
            stamp: vec![0; n],
        })
    }

    /// Item names, in the caller's order (`items()[0]` is the reference item).
    pub fn items(&self) -> &[String] {
        &self.items
    }

    pub fn n_items(&self) -> usize {
        self.items.len()
    }

    pub fn n_rankings(&self) -> usize {
        self.weights.len()
    }

    /// Append one ranking: ordered groups of item indices (best first; a group of more than
    /// one item is a tie) with a weight (a frequency; 1 for a single observation).
    pub fn push<G: AsRef<[usize]>>(&mut self, groups: &[G], weight: f64) -> Result<(), PlError> {
        let r = self.weights.len();
        if !(weight.is_finite() && weight >= 0.0) {
            return Err(PlError::BadWeight { ranking: r, weight });
        }
        if r + 1 >= u32::MAX as usize {
            return Err(PlError::TooLarge);
        }
        let stamp = (r as u32).wrapping_add(1);
        let n = self.items.len();
        let m0 = self.members.len();
        let g0 = self.group_starts.len();
        let fail = |s: &mut Self, e: PlError| {
            s.members.truncate(m0);
            s.group_starts.truncate(g0);
            Err(e)
        };
        for (gi, group) in groups.iter().enumerate() {
            let group = group.as_ref();
            if group.is_empty() {
                return fail(
                    self,
                    PlError::EmptyGroup {
                        ranking: r,
                        group: gi,
                    },
                );
            }
            for &i in group {
                if i >= n {
                    return fail(
                        self,
                        PlError::ItemIndexOutOfRange {
                            ranking: r,
                            index: i,
                            n_items: n,
                        },
                    );
                }
                if self.stamp[i] == stamp {
                    let item = self.items[i].clone();
                    return fail(self, PlError::RepeatedItemInRanking { ranking: r, item });
                }
                self.stamp[i] = stamp;
                self.members.push(i as u32);
            }
            if self.members.len() >= u32::MAX as usize {
                return fail(self, PlError::TooLarge);
            }
            self.group_starts.push(self.members.len() as u32);
        }
        self.ranking_starts
            .push((self.group_starts.len() - 1) as u32);
        self.weights.push(weight);
        Ok(())
    }

    /// Build from named rankings (the fixture / CLI format).
    pub fn from_input(input: &PlInput) -> Result<Self, PlError> {
        let mut set = Rankings::new(input.items.clone())?;
        if let Some(w) = &input.weights
            && w.len() != input.rankings.len()
        {
            return Err(PlError::WeightCount {
                n_weights: w.len(),
                n_rankings: input.rankings.len(),
            });
        }
        let index: HashMap<&str, usize> = input
            .items
            .iter()
            .enumerate()
            .map(|(i, s)| (s.as_str(), i))
            .collect();
        let mut groups: Vec<Vec<usize>> = Vec::new();
        for (r, ranking) in input.rankings.iter().enumerate() {
            groups.clear();
            for group in ranking {
                let mut g = Vec::with_capacity(group.len());
                for name in group {
                    match index.get(name.as_str()) {
                        Some(&i) => g.push(i),
                        None => {
                            return Err(PlError::UnknownItem {
                                ranking: r,
                                item: name.clone(),
                            });
                        }
                    }
                }
                groups.push(g);
            }
            let w = input.weights.as_ref().map_or(1.0, |w| w[r]);
            set.push(&groups, w)?;
        }
        Ok(set)
    }

    /// Groups of ranking `r` as slices of item indices.
    pub fn groups(&self, r: usize) -> impl Iterator<Item = &[u32]> + '_ {
        let (a, b) = (
            self.ranking_starts[r] as usize,
            self.ranking_starts[r + 1] as usize,
        );
        (a..b).map(move |g| {
            &self.members[self.group_starts[g] as usize..self.group_starts[g + 1] as usize]
        })
    }

    pub fn weight(&self, r: usize) -> f64 {
        self.weights[r]
    }
}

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
        perm.sort_by(|&a, &b| set.items[a].as_bytes().cmp(set.items[b].as_bytes()));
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
