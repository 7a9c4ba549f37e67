//! Tukey-Kramer honestly-significant-difference (HSD) comparisons of group means, as R's
//! `TukeyHSD(aov(y ~ g))` computes them, with the p-values and critical values taken from
//! our own studentized range (R's is off by up to 1e-4 at small df).
//!
//! Why here: a local ranking is decided by which pairs of methods differ significantly, so
//! this is where rankings are made. Inputs are validated into typed errors; the degenerate
//! cases that still have a sensible answer get one (a group of one sample contributes no
//! residual df; zero pooled variance makes every unequal pair significant with p = 0, a
//! zero-width interval and `q = f64::MAX` standing for an unbounded statistic, and every equal
//! pair p = 1 and q = 0). Values inside a group are summed in sorted order and the groups' sums
//! of squares in name order, so the result does not depend on the order of trials or groups
//! (bit for bit).

use std::collections::BTreeMap;

use serde::{Deserialize, Serialize};
use thiserror::Error;

use crate::studentized_range::{StudentizedRange, StudentizedRangeError};
use crate::version::RankingVersion;

/// One group's samples (e.g. one method's per-trial test metrics).
#[derive(Debug, Clone, PartialEq)]
pub struct Group {
    pub name: String,
    pub values: Vec<f64>,
}

impl Group {
    pub fn new(name: impl Into<String>, values: Vec<f64>) -> Self {
        Group {
            name: name.into(),
            values,
        }
    }
}

/// The JSON input of `rb2 stats tukey-hsd` (the conformance fixtures' field names): `groups`
/// (names, in pair order), `data` ({group: [values]}) and optionally `alpha`; other fields are
/// ignored.
#[derive(Debug, Clone, Deserialize)]
pub struct HsdInput {
    pub groups: Vec<String>,
    pub data: BTreeMap<String, Vec<f64>>,
    pub alpha: Option<f64>,
}

impl HsdInput {
    /// The groups in `groups` order, each with its values from `data`.
    pub fn groups(&self) -> Result<Vec<Group>, HsdError> {
        self.groups
            .iter()
            .map(|name| match self.data.get(name) {
                Some(values) => Ok(Group::new(name.clone(), values.clone())),
                None => Err(HsdError::UnlistedGroup(name.clone())),
            })
            .collect()
    }

    /// `alpha`, or the RB2 default.
    pub fn alpha(&self) -> f64 {
        self.alpha.unwrap_or(crate::local::DEFAULT_ALPHA)
    }
}

/// Why an HSD could not be computed.
#[derive(Debug, Clone, PartialEq, Error)]
pub enum HsdError {
    #[error("at least two groups are needed, got {0}")]
    TooFewGroups(usize),
    #[error("too many groups ({0})")]
    TooManyGroups(usize),
    #[error("group {0:?} has no values")]
    EmptyGroup(String),
    #[error("group name {0:?} appears more than once")]
    DuplicateGroup(String),
    #[error("group {group:?} value #{index} is not finite ({value})")]
    NonFiniteValue {
        group: String,
        index: usize,
        value: f64,
    },
    #[error("no residual degrees of freedom (every group has a single value)")]
    NoResidualDf,
    #[error("a mean or the pooled variance overflowed (values too large)")]
    NonFiniteStatistic,
    #[error("alpha must lie strictly between 0 and 1, got {0}")]
    InvalidAlpha(f64),
    #[error("group {0:?} is listed in `groups` but has no entry in `data`")]
    UnlistedGroup(String),
    #[error(transparent)]
    Distribution(#[from] StudentizedRangeError),
}

/// Size and mean of one group.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct GroupSummary {
    pub name: String,
    pub n: usize,
    pub mean: f64,
}

/// Means, sizes and the pooled within-group variance (the one-way ANOVA residual).
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct Pooled {
    /// In input order.
    pub groups: Vec<GroupSummary>,
    /// Pooled residual variance, SS_within / df_residual.
    pub mse: f64,
    /// Total size minus the number of groups.
    pub df_residual: usize,
}

