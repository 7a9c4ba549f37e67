//! Ranking versions: which arithmetic derives a federation's board.
//!
//! Why versions: every peer of a federation must derive the same board bytes from the same
//! log for ever, whatever build it runs, and the last bits of a Plackett-Luce worth depend on
//! the order of every floating-point operation. A faster or more accurate ranker therefore
//! cannot replace the old one in place: the genesis record fixes `ranking_version` once, and
//! each version's arithmetic is kept as long as federations that name it may exist.
//!
//! - **1**: the original ranker, kept verbatim in `crate::v1` (its Plackett-Luce fit, and the
//!   studentized range without the lower-tail series).
//! - **2**: the current code (`crate::plackett_luce`, `crate::studentized_range`): passes over
//!   fixed data pieces reduced in piece order, blocked Cholesky, the lower tail in relative
//!   terms. Same model and same rules; estimates agree with version 1's to ~1e-12, so rankings
//!   only differ where a test statistic sits on its threshold to the last bits.
//!
//! New federations get [`RankingVersion::LATEST`].

use crate::plackett_luce::{PlError, PlFit, PlOptions, Rankings};
use crate::studentized_range::{StudentizedRange, StudentizedRangeError};

/// A ranking version this build can derive.
#[derive(Debug, Clone, Copy, PartialEq, Eq, PartialOrd, Ord, Hash)]
pub enum RankingVersion {
    V1,
    V2,
}

impl RankingVersion {
    /// The version new federations get.
    pub const LATEST: RankingVersion = RankingVersion::V2;

    /// Every version this build derives, oldest first.
    pub const SUPPORTED: [RankingVersion; 2] = [RankingVersion::V1, RankingVersion::V2];

    /// The version a genesis's `ranking_version` names, if this build derives it.
    pub fn from_number(n: u16) -> Option<RankingVersion> {
        Self::SUPPORTED.into_iter().find(|v| v.number() == n)
    }

    /// The number a genesis and a board carry.
    pub const fn number(self) -> u16 {
        match self {
            RankingVersion::V1 => 1,
            RankingVersion::V2 => 2,
        }
    }

    /// The studentized range for (k, df) as this version evaluates it.
    pub fn studentized_range(
        self,
        k: u32,
        df: f64,
    ) -> Result<StudentizedRange, StudentizedRangeError> {
        match self {
            RankingVersion::V1 => crate::v1::studentized_range(k, df),
            RankingVersion::V2 => StudentizedRange::new(k, df),
        }
    }

    /// The Plackett-Luce fit of `set` as this version computes it.
    pub fn fit_plackett_luce(self, set: &Rankings, opts: &PlOptions) -> Result<PlFit, PlError> {
        match self {
            RankingVersion::V1 => crate::v1::plackett_luce::fit(set, opts),
            RankingVersion::V2 => crate::plackett_luce::fit(set, opts),
        }
    }
}

#[cfg(test)]
mod tests {
    use super::RankingVersion;

    #[test]
    fn numbers_round_trip_and_unknown_numbers_are_none() {
        for v in RankingVersion::SUPPORTED {
            assert_eq!(RankingVersion::from_number(v.number()), Some(v));
        }
        assert_eq!(RankingVersion::from_number(0), None);
        assert_eq!(RankingVersion::from_number(3), None);
        assert_eq!(RankingVersion::LATEST.number(), 2);
    }
}
