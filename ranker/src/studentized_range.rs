//! The studentized range distribution: CDF, upper tail and quantile for `k >= 2` means and
//! `df` error degrees of freedom (finite, including non-integer, or infinite).
//!
//! Why our own: Tukey HSD p-values and confidence intervals come from this distribution, and
//! R's `ptukey`/`qtukey` (AS 190) lose up to 1e-4 at df = 2 and ~3e-7 at k = 50. We need 1e-9
//! (CDF) and 1e-8 relative (quantile) everywhere, bit-identical on every peer.
//!
//! Method: with s = chi_df / sqrt(df) and R_k the range of k standard normals,
//! `P(Q <= q) = E[P(R_k <= q s)]`. The outer expectation runs over t = ln s, whose density is
//! `sqrt(df/pi) e^{-c(df/2)} exp(h(t))` with `h(t) = df (t - (e^{2t} - 1) / 2) <= 0` (mode at
//! t = 0 for every df, width 1/sqrt(2 df)); it is normalised by the same quadrature, so
//! quadrature error in the normalisation cancels. The inner probability is
//! `P(R_k <= w) = k ∫_0^∞ [φ(u - w/2) + φ(u + w/2)] D(u)^{k-1} du`,
//! `D(u) = Φ(u + w/2) - Φ(u - w/2)` (the form symmetric about the midpoint; exact for k = 2:
//! `erf(w/2)`). Both integrals are composite 16-point Gauss-Legendre rules on panels laid out
//! from the integrands' scales; regions where `P(R_k <= w)` is provably below 1e-22 or above
//! 1 - 1e-17 are not integrated. The quantile is a safeguarded Newton iteration inside a
//! bracket (the density comes out of the same pass). All sums run in a fixed order.
//!
//! For finite df the inner probability is tabulated once per [`StudentizedRange`] (piecewise
//! Chebyshev, degree 24 on pieces of width 1; agrees with the direct integral to < 1e-14),
//! so each CDF costs a few hundred table look-ups. Measured accuracy: worst |cdf - reference|
//! 2.2e-13 and worst quantile relative error 2.4e-12 over the public fixture grid; against
//! scipy 1.17.1 over k in 2..=100, df in [1, inf], q in [0.1, 50]: 7e-13 (cdf), 4e-11
//! (quantiles; scipy's own root-finding tolerance).
//!
//! The lower tail is accurate in relative terms, not only absolute: for small q the CDF is
//! its expansion at q = 0 (`LowerTail`, three correction terms, used while the first is below
//! 1e-3), which also inverts the quantile for tiny p (p = 1e-300 included). Against an
//! independent relative-accuracy reference (`tests/fixtures/studentized_range_lower_tail.json`,
//! CDF values from 1e-3 down to 1e-300, k 2..=100): worst relative error 1e-7 (k = 10 at
//! P ~ 1e-12, where the quadratures' table of P(R_k <= w), accurate to ~1e-20 absolute, is
//! used), ~1e-11 elsewhere.

mod chebyshev;
mod gauss_legendre;
mod normal;

use thiserror::Error;

/// Errors for invalid arguments. Valid arguments never fail.
#[derive(Debug, Clone, PartialEq, Error)]
pub enum StudentizedRangeError {
    #[error("number of means k must be at least 2, got {0}")]
    InvalidK(u32),
    #[error("degrees of freedom must be at least 1 (or infinite), got {0}")]
    InvalidDf(f64),
    #[error("q must not be NaN")]
    InvalidQ,
    #[error("probability must lie in [0, 1], got {0}")]
    InvalidProbability(f64),
    #[error("the p = 1 quantile is infinite: p must be below 1")]
    InfiniteQuantile,
}

