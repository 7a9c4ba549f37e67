//! Plackett-Luce maximum likelihood with ties of any order (Turner et al. 2020; R package
//! PlackettLuce 0.4.5): partial rankings, weights, pseudo-rankings, data-only standard errors
//! and quasi-standard errors.
//!
//! This is the global-ranking model of DESIGN §7: every local ranking (methods grouped into
//! tie groups by their local rank) is one PL ranking. The conventions (tie orders that never
//! occur are left out of the denominators, pseudo-rankings against a hypothetical item of
//! log-worth 0, log-likelihood and covariance without the pseudo data, referencing) follow R so
//! results can be checked against it. The solver is Newton on the concave log-likelihood; all
//! work is done on a canonical ordering of items and rankings, so the result is bit-identical
//! whatever order the caller lists them in.

mod data;
mod error;
mod likelihood;
mod linalg;
mod network;
mod prior;
mod quasi;
mod solver;
mod stream;

pub use data::{PlInput, Rankings};
pub use error::PlError;
pub use prior::{NormalPrior, PriorError, SYMMETRY_TOL, SigmaRows};
pub use solver::SolverOptions;

use data::Canonical;
use likelihood::Evaluator;
use linalg::{Mat, cholesky, cholesky_inverse};
use serde::de::{MapAccess, Visitor};
use serde::ser::SerializeMap;
use serde::{Deserialize, Deserializer, Serialize, Serializer};
use solver::{PriorTerm, Problem, reduced_system};

/// Fit settings.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct PlOptions {
    /// Pseudo-rankings: a hypothetical item (log-worth 0) wins and loses `npseudo` paired
    /// comparisons against every item. 0 = plain maximum likelihood (needs a strongly
    /// connected win/loss network).
    pub npseudo: f64,
    /// Compute the covariance matrix and standard errors.
    pub vcov: bool,
    /// Compute quasi-standard errors (needs `vcov`).
    pub quasi: bool,
    pub solver: SolverOptions,
}

impl Default for PlOptions {
    fn default() -> Self {
        PlOptions {
            npseudo: 0.0,
            vcov: true,
            quasi: true,
            solver: SolverOptions::default(),
        }
    }
}

/// Values keyed by name, serialised as a JSON object in this order.
#[derive(Debug, Clone, PartialEq, Default)]
pub struct NamedValues(pub Vec<(String, f64)>);

impl NamedValues {
    pub fn get(&self, name: &str) -> Option<f64> {
        self.0.iter().find(|(n, _)| n == name).map(|&(_, v)| v)
    }
    pub fn values(&self) -> impl Iterator<Item = f64> + '_ {
        self.0.iter().map(|&(_, v)| v)
    }
}

impl Serialize for NamedValues {
    fn serialize<S: Serializer>(&self, s: S) -> Result<S::Ok, S::Error> {
        let mut m = s.serialize_map(Some(self.0.len()))?;
        for (k, v) in &self.0 {
            m.serialize_entry(k, v)?;
        }
        m.end()
    }
}

impl<'de> Deserialize<'de> for NamedValues {
    fn deserialize<D: Deserializer<'de>>(d: D) -> Result<Self, D::Error> {
        struct V;
        impl<'de> Visitor<'de> for V {
            type Value = NamedValues;
            fn expecting(&self, f: &mut std::fmt::Formatter) -> std::fmt::Result {
                f.write_str("an object of numbers")
            }
            fn visit_map<A: MapAccess<'de>>(self, mut a: A) -> Result<NamedValues, A::Error> {
                let mut out = Vec::new();
                while let Some((k, v)) = a.next_entry::<String, f64>()? {
                    out.push((k, v));
                }
                Ok(NamedValues(out))
            }
        }
        d.deserialize_map(V)
    }
}

/// A covariance matrix with row / column names.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Covariance {
    pub names: Vec<String>,
    pub matrix: Vec<Vec<f64>>,
}

