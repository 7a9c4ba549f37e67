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