/// Outer tails beyond `h(t) = -OUTER_LOG_TAIL` carry < e^-46 of the chi mass.
const OUTER_LOG_TAIL: f64 = 46.0;
/// Panels spanning the whole chi density (in t = ln s).
const OUTER_DENSITY_PANELS: usize = 24;
/// Panel width (in t) around the mode, t in [-4, t_hi].
const OUTER_MODE_WIDTH: f64 = 0.5;
/// Panel width (in t) where the inner probability rises from ~1e-2 to 1.
const OUTER_TRANSITION_WIDTH: f64 = 0.2;
/// Below ~1e-2 the inner probability is ~ c w^(k-1): panel width 3/(k-1) in t, at most this.
const OUTER_POWER_WIDTH: f64 = 1.0;
/// Inner panel width in u.
const INNER_WIDTH: f64 = 1.0;
/// `P(R_k <= w)` is treated as 0 below this bound and as 1 when `1 - P` is below `ONE_EPS`.
const ZERO_EPS: f64 = 1e-22;
const ONE_EPS: f64 = 1e-17;
/// Smallest df accepted (R's `ptukey` needs 2; Tukey HSD's residual df is an integer >= 1).
pub const MIN_DF: f64 = 1.0;
/// Beyond this df the chi scale has variance < 5e-13 and the normal limit is used.
const DF_AS_INFINITE: f64 = 1e12;

fn check_k_df(k: u32, df: f64) -> Result<(), StudentizedRangeError> {
    if k < 2 {
        return Err(StudentizedRangeError::InvalidK(k));
    }
    if df.is_nan() || df < MIN_DF {
        return Err(StudentizedRangeError::InvalidDf(df));
    }
    Ok(())
}

/// `P(Q <= q)` for the studentized range with `k` means and `df >= 1` degrees of freedom
/// (any real; `f64::INFINITY` for the normal limit). `q <= 0` gives 0, `q = inf` gives 1.
/// For many evaluations with the same (k, df), build a [`StudentizedRange`] once.
pub fn cdf(q: f64, k: u32, df: f64) -> Result<f64, StudentizedRangeError> {
    StudentizedRange::new(k, df)?.cdf(q)
}

/// `P(Q > q) = 1 - cdf` (absolute accuracy; values below ~1e-15 are rounding noise).
pub fn sf(q: f64, k: u32, df: f64) -> Result<f64, StudentizedRangeError> {
    StudentizedRange::new(k, df)?.sf(q)
}

/// The `p` quantile: the `q` with `cdf(q) = p`. `p = 0` gives 0; `p = 1` (an infinite
/// quantile) is [`StudentizedRangeError::InfiniteQuantile`].
pub fn quantile(p: f64, k: u32, df: f64) -> Result<f64, StudentizedRangeError> {
    StudentizedRange::new(k, df)?.quantile(p)
}

/// The distribution for one (k, df), with the inner range probability tabulated once
/// (piecewise Chebyshev, ~1e-16) so that repeated CDF/quantile calls are cheap.
#[derive(Debug, Clone)]
pub struct StudentizedRange {
    k: u32,
    df: f64,
    bounds: RangeBounds,
    inner: Inner,
    /// The lower-tail series (`None`: ranking version 1, the quadratures throughout).
    lower: Option<LowerTail>,
}

/// How `P(R_k <= w)` and its density are evaluated.
#[derive(Debug, Clone)]
enum Inner {
    /// k = 2: `erf(w / 2)`.
    Closed,
    /// The inner integral itself (df = infinity: one evaluation per call).
    Direct,
    /// Tabulated on [bounds.zero, bounds.one] (finite df: hundreds of evaluations per call).
    Table(chebyshev::Piecewise<2>),
}

/// Width (in w) of the pieces of the tabulated range probability.
const TABLE_WIDTH: f64 = 1.0;

impl StudentizedRange {
    /// Validate (k >= 2, df >= 1 or infinite) and prepare the distribution.
    pub fn new(k: u32, df: f64) -> Result<Self, StudentizedRangeError> {
        let mut dist = Self::without_lower_tail(k, df)?;
        dist.lower = Some(LowerTail::new(k, dist.df));
        Ok(dist)
    }