/// One pairwise comparison, oriented like R: `diff = mean(second) - mean(first)` with `first`
/// before `second` in the input order.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct HsdPair {
    /// Index of the earlier group.
    pub first: usize,
    /// Index of the later group.
    pub second: usize,
    pub diff: f64,
    /// Simultaneous confidence interval at `1 - alpha`.
    pub lwr: f64,
    pub upr: f64,
    /// Family-wise adjusted p-value, `P(Q > q)`.
    pub p_adj: f64,
    /// Tukey-Kramer statistic `|diff| / sqrt(mse/2 (1/n_first + 1/n_second))`; `f64::MAX`
    /// (not infinity, which JSON cannot carry) when the pooled variance is 0 and the means differ.
    pub q: f64,
}

/// A full Tukey-Kramer HSD analysis.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct Hsd {
    pub pooled: Pooled,
    pub alpha: f64,
    /// `q_{1-alpha}(k, df_residual)`, the critical studentized range.
    pub q_crit: f64,
    /// All pairs (i, j), i < j, in the order (0,1), (0,2), ..., (1,2), ... (R's row order).
    pub pairs: Vec<HsdPair>,
}

impl Hsd {
    /// Number of groups.
    pub fn k(&self) -> usize {
        self.pooled.groups.len()
    }

    /// The comparison of groups `i` and `j` (either order), if both exist and differ.
    pub fn pair(&self, i: usize, j: usize) -> Option<&HsdPair> {
        self.pairs.get(pair_index(self.k(), i, j)?)
    }

    /// Whether groups `i` and `j` differ at level `alpha` (`p_adj < alpha`).
    pub fn significant(&self, i: usize, j: usize) -> bool {
        self.pair(i, j).is_some_and(|p| p.p_adj < self.alpha)
    }
}

fn check_alpha(alpha: f64) -> Result<(), HsdError> {
    if alpha > 0.0 && alpha < 1.0 {
        Ok(())
    } else {
        Err(HsdError::InvalidAlpha(alpha))
    }
}

/// Sizes, means and pooled variance of one or more groups (validating the input).
pub fn pooled(groups: &[Group]) -> Result<Pooled, HsdError> {
    let mut summaries = Vec::with_capacity(groups.len());
    let mut group_ss = Vec::with_capacity(groups.len());
    let mut total = 0usize;
    for (gi, g) in groups.iter().enumerate() {
        if groups[..gi].iter().any(|h| h.name == g.name) {
            return Err(HsdError::DuplicateGroup(g.name.clone()));
        }
        if g.values.is_empty() {
            return Err(HsdError::EmptyGroup(g.name.clone()));
        }
        if let Some((index, &value)) = g.values.iter().enumerate().find(|(_, v)| !v.is_finite()) {
            return Err(HsdError::NonFiniteValue {
                group: g.name.clone(),
                index,
                value,
            });
        }
        let mut sorted = g.values.clone();
        sorted.sort_by(f64::total_cmp);
        let n = sorted.len();
        let mean = sorted.iter().sum::<f64>() / n as f64;
        let ss = sorted.iter().map(|v| (v - mean) * (v - mean)).sum::<f64>();
        if !mean.is_finite() || !ss.is_finite() {
            return Err(HsdError::NonFiniteStatistic);
        }
        total += n;
        group_ss.push(ss);
        summaries.push(GroupSummary {
            name: g.name.clone(),
            n,
            mean,
        });
    }
    let df_residual = total - groups.len();
    if df_residual == 0 {
        return Err(HsdError::NoResidualDf);
    }
    // The groups' sums of squares are added in name order (names are unique), not input
    // order: the pooled variance is then the same bits whatever order the groups come in.
    let mut by_name: Vec<usize> = (0..groups.len()).collect();
    by_name.sort_by(|&a, &b| groups[a].name.as_bytes().cmp(groups[b].name.as_bytes()));
    let ss = by_name.iter().map(|&g| group_ss[g]).sum::<f64>();
    if !ss.is_finite() {
        return Err(HsdError::NonFiniteStatistic);
    }
    Ok(Pooled {
        groups: summaries,
        mse: ss / df_residual as f64,
        df_residual,
    })
}

