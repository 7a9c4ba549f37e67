//! Typed errors of the Plackett-Luce fit: bad input is reported, never panicked on.

use thiserror::Error;

/// Why a Plackett-Luce fit could not be produced.
#[derive(Debug, Clone, PartialEq, Error)]
pub enum PlError {
    #[error("no items given")]
    NoItems,
    #[error("item name {0:?} is listed more than once")]
    DuplicateItem(String),
    #[error("ranking {ranking}: unknown item {item:?}")]
    UnknownItem { ranking: usize, item: String },
    #[error("ranking {ranking}: item index {index} out of range (there are {n_items} items)")]
    ItemIndexOutOfRange {
        ranking: usize,
        index: usize,
        n_items: usize,
    },
    #[error("ranking {ranking}: item {item:?} appears more than once")]
    RepeatedItemInRanking { ranking: usize, item: String },
    #[error("ranking {ranking}: group {group} is empty")]
    EmptyGroup { ranking: usize, group: usize },
    #[error("{n_weights} weights given for {n_rankings} rankings")]
    WeightCount { n_weights: usize, n_rankings: usize },
    #[error("ranking {ranking}: weight {weight} is not a finite non-negative number")]
    BadWeight { ranking: usize, weight: f64 },
    #[error("npseudo must be a finite non-negative number, got {0}")]
    BadNpseudo(f64),
    /// Nothing to fit: two or more items but no ranking of two or more of them with positive
    /// weight; the pseudo-rankings alone would give a "fit" with negative residual df and a
    /// log-likelihood of 0.
    #[error(
        "no ranking compares two or more items with a positive weight: there is no data to fit"
    )]
    NoData,
    #[error("too many items or rankings for 32-bit indexing")]
    TooLarge,
    /// R: "Network is not fully connected - cannot estimate all item parameters with npseudo = 0".
    #[error(
        "network is not strongly connected: with npseudo = 0 the worths of {n_unreached} of {n_items} items \
         cannot be estimated (every item must both beat and be beaten by the rest, directly or \
         indirectly; ties do not connect); use npseudo > 0"
    )]
    NotStronglyConnected { n_unreached: usize, n_items: usize },
    #[error(
        "the solver did not converge in {iterations} iterations (a tie parameter may be unbounded)"
    )]
    NotConverged { iterations: usize },
    #[error("non-finite log-likelihood during the fit")]
    NonFinite,
    /// A normal prior that does not fit the rankings' items or is not a covariance.
    #[error(transparent)]
    Prior(#[from] super::prior::PriorError),
}