    /// The distribution as ranking version 1 evaluates it (`crate::v1::studentized_range`):
    /// the quadratures at every q, accurate in absolute terms only in the far lower tail.
    pub(crate) fn without_lower_tail(k: u32, df: f64) -> Result<Self, StudentizedRangeError> {
        check_k_df(k, df)?;
        let bounds = RangeBounds::new(k);
        let df = if df >= DF_AS_INFINITE {
            f64::INFINITY
        } else {
            df
        };
        let inner = if k == 2 {
            Inner::Closed
        } else if df == f64::INFINITY {
            Inner::Direct
        } else {
            Inner::Table(chebyshev::Piecewise::new(
                bounds.zero,
                bounds.one,
                TABLE_WIDTH,
                |w| {
                    let (c, d) = range_integral(w, k);
                    [c, d]
                },
            ))
        };
        Ok(StudentizedRange {
            k,
            df,
            bounds,
            inner,
            lower: None,
        })
    }

    /// Number of means.
    pub fn k(&self) -> u32 {
        self.k
    }

    /// Degrees of freedom (infinite beyond 1e12, where the difference is below 1e-12).
    pub fn df(&self) -> f64 {
        self.df
    }

    /// `P(Q <= q)`, accurate in relative terms in the lower tail too (module docs).
    pub fn cdf(&self, q: f64) -> Result<f64, StudentizedRangeError> {
        if q.is_nan() {
            return Err(StudentizedRangeError::InvalidQ);
        }
        Ok(self.cdf_and_density(q).0)
    }

    /// `P(Q > q) = 1 - cdf` (absolute accuracy; values below ~1e-15 are rounding noise).
    pub fn sf(&self, q: f64) -> Result<f64, StudentizedRangeError> {
        Ok((1.0 - self.cdf(q)?).max(0.0))
    }

    /// The `p` quantile (`p = 0` gives 0; `p = 1`, whose quantile is infinite, is an error).
    /// Accurate in relative terms for any `p > 0`, down to subnormal probabilities.
    pub fn quantile(&self, p: f64) -> Result<f64, StudentizedRangeError> {
        if !(0.0..=1.0).contains(&p) {
            return Err(StudentizedRangeError::InvalidProbability(p));
        }
        if p == 0.0 {
            return Ok(0.0);
        }
        if p == 1.0 {
            return Err(StudentizedRangeError::InfiniteQuantile);
        }
        if let Some(lower) = self.lower.as_ref().filter(|l| p <= l.p_max) {
            return Ok(lower.quantile(p));
        }
        // Bracket: cdf(lo) < p <= cdf(hi).
        let mut lo = 0.0_f64;
        let mut hi = 4.0_f64;
        let (mut f_hi, mut d_hi) = self.cdf_and_density(hi);
        while f_hi < p {
            lo = hi;
            hi *= 4.0;
            if !hi.is_finite() {
                return Err(StudentizedRangeError::InfiniteQuantile);
            }
            (f_hi, d_hi) = self.cdf_and_density(hi);
        }
        if f_hi == p {
            return Ok(hi);
        }
        // Safeguarded Newton from the upper end; any step leaving the bracket is replaced by
        // bisection (geometric while the bracket spans orders of magnitude).
        let (mut x, mut fx, mut dx) = (hi, f_hi, d_hi);
        for _ in 0..400 {
            let newton = if dx > 0.0 {
                x - (fx - p) / dx
            } else {
                f64::NAN
            };
            let next = if newton > lo && newton < hi {
                newton
            } else if lo > 0.0 && hi > 4.0 * lo {
                libm::sqrt(lo * hi)
            } else {
                0.5 * (lo + hi)
            };
            let step = (next - x).abs();
            x = next;
            (fx, dx) = self.cdf_and_density(x);
            if fx == p {
                return Ok(x);
            }
            if fx < p {
                lo = x;
            } else {
                hi = x;
            }
            if step <= 1e-14 * x || hi - lo <= 4.0 * f64::EPSILON * hi {
                return Ok(x);
            }
        }
        Ok(x)
    }