/// Quasi-standard errors (qvcalc), reference-free.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct QuasiSe {
    #[serde(rename = "ref")]
    pub reference: String,
    #[serde(rename = "quasiSE")]
    pub quasi_se: NamedValues,
    #[serde(rename = "quasiVar")]
    pub quasi_var: NamedValues,
    /// Relative errors of the contrast SEs, keyed "a,b" (only for at most 10 items).
    #[serde(skip_serializing_if = "Option::is_none", default)]
    pub relerrs: Option<NamedValues>,
    pub max_abs_relerr: f64,
}

/// A Plackett-Luce fit, with field names as in the conformance fixtures.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct PlFit {
    pub items: Vec<String>,
    pub npseudo: f64,
    /// Observed tie orders including 1; only these enter the model.
    pub tie_orders: Vec<usize>,
    /// log(α_i / α_ref), ref = items[0].
    pub log_worth_ref_first: NamedValues,
    /// None when the data-only information is singular (or vcov was not requested).
    pub log_worth_ref_first_se: Option<NamedValues>,
    pub log_worth_centred: NamedValues,
    pub log_worth_centred_se: Option<NamedValues>,
    /// α_i / Σ α (sums to 1).
    pub worth: NamedValues,
    pub worth_se: Option<NamedValues>,
    /// log δ_k keyed "tie<k>" for each observed k > 1.
    pub log_delta: NamedValues,
    pub log_delta_se: Option<NamedValues>,
    /// Log-likelihood at the estimates, pseudo-rankings excluded.
    pub loglik: f64,
    pub null_loglik: f64,
    pub deviance: f64,
    pub aic: f64,
    pub rank: usize,
    pub df_null: f64,
    pub df_residual: f64,
    pub iterations: usize,
    /// Data-only covariance of (log-worths ref = items[0], log-deltas), in `names` order.
    pub vcov_ref_first: Option<Covariance>,
    pub quasi: Option<QuasiSe>,
    /// Items by decreasing worth (ties in caller order).
    pub order_by_worth: Vec<String>,
}

impl PlFit {
    /// Variance of θ_a − θ_b (caller item indices), from the full covariance.
    pub fn diff_variance(&self, a: usize, b: usize) -> Option<f64> {
        let v = self.vcov_ref_first.as_ref()?;
        let m = &v.matrix;
        Some(m[a][a] + m[b][b] - 2.0 * m[a][b])
    }
}

/// Fit from the fixture / CLI input form.
pub fn fit_input(input: &PlInput, opts: &PlOptions) -> Result<PlFit, PlError> {
    let set = Rankings::from_input(input)?;
    fit(&set, opts)
}

/// A maximum a posteriori fit with a normal prior on the log-worths (see the `prior` module
/// for R's definitions this follows).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct PriorFit {
    /// The fit at the posterior mode: estimates, `loglik` (the data's, prior excluded), df and
    /// rank as for a plain fit; the covariance and every `*_se` from the data information plus
    /// Σ⁻¹, referenced to `items[0]` as R's `vcov()` does.
    pub fit: PlFit,
    /// The log-worths themselves, θ = log α, whose level the prior identifies.
    pub log_worth_raw: NamedValues,
    /// `loglik − ½ (θ − μ)ᵀ Σ⁻¹ (θ − μ)` at the mode (R's `logposterior`).
    pub logposterior: f64,
}

/// Fit with a multivariate normal prior on the log-worths (R PlackettLuce's `normal =
/// list(mu, Sigma)`): the posterior mode, by the same Newton solver as [`fit`] with the
/// prior's gradient and precision added. `opts.npseudo` must be 0.
pub fn fit_normal_prior(
    set: &Rankings,
    opts: &PlOptions,
    prior: &NormalPrior,
) -> Result<PriorFit, PlError> {
    if opts.npseudo != 0.0 {
        return Err(PriorError::WithPseudo(opts.npseudo).into());
    }
    let (fit, extra) = fit_with(set, opts, Some(prior))?;
    let (log_worth_raw, logposterior) = extra.ok_or(PlError::NonFinite)?;
    Ok(PriorFit {
        fit,
        log_worth_raw,
        logposterior,
    })
}