/// What both analyses start from: the checked input's pooled groups, the studentized range
/// for (k groups, residual df) of `version`, and the critical value `q_{1-alpha}`.
fn prepare(
    groups: &[Group],
    alpha: f64,
    version: RankingVersion,
) -> Result<(Pooled, StudentizedRange, f64), HsdError> {
    prepare_cached(groups, alpha, version, &mut CriticalCache::default())
}

fn prepare_cached(
    groups: &[Group],
    alpha: f64,
    version: RankingVersion,
    cache: &mut CriticalCache,
) -> Result<(Pooled, StudentizedRange, f64), HsdError> {
    check_alpha(alpha)?;
    if groups.len() < 2 {
        return Err(HsdError::TooFewGroups(groups.len()));
    }
    let k = u32::try_from(groups.len()).map_err(|_| HsdError::TooManyGroups(groups.len()))?;
    let pooled = pooled(groups)?;
    let (dist, q_crit) = cache.critical(version, k, pooled.df_residual as f64, alpha)?;
    Ok((pooled, dist.clone(), q_crit))
}

/// Studentized range distributions and their `1 − alpha` quantiles by (ranking version, k,
/// df, alpha), for callers that run many HSDs of the same shape (the power simulation of
/// `rb2 plan` ranks thousands of simulated labs): building the distribution and finding the
/// quantile is most of an HSD's cost, and a cached value is the one `prepare` computes, so
/// the decisions are the same bits with or without the cache. It holds at most
/// `CriticalCache::MAX` shapes (it is emptied when full).
#[derive(Debug, Clone, Default)]
pub struct CriticalCache {
    map: BTreeMap<(u16, u32, u64, u64), (StudentizedRange, f64)>,
}

impl CriticalCache {
    pub const MAX: usize = 4096;

    /// The distribution for (k, df) of `version` and its `1 − alpha` quantile.
    pub fn critical(
        &mut self,
        version: RankingVersion,
        k: u32,
        df: f64,
        alpha: f64,
    ) -> Result<(&StudentizedRange, f64), StudentizedRangeError> {
        let key = (version.number(), k, df.to_bits(), alpha.to_bits());
        if self.map.len() >= Self::MAX && !self.map.contains_key(&key) {
            self.map.clear();
        }
        let (dist, q) = match self.map.entry(key) {
            std::collections::btree_map::Entry::Occupied(o) => o.into_mut(),
            std::collections::btree_map::Entry::Vacant(v) => {
                let dist = version.studentized_range(k, df)?;
                let q = dist.quantile(1.0 - alpha)?;
                v.insert((dist, q))
            }
        };
        Ok((dist, *q))
    }
}

/// The Tukey-Kramer standard error of the difference of groups `i` and `j`.
fn pair_se(pooled: &Pooled, i: usize, j: usize) -> f64 {
    let (ni, nj) = (pooled.groups[i].n as f64, pooled.groups[j].n as f64);
    libm::sqrt(0.5 * pooled.mse * (1.0 / ni + 1.0 / nj))
}

/// Tukey-Kramer HSD of `groups` (at least two, unequal sizes allowed) at level `alpha`.
pub fn tukey_hsd(groups: &[Group], alpha: f64) -> Result<Hsd, HsdError> {
    tukey_hsd_with(groups, alpha, RankingVersion::LATEST)
}