    /// CDF and density at `q` (not NaN).
    fn cdf_and_density(&self, q: f64) -> (f64, f64) {
        if q <= 0.0 {
            return (0.0, 0.0);
        }
        if q == f64::INFINITY {
            return (1.0, 0.0);
        }
        if let Some(lower) = self.lower.as_ref().filter(|l| q <= l.q_max) {
            return lower.cdf_and_density(q);
        }
        if self.df == f64::INFINITY {
            return self.range_cdf_and_density(q);
        }
        outer(q, self)
    }

    /// `P(R_k <= w)` and its density, for the range of `k` standard normals.
    fn range_cdf_and_density(&self, w: f64) -> (f64, f64) {
        if w <= self.bounds.zero {
            return (0.0, 0.0);
        }
        if w >= self.bounds.one {
            return (1.0, 0.0);
        }
        match &self.inner {
            Inner::Closed => {
                // R_2 = |Z1 - Z2| ~ sqrt(2) |Z|.
                let x = w * std::f64::consts::FRAC_1_SQRT_2;
                (
                    normal::interval(-x, x),
                    std::f64::consts::SQRT_2 * normal::pdf(x),
                )
            }
            Inner::Direct => range_integral(w, self.k),
            Inner::Table(t) => {
                let [c, d] = t.eval(w);
                (c.clamp(0.0, 1.0), d.max(0.0))
            }
        }
    }
}

/// Where `P(R_k <= w)` is negligible (`w <= zero`), where it is ~ c w^(k-1) below 1e-2
/// (`w <= power`) and where it is within `ONE_EPS` of 1 (`w >= one`).
#[derive(Debug, Clone)]
struct RangeBounds {
    zero: f64,
    power: f64,
    one: f64,
}

impl RangeBounds {
    fn new(k: u32) -> Self {
        let kf = f64::from(k);
        let km1 = kf - 1.0;
        let sqrt_2pi = 2.506_628_274_631_000_7;
        // P(R_k <= w) <= k (w / sqrt(2 pi))^(k-1).
        let zero = sqrt_2pi * libm::exp((libm::log(ZERO_EPS) - libm::log(kf)) / km1);
        let power = sqrt_2pi * libm::exp((libm::log(1e-2) - libm::log(kf)) / km1);
        // 1 - P(R_k <= w) <= C(k, 2) P(|Z1 - Z2| > w) = k (k - 1) Φc(w / sqrt 2).
        let tail = |w: f64| kf * km1 * normal::sf(w * std::f64::consts::FRAC_1_SQRT_2);
        let (mut a, mut b) = (0.0_f64, 1.0_f64);
        while tail(b) >= ONE_EPS {
            a = b;
            b *= 2.0;
        }
        for _ in 0..60 {
            let m = 0.5 * (a + b);
            if tail(m) >= ONE_EPS {
                a = m;
            } else {
                b = m;
            }
        }
        RangeBounds {
            zero,
            power: power.max(zero),
            one: b,
        }
    }
}

/// Relative size of the series' first correction at its switch point: the neglected
/// terms are of relative order its fourth power (below ~4e-12 for every k and df).
const LOWER_SERIES_TERM: f64 = 1e-3;