/// Fit the Plackett-Luce model with ties.
pub fn fit(set: &Rankings, opts: &PlOptions) -> Result<PlFit, PlError> {
    fit_with(set, opts, None).map(|(f, _)| f)
}

/// The fit, with a prior's raw log-worths and log posterior when one is given. Without a
/// prior every operation is the plain fit's (ranking versions 2 and 3 pin its bits).
fn fit_with(
    set: &Rankings,
    opts: &PlOptions,
    prior: Option<&NormalPrior>,
) -> Result<(PlFit, Option<(NamedValues, f64)>), PlError> {
    if !(opts.npseudo.is_finite() && opts.npseudo >= 0.0) {
        return Err(PlError::BadNpseudo(opts.npseudo));
    }
    let n = set.n_items();
    let canon = Canonical::build(set)?;
    // The prior in canonical item order, like everything the solver reads.
    let term = prior
        .map(|p| p.resolve(set.items(), &canon.inv))
        .transpose()?;
    // With two or more items and no comparison, only the pseudo-rankings would be "fitted"
    // (negative residual df, log-likelihood 0); a single item needs no data.
    if canon.events.is_empty() && n >= 2 {
        return Err(PlError::NoData);
    }
    let orders = tie_orders(&canon);
    // A prior bounds every worth (R checks connectivity only without one).
    if opts.npseudo == 0.0 && term.is_none() {
        let bad = network::count_not_strongly_connected(n, &canon);
        if bad > 0 {
            return Err(PlError::NotStronglyConnected {
                n_unreached: bad,
                n_items: n,
            });
        }
    }
    let eval = Evaluator::new(n, orders.clone());
    let n_params = eval.n_params();
    let mut problem = Problem::new(&canon, eval, opts.npseudo, opts.solver.threads);
    if let Some(t) = &term {
        problem = problem.with_prior(t.clone());
    }
    let sol = problem.solve(&opts.solver, opts.vcov)?;

    let items = set.items();
    let tie_names: Vec<String> = orders[1..].iter().map(|k| format!("tie{k}")).collect();
    let theta = &sol.theta; // canonical order
    let inv = &canon.inv;
    let r = inv[0];
    let named = |f: &dyn Fn(usize) -> f64| -> NamedValues {
        NamedValues(
            items
                .iter()
                .enumerate()
                .map(|(u, s)| (s.clone(), f(inv[u])))
                .collect(),
        )
    };
    let log_worth_ref_first = named(&|c| theta[c] - theta[r]);
    let mean = theta.iter().sum::<f64>() / n as f64;
    let log_worth_centred = named(&|c| theta[c] - mean);
    let mx = theta.iter().fold(f64::NEG_INFINITY, |a, &b| a.max(b));
    let ex: Vec<f64> = theta.iter().map(|&t| libm::exp(t - mx)).collect();
    let sum_ex: f64 = ex.iter().sum();
    let worth_c: Vec<f64> = ex.iter().map(|&e| e / sum_ex).collect();
    let worth = named(&|c| worth_c[c]);
    let log_delta = NamedValues(
        tie_names
            .iter()
            .cloned()
            .zip(sol.log_delta.iter().copied())
            .collect(),
    );

    let (null_loglik, df_null) = null_model(&canon, &orders);
    let loglik = sol.data.loglik;
    let rank = (n - 1) + (orders.len() - 1);

    // Data-only covariance, canonical layout with canonical item 0 as reference; with a
    // prior, the inverse of data information + Σ⁻¹ over every parameter.
    let threads =
        || solver::resolve_threads(opts.solver.threads, n_params >= solver::PARALLEL_MIN_PARAMS);
    let vfull = match (&term, opts.vcov) {
        (_, false) => None,
        (None, true) => data_covariance(&sol, &canon, n, n_params, threads()),
        (Some(t), true) => prior_covariance(&sol, t, n_params, threads()),
    };
    let extra = term.as_ref().map(|t| {
        let raw = named(&|c| theta[c]);
        let logp = loglik + t.accum(theta, n_params, likelihood::Mode::Loglik).loglik;
        (raw, logp)
    });
    let mut out_se = None;
    let mut centred_se = None;
    let mut worth_se = None;
    let mut log_delta_se = None;
    let mut vcov_ref_first = None;
    let mut quasi_out = None;
    if let Some(v) = &vfull {
        let vr = |a: usize, b: usize| -> f64 {
            // Canonical parameter indices; items re-referenced to canonical item r.
            let (ia, ib) = (a < n, b < n);
            match (ia, ib) {
                (true, true) => v.get(a, b) - v.get(a, r) - v.get(r, b) + v.get(r, r),
                (true, false) => v.get(a, b) - v.get(r, b),
                (false, true) => v.get(a, b) - v.get(a, r),
                (false, false) => v.get(a, b),
            }
        };
        out_se = Some(named(&|c| vr(c, c).max(0.0).sqrt()));
        let row_mean: Vec<f64> = (0..n)
            .map(|a| (0..n).map(|b| v.get(a, b)).sum::<f64>() / n as f64)
            .collect();
        let grand = row_mean.iter().sum::<f64>() / n as f64;
        centred_se = Some(named(&|c| {
            (v.get(c, c) - 2.0 * row_mean[c] + grand).max(0.0).sqrt()
        }));
        let vw: Vec<f64> = (0..n)
            .map(|a| (0..n).map(|b| v.get(a, b) * worth_c[b]).sum::<f64>())
            .collect();
        let wvw: f64 = (0..n).map(|a| worth_c[a] * vw[a]).sum();
        worth_se = Some(named(&|c| {
            let var = worth_c[c] * worth_c[c] * (v.get(c, c) - 2.0 * vw[c] + wvw);
            var.max(0.0).sqrt()
        }));
        log_delta_se = Some(NamedValues(
            tie_names
                .iter()
                .enumerate()
                .map(|(t, s)| (s.clone(), v.get(n + t, n + t).max(0.0).sqrt()))
                .collect(),
        ));
        // Caller-order layout: items then ties.
        let layout: Vec<usize> = (0..n).map(|u| inv[u]).chain(n..n_params).collect();
        let names: Vec<String> = items
            .iter()
            .cloned()
            .chain(tie_names.iter().cloned())
            .collect();
        let matrix = layout
            .iter()
            .map(|&a| layout.iter().map(|&b| vr(a, b)).collect())
            .collect();
        vcov_ref_first = Some(Covariance { names, matrix });
        if opts.quasi {
            let mut vi = Mat::zeros(n);
            for a in 0..n {
                for b in 0..n {
                    vi.set(a, b, v.get(a, b));
                }
            }
            if let Some(q) = quasi::quasi_variances(&vi) {
                let qse = named(&|c| q.quasi_var[c].max(0.0).sqrt());
                let qv = named(&|c| q.quasi_var[c]);
                let max_abs_relerr = q.relerrs.iter().fold(0.0f64, |a, r| a.max(r.2.abs()));
                let relerrs = (n <= 10).then(|| {
                    let mut out = Vec::new();
                    for a in 0..n {
                        for b in a + 1..n {
                            let (ca, cb) = (inv[a].min(inv[b]), inv[a].max(inv[b]));
                            let e = q
                                .relerrs
                                .iter()
                                .find(|x| x.0 == ca && x.1 == cb)
                                .map_or(f64::NAN, |x| x.2);
                            out.push((format!("{},{}", items[a], items[b]), e));
                        }
                    }
                    NamedValues(out)
                });
                quasi_out = Some(QuasiSe {
                    reference: items[0].clone(),
                    quasi_se: qse,
                    quasi_var: qv,
                    relerrs,
                    max_abs_relerr,
                });
            }
        }
    }
    let mut order: Vec<usize> = (0..n).collect();
    order.sort_by(|&a, &b| worth_c[inv[b]].total_cmp(&worth_c[inv[a]]).then(a.cmp(&b)));
    let out = PlFit {
        items: items.to_vec(),
        npseudo: opts.npseudo,
        tie_orders: orders.clone(),
        log_worth_ref_first,
        log_worth_ref_first_se: out_se,
        log_worth_centred,
        log_worth_centred_se: centred_se,
        worth,
        worth_se,
        log_delta,
        log_delta_se,
        loglik,
        null_loglik,
        deviance: -2.0 * loglik,
        aic: -2.0 * loglik + 2.0 * rank as f64,
        rank,
        df_null,
        df_residual: df_null - rank as f64,
        iterations: sol.iterations,
        vcov_ref_first,
        quasi: quasi_out,
        order_by_worth: order.into_iter().map(|u| items[u].clone()).collect(),
    };
    Ok((out, extra))
}

