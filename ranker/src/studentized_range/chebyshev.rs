//! Piecewise Chebyshev interpolation of a smooth function on [a, b]: the range
//! probability P(R_k <= w) is tabulated once per k so that each outer quadrature node costs a
//! Clenshaw sum instead of a full inner integral (about 500x cheaper; same accuracy, since
//! P(R_k <= w) is entire in w and the pieces are short).

/// Degree of each piece.
const DEGREE: usize = 24;
const POINTS: usize = DEGREE + 1;

/// Piecewise Chebyshev expansions of `m` functions on equal pieces of [a, b].
#[derive(Debug, Clone)]
pub(crate) struct Piecewise<const M: usize> {
    a: f64,
    width: f64,
    /// coefficients[piece][function][degree]
    coefficients: Vec<[[f64; POINTS]; M]>,
}

impl<const M: usize> Piecewise<M> {
    /// Interpolate `f` (returning `M` values) on [a, b] with pieces of width at most `max_width`.
    pub(crate) fn new(a: f64, b: f64, max_width: f64, f: impl Fn(f64) -> [f64; M]) -> Self {
        let pieces = ((b - a) / max_width).ceil().clamp(1.0, 1.0e5) as usize;
        let width = (b - a) / pieces as f64;
        let n = POINTS as f64;
        // Chebyshev points of the first kind: x_j = cos(pi (j + 1/2) / n).
        let xs: Vec<f64> = (0..POINTS)
            .map(|j| libm::cos(std::f64::consts::PI * (j as f64 + 0.5) / n))
            .collect();
        let cosines: Vec<[f64; POINTS]> = (0..POINTS)
            .map(|m| {
                let mut row = [0.0; POINTS];
                for (j, c) in row.iter_mut().enumerate() {
                    *c = libm::cos(std::f64::consts::PI * m as f64 * (j as f64 + 0.5) / n);
                }
                row
            })
            .collect();
        let mut coefficients = Vec::with_capacity(pieces);
        for p in 0..pieces {
            let left = a + width * p as f64;
            let values: Vec<[f64; M]> = xs
                .iter()
                .map(|x| f(left + 0.5 * width * (x + 1.0)))
                .collect();
            let mut c = [[0.0; POINTS]; M];
            for (fi, cf) in c.iter_mut().enumerate() {
                for (m, cm) in cf.iter_mut().enumerate() {
                    let mut s = 0.0;
                    for (j, v) in values.iter().enumerate() {
                        s += v[fi] * cosines[m][j];
                    }
                    *cm = s * 2.0 / n;
                }
                cf[0] *= 0.5;
            }
            coefficients.push(c);
        }
        Piecewise {
            a,
            width,
            coefficients,
        }
    }

    /// All `M` interpolants at `w` (clamped into [a, b]).
    pub(crate) fn eval(&self, w: f64) -> [f64; M] {
        let pos = ((w - self.a) / self.width).max(0.0);
        let last = self.coefficients.len() - 1;
        let piece = (pos.floor() as usize).min(last);
        let x = (2.0 * (pos - piece as f64) - 1.0).clamp(-1.0, 1.0);
        let mut out = [0.0; M];
        for (o, c) in out.iter_mut().zip(&self.coefficients[piece]) {
            // Clenshaw recurrence.
            let (mut b1, mut b2) = (0.0, 0.0);
            for &cm in c[1..].iter().rev() {
                let b0 = 2.0 * x * b1 - b2 + cm;
                b2 = b1;
                b1 = b0;
            }
            *o = x * b1 - b2 + c[0];
        }
        out
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn reproduces_smooth_functions() {
        let p = Piecewise::new(0.0, 7.0, 1.0, |x| [libm::sin(x), libm::exp(-x * x)]);
        for i in 0..=700 {
            let x = f64::from(i) * 0.01;
            let [s, g] = p.eval(x);
            assert!((s - libm::sin(x)).abs() < 5e-15, "{x}: {s:e}");
            assert!((g - libm::exp(-x * x)).abs() < 5e-15, "{x}: {g:e}");
        }
    }
}
