//! Quasi-variances (Firth & de Menezes 2004), computed as R's qvcalc 1.0.2 does.
//!
//! qvcalc fits `log v_ij ≈ log(q_i + q_j)` by least squares over all simple contrasts i < j,
//! where `v_ij = V_ii + V_jj − 2 V_ij` is the variance of the log-worth difference (a GLM with
//! identity variance and the link `η = exp(μ)`, η = q_i + q_j). Here the same least-squares
//! problem is solved by Gauss-Newton with step halving, started as R's IRLS is.

use super::linalg::{Mat, cholesky, cholesky_solve};

/// Quasi-variances and the relative errors of the approximated contrast standard errors.
#[derive(Debug, Clone, PartialEq)]
pub(crate) struct QuasiFit {
    pub quasi_var: Vec<f64>,
    /// (i, j, relative error) for i < j: `sqrt((q_i + q_j) / v_ij) − 1`.
    pub relerrs: Vec<(usize, usize, f64)>,
}

/// `v` is the N×N covariance of the log-worths (any reference). None when N < 3 (qvcalc
/// refuses) or when some contrast variance is not positive.
pub(crate) fn quasi_variances(v: &Mat) -> Option<QuasiFit> {
    let n = v.n;
    if n < 3 {
        return None;
    }
    let mut pairs = Vec::with_capacity(n * (n - 1) / 2);
    for i in 0..n {
        for j in i + 1..n {
            let c = v.get(i, i) + v.get(j, j) - 2.0 * v.get(i, j);
            if !(c > 0.0 && c.is_finite()) {
                return None;
            }
            pairs.push((i, j, libm::log(c), c));
        }
    }
    // IRLS start (mustart = y): eta = v_ij, weights 1/eta^2, working response z = eta,
    // i.e. a weighted linear least-squares fit of v_ij by q_i + q_j.
    let mut q = {
        let mut h = Mat::zeros(n);
        let mut g = vec![0.0; n];
        for &(i, j, _, c) in &pairs {
            let w = 1.0 / (c * c);
            add_pair(&mut h, &mut g, i, j, w, w * c);
        }
        let l = cholesky(&h, 0.0, 1).ok()?;
        cholesky_solve(&l, &g)
    };
    // Deviance at q, keeping each pair's residual y - log(q_i + q_j): the Gauss-Newton step
    // from an accepted point reads them instead of taking the same logarithms again.
    let dev = |q: &[f64], res: &mut Vec<f64>| -> Option<f64> {
        res.clear();
        let mut s = 0.0;
        for &(i, j, y, _) in &pairs {
            let eta = q[i] + q[j];
            if eta.is_nan() || eta <= 0.0 {
                return None;
            }
            let r = y - libm::log(eta);
            res.push(r);
            s += r * r;
        }
        Some(s)
    };
    let mut res = Vec::with_capacity(pairs.len());
    let mut cand_res = Vec::with_capacity(pairs.len());
    let mut d = dev(&q, &mut res)?;
    for _ in 0..200 {
        // Gauss-Newton: residual r = y − log(eta), d log(eta)/d q_i = 1/eta.
        let mut h = Mat::zeros(n);
        let mut g = vec![0.0; n];
        for (&(i, j, _, _), &r) in pairs.iter().zip(&res) {
            let eta = q[i] + q[j];
            let w = 1.0 / (eta * eta);
            add_pair(&mut h, &mut g, i, j, w, r / eta);
        }
        let l = cholesky(&h, 0.0, 1).ok()?;
        let step = cholesky_solve(&l, &g);
        let mut t = 1.0;
        let mut accepted = None;
        while t > 1e-10 {
            let cand: Vec<f64> = q.iter().zip(&step).map(|(a, b)| a + t * b).collect();
            if let Some(dc) = dev(&cand, &mut cand_res)
                && dc <= d
            {
                accepted = Some((cand, dc));
                break;
            }
            t *= 0.5;
        }
        let Some((cand, dc)) = accepted else { break };
        std::mem::swap(&mut res, &mut cand_res);
        let change = cand.iter().zip(&q).fold(0.0f64, |a, (x, y)| {
            a.max((x - y).abs() / y.abs().max(1e-300))
        });
        q = cand;
        let old = d;
        d = dc;
        if change < 1e-13 || (old - d).abs() <= 1e-16 * d.max(1e-300) {
            break;
        }
    }
    let relerrs = pairs
        .iter()
        .map(|&(i, j, _, c)| (i, j, ((q[i] + q[j]) / c).sqrt() - 1.0))
        .collect();
    Some(QuasiFit {
        quasi_var: q,
        relerrs,
    })
}

fn add_pair(h: &mut Mat, g: &mut [f64], i: usize, j: usize, w: f64, gv: f64) {
    // Design row e_i + e_j; lower triangle (i < j).
    let n = h.n;
    h.a[i * n + i] += w;
    h.a[j * n + j] += w;
    h.a[j * n + i] += w;
    g[i] += gv;
    g[j] += gv;
}
