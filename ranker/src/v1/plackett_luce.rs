//! Ranking version 1's Plackett-Luce fit: the code exactly as it ranked every board up to
//! `ranking_version` 2 (commit 7017ec9), kept so that a federation whose genesis names version 1
//! derives the same board bytes for ever, whatever build its peers run (see `crate::v1`).
//!
//! Do not "improve" this module: a change to any floating-point operation, or to the order of
//! one, moves the last bits of worths and so the board digest of existing federations. New
//! arithmetic goes into `crate::plackett_luce` under a new ranking version. The caller-facing
//! types (`Rankings`, `PlOptions`, `PlFit`, `PlError`) are the current module's, so both
//! versions read the same input and give the same kind of fit; version 1 never returns the
//! errors version 2 added (`PlError::NoData`) and ignores `SolverOptions::threads` (it runs on
//! one thread).
//!
//! Plackett-Luce maximum likelihood with ties of any order (Turner et al. 2020; R package
//! PlackettLuce 0.4.5): partial rankings, weights, pseudo-rankings, data-only standard errors
//! and quasi-standard errors; Newton on the concave log-likelihood over a canonical ordering
//! of items and rankings.

mod data;
mod likelihood;
mod linalg;
mod network;
mod quasi;
mod solver;

use crate::plackett_luce::{
    Covariance, NamedValues, PlError, PlFit, PlInput, PlOptions, QuasiSe, Rankings,
};
use data::Canonical;
use likelihood::Evaluator;
use linalg::{Mat, cholesky, cholesky_inverse};
use solver::{Problem, reduced_system};

/// Fit from the fixture / CLI input form.
pub fn fit_input(input: &PlInput, opts: &PlOptions) -> Result<PlFit, PlError> {
    let set = Rankings::from_input(input)?;
    fit(&set, opts)
}

/// Fit the Plackett-Luce model with ties.
pub fn fit(set: &Rankings, opts: &PlOptions) -> Result<PlFit, PlError> {
    if !(opts.npseudo.is_finite() && opts.npseudo >= 0.0) {
        return Err(PlError::BadNpseudo(opts.npseudo));
    }
    let n = set.n_items();
    let canon = Canonical::build(set)?;
    let orders = tie_orders(&canon);
    if opts.npseudo == 0.0 {
        let bad = network::count_not_strongly_connected(n, &canon.ranking_groups);
        if bad > 0 {
            return Err(PlError::NotStronglyConnected {
                n_unreached: bad,
                n_items: n,
            });
        }
    }
    let eval = Evaluator::new(n, orders.clone());
    let n_params = eval.n_params();
    let sol = Problem::new(&canon, eval, opts.npseudo).solve(&opts.solver, opts.vcov)?;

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

    // Data-only covariance, canonical layout with canonical item 0 as reference.
    let vfull = if opts.vcov {
        data_covariance(&sol, &canon, n, n_params)
    } else {
        None
    };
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
    Ok(PlFit {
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
    })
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

/// Inverse of the data-only information with canonical item 0 as reference, embedded in the
/// full canonical layout (zero row and column 0). None when singular.
fn data_covariance(
    sol: &solver::Solution,
    canon: &Canonical,
    n: usize,
    n_params: usize,
) -> Option<Mat> {
    if !network::co_occurrence_connected(n, &canon.ranking_groups) {
        return None;
    }
    let free: Vec<usize> = (1..n_params).collect();
    let mut full = Mat::zeros(n_params);
    if free.is_empty() {
        return Some(full);
    }
    let (h, _) = reduced_system(&sol.data, None, &free);
    let l = cholesky(&h, 1e-10).ok()?;
    let v = cholesky_inverse(&l);
    for (a, &pa) in free.iter().enumerate() {
        for (b, &pb) in free.iter().enumerate() {
            full.set(pa, pb, v.get(a, b));
        }
    }
    Some(full)
}
