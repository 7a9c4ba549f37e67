//! The Plackett-Luce-with-ties log-likelihood, its gradient and its (expected = observed)
//! information, accumulated ranking by ranking in one fixed order (a ranking's choice events
//! are summed by position in the ranking first, then scattered into the totals once).
//!
//! For a choice of group C (|C| = c) from the set A (|A| = m),
//! `log P = log δ_c + mean_{i∈C} θ_i − log D`, with
//! `D = Σ_{k ∈ tie orders, k ≤ m} δ_k e_k(α^{1/k} over A)`, `e_k` the elementary symmetric
//! polynomial. The subset sums over A are never enumerated: `e_k`, its one-item-removed values
//! (gradient) and two-items-removed values (Hessian) come from prefix / suffix ESP tables,
//! which take only additions of positive numbers (numerically stable) and O(m·k) time, so the
//! cost per ranking is O(m²) for the dense Hessian block and the total is linear in the number
//! of rankings. Worths are scaled by a common factor (the largest worth) before use so nothing
//! overflows; the rare event whose worths all underflow at that scale is recomputed locally.

mod small;

use super::data::Event;
use super::linalg::Mat;

/// Marker for "this member has no free parameter" (the hypothetical pseudo-ranking item).
pub(crate) const HYPOTHETICAL: u32 = u32::MAX;

/// What to accumulate.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub(crate) enum Mode {
    Loglik,
    /// Log-likelihood and gradient (no information matrix).
    Grad,
    Full,
}

/// Log-likelihood, gradient and information (lower triangle) in the full parameter layout:
/// `θ_0..θ_{N-1}` then `log δ_k` for each observed tie order k > 1.
#[derive(Debug, Clone)]
pub(crate) struct Accum {
    pub loglik: f64,
    pub grad: Vec<f64>,
    pub info: Mat,
}

impl Accum {
    /// A zero accumulation (the start of a sum of pieces).
    pub fn empty(p: usize, mode: Mode) -> Self {
        Accum::new(p, mode)
    }

    /// Add another accumulation of the same mode (lower triangle of the information).
    pub fn add(&mut self, other: &Accum) {
        self.loglik += other.loglik;
        for (a, b) in self.grad.iter_mut().zip(&other.grad) {
            *a += b;
        }
        let n = self.info.n;
        for i in 0..n {
            let (dst, src) = (
                &mut self.info.a[i * n..=i * n + i],
                &other.info.a[i * n..=i * n + i],
            );
            for (a, b) in dst.iter_mut().zip(src) {
                *a += b;
            }
        }
    }

    /// Make this a zero accumulation for `p` parameters in `mode`, keeping its memory when it
    /// has the right shape (only the lower triangle of the information is ever read or
    /// written, so only that is cleared).
    pub fn reset(&mut self, p: usize, mode: Mode) {
        let (g, m) = match mode {
            Mode::Loglik => (0, 0),
            Mode::Grad => (p, 0),
            Mode::Full => (p, p),
        };
        if self.grad.len() != g || self.info.n != m {
            *self = Accum::new(p, mode);
            return;
        }
        self.loglik = 0.0;
        self.grad.fill(0.0);
        for i in 0..m {
            self.info.a[i * m..=i * m + i].fill(0.0);
        }
    }

    fn new(p: usize, mode: Mode) -> Self {
        let (g, m) = match mode {
            Mode::Loglik => (0, 0),
            Mode::Grad => (p, 0),
            Mode::Full => (p, p),
        };
        Accum {
            loglik: 0.0,
            grad: vec![0.0; g],
            info: Mat::zeros(m),
        }
    }
}