/// `tukey_hsd` with the studentized range of ranking version `version` (a board ranks with
/// its federation's version; `crate::v1` says what version 1 does differently).
pub fn tukey_hsd_with(
    groups: &[Group],
    alpha: f64,
    version: RankingVersion,
) -> Result<Hsd, HsdError> {
    let (pooled, dist, q_crit) = prepare(groups, alpha, version)?;
    let g = &pooled.groups;
    let mut pairs = Vec::with_capacity(g.len() * (g.len() - 1) / 2);
    for i in 0..g.len() {
        for j in i + 1..g.len() {
            let diff = g[j].mean - g[i].mean;
            let se = pair_se(&pooled, i, j);
            let (q, p_adj) = if se > 0.0 {
                let q = diff.abs() / se;
                (q, dist.sf(q)?)
            } else if diff == 0.0 {
                (0.0, 1.0)
            } else {
                // Zero pooled variance and unequal means: the statistic is unbounded. It is
                // reported as the largest finite number (above every finite statistic) so
                // that it stays a number in JSON; p = 0.
                (f64::MAX, 0.0)
            };
            let half = q_crit * se;
            pairs.push(HsdPair {
                first: i,
                second: j,
                diff,
                lwr: diff - half,
                upr: diff + half,
                p_adj,
                q,
            });
        }
    }
    Ok(Hsd {
        pooled,
        alpha,
        q_crit,
        pairs,
    })
}

/// How far (relative) a pair's statistic must lie from the critical value for its decision
/// to be taken without its p-value. Far above every numerical error of `sf` and `quantile`
/// (below 1e-12) and well below any real difference: a pair this close to the boundary is
/// rare, and gets its p-value.
const CLEAR_MARGIN: f64 = 1e-3;

/// Which pairs of groups differ at level `alpha`: the decisions of [`Hsd::significant`]
/// without the cost of every p-value (a local ranking needs only the decisions; with a
/// thousand methods there are half a million pairs).
#[derive(Debug, Clone, PartialEq)]
pub struct Significance {
    pub pooled: Pooled,
    /// Pair decisions in [`Hsd::pairs`] order.
    differs: Vec<bool>,
}

impl Significance {
    /// Whether groups `i` and `j` differ (`false` for `i == j` or an unknown index).
    pub fn significant(&self, i: usize, j: usize) -> bool {
        pair_index(self.pooled.groups.len(), i, j)
            .and_then(|index| self.differs.get(index).copied())
            .unwrap_or(false)
    }
}

/// Index of the pair (i, j), either order, in the (0,1), (0,2), ..., (1,2), ... order.
fn pair_index(k: usize, i: usize, j: usize) -> Option<usize> {
    let (a, b) = if i < j { (i, j) } else { (j, i) };
    if a == b || b >= k {
        return None;
    }
    // Pairs before row a: sum_{r < a} (k - 1 - r).
    Some(a * (2 * k - a - 1) / 2 + (b - a - 1))
}

/// The significance decisions of `tukey_hsd_with(groups, alpha, version)`, pair for pair the
/// same: `p_adj < alpha` is `q > q_crit` (the survival function is decreasing), so a pair
/// whose statistic is clearly above or below the critical value is decided by comparing the
/// two, and only a pair within `CLEAR_MARGIN` of it (or with a non-finite statistic) gets its
/// p-value computed and compared as `tukey_hsd` does.
pub fn significance_with(
    groups: &[Group],
    alpha: f64,
    version: RankingVersion,
) -> Result<Significance, HsdError> {
    significance_cached(groups, alpha, version, &mut CriticalCache::default())
}

/// `significance_with`, taking the distribution and critical value from `cache`.
pub fn significance_cached(
    groups: &[Group],
    alpha: f64,
    version: RankingVersion,
    cache: &mut CriticalCache,
) -> Result<Significance, HsdError> {
    let (pooled, dist, q_crit) = prepare_cached(groups, alpha, version, cache)?;
    let (above, below) = (q_crit * (1.0 + CLEAR_MARGIN), q_crit * (1.0 - CLEAR_MARGIN));
    let g = &pooled.groups;
    let mut differs = Vec::with_capacity(g.len() * (g.len() - 1) / 2);
    for i in 0..g.len() {
        for j in i + 1..g.len() {
            let diff = g[j].mean - g[i].mean;
            let se = pair_se(&pooled, i, j);
            let differ = if se > 0.0 {
                let q = diff.abs() / se;
                if q.is_finite() && q > above {
                    true
                } else if q.is_finite() && q < below {
                    false
                } else {
                    dist.sf(q)? < alpha
                }
            } else {
                diff != 0.0
            };
            differs.push(differ);
        }
    }
    Ok(Significance { pooled, differs })
}