fn tie_orders(canon: &Canonical) -> Vec<usize> {
    let mut seen = vec![false; 2];
    seen[1] = true;
    for e in &canon.events {
        let c = e.chosen as usize;
        if c >= seen.len() {
            seen.resize(c + 1, false);
        }
        seen[c] = true;
    }
    (1..seen.len()).filter(|&k| seen[k]).collect()
}

/// Number of possible selections from a set of m: Σ_{k ∈ orders, k ≤ m} C(m, k).
fn n_selections(m: usize, orders: &[usize]) -> f64 {
    let mut exact: Option<u128> = Some(0);
    let mut approx = 0.0f64;
    for &k in orders.iter().take_while(|&&k| k <= m) {
        let mut c: Option<u128> = Some(1);
        let mut cf = 1.0f64;
        for i in 1..=k {
            c = c
                .and_then(|c| c.checked_mul((m - k + i) as u128))
                .map(|c| c / i as u128);
            cf = cf * (m - k + i) as f64 / i as f64;
        }
        exact = exact.and_then(|e| c.and_then(|c| e.checked_add(c)));
        approx += cf;
    }
    exact.map_or(approx, |e| e as f64)
}

/// Null log-likelihood (all worths and deltas 1) and null degrees of freedom, data only.
fn null_model(canon: &Canonical, orders: &[usize]) -> (f64, f64) {
    let mut cache: Vec<f64> = Vec::new();
    let mut ll = 0.0;
    let mut df = 0.0;
    for e in &canon.events {
        let m = (e.end - e.start) as usize;
        if m >= cache.len() {
            let old = cache.len();
            cache.resize(m + 1, 0.0);
            for (mm, slot) in cache.iter_mut().enumerate().skip(old) {
                *slot = n_selections(mm, orders);
            }
        }
        let s = cache[m];
        ll -= e.weight * libm::log(s);
        df += e.weight * (s - 1.0);
    }
    (ll, df)
}