/// Evaluates choice events for one tie model.
#[derive(Debug, Clone)]
pub(crate) struct Evaluator {
    pub n_items: usize,
    /// Observed tie orders, ascending, starting with 1.
    pub orders: Vec<usize>,
    /// `order_index[c]` = position of order c in `orders` (usize::MAX when unobserved).
    order_index: Vec<usize>,
    /// `1 / orders[o]` (a multiplication in the inner loop instead of a division).
    inv_orders: Vec<f64>,
    // Per-pass precomputed scaled worths y[o][i] = exp((θ_i − shift) / k_o), i ≤ N
    // (index N is the hypothetical item, θ = 0).
    y: Vec<Vec<f64>>,
    /// The same per item, interleaved: `y[0][i], .., y[T-1][i], θ_i` (one cache line per item
    /// for the fast path, `small`).
    yi: Vec<f64>,
    shift: f64,
    theta: Vec<f64>,
    log_delta: Vec<f64>,
    delta: Vec<f64>,
    // Scratch.
    x: Vec<f64>,
    q: Vec<f64>,
    g: Vec<f64>,
    e: Vec<f64>,
    p: Vec<f64>,
    pre: Vec<f64>,
    suf: Vec<f64>,
    mid: Vec<f64>,
    hp: Vec<f64>,
    pre3: Vec<f64>,
    suf3: Vec<f64>,
    q2: Vec<f64>,
    pidx: Vec<usize>,
    // One ranking's contributions, by position in the ranking (`m_r` members, `n_ties` tie
    // parameters): item gradient, item information (m_r x m_r, upper triangle), tie gradient,
    // tie-item information (n_ties x m_r) and tie-tie information (n_ties x n_ties).
    lg: Vec<f64>,
    lh: Vec<f64>,
    lt: Vec<f64>,
    lht: Vec<f64>,
    ltt: Vec<f64>,
    m_r: usize,
    off: usize,
}

impl Evaluator {
    pub fn new(n_items: usize, orders: Vec<usize>) -> Self {
        let max = *orders.last().unwrap_or(&1);
        let mut order_index = vec![usize::MAX; max + 1];
        for (o, &k) in orders.iter().enumerate() {
            order_index[k] = o;
        }
        let t = orders.len();
        let inv_orders = orders.iter().map(|&k| 1.0 / k as f64).collect();
        Evaluator {
            n_items,
            orders,
            order_index,
            inv_orders,
            y: vec![Vec::new(); t],
            yi: Vec::new(),
            shift: 0.0,
            theta: Vec::new(),
            log_delta: vec![0.0; t],
            delta: vec![1.0; t],
            x: Vec::new(),
            q: Vec::new(),
            g: Vec::new(),
            e: vec![0.0; t],
            p: vec![0.0; t],
            pre: Vec::new(),
            suf: Vec::new(),
            mid: Vec::new(),
            hp: Vec::new(),
            pre3: Vec::new(),
            suf3: Vec::new(),
            q2: Vec::new(),
            pidx: Vec::new(),
            lg: Vec::new(),
            lh: Vec::new(),
            lt: Vec::new(),
            lht: Vec::new(),
            ltt: Vec::new(),
            m_r: 0,
            off: 0,
        }
    }

    /// Number of parameters in the full layout.
    pub fn n_params(&self) -> usize {
        self.n_items + self.orders.len() - 1
    }

    /// Set the point: `theta` has N entries, `log_delta` one per tie order above 1.
    pub fn set_point(&mut self, theta: &[f64], log_delta: &[f64]) {
        let n = self.n_items;
        self.theta.clear();
        self.theta.extend_from_slice(theta);
        self.theta.push(0.0);
        self.log_delta[0] = 0.0;
        self.delta[0] = 1.0;
        for (o, &ld) in log_delta.iter().enumerate() {
            self.log_delta[o + 1] = ld;
            self.delta[o + 1] = libm::exp(ld);
        }
        let mut shift = f64::NEG_INFINITY;
        for &t in &self.theta {
            if t > shift {
                shift = t;
            }
        }
        self.shift = shift;
        for (o, &k) in self.orders.iter().enumerate() {
            let inv_k = 1.0 / k as f64;
            let y = &mut self.y[o];
            y.clear();
            y.extend(self.theta.iter().map(|&t| libm::exp((t - shift) * inv_k)));
            debug_assert_eq!(y.len(), n + 1);
        }
        self.yi.clear();
        for i in 0..=n {
            self.yi.extend(self.y.iter().map(|y| y[i]));
            self.yi.push(self.theta[i]);
        }
    }

    /// Accumulate a batch of rankings into a fresh accumulator.
    pub fn pass<'a, I>(&mut self, rankings: I, mode: Mode) -> Accum
    where
        I: IntoIterator<Item = (&'a [u32], &'a [Event])>,
    {
        let mut acc = Accum::new(self.n_params(), mode);
        self.add_rankings(rankings, mode, &mut acc);
        acc
    }

