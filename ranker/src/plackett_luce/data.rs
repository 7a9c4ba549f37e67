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
        self.push_groups(groups.iter().map(AsRef::as_ref), weight)
    }

    /// Append one ranking given flat: `members` with the end of each group in `group_ends`.
    pub(crate) fn push_flat(
        &mut self,
        members: &[usize],
        group_ends: &[usize],
        weight: f64,
    ) -> Result<(), PlError> {
        let mut start = 0;
        let groups = group_ends.iter().map(|&end| {
            let g = members.get(start..end).unwrap_or(&[]);
            start = end;
            g
        });
        self.push_groups(groups, weight)
    }

    /// Replace every weight (one per ranking, each finite and non-negative).
    pub(crate) fn set_weights(&mut self, weights: Vec<f64>) -> Result<(), PlError> {
        if weights.len() != self.weights.len() {
            return Err(PlError::WeightCount {
                n_weights: weights.len(),
                n_rankings: self.weights.len(),
            });
        }
        if let Some((ranking, &weight)) = weights
            .iter()
            .enumerate()
            .find(|(_, w)| !(w.is_finite() && **w >= 0.0))
        {
            return Err(PlError::BadWeight { ranking, weight });
        }
        self.weights = weights;
        Ok(())
    }

    fn push_groups<'g>(
        &mut self,
        groups: impl Iterator<Item = &'g [usize]>,
        weight: f64,
    ) -> Result<(), PlError> {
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
        for (gi, group) in groups.enumerate() {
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
    /// Start of each ranking's events in `events`, plus a final end marker (a ranking's
    /// members are `members[events[first].start..events[first].end]`). Only rankings with
    /// positive weight and at least two items are kept.
    pub ranking_events: Vec<u32>,
}

impl Canonical {
    pub fn build(set: &Rankings) -> Result<Self, PlError> {
        let n = set.n_items();
        let mut perm: Vec<usize> = (0..n).collect();
        perm.sort_by(|&a, &b| set.items[a].as_bytes().cmp(set.items[b].as_bytes()));
        let mut inv = vec![0u32; n];
        for (c, &u) in perm.iter().enumerate() {
            inv[u] = c as u32;
        }
        // Canonical members: the caller's flat layout remapped, each group sorted (groups and
        // rankings keep their places, so `set`'s group and ranking starts still apply).
        let mut canon_members: Vec<u32> = set.members.iter().map(|&u| inv[u as usize]).collect();
        for g in set.group_starts.windows(2) {
            if let Some(group) = canon_members.get_mut(g[0] as usize..g[1] as usize) {
                group.sort_unstable();
            }
        }
        let groups_of = |r: usize| {
            let (a, b) = (
                set.ranking_starts[r] as usize,
                set.ranking_starts[r + 1] as usize,
            );
            set.group_starts[a..=b]
                .windows(2)
                .map(|g| (g[0] as usize, g[1] as usize))
        };
        let size = |r: usize| {
            let (a, b) = (
                set.ranking_starts[r] as usize,
                set.ranking_starts[r + 1] as usize,
            );
            (set.group_starts[b] - set.group_starts[a]) as usize
        };
        // Keep only weight > 0 and >= 2 items; sort by the groups (size, then members), then
        // by weight bits.
        let order: Vec<usize> = (0..set.n_rankings())
            .filter(|&r| set.weights[r] > 0.0 && size(r) >= 2)
            .collect();
        // The sort key of a ranking is its groups flattened as (size, members...) one after
        // the other: comparing these sequences lexicographically is comparing the (size,
        // members) pairs group by group (equal sizes align the next group's size), and a
        // flat slice compares much faster than a chain of iterators. Rankings with equal keys
        // and weight bits are identical, so an unstable sort gives the same canonical form.
        let mut key_starts: Vec<usize> = Vec::with_capacity(order.len() + 1);
        let mut keys: Vec<u32> = Vec::with_capacity(set.members.len() + set.group_starts.len());
        // Members and choice events of each kept ranking (in `order`).
        let mut sizes: Vec<u32> = Vec::with_capacity(order.len());
        let mut n_events: Vec<u32> = Vec::with_capacity(order.len());
        for &r in &order {
            key_starts.push(keys.len());
            let (mut size, mut groups, mut last) = (0, 0, 0);
            for (s, e) in groups_of(r) {
                keys.push((e - s) as u32);
                keys.extend_from_slice(&canon_members[s..e]);
                size += e - s;
                groups += 1;
                last = e - s;
            }
            sizes.push(size as u32);
            // The last group is a choice only if it is a tie (more than one item).
            n_events.push(groups - u32::from(last == 1));
        }
        key_starts.push(keys.len());
        let total: usize = sizes.iter().map(|&s| s as usize).sum();
        if total >= u32::MAX as usize {
            return Err(PlError::TooLarge);
        }
        let key = |i: u32| &keys[key_starts[i as usize]..key_starts[i as usize + 1]];
        // The first four entries packed into one integer decide most comparisons. A key
        // shorter than four is padded with 0, below any group size, which is what follows
        // the end of a shorter key in a longer one.
        let mut sorted: Vec<(u128, u32)> = (0..order.len() as u32)
            .map(|i| {
                let k = key(i);
                let word = |j: usize| u128::from(k.get(j).copied().unwrap_or(0));
                (
                    (word(0) << 96) | (word(1) << 64) | (word(2) << 32) | word(3),
                    i,
                )
            })
            .collect();
        let weight = |i: u32| set.weights[order[i as usize]];
        sorted.sort_unstable_by(|&(pa, a), &(pb, b)| {
            pa.cmp(&pb)
                .then_with(|| key(a).cmp(key(b)))
                .then_with(|| weight(a).to_bits().cmp(&weight(b).to_bits()))
        });
        // Where each ranking goes (its members and events), then the rankings written there
        // in their input order: reading the keys in order and writing to scattered places is
        // much faster than reading them in sorted order (a cache miss per ranking).
        let mut member_start = vec![0u32; order.len()];
        let mut event_start = vec![0u32; order.len()];
        let mut ranking_events = Vec::with_capacity(order.len() + 1);
        let (mut mo, mut eo) = (0u32, 0u32);
        for &(_, i) in &sorted {
            member_start[i as usize] = mo;
            event_start[i as usize] = eo;
            ranking_events.push(eo);
            mo += sizes[i as usize];
            eo += n_events[i as usize];
        }
        ranking_events.push(eo);
        let mut members = vec![0u32; total];
        let blank = Event {
            start: 0,
            end: 0,
            chosen: 0,
            weight: 0.0,
        };
        let mut events = vec![blank; eo as usize];
        for i in 0..order.len() as u32 {
            let (base, size) = (member_start[i as usize], sizes[i as usize]);
            let end = base + size;
            let w = weight(i);
            let mut e = event_start[i as usize] as usize;
            let (mut pos, mut k) = (base, key(i));
            while let Some((&len, rest)) = k.split_first() {
                let (group, rest) = rest.split_at((len as usize).min(rest.len()));
                members[pos as usize..pos as usize + group.len()].copy_from_slice(group);
                if pos + len < end || len > 1 {
                    events[e] = Event {
                        start: pos,
                        end,
                        chosen: len,
                        weight: w,
                    };
                    e += 1;
                }
                pos += len;
                k = rest;
            }
        }
        Ok(Canonical {
            inv: inv.into_iter().map(|c| c as usize).collect(),
            members,
            events,
            ranking_events,
        })
    }

    /// Number of (kept) rankings.
    pub fn n_rankings(&self) -> usize {
        self.ranking_events.len().saturating_sub(1)
    }

    /// Ranking `r`: its members (best group first) and its choice events.
    pub fn ranking(&self, r: usize) -> (&[u32], &[Event]) {
        let (a, b) = (
            self.ranking_events[r] as usize,
            self.ranking_events[r + 1] as usize,
        );
        let events = &self.events[a..b];
        let members = events.first().map_or(&self.members[..0], |e| {
            &self.members[e.start as usize..e.end as usize]
        });
        (members, events)
    }

    /// The tie groups of ranking `r`, best first: one per choice event, plus the final single
    /// item when the last group is not a tie.
    pub fn groups(&self, r: usize) -> impl Iterator<Item = &[u32]> + '_ {
        let (members, events) = self.ranking(r);
        let base = events.first().map_or(0, |e| e.start as usize);
        let last_end = events
            .last()
            .map_or(0, |e| (e.start + e.chosen) as usize - base);
        events
            .iter()
            .map(move |e| {
                let s = e.start as usize - base;
                &members[s..s + e.chosen as usize]
            })
            .chain((last_end < members.len()).then(|| &members[last_end..]))
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use rand::{Rng, SeedableRng};

    /// The canonical rankings come out in the order of their tie groups compared group by
    /// group as (size, members) — the packed sort key must agree with that order, including
    /// rankings that are a prefix of others and item 0 (a key entry of 0) anywhere.
    #[test]
    fn canonical_rankings_are_sorted_group_by_group() {
        let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(18);
        let n = 5;
        let mut set = Rankings::new((0..n).map(|i| format!("i{i}")).collect()).unwrap();
        for fixed in [
            vec![vec![0, 1]],
            vec![vec![0, 1], vec![2]],
            vec![vec![0], vec![1]],
            vec![vec![0], vec![1], vec![2]],
            vec![vec![0], vec![1, 2]],
            vec![vec![1, 0]],
        ] {
            set.push(&fixed, 1.0).unwrap();
        }
        for _ in 0..2000 {
            let size = rng.gen_range(2..=n);
            let mut items: Vec<usize> = (0..n).collect();
            for i in 0..size {
                let j = rng.gen_range(i..n);
                items.swap(i, j);
            }
            let mut groups: Vec<Vec<usize>> = Vec::new();
            for &i in &items[..size] {
                match groups.last_mut() {
                    Some(g) if rng.gen_bool(0.3) => g.push(i),
                    _ => groups.push(vec![i]),
                }
            }
            set.push(&groups, f64::from(rng.gen_range(1..3u8))).unwrap();
        }
        let canon = Canonical::build(&set).unwrap();
        assert_eq!(canon.n_rankings(), set.n_rankings());
        let groups = |r: usize| -> Vec<(usize, Vec<u32>)> {
            canon.groups(r).map(|g| (g.len(), g.to_vec())).collect()
        };
        for r in 1..canon.n_rankings() {
            let (a, b) = (groups(r - 1), groups(r));
            assert!(
                a <= b,
                "canonical rankings {} and {r} out of order: {a:?} > {b:?}",
                r - 1
            );
        }
    }
}
