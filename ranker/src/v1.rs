//! Ranking version 1: the arithmetic that derived every board before version 2, kept so that
//! a federation whose genesis names `ranking_version = 1` derives the same bytes for ever
//! (`crate::version`). One module holds all of it:
//!
//! - `plackett_luce`: the version-1 Plackett-Luce fit, verbatim (one thread, the original
//!   accumulation order and dense factorisations);
//! - [`studentized_range`]: the studentized range evaluated by the quadratures alone, without
//!   version 2's lower-tail series (which moves the last bits of small CDF values).
//!
//! Everything else a board uses is shared, because version 2 computes it with the same
//! operations in the same order: the HSD pools the groups' sums of squares in name order,
//! and the local ranking hands it the groups already in name order (version 1 summed in input
//! order, which was that same order); version 2's `q = f64::MAX` at zero pooled variance and
//! its refusal of the p = 1 quantile change nothing a board shows (a board reads neither `q`
//! nor a quantile at p = 1, since alpha > 0).

pub mod plackett_luce;

use crate::studentized_range::{StudentizedRange, StudentizedRangeError};

/// The studentized range as version 1 evaluates it (no lower-tail series).
pub fn studentized_range(k: u32, df: f64) -> Result<StudentizedRange, StudentizedRangeError> {
    StudentizedRange::without_lower_tail(k, df)
}