    /// Accumulate rankings: each is its members (canonical item ids; `HYPOTHETICAL` members are
    /// mapped to index N) and its choice events, whose `start`/`end` are positions in the
    /// members' slice plus a common base (the first event's `start`). A ranking's contributions
    /// are summed by position in the ranking first and then added to `acc` once: one scattered
    /// write per item pair per ranking instead of one per choice event.
    pub fn add_rankings<'a, I>(&mut self, rankings: I, mode: Mode, acc: &mut Accum)
    where
        I: IntoIterator<Item = (&'a [u32], &'a [Event])>,
    {
        let mut sc = small::Scratch::new();
        // The last ranking the fast path took: its contributions are still in `sc`. Canonical
        // order puts identical rankings (same groups, same weight) next to each other, and a
        // federation's many local rankings repeat a few orders, so a repeat is scattered again
        // without being recomputed: the same values, added in the same order.
        let mut last: Option<(&[u32], &[Event])> = None;
        for (members, events) in rankings {
            let repeat = last.is_some_and(|l| same_ranking(l, (members, events)));
            if self.ranking_small(&mut sc, members, events, mode, repeat, acc) {
                last = Some((members, events));
            } else {
                last = None;
                self.ranking_general(members, events, mode, acc);
            }
        }
    }

    /// One ranking by the general path: any size, any tie order, pseudo-rankings.
    fn ranking_general(&mut self, members: &[u32], events: &[Event], mode: Mode, acc: &mut Accum) {
        let t = self.orders.len() - 1;
        let Some(first) = events.first() else {
            return;
        };
        let base = first.start as usize;
        let m = members.len();
        if mode != Mode::Loglik {
            self.m_r = m;
            reset(&mut self.lg, m);
            reset(&mut self.lt, t);
            if mode == Mode::Full {
                reset(&mut self.lh, m * m);
                reset(&mut self.lht, t * m);
                reset(&mut self.ltt, t * t);
            }
        }
        for e in events {
            let (a, b) = (e.start as usize - base, e.end as usize - base);
            let Some(sub) = members.get(a..b) else {
                continue;
            };
            self.off = a;
            self.event(sub, e.chosen as usize, e.weight, mode, acc);
        }
        if mode != Mode::Loglik {
            self.scatter(members, mode, acc);
        }
    }

    /// Add one ranking's local sums to `acc` (members `HYPOTHETICAL` have no parameter).
    fn scatter(&self, members: &[u32], mode: Mode, acc: &mut Accum) {
        let n = self.n_items;
        let m = members.len();
        let t = self.orders.len() - 1;
        let full = mode == Mode::Full;
        for (a, &ia) in members.iter().enumerate() {
            if ia == HYPOTHETICAL {
                continue;
            }
            let pa = ia as usize;
            acc.grad[pa] += self.lg[a];
            if !full {
                continue;
            }
            for (b, &ib) in members.iter().enumerate().skip(a) {
                if ib == HYPOTHETICAL {
                    continue;
                }
                add_lower(&mut acc.info, pa, ib as usize, self.lh[a * m + b]);
            }
        }
        for o in 0..t {
            let po = n + o;
            acc.grad[po] += self.lt[o];
            if !full {
                continue;
            }
            for (a, &ia) in members.iter().enumerate() {
                if ia != HYPOTHETICAL {
                    add_lower(&mut acc.info, po, ia as usize, self.lht[o * m + a]);
                }
            }
            for o2 in 0..=o {
                add_lower(&mut acc.info, po, n + o2, self.ltt[o * t + o2]);
            }
        }
    }