/// The lower tail in relative terms: the quadratures are accurate in absolute terms only, so
/// for small q the CDF comes from its expansion at q = 0. For the range of k normals,
/// expanding `k phi(u) [Phi(u+w) - Phi(u)]^(k-1)` in w (Hermite series of `Phi(u+w) - Phi(u)`,
/// moments of `phi^k`) gives
/// `P(R_k <= w) = sqrt(k) (w / sqrt(2 pi))^(k-1) [1 - c2 w^2 + c4 w^4 - c6 w^6 + O(w^8)]`,
/// `c2 = (k-1)(k+2) / (24 k)`, `c4 = (k-1)(k+4)(5k^2 - k + 6) / (5760 k^2)`,
/// `c6 = (k-1)(k+6)(35k^4 + 14k^3 + 93k^2 - 102k + 240) / (2903040 k^3)` (for k = 2 these are
/// the Taylor coefficients of `erf(w/2)`). Averaging `w = q s` over the scale s = chi_df / sqrt(df),
/// `E[s^(m+2)] / E[s^m] = (df + m) / df`, gives `P(Q <= q) = C q^(k-1) S(q)` with
/// `C = sqrt(k) (2 pi)^(-(k-1)/2) E[s^(k-1)]`, `E[s^m] = (2/df)^(m/2) Gamma((df+m)/2) / Gamma(df/2)`
/// and `S = 1 - B2 q^2 + B4 q^4 - B6 q^6` (`B_{2j} = c_{2j}` times the moment ratios; 1 for
/// infinite df). It is used for `q <= q_max`, where `B2 q^2 <= LOWER_SERIES_TERM`.
#[derive(Debug, Clone)]
struct LowerTail {
    /// Exponent k - 1.
    km1: f64,
    ln_c: f64,
    b: [f64; 3],
    q_max: f64,
    /// The CDF at `q_max`.
    p_max: f64,
}

impl LowerTail {
    fn new(k: u32, df: f64) -> Self {
        let kf = f64::from(k);
        let km1 = kf - 1.0;
        let ln_moment = if df == f64::INFINITY {
            0.0
        } else {
            0.5 * km1 * libm::log(2.0 / df) + libm::lgamma(0.5 * (df + km1))
                - libm::lgamma(0.5 * df)
        };
        let ln_c =
            0.5 * libm::log(kf) - 0.5 * km1 * libm::log(2.0 * std::f64::consts::PI) + ln_moment;
        let ratio = |j: f64| {
            if df == f64::INFINITY {
                1.0
            } else {
                (df + km1 + 2.0 * j) / df
            }
        };
        let (m2, m4, m6) = {
            let m2 = ratio(0.0);
            let m4 = m2 * ratio(1.0);
            (m2, m4, m4 * ratio(2.0))
        };
        let c2 = km1 * (kf + 2.0) / (24.0 * kf);
        let c4 = km1 * (kf + 4.0) * (5.0 * kf * kf - kf + 6.0) / (5760.0 * kf * kf);
        let c6 = km1 * (kf + 6.0) * ((((35.0 * kf + 14.0) * kf + 93.0) * kf - 102.0) * kf + 240.0)
            / (2_903_040.0 * kf * kf * kf);
        let b = [c2 * m2, c4 * m4, c6 * m6];
        let q_max = libm::sqrt(LOWER_SERIES_TERM / b[0]);
        let mut tail = LowerTail {
            km1,
            ln_c,
            b,
            q_max,
            p_max: 0.0,
        };
        tail.p_max = tail.cdf_and_density(q_max).0;
        tail
    }

    /// `S(q)` and `q S'(q)`.
    fn correction(&self, q: f64) -> (f64, f64) {
        let x = q * q;
        let [b2, b4, b6] = self.b;
        let s = 1.0 - x * (b2 - x * (b4 - x * b6));
        let qds = -x * (2.0 * b2 - x * (4.0 * b4 - x * 6.0 * b6));
        (s, qds)
    }

    /// CDF and density for `0 < q <= q_max`.
    fn cdf_and_density(&self, q: f64) -> (f64, f64) {
        let lead = libm::exp(self.ln_c + self.km1 * libm::log(q));
        let (s, qds) = self.correction(q);
        (lead * s, lead / q * (self.km1 * s + qds))
    }