#[cfg(test)]
mod tests {
    use super::*;

    fn decisions_agree(groups: &[Group], alpha: f64) {
        for version in RankingVersion::SUPPORTED {
            let hsd = tukey_hsd_with(groups, alpha, version).unwrap();
            let sig = significance_with(groups, alpha, version).unwrap();
            assert_eq!(sig.pooled, hsd.pooled);
            for p in &hsd.pairs {
                assert_eq!(
                    sig.significant(p.first, p.second),
                    p.p_adj < alpha,
                    "pair {}-{}: q {} q_crit {} p {}",
                    p.first,
                    p.second,
                    p.q,
                    hsd.q_crit,
                    p.p_adj
                );
                assert_eq!(
                    sig.significant(p.second, p.first),
                    hsd.significant(p.first, p.second)
                );
            }
        }
    }

    #[test]
    fn significance_decides_every_pair_as_the_full_hsd() {
        // Statistics placed on, just inside and just outside the critical value and the
        // margin around it, for several alphas.
        for alpha in [0.05, 0.01, 1e-6] {
            let base: Vec<Group> = (0..4)
                .map(|i| Group::new(format!("g{i}"), vec![0.0, 1.0, 2.0, 3.0, 4.0]))
                .collect();
            let hsd = tukey_hsd(&base, alpha).unwrap();
            let se = (0.5 * hsd.pooled.mse * (2.0 / 5.0)).sqrt();
            for rel in [-2e-3, -1e-3, -1e-6, -1e-12, 0.0, 1e-12, 1e-6, 1e-3, 2e-3] {
                let shift = hsd.q_crit * (1.0 + rel) * se;
                let mut groups = base.clone();
                for (gi, g) in groups.iter_mut().enumerate() {
                    for v in &mut g.values {
                        *v += shift * gi as f64 * 0.5;
                    }
                }
                groups[1].values.iter_mut().for_each(|v| *v += shift * 0.5);
                decisions_agree(&groups, alpha);
            }
        }
        // Zero pooled variance: unequal means differ, equal ones do not.
        let flat = vec![
            Group::new("a", vec![1.0, 1.0]),
            Group::new("b", vec![1.0, 1.0]),
            Group::new("c", vec![2.0, 2.0]),
        ];
        decisions_agree(&flat, 0.05);
        let sig = significance_with(&flat, 0.05, RankingVersion::LATEST).unwrap();
        assert!(sig.significant(0, 2) && !sig.significant(0, 1) && !sig.significant(1, 1));
        // Many groups of unequal sizes.
        let many: Vec<Group> = (0..40)
            .map(|i| {
                let n = 3 + i % 5;
                let values = (0..n)
                    .map(|t| (i * 7 % 23) as f64 * 0.1 + (t % 3) as f64 * 0.3)
                    .collect();
                Group::new(format!("m{i:02}"), values)
            })
            .collect();
        decisions_agree(&many, 0.05);
    }

    #[test]
    fn pair_index_matches_enumeration_order() {
        let groups: Vec<Group> = (0..6)
            .map(|i| Group::new(format!("g{i}"), vec![f64::from(i), f64::from(i) + 1.0]))
            .collect();
        let hsd = tukey_hsd(&groups, 0.05).unwrap();
        for p in &hsd.pairs {
            assert_eq!(hsd.pair(p.first, p.second), Some(p));
            assert_eq!(hsd.pair(p.second, p.first), Some(p));
        }
        assert_eq!(hsd.pair(2, 2), None);
        assert_eq!(hsd.pair(0, 6), None);
    }
}