/// Inverse of the data information plus the prior's precision, every parameter free (the
/// prior makes it positive definite). None when numerically singular.
fn prior_covariance(
    sol: &solver::Solution,
    term: &PriorTerm,
    n_params: usize,
    threads: usize,
) -> Option<Mat> {
    let all: Vec<usize> = (0..n_params).collect();
    let at = term.accum(&sol.theta, n_params, likelihood::Mode::Full);
    let (h, _) = reduced_system(&sol.data, Some(&at), &all);
    let l = cholesky(&h, 1e-10, threads).ok()?;
    Some(cholesky_inverse(&l, threads))
}

/// Inverse of the data-only information with canonical item 0 as reference, embedded in the
/// full canonical layout (zero row and column 0). None when singular.
fn data_covariance(
    sol: &solver::Solution,
    canon: &Canonical,
    n: usize,
    n_params: usize,
    threads: usize,
) -> Option<Mat> {
    if !network::co_occurrence_connected(n, canon) {
        return None;
    }
    let free: Vec<usize> = (1..n_params).collect();
    let mut full = Mat::zeros(n_params);
    if free.is_empty() {
        return Some(full);
    }
    let (h, _) = reduced_system(&sol.data, None, &free);
    let l = cholesky(&h, 1e-10, threads).ok()?;
    let v = cholesky_inverse(&l, threads);
    for (a, &pa) in free.iter().enumerate() {
        for (b, &pb) in free.iter().enumerate() {
            full.set(pa, pb, v.get(a, b));
        }
    }
    Some(full)
}