    /// The q with `cdf(q) = p` for `0 < p <= p_max`: Newton on `ln cdf` against `ln q`, from
    /// the leading term's inverse (the correction is below 1e-3, so a few steps reach rounding).
    fn quantile(&self, p: f64) -> f64 {
        let ln_p = libm::log(p);
        let mut ln_q = (ln_p - self.ln_c) / self.km1;
        for _ in 0..12 {
            let q = libm::exp(ln_q).min(self.q_max);
            let (s, qds) = self.correction(q);
            let f = self.ln_c + self.km1 * libm::log(q) + libm::log(s) - ln_p;
            let slope = self.km1 + qds / s;
            let step = f / slope;
            ln_q = libm::log(q) - step;
            if step.abs() <= 1e-15 {
                break;
            }
        }
        libm::exp(ln_q).min(self.q_max)
    }
}

/// `x^n` by binary powering (fixed operation order, so the same bits everywhere).
fn powu(mut x: f64, mut n: u32) -> f64 {
    let mut acc = 1.0;
    while n > 0 {
        if n & 1 == 1 {
            acc *= x;
        }
        x *= x;
        n >>= 1;
    }
    acc
}

/// The inner integral for any k >= 2 (also used to check the k = 2 closed form).
fn range_integral(w: f64, k: u32) -> (f64, f64) {
    let kf = f64::from(k);
    let a = 0.5 * w;
    // k φ(x) < 1e-22 beyond |x| > span.
    let span = libm::sqrt(2.0 * (libm::log(kf) - libm::log(ZERO_EPS)));
    let u_lo = (a - span).max(0.0);
    let u_hi = a + span;
    let panels = ((u_hi - u_lo) / INNER_WIDTH).ceil().max(1.0) as usize;
    let h = (u_hi - u_lo) / panels as f64;
    let rule = gauss_legendre::rule();
    let (mut sum, mut dsum) = (0.0, 0.0);
    for j in 0..panels {
        let left = u_lo + h * j as f64;
        let half = 0.5 * h;
        let mid = left + half;
        for (x, wt) in rule.nodes.iter().zip(&rule.weights) {
            let u = mid + half * x;
            let (d, outside) = normal::interval_and_outside(u - a, u + a);
            if d <= 0.0 {
                continue;
            }
            let p1 = normal::pdf(u - a);
            let p2 = normal::pdf(u + a);
            // D^(k-2), via log1p when D is near 1 to keep relative precision.
            let dk2 = if d > 0.5 {
                libm::exp((kf - 2.0) * libm::log1p(-outside))
            } else {
                powu(d, k - 2)
            };
            let ww = wt * half;
            sum += ww * (p1 + p2) * dk2 * d;
            dsum += ww * p1 * p2 * dk2;
        }
    }
    let c = (kf * sum).min(1.0);
    let dens = 2.0 * kf * (kf - 1.0) * dsum;
    (c, dens)
}

/// `h(t) = df (t - (e^{2t} - 1)/2)`, the log of the (unnormalised) density of t = ln s.
/// Near the mode the bracket cancels to `-(t^2 + 2t^3/3 + ...)`; a series keeps it exact.
fn log_chi_density(t: f64, df: f64) -> f64 {
    let g = if t.abs() < 0.25 {
        // t - (e^{2t} - 1)/2 = -sum_{n>=2} 2^{n-1} t^n / n!
        let mut term = t * t; // n = 2: 2 t^2 / 2
        let mut sum = term;
        for n in 3..=20 {
            term *= 2.0 * t / f64::from(n);
            sum += term;
        }
        -sum
    } else {
        t - 0.5 * libm::expm1(2.0 * t)
    };
    df * g
}

/// The t where `h(t) = -OUTER_LOG_TAIL`, left (`t < 0`) or right (`t > 0`) of the mode.
fn outer_limit(df: f64, left: bool) -> f64 {
    // h(t) <= df t + df/2 on the left and <= -df t^2 on the right.
    let (mut a, mut b) = if left {
        (-(OUTER_LOG_TAIL / df) - 1.0, 0.0)
    } else {
        (0.0, libm::sqrt(OUTER_LOG_TAIL / df))
    };
    for _ in 0..80 {
        let m = 0.5 * (a + b);
        let inside = log_chi_density(m, df) > -OUTER_LOG_TAIL;
        match (left, inside) {
            (true, true) | (false, false) => b = m,
            (true, false) | (false, true) => a = m,
        }
    }
    if left { a } else { b }
}