    // Index loops over parallel per-member arrays read more clearly than zipped iterators here.
    #[allow(clippy::needless_range_loop)]
    fn event(&mut self, members: &[u32], chosen: usize, w: f64, mode: Mode, acc: &mut Accum) {
        let m = members.len();
        let n = self.n_items;
        let t_all = self.orders.len();
        // Orders that fit in this choice set.
        let t = self.orders.iter().take_while(|&&k| k <= m).count();
        self.x.resize(t_all * m, 0.0);
        let hyp = |i: u32| if i == HYPOTHETICAL { n } else { i as usize };
        // Scaled worths: global scale, or local scale when they all underflow.
        let mut ymax = 0.0f64;
        for &i in members {
            let v = self.y[0][hyp(i)];
            if v > ymax {
                ymax = v;
            }
        }
        let shift = if ymax > 1e-250 {
            for o in 0..t {
                for (l, &i) in members.iter().enumerate() {
                    self.x[o * m + l] = self.y[o][hyp(i)];
                }
            }
            self.shift
        } else {
            let mut mx = f64::NEG_INFINITY;
            for &i in members {
                mx = mx.max(self.theta[hyp(i)]);
            }
            for o in 0..t {
                let inv_k = 1.0 / self.orders[o] as f64;
                for (l, &i) in members.iter().enumerate() {
                    self.x[o * m + l] = libm::exp((self.theta[hyp(i)] - mx) * inv_k);
                }
            }
            mx
        };
        // Numerator.
        let c_o = self.order_index.get(chosen).copied().unwrap_or(usize::MAX);
        let mut sum_c = 0.0;
        for &i in &members[..chosen] {
            sum_c += self.theta[hyp(i)];
        }
        let ld_c = if c_o == usize::MAX {
            f64::NEG_INFINITY
        } else {
            self.log_delta[c_o]
        };
        if mode == Mode::Loglik {
            let mut d = 0.0;
            for o in 0..t {
                let k = self.orders[o];
                let xs = &self.x[o * m..o * m + m];
                let e = if k == 1 {
                    xs.iter().sum::<f64>()
                } else {
                    esp_top(xs, k, &mut self.pre)
                };
                d += self.delta[o] * e;
            }
            acc.loglik += w * (ld_c + sum_c / chosen as f64 - shift - libm::log(d));
            return;
        }
        // Full: E_k and q_{k,l} = δ_k x_l e_{k-1}(A∖l) / (k D) per order, g_l = Σ_k q_{k,l}.
        // Orders 1-3 use closed forms on running prefix / suffix sums; higher orders use the
        // generic ESP tables.
        self.q.resize(t_all * m, 0.0);
        self.g.clear();
        self.g.resize(m, 0.0);
        self.pre3.resize(m, 0.0);
        self.suf3.resize(m, 0.0);
        let full = mode == Mode::Full;
        let generic = t > 0 && self.orders[t - 1] >= 4;
        if generic {
            self.hp.clear();
            self.hp.resize(m * m, 0.0);
        }
        let mut d = 0.0;
        for o in 0..t {
            let k = self.orders[o];
            let base = o * m;
            match k {
                1 => {
                    let mut s = 0.0;
                    for l in 0..m {
                        let x = self.x[base + l];
                        s += x;
                        self.q[base + l] = x;
                    }
                    self.e[o] = s;
                }
                2 => {
                    // a_l = Σ_{t≠l} x_t as prefix + suffix sums (no cancellation).
                    let mut suf = 0.0;
                    for l in (0..m).rev() {
                        self.suf3[l] = suf; // scratch reuse: overwritten below for k = 3
                        suf += self.x[base + l];
                    }
                    let (mut pre, mut e2) = (0.0, 0.0);
                    for l in 0..m {
                        let x = self.x[base + l];
                        e2 += x * pre;
                        self.q[base + l] = x * (pre + self.suf3[l]) * 0.5;
                        pre += x;
                    }
                    self.e[o] = e2;
                }
                3 => {
                    // a_l = e_2(A∖l) = P2 + P1·Q1 + Q2 (prefix P, suffix Q); the pair terms
                    // need P1 and Q1 again, kept in pre3 / suf3.
                    let (mut s1, mut s2) = (0.0, 0.0);
                    for l in (0..m).rev() {
                        self.suf3[l] = s1;
                        self.hp_q2(l, s2);
                        let x = self.x[base + l];
                        s2 += x * s1;
                        s1 += x;
                    }
                    let (mut p1, mut p2, mut e3) = (0.0, 0.0, 0.0);
                    for l in 0..m {
                        let x = self.x[base + l];
                        self.pre3[l] = p1;
                        e3 += x * p2;
                        let a = p2 + p1 * self.suf3[l] + self.q2[l];
                        self.q[base + l] = x * a * (1.0 / 3.0);
                        p2 += x * p1;
                        p1 += x;
                    }
                    self.e[o] = e3;
                }
                _ => {
                    let xs = &self.x[base..base + m];
                    build_tables(xs, k, &mut self.pre, &mut self.suf);
                    let w1 = k + 1;
                    self.e[o] = self.pre[m * w1 + k];
                    for l in 0..m {
                        let mut a = 0.0;
                        for s in 0..k {
                            a += self.pre[l * w1 + s] * self.suf[(l + 1) * w1 + (k - 1 - s)];
                        }
                        self.q[base + l] = xs[l] * a / k as f64;
                    }
                    if full {
                        // Pair terms δ_k x_l x_j e_{k-2}(A∖{l,j}) / k² (scaled by 1/D below).
                        let f = self.delta[o] / (k * k) as f64;
                        let r = k - 2;
                        self.mid.resize(r + 1, 0.0);
                        for l in 0..m {
                            for v in self.mid.iter_mut() {
                                *v = 0.0;
                            }
                            self.mid[0] = 1.0;
                            for j in l + 1..m {
                                let mut b = 0.0;
                                for s in 0..=r {
                                    let ps = self.pre[l * w1 + s];
                                    if ps == 0.0 {
                                        continue;
                                    }
                                    for tt in 0..=(r - s) {
                                        b += ps
                                            * self.mid[tt]
                                            * self.suf[(j + 1) * w1 + (r - s - tt)];
                                    }
                                }
                                self.hp[l * m + j] += f * xs[l] * xs[j] * b;
                                for rr in (1..=r).rev() {
                                    self.mid[rr] += xs[j] * self.mid[rr - 1];
                                }
                            }
                        }
                    }
                }
            }
            d += self.delta[o] * self.e[o];
        }
        let inv_d = 1.0 / d;
        for o in 0..t {
            self.p[o] = self.delta[o] * self.e[o] * inv_d;
            let f = self.delta[o] * inv_d;
            for l in 0..m {
                let v = self.q[o * m + l] * f;
                self.q[o * m + l] = v;
                self.g[l] += v;
            }
        }
        acc.loglik += w * (ld_c + sum_c / chosen as f64 - shift - libm::log(d));
        // Pair terms of ∇²D / D: order 2 has e_0 = 1, order 3 has e_1(A∖{l,j}) =
        // P1_l + (sum strictly between) + Q1_j.
        let o2 = self.order_index.get(2).copied().filter(|&o| o < t);
        let o3 = self.order_index.get(3).copied().filter(|&o| o < t);
        let f2 = o2.map_or(0.0, |o| self.delta[o] * inv_d * 0.25);
        let f3 = o3.map_or(0.0, |o| self.delta[o] * inv_d * (1.0 / 9.0));
        let (b2, b3) = (o2.unwrap_or(0) * m, o3.unwrap_or(0) * m);
        // Scatter.
        self.pidx.clear();
        for &i in members {
            self.pidx.push(if i == HYPOTHETICAL {
                usize::MAX
            } else {
                i as usize
            });
        }
        let inv_c = 1.0 / chosen as f64;
        for l in 0..m {
            let pl = self.pidx[l];
            if pl == usize::MAX {
                continue;
            }
            let ind = if l < chosen { inv_c } else { 0.0 };
            let (mr, off) = (self.m_r, self.off);
            self.lg[off + l] += w * (ind - self.g[l]);
            if !full {
                continue;
            }
            // Diagonal: Σ_o q_{o,l} / k_o − g_l².
            let mut dd = 0.0;
            for o in 0..t {
                dd += self.q[o * m + l] * self.inv_orders[o];
            }
            let gl = self.g[l];
            self.lh[(off + l) * mr + off + l] += w * (dd - gl * gl);
            let mut mid3 = 0.0;
            for j in l + 1..m {
                let mut pair = 0.0;
                if o2.is_some() {
                    pair += f2 * self.x[b2 + l] * self.x[b2 + j];
                }
                if o3.is_some() {
                    let x3l = self.x[b3 + l];
                    let x3j = self.x[b3 + j];
                    pair += f3 * x3l * x3j * (self.pre3[l] + mid3 + self.suf3[j]);
                    mid3 += x3j;
                }
                if generic {
                    pair += self.hp[l * m + j] * inv_d;
                }
                let pj = self.pidx[j];
                if pj == usize::MAX {
                    continue;
                }
                self.lh[(off + l) * mr + off + j] += w * (pair - gl * self.g[j]);
            }
        }
        let t_all_m1 = t_all - 1;
        for o in 1..t {
            let ind = if o == c_o { 1.0 } else { 0.0 };
            self.lt[o - 1] += w * (ind - self.p[o]);
            if !full {
                continue;
            }
            for l in 0..m {
                let pl = self.pidx[l];
                if pl == usize::MAX {
                    continue;
                }
                self.lht[(o - 1) * self.m_r + self.off + l] +=
                    w * (self.q[o * m + l] - self.p[o] * self.g[l]);
            }
            for o2 in 1..=o {
                let diag = if o2 == o { self.p[o] } else { 0.0 };
                self.ltt[(o - 1) * t_all_m1 + (o2 - 1)] += w * (diag - self.p[o] * self.p[o2]);
            }
        }
    }

