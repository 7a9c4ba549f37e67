//! Gauss-Legendre rules on [-1, 1], computed once by Newton iteration on the Legendre
//! recurrence (no hard-coded tables to mistype). Every quadrature in the studentized range
//! is a composite of these rules, so their accuracy bounds everything downstream.

use std::sync::OnceLock;

/// Number of points of the rule every panel uses.
pub(crate) const ORDER: usize = 16;

/// Nodes and weights of an `ORDER`-point Gauss-Legendre rule on [-1, 1], nodes ascending.
#[derive(Debug)]
pub(crate) struct Rule {
    pub nodes: [f64; ORDER],
    pub weights: [f64; ORDER],
}

/// The shared rule (computed on first use; pure arithmetic, so the same bits every time).
pub(crate) fn rule() -> &'static Rule {
    static RULE: OnceLock<Rule> = OnceLock::new();
    RULE.get_or_init(|| compute(ORDER))
}

/// Legendre polynomial P_n(x) and its derivative, by the three-term recurrence.
fn legendre(n: usize, x: f64) -> (f64, f64) {
    let mut p0 = 1.0;
    let mut p1 = x;
    for j in 2..=n {
        let jf = j as f64;
        let p2 = ((2.0 * jf - 1.0) * x * p1 - (jf - 1.0) * p0) / jf;
        p0 = p1;
        p1 = p2;
    }
    let nf = n as f64;
    let dp = nf * (x * p1 - p0) / (x * x - 1.0);
    (p1, dp)
}

fn compute(n: usize) -> Rule {
    let mut nodes = [0.0; ORDER];
    let mut weights = [0.0; ORDER];
    let nf = n as f64;
    for i in 0..n.div_ceil(2) {
        // Tricomi's initial guess for the i-th largest root, then Newton to convergence.
        let mut x = libm::cos(std::f64::consts::PI * (i as f64 + 0.75) / (nf + 0.5));
        for _ in 0..100 {
            let (p, dp) = legendre(n, x);
            let dx = p / dp;
            x -= dx;
            if dx.abs() <= 1e-16 {
                break;
            }
        }
        let (_, dp) = legendre(n, x);
        let w = 2.0 / ((1.0 - x * x) * dp * dp);
        nodes[i] = -x;
        weights[i] = w;
        nodes[n - 1 - i] = x;
        weights[n - 1 - i] = w;
    }
    Rule { nodes, weights }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn weights_sum_to_two_and_integrate_polynomials_exactly() {
        let r = rule();
        let sum: f64 = r.weights.iter().sum();
        assert!((sum - 2.0).abs() < 1e-14, "{sum}");
        // Exact for degree <= 2n - 1: integral of x^30 over [-1, 1] is 2/31.
        let m: f64 = r
            .nodes
            .iter()
            .zip(&r.weights)
            .map(|(x, w)| w * x.powi(30))
            .sum();
        assert!((m - 2.0 / 31.0).abs() < 1e-15, "{m}");
        for w in r.nodes.windows(2) {
            assert!(w[0] < w[1]);
        }
    }
}
