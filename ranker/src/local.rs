//! Local rankings: one lab's ranking of the methods it ran on one task in one campaign.
//!
//! The shared data types live here so the global ranking (Plackett-Luce over many local
//! rankings) and the board derivation consume exactly what the local ranking produces.

use serde::{Deserialize, Serialize};

/// One (lab, task, campaign) local ranking (DESIGN §7): Tukey-Kramer HSD on the per-trial
/// test metrics; rank = 1 + the number of methods significantly better.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct LocalRanking {
    pub lab: String,
    pub task: String,
    pub campaign: String,
    /// Family-wise significance level used for the HSD comparisons.
    pub alpha: f64,
    /// Sorted by rank, then by method name.
    pub entries: Vec<LocalEntry>,
}

/// One method's line in a local ranking.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct LocalEntry {
    pub method: String,
    /// Number of test trials.
    pub n: usize,
    pub mean: f64,
    /// Confidence interval of the mean (pooled-variance t interval at 1 - alpha).
    pub ci_lower: f64,
    pub ci_upper: f64,
    /// 1 + the number of methods significantly better than this one.
    pub rank: u32,
    /// Compact letter display: methods sharing a letter are not significantly different.
    pub letters: String,
}

pub mod letters;

use thiserror::Error;

use crate::hsd::{self, CriticalCache, Group, HsdError};
use crate::version::RankingVersion;

/// Significance level used when the federation's genesis does not set one.
pub const DEFAULT_ALPHA: f64 = 0.05;

/// One method's per-trial test metrics (higher is better).
#[derive(Debug, Clone, PartialEq)]
pub struct MethodTrials {
    pub method: String,
    pub values: Vec<f64>,
}

impl MethodTrials {
    pub fn new(method: impl Into<String>, values: Vec<f64>) -> Self {
        MethodTrials {
            method: method.into(),
            values,
        }
    }
}

/// Why a local ranking could not be computed.
#[derive(Debug, Clone, PartialEq, Error)]
pub enum LocalRankingError {
    #[error("no methods to rank")]
    NoMethods,
    #[error(transparent)]
    Hsd(#[from] HsdError),
    #[error(transparent)]
    Letters(#[from] letters::LettersError),
}

/// Ranks under the RB2 rule: `rank(g) = 1 + #{h : mean(h) > mean(g) and significant(g, h)}`.
pub fn ranks(means: &[f64], significant: impl Fn(usize, usize) -> bool) -> Vec<u32> {
    (0..means.len())
        .map(|g| {
            let better = (0..means.len())
                .filter(|&h| h != g && means[h] > means[g] && significant(g, h))
                .count();
            u32::try_from(better).map_or(u32::MAX, |b| b.saturating_add(1))
        })
        .collect()
}

/// Ranks and compact letters for every group of an HSD (in the HSD's group order).
pub fn hsd_ranks_and_letters(hsd: &hsd::Hsd) -> Result<(Vec<u32>, Vec<String>), LocalRankingError> {
    ranks_and_letters(&hsd.pooled, |i, j| hsd.significant(i, j))
}

/// Ranks and compact letters of the pooled groups under the decisions `significant`.
fn ranks_and_letters(
    pooled: &hsd::Pooled,
    significant: impl Fn(usize, usize) -> bool,
) -> Result<(Vec<u32>, Vec<String>), LocalRankingError> {
    let means: Vec<f64> = pooled.groups.iter().map(|g| g.mean).collect();
    let names: Vec<&str> = pooled.groups.iter().map(|g| g.name.as_str()).collect();
    let ranks = ranks(&means, &significant);
    let letters = letters::compact_letters(&means, &names, &significant)?;
    Ok((ranks, letters))
}

/// The local ranking of one (lab, task, campaign) from each method's per-trial test metrics
/// (DESIGN §7): Tukey-Kramer HSD at `alpha`, rank = 1 + the number of methods significantly
/// better, compact letters, and each mean with its pooled-variance t interval at `1 - alpha`.
///
/// Methods are analysed in name order and trial values summed in sorted order, so neither the
/// order of `methods` nor of their trials changes a bit of the result. A single method gets
/// rank 1 and letter "a" (its interval from its own variance).
pub fn local_ranking(
    lab: &str,
    task: &str,
    campaign: &str,
    methods: &[MethodTrials],
    alpha: f64,
) -> Result<LocalRanking, LocalRankingError> {
    local_ranking_with(lab, task, campaign, methods, alpha, RankingVersion::LATEST)
}

/// `local_ranking` with the arithmetic of ranking version `version` (a board ranks with its
/// federation's version).
pub fn local_ranking_with(
    lab: &str,
    task: &str,
    campaign: &str,
    methods: &[MethodTrials],
    alpha: f64,
    version: RankingVersion,
) -> Result<LocalRanking, LocalRankingError> {
    local_ranking_cached(
        lab,
        task,
        campaign,
        methods,
        alpha,
        version,
        &mut CriticalCache::default(),
    )
}

/// `local_ranking_with`, taking the studentized range distributions and critical values from
/// `cache` (the same values, so the same ranking bit for bit): for callers that rank many
/// groups of the same shape, such as the power simulation (`crate::power`).
pub fn local_ranking_cached(
    lab: &str,
    task: &str,
    campaign: &str,
    methods: &[MethodTrials],
    alpha: f64,
    version: RankingVersion,
    cache: &mut CriticalCache,
) -> Result<LocalRanking, LocalRankingError> {
    if methods.is_empty() {
        return Err(LocalRankingError::NoMethods);
    }
    if !(alpha > 0.0 && alpha < 1.0) {
        return Err(HsdError::InvalidAlpha(alpha).into());
    }
    let mut sorted: Vec<&MethodTrials> = methods.iter().collect();
    sorted.sort_by(|a, b| a.method.cmp(&b.method));
    let groups: Vec<Group> = sorted
        .iter()
        .map(|m| Group::new(m.method.clone(), m.values.clone()))
        .collect();
    let (pooled, ranks, letters) = if groups.len() == 1 {
        (hsd::pooled(&groups)?, vec![1], vec!["a".to_string()])
    } else {
        // Only the decisions are needed, not every pair's p-value.
        let sig = hsd::significance_cached(&groups, alpha, version, cache)?;
        let (ranks, letters) = ranks_and_letters(&sig.pooled, |i, j| sig.significant(i, j))?;
        (sig.pooled, ranks, letters)
    };
    // t_{1 - alpha/2, df} = q_{1 - alpha}(2, df) / sqrt 2 (the k = 2 studentized range is
    // sqrt 2 |T|).
    let t = cache
        .critical(version, 2, pooled.df_residual as f64, alpha)
        .map_err(HsdError::from)?
        .1
        * std::f64::consts::FRAC_1_SQRT_2;
    let mut entries: Vec<LocalEntry> = pooled
        .groups
        .iter()
        .zip(ranks)
        .zip(letters)
        .map(|((g, rank), letters)| {
            let half = t * libm::sqrt(pooled.mse / g.n as f64);
            LocalEntry {
                method: g.name.clone(),
                n: g.n,
                mean: g.mean,
                ci_lower: g.mean - half,
                ci_upper: g.mean + half,
                rank,
                letters,
            }
        })
        .collect();
    entries.sort_by(|a, b| a.rank.cmp(&b.rank).then_with(|| a.method.cmp(&b.method)));
    Ok(LocalRanking {
        lab: lab.to_string(),
        task: task.to_string(),
        campaign: campaign.to_string(),
        alpha,
        entries,
    })
}