    #[inline]
    fn hp_q2(&mut self, l: usize, v: f64) {
        if self.q2.len() <= l {
            self.q2.resize(l + 1, 0.0);
        }
        self.q2[l] = v;
    }
}

/// Whether two rankings have the same members and the same choice events (positions taken
/// from each one's own base, weights bit for bit): what the fast path computes from.
fn same_ranking(a: (&[u32], &[Event]), b: (&[u32], &[Event])) -> bool {
    let (Some(fa), Some(fb)) = (a.1.first(), b.1.first()) else {
        return false;
    };
    a.0 == b.0
        && a.1.len() == b.1.len()
        && a.1.iter().zip(b.1).all(|(x, y)| {
            x.start.wrapping_sub(fa.start) == y.start.wrapping_sub(fb.start)
                && x.end.wrapping_sub(fa.start) == y.end.wrapping_sub(fb.start)
                && x.chosen == y.chosen
                && x.weight.to_bits() == y.weight.to_bits()
        })
}

/// Zero `v` and size it to `len`.
fn reset(v: &mut Vec<f64>, len: usize) {
    v.clear();
    v.resize(len, 0.0);
}

#[inline]
fn add_lower(m: &mut Mat, i: usize, j: usize, v: f64) {
    // max / min rather than a branch: the order of a ranking's members is data, and a
    // mispredicted branch per information entry costs more than the addition.
    let (r, c) = (i.max(j), i.min(j));
    let n = m.n;
    m.a[r * n + c] += v;
}

