//! Kendall's rank correlation τ-b (with ties), as `scipy.stats.kendalltau` computes it by
//! default: how well two orderings of the same items agree, from −1 (reversed) through 0 to
//! 1 (the same order).
//!
//! Why τ-b: the orders RB2 compares are full of ties (methods that never succeed share a
//! score; a board's significance ranks tie everything it cannot separate), and τ-b is the
//! variant whose ties in either order shrink the denominator rather than count as
//! disagreement:
//!
//! ```text
//! τ_b = (n_c − n_d) / sqrt((n_0 − n_1)(n_0 − n_2))
//! ```
//!
//! over the n_0 = n(n − 1)/2 pairs, n_c concordant and n_d discordant ones (pairs tied in
//! either order are neither), n_1 and n_2 the pairs tied in the first and in the second
//! order. The pair counts are exact integers (every pair is visited once: O(n²), bounded by
//! [`MAX_ITEMS`]); only the final division is floating point. Where scipy answers NaN (fewer
//! than two items, or an order that ties every item) this answers a typed error instead.
//! `ranker/tests/kendall.rs` checks it against scipy's values.

use thiserror::Error;

/// Most items one τ is computed over (the pair loop is quadratic).
pub const MAX_ITEMS: usize = 10_000;

/// Why τ-b is not defined for the input.
#[derive(Debug, Clone, PartialEq, Error)]
pub enum KendallError {
    #[error("the two orders have different lengths ({0} and {1})")]
    LengthMismatch(usize, usize),
    #[error("τ needs at least two items, got {0}")]
    TooFew(usize),
    #[error("at most {MAX_ITEMS} items, got {0}")]
    TooMany(usize),
    #[error("item {index} of the {which} order is not a finite number")]
    NotFinite { which: &'static str, index: usize },
    #[error("the {0} order ties every item, so τ is undefined")]
    AllTied(&'static str),
}

/// The pair counts behind τ-b.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct PairCounts {
    /// n(n − 1)/2.
    pub pairs: u64,
    pub concordant: u64,
    pub discordant: u64,
    /// Pairs tied in the first order (whatever the second says).
    pub tied_first: u64,
    /// Pairs tied in the second order.
    pub tied_second: u64,
}

impl PairCounts {
    /// τ-b from the counts (None where a denominator factor is 0).
    pub fn tau_b(&self) -> Option<f64> {
        let a = self.pairs - self.tied_first;
        let b = self.pairs - self.tied_second;
        if a == 0 || b == 0 {
            return None;
        }
        let num = self.concordant as f64 - self.discordant as f64;
        Some(num / ((a as f64) * (b as f64)).sqrt())
    }
}

/// The pair counts of `x` against `y` (item i scores `x[i]` in one order, `y[i]` in the other;
/// larger or smaller first makes no difference as long as both orders use the same sense).
pub fn pair_counts(x: &[f64], y: &[f64]) -> Result<PairCounts, KendallError> {
    if x.len() != y.len() {
        return Err(KendallError::LengthMismatch(x.len(), y.len()));
    }
    let n = x.len();
    if n > MAX_ITEMS {
        return Err(KendallError::TooMany(n));
    }
    for (which, v) in [("first", x), ("second", y)] {
        if let Some(index) = v.iter().position(|a| !a.is_finite()) {
            return Err(KendallError::NotFinite { which, index });
        }
    }
    if n < 2 {
        return Err(KendallError::TooFew(n));
    }
    let mut c = PairCounts {
        pairs: (n as u64) * (n as u64 - 1) / 2,
        concordant: 0,
        discordant: 0,
        tied_first: 0,
        tied_second: 0,
    };
    for (i, (xi, yi)) in x.iter().zip(y).enumerate() {
        for (xj, yj) in x.iter().zip(y).skip(i + 1) {
            let dx = xi.partial_cmp(xj);
            let dy = yi.partial_cmp(yj);
            use std::cmp::Ordering::Equal;
            match (dx, dy) {
                (Some(Equal), Some(Equal)) => {
                    c.tied_first += 1;
                    c.tied_second += 1;
                }
                (Some(Equal), _) => c.tied_first += 1,
                (_, Some(Equal)) => c.tied_second += 1,
                (a, b) if a == b => c.concordant += 1,
                _ => c.discordant += 1,
            }
        }
    }
    Ok(c)
}

/// Kendall's τ-b of two scorings of the same items (`x[i]` and `y[i]` are item i's).
pub fn tau_b(x: &[f64], y: &[f64]) -> Result<f64, KendallError> {
    let c = pair_counts(x, y)?;
    if c.tied_first == c.pairs {
        return Err(KendallError::AllTied("first"));
    }
    if c.tied_second == c.pairs {
        return Err(KendallError::AllTied("second"));
    }
    c.tau_b().ok_or(KendallError::AllTied("first"))
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn identical_reversed_and_independent_orders() {
        let x = [1.0, 2.0, 3.0, 4.0];
        assert_eq!(tau_b(&x, &x), Ok(1.0));
        assert_eq!(tau_b(&x, &[4.0, 3.0, 2.0, 1.0]), Ok(-1.0));
        // 3 concordant, 3 discordant.
        assert_eq!(tau_b(&x, &[2.0, 4.0, 1.0, 3.0]), Ok(0.0));
    }

    #[test]
    fn undefined_inputs_are_typed_errors() {
        assert_eq!(tau_b(&[1.0], &[1.0]), Err(KendallError::TooFew(1)));
        assert_eq!(
            tau_b(&[1.0, 2.0], &[1.0]),
            Err(KendallError::LengthMismatch(2, 1))
        );
        assert_eq!(
            tau_b(&[1.0, 1.0, 1.0], &[1.0, 2.0, 3.0]),
            Err(KendallError::AllTied("first"))
        );
        assert_eq!(
            tau_b(&[1.0, 2.0, 3.0], &[0.5, 0.5, 0.5]),
            Err(KendallError::AllTied("second"))
        );
        assert_eq!(
            tau_b(&[1.0, f64::NAN], &[1.0, 2.0]),
            Err(KendallError::NotFinite {
                which: "first",
                index: 1
            })
        );
        let big = vec![0.0; MAX_ITEMS + 1];
        assert_eq!(tau_b(&big, &big), Err(KendallError::TooMany(MAX_ITEMS + 1)));
    }

    #[test]
    fn counts_add_up() {
        let x = [1.0, 1.0, 2.0, 3.0, 3.0];
        let y = [2.0, 1.0, 1.0, 3.0, 3.0];
        let c = pair_counts(&x, &y).unwrap();
        // Pairs tied in both orders are in both tie counts.
        let both = 1; // items 3 and 4
        assert_eq!(
            c.concordant + c.discordant + c.tied_first + c.tied_second - both,
            c.pairs
        );
    }
}
