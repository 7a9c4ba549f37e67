//! A multivariate normal prior on the log-worths (R PlackettLuce's `normal = list(mu, Sigma)`):
//! the fit is then the maximum a posteriori estimate, for boards with few labs, where the
//! likelihood alone is flat in directions the data barely see.
//!
//! The definitions are R PlackettLuce 0.4.5's (`PlackettLuce()`, `vcov.PlackettLuce()`):
//!
//! * the prior is on the *unconstrained* log-worths `θ = log α` (one per item, no reference
//!   item fixed): the likelihood is invariant to a common shift of θ and the prior picks the
//!   shift, so every item's log-worth is free (R: "log-worths identified by the prior");
//! * the objective is `loglik(θ, δ) − ½ (θ − μ)ᵀ Σ⁻¹ (θ − μ)` (no normalising constant), and
//!   its maximum is reported as `logposterior`; `loglik` is the data log-likelihood at the
//!   maximum, and deviance, AIC, rank and degrees of freedom are the plain fit's, computed
//!   from it;
//! * pseudo-rankings are not used with a prior (R sets `npseudo` to 0; here a non-zero one is
//!   refused), and the network need not be strongly connected: the prior bounds every worth;
//! * the covariance is the inverse of the data information plus Σ⁻¹ on the log-worth block,
//!   and R then re-references it to the first item as for a plain fit (`vcov(fit)` has a
//!   zero first row), so `vcov_ref_first` and the `*_se` fields are the prior-augmented ones.
//!
//! The prior comes keyed by item name (its JSON form: `{"mu": {item: m}, "Sigma": {item:
//! {item: s}}}`), so it cannot silently be applied in the wrong item order; an off-diagonal
//! entry not given is 0, and one given both ways must agree.

use super::NamedValues;
use super::linalg::{Mat, cholesky, cholesky_inverse};
use super::solver::PriorTerm;
use serde::de::{MapAccess, Visitor};
use serde::{Deserialize, Deserializer, Serialize, Serializer};
use std::collections::HashMap;
use thiserror::Error;

/// Off-diagonal entries given both ways may differ by this much relative to
/// `sqrt(Σ_ii Σ_jj)` (rounding in a printed matrix), and are then averaged.
pub const SYMMETRY_TOL: f64 = 1e-9;

/// A normal prior on the log-worths, keyed by item.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct NormalPrior {
    /// Prior mean of each item's log-worth.
    pub mu: NamedValues,
    /// Prior covariance: one row per item, keyed by item; off-diagonal entries not given are 0.
    #[serde(rename = "Sigma")]
    pub sigma: SigmaRows,
}

/// The rows of Σ in the order given, each keyed by the column's item.
#[derive(Debug, Clone, PartialEq, Default)]
pub struct SigmaRows(pub Vec<(String, NamedValues)>);

impl Serialize for SigmaRows {
    fn serialize<S: Serializer>(&self, s: S) -> Result<S::Ok, S::Error> {
        use serde::ser::SerializeMap;
        let mut m = s.serialize_map(Some(self.0.len()))?;
        for (k, v) in &self.0 {
            m.serialize_entry(k, v)?;
        }
        m.end()
    }
}

impl<'de> Deserialize<'de> for SigmaRows {
    fn deserialize<D: Deserializer<'de>>(d: D) -> Result<Self, D::Error> {
        struct V;
        impl<'de> Visitor<'de> for V {
            type Value = SigmaRows;
            fn expecting(&self, f: &mut std::fmt::Formatter) -> std::fmt::Result {
                f.write_str("an object of rows, each an object of numbers")
            }
            fn visit_map<A: MapAccess<'de>>(self, mut a: A) -> Result<SigmaRows, A::Error> {
                let mut out = Vec::new();
                while let Some((k, v)) = a.next_entry::<String, NamedValues>()? {
                    out.push((k, v));
                }
                Ok(SigmaRows(out))
            }
        }
        d.deserialize_map(V)
    }
}

/// Why a normal prior cannot be used with the rankings given.
#[derive(Debug, Clone, PartialEq, Error)]
pub enum PriorError {
    #[error("normal prior: {what} names item {item:?}, which is not one of the rankings' items")]
    UnknownItem { what: &'static str, item: String },
    #[error("normal prior: {what} gives item {item:?} more than once")]
    Duplicate { what: String, item: String },
    #[error(
        "normal prior: {what} has {got} of the {want} items (every item needs one; missing: {missing:?})"
    )]
    Dimension {
        what: &'static str,
        got: usize,
        want: usize,
        missing: String,
    },
    #[error("normal prior: {what} is not a finite number ({value})")]
    NonFinite { what: String, value: f64 },
    #[error(
        "normal prior: Sigma is not symmetric: Sigma[{a}][{b}] = {ab} but Sigma[{b}][{a}] = {ba}"
    )]
    NotSymmetric {
        a: String,
        b: String,
        ab: f64,
        ba: f64,
    },
    #[error(
        "normal prior: Sigma is not positive definite (its Cholesky factorisation fails at item {item:?})"
    )]
    NotPositiveDefinite { item: String },
    #[error(
        "normal prior: pseudo-rankings are not used with a prior (R sets npseudo to 0), got npseudo = {0}"
    )]
    WithPseudo(f64),
}

