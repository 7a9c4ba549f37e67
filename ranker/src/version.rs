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
//! - **3**: version 2's arithmetic, and one rule changed: the suggested baselines are read
//!   from the fit the board ranks with, instead of a second fit of every method with the
//!   pending ones included. Pending methods are whatever their proposer registered, as many
//!   as it likes: with 400 of them in one campaign that second fit took every peer 65 s.
//!   And the board's cut lists the equivocations the board applied, its digest covering
//!   them: two nodes holding the same feeds but not the same proofs show different cuts.
//!   And each ranked method's row carries its position by worth with a bootstrap interval,
//!   beside the significance rank.
//!
//! New federations get [`RankingVersion::LATEST`].

use crate::plackett_luce::{PlError, PlFit, PlOptions, Rankings};
use crate::studentized_range::{StudentizedRange, StudentizedRangeError};

/// A ranking version this build can derive.
#[derive(Debug, Clone, Copy, PartialEq, Eq, PartialOrd, Ord, Hash)]
pub enum RankingVersion {
    V1,
    V2,
    V3,
}

impl RankingVersion {
    /// The version new federations get.
    pub const LATEST: RankingVersion = RankingVersion::V3;

    /// Every version this build derives, oldest first.
    pub const SUPPORTED: [RankingVersion; 3] =
        [RankingVersion::V1, RankingVersion::V2, RankingVersion::V3];

    /// The version a genesis's `ranking_version` names, if this build derives it.
    pub fn from_number(n: u16) -> Option<RankingVersion> {
        Self::SUPPORTED.into_iter().find(|v| v.number() == n)
    }

    /// The number a genesis and a board carry.
    pub const fn number(self) -> u16 {
        match self {
            RankingVersion::V1 => 1,
            RankingVersion::V2 => 2,
            RankingVersion::V3 => 3,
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
            RankingVersion::V2 | RankingVersion::V3 => StudentizedRange::new(k, df),
        }
    }

    /// The Plackett-Luce fit of `set` as this version computes it.
    pub fn fit_plackett_luce(self, set: &Rankings, opts: &PlOptions) -> Result<PlFit, PlError> {
        match self {
            RankingVersion::V1 => crate::v1::plackett_luce::fit(set, opts),
            RankingVersion::V2 | RankingVersion::V3 => crate::plackett_luce::fit(set, opts),
        }
    }

    /// Whether the board's ranking rows carry each method's position by worth and its
    /// bootstrap interval: version 3 on.
    pub const fn shows_positions(self) -> bool {
        matches!(self, RankingVersion::V3)
    }

    /// Whether the board's cut lists the equivocations it applied (and its digest covers
    /// them): version 3 on.
    pub const fn cut_names_equivocations(self) -> bool {
        matches!(self, RankingVersion::V3)
    }

    /// Whether the suggested baselines come from a fit of every method, pending ones
    /// included (versions 1 and 2), rather than from the fit of the ranked methods.
    pub const fn suggests_from_every_method(self) -> bool {
        matches!(self, RankingVersion::V1 | RankingVersion::V2)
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
        assert_eq!(RankingVersion::from_number(4), None);
        assert_eq!(RankingVersion::LATEST.number(), 3);
    }
}