/// `e_k` of `xs` (prefix table only).
fn esp_top(xs: &[f64], k: usize, buf: &mut Vec<f64>) -> f64 {
    buf.clear();
    buf.resize(k + 1, 0.0);
    buf[0] = 1.0;
    for &x in xs {
        for r in (1..=k).rev() {
            buf[r] += x * buf[r - 1];
        }
    }
    buf[k]
}

/// Prefix and suffix ESP tables up to degree k: `pre[t][r]` = e_r(x_0..x_{t-1}),
/// `suf[t][r]` = e_r(x_t..x_{m-1}), rows of width k + 1, m + 1 rows each.
fn build_tables(xs: &[f64], k: usize, pre: &mut Vec<f64>, suf: &mut Vec<f64>) {
    let m = xs.len();
    let w1 = k + 1;
    pre.clear();
    pre.resize((m + 1) * w1, 0.0);
    suf.clear();
    suf.resize((m + 1) * w1, 0.0);
    pre[0] = 1.0;
    for t in 0..m {
        let (a, b) = pre.split_at_mut((t + 1) * w1);
        let prev = &a[t * w1..];
        let next = &mut b[..w1];
        next[0] = 1.0;
        for r in 1..=k {
            next[r] = prev[r] + xs[t] * prev[r - 1];
        }
    }
    suf[m * w1] = 1.0;
    for t in (0..m).rev() {
        let (a, b) = suf.split_at_mut((t + 1) * w1);
        let next = &b[..w1];
        let cur = &mut a[t * w1..];
        cur[0] = 1.0;
        for r in 1..=k {
            cur[r] = next[r] + xs[t] * next[r - 1];
        }
    }
}