impl NormalPrior {
    /// An independent prior: mean `mean` and variance `variance` for every item's log-worth
    /// (R: `list(mu = rep(mean, N), Sigma = diag(variance, N))`).
    pub fn iid(items: &[String], mean: f64, variance: f64) -> Self {
        NormalPrior {
            mu: NamedValues(items.iter().map(|s| (s.clone(), mean)).collect()),
            sigma: SigmaRows(
                items
                    .iter()
                    .map(|s| (s.clone(), NamedValues(vec![(s.clone(), variance)])))
                    .collect(),
            ),
        }
    }

    /// Check the prior against `items` and invert Σ, in the canonical item order (`inv[u]` =
    /// canonical index of caller item `u`), so that the fit is the same bits whatever order
    /// the caller lists the items in.
    pub(crate) fn resolve(&self, items: &[String], inv: &[usize]) -> Result<PriorTerm, PriorError> {
        let n = items.len();
        let index: HashMap<&str, usize> = items
            .iter()
            .enumerate()
            .map(|(i, s)| (s.as_str(), i))
            .collect();
        let lookup = |what: &'static str, item: &str| -> Result<usize, PriorError> {
            index
                .get(item)
                .copied()
                .ok_or_else(|| PriorError::UnknownItem {
                    what,
                    item: item.to_string(),
                })
        };
        let missing = |seen: &[bool]| -> String {
            let names: Vec<&str> = items
                .iter()
                .zip(seen)
                .filter(|(_, s)| !**s)
                .map(|(i, _)| i.as_str())
                .take(5)
                .collect();
            let more = seen.iter().filter(|s| !**s).count() - names.len();
            let mut out = names.join(", ");
            if more > 0 {
                out.push_str(&format!(" and {more} more"));
            }
            out
        };
        let finite = |what: String, value: f64| -> Result<f64, PriorError> {
            if value.is_finite() {
                Ok(value)
            } else {
                Err(PriorError::NonFinite { what, value })
            }
        };

        let mut mu = vec![0.0; n];
        let mut seen = vec![false; n];
        for (item, v) in &self.mu.0 {
            let i = lookup("mu", item)?;
            if seen[i] {
                return Err(PriorError::Duplicate {
                    what: "mu".into(),
                    item: item.clone(),
                });
            }
            seen[i] = true;
            mu[i] = finite(format!("mu[{item}]"), *v)?;
        }
        let got = seen.iter().filter(|s| **s).count();
        if got != n {
            return Err(PriorError::Dimension {
                what: "mu",
                got,
                want: n,
                missing: missing(&seen),
            });
        }

        // Entries as given: None = not given (0 off the diagonal).
        let mut given: Vec<Option<f64>> = vec![None; n * n];
        let mut row_seen = vec![false; n];
        for (row, cols) in &self.sigma.0 {
            let i = lookup("Sigma (a row)", row)?;
            if row_seen[i] {
                return Err(PriorError::Duplicate {
                    what: "Sigma".into(),
                    item: row.clone(),
                });
            }
            row_seen[i] = true;
            for (col, v) in &cols.0 {
                let j = lookup("Sigma (a column)", col)?;
                let slot = &mut given[i * n + j];
                if slot.is_some() {
                    return Err(PriorError::Duplicate {
                        what: format!("Sigma[{row}]"),
                        item: col.clone(),
                    });
                }
                *slot = Some(finite(format!("Sigma[{row}][{col}]"), *v)?);
            }
        }
        let diag_seen: Vec<bool> = (0..n).map(|i| given[i * n + i].is_some()).collect();
        let got = diag_seen.iter().filter(|s| **s).count();
        if got != n {
            return Err(PriorError::Dimension {
                what: "Sigma's diagonal",
                got,
                want: n,
                missing: missing(&diag_seen),
            });
        }
        // caller[c] = the caller index of canonical item c.
        let mut caller = vec![0; n];
        for (u, &c) in inv.iter().enumerate() {
            caller[c] = u;
        }
        let mut sigma = Mat::zeros(n);
        for ci in 0..n {
            for cj in 0..=ci {
                let (i, j) = (caller[ci], caller[cj]);
                let v = match (given[i * n + j], given[j * n + i]) {
                    (Some(a), Some(b)) if i != j => {
                        let scale = (given[i * n + i].unwrap_or(0.0)
                            * given[j * n + j].unwrap_or(0.0))
                        .abs()
                        .sqrt();
                        if (a - b).abs() > SYMMETRY_TOL * scale {
                            return Err(PriorError::NotSymmetric {
                                a: items[i].clone(),
                                b: items[j].clone(),
                                ab: a,
                                ba: b,
                            });
                        }
                        0.5 * (a + b)
                    }
                    (Some(a), _) | (None, Some(a)) => a,
                    (None, None) => 0.0,
                };
                sigma.set(ci, cj, v);
            }
        }
        // Positive definite with a pivot well above rounding: a singular Σ has no inverse.
        let l = cholesky(&sigma, 1e-12, 1).map_err(|c| PriorError::NotPositiveDefinite {
            item: caller
                .get(c)
                .and_then(|&u| items.get(u))
                .cloned()
                .unwrap_or_default(),
        })?;
        let precision = cholesky_inverse(&l, 1);
        let mut mu_c = vec![0.0; n];
        for (u, &c) in inv.iter().enumerate() {
            mu_c[c] = mu[u];
        }
        Ok(PriorTerm {
            mu: mu_c,
            precision,
        })
    }
}