/// Append `n` equal panels' inner breakpoints and ends on [a, b] (if non-empty) to `out`.
fn push_grid(out: &mut Vec<f64>, a: f64, b: f64, width: f64) {
    if b <= a {
        return;
    }
    let n = ((b - a) / width).ceil().clamp(1.0, 100_000.0) as usize;
    let h = (b - a) / n as f64;
    for j in 0..=n {
        out.push(if j == n { b } else { a + h * j as f64 });
    }
}

/// Breakpoints for the chi density alone: `OUTER_DENSITY_PANELS` over the whole range (the
/// long exponential left tail of small df) and width `OUTER_MODE_WIDTH` around the mode.
fn push_density_grid(out: &mut Vec<f64>, t_lo: f64, t_hi: f64) {
    push_grid(out, t_lo, t_hi, (t_hi - t_lo) / OUTER_DENSITY_PANELS as f64);
    push_grid(out, t_lo.max(-4.0), t_hi, OUTER_MODE_WIDTH);
}

/// The outer expectation over t = ln s, for finite df.
fn outer(q: f64, dist: &StudentizedRange) -> (f64, f64) {
    let (k, df, bounds) = (dist.k, dist.df, &dist.bounds);
    let t_lo = outer_limit(df, true);
    let t_hi = outer_limit(df, false);
    let ln_q = libm::log(q);
    // t where q e^t crosses the inner bounds.
    let t_zero = libm::log(bounds.zero) - ln_q;
    let t_power = libm::log(bounds.power) - ln_q;
    let t_one = libm::log(bounds.one) - ln_q;
    if t_one <= t_lo {
        return (1.0, 0.0);
    }
    if t_zero >= t_hi {
        return (0.0, 0.0);
    }
    let mut bps = Vec::with_capacity(256);
    push_density_grid(&mut bps, t_lo, t_hi);
    let power_width = (3.0 / f64::from(k - 1)).min(OUTER_POWER_WIDTH);
    push_grid(&mut bps, t_zero.max(t_lo), t_power.min(t_hi), power_width);
    push_grid(
        &mut bps,
        t_power.max(t_lo),
        t_one.min(t_hi),
        OUTER_TRANSITION_WIDTH,
    );
    bps.sort_by(f64::total_cmp);
    let min_gap = 1e-12 * (t_hi - t_lo);
    bps.dedup_by(|b, a| *b - *a <= min_gap);

    let rule = gauss_legendre::rule();
    let (mut norm, mut sum, mut dsum) = (0.0, 0.0, 0.0);
    for pair in bps.windows(2) {
        let half = 0.5 * (pair[1] - pair[0]);
        let mid = pair[0] + half;
        for (x, wt) in rule.nodes.iter().zip(&rule.weights) {
            let t = mid + half * x;
            let weight = wt * half * libm::exp(log_chi_density(t, df));
            norm += weight;
            let s = libm::exp(t);
            let (c, d) = dist.range_cdf_and_density(q * s);
            sum += weight * c;
            dsum += weight * s * d;
        }
    }
    ((sum / norm).clamp(0.0, 1.0), dsum / norm)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn inner_integral_matches_k2_closed_form() {
        for &w in &[0.01, 0.3, 1.0, 2.5, 4.0, 7.0, 11.0] {
            let (c, d) = range_integral(w, 2);
            let exact = libm::erf(0.5 * w);
            let dexact = std::f64::consts::FRAC_2_SQRT_PI * 0.5 * libm::exp(-0.25 * w * w);
            assert!((c - exact).abs() < 1e-15, "w={w}: {c} vs {exact}");
            assert!((d - dexact).abs() < 1e-14, "w={w}: {d} vs {dexact}");
        }
    }

    #[test]
    fn outer_density_normalises_to_the_analytic_constant() {
        // ∫ exp(h(t)) dt = sqrt(pi / df) e^{lnΓ(df/2) - Stirling(df/2)}.
        for &df in &[1.0, 1.5, 2.0, 5.0, 30.0, 1000.0] {
            let t_lo = outer_limit(df, true);
            let t_hi = outer_limit(df, false);
            let mut bps = Vec::new();
            push_density_grid(&mut bps, t_lo, t_hi);
            bps.sort_by(f64::total_cmp);
            bps.dedup();
            let rule = gauss_legendre::rule();
            let mut norm = 0.0;
            for pair in bps.windows(2) {
                let half = 0.5 * (pair[1] - pair[0]);
                for (x, wt) in rule.nodes.iter().zip(&rule.weights) {
                    let t = pair[0] + half + half * x;
                    norm += wt * half * libm::exp(log_chi_density(t, df));
                }
            }
            let x = 0.5 * df;
            let stirling =
                (x - 0.5) * libm::log(x) - x + 0.5 * libm::log(2.0 * std::f64::consts::PI);
            let exact =
                libm::sqrt(std::f64::consts::PI / df) * libm::exp(libm::lgamma(x) - stirling);
            assert!(
                (norm / exact - 1.0).abs() < 1e-12,
                "df={df}: {norm} vs {exact}"
            );
        }
    }

    #[test]
    fn table_matches_the_direct_integral() {
        for &k in &[3u32, 4, 5, 10, 20, 50, 100, 1000] {
            let dist = StudentizedRange::new(k, 10.0).unwrap();
            let (mut worst_c, mut worst_d) = (0.0_f64, 0.0_f64);
            for i in 0..=400 {
                let w = dist.bounds.zero
                    + (dist.bounds.one - dist.bounds.zero) * f64::from(i) / 400.0
                    + 1e-3;
                let (c, d) = dist.range_cdf_and_density(w);
                let (c0, d0) = if w < dist.bounds.one {
                    range_integral(w, k)
                } else {
                    (1.0, 0.0)
                };
                worst_c = worst_c.max((c - c0).abs());
                worst_d = worst_d.max((d - d0).abs());
            }
            assert!(worst_c < 1e-14, "k={k}: cdf {worst_c:e}");
            assert!(worst_d < 1e-12, "k={k}: density {worst_d:e}");
        }
    }

    #[test]
    fn powu_matches_repeated_multiplication() {
        let mut acc = 1.0;
        for n in 0..20 {
            assert!((powu(0.93, n) / acc - 1.0).abs() < 1e-14);
            acc *= 0.93;
        }
    }

    #[test]
    fn invalid_arguments_are_errors() {
        assert_eq!(cdf(1.0, 1, 5.0), Err(StudentizedRangeError::InvalidK(1)));
        assert!(matches!(
            cdf(1.0, 3, 0.0),
            Err(StudentizedRangeError::InvalidDf(_))
        ));
        assert!(matches!(
            cdf(1.0, 3, f64::NAN),
            Err(StudentizedRangeError::InvalidDf(_))
        ));
        assert_eq!(cdf(f64::NAN, 3, 5.0), Err(StudentizedRangeError::InvalidQ));
        assert!(matches!(
            quantile(1.5, 3, 5.0),
            Err(StudentizedRangeError::InvalidProbability(_))
        ));
        assert_eq!(cdf(-1.0, 3, 5.0), Ok(0.0));
        assert_eq!(cdf(f64::INFINITY, 3, 5.0), Ok(1.0));
        assert_eq!(quantile(0.0, 3, 5.0), Ok(0.0));
        assert_eq!(
            quantile(1.0, 3, 5.0),
            Err(StudentizedRangeError::InfiniteQuantile)
        );
    }
}
