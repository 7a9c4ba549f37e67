//! The common ranking of a pass, evaluated fast: at most [`MAX_M`] members, every one a real
//! item, and tie orders of at most 3 (the closed forms; no ESP tables).
//!
//! Why a second path: the general [`Evaluator::event`](super::Evaluator) works on growable
//! scratch vectors, one choice event at a time, and recomputes per event what its ranking's
//! events share. Here a ranking's scaled worths are gathered once into stack arrays, and the
//! suffix sums of the order-2 and order-3 closed forms (which only depend on the members after
//! a position, and every event of a ranking ends at the ranking's end) are computed once per
//! ranking instead of once per event.
//!
//! Every value is the result of the same floating-point operations, in the same order, as in
//! the general path: a fit is the same bits whichever path evaluates a ranking (the ranking
//! version's arithmetic is unchanged; `tests/version_pins.rs` holds the proof).

use super::super::data::Event;
use super::{Accum, Evaluator, Mode, add_lower};

/// Largest ranking (members) the fast path takes; larger ones take the general path.
pub(super) const MAX_M: usize = 16;

impl Evaluator {
    /// Accumulate one ranking (its members and choice events, as in
    /// [`Evaluator::add_rankings`]) into `acc` and return true, or return false having done
    /// nothing when it is not of the kind this path takes (the general path then evaluates it).
    // Positions index several parallel per-member arrays at once.
    #[allow(clippy::needless_range_loop)]
    pub(super) fn ranking_small(
        &self,
        members: &[u32],
        events: &[Event],
        mode: Mode,
        acc: &mut Accum,
    ) -> bool {
        let m_r = members.len();
        let t_all = self.orders.len();
        let n = self.n_items;
        if mode == Mode::Loglik
            || m_r > MAX_M
            || t_all > 3
            || self.orders.last().is_none_or(|&k| k > 3)
        {
            return false;
        }
        let (Some(first), Some(last)) = (events.first(), events.last()) else {
            return false;
        };
        let base = first.start as usize;
        // Every event chooses from a suffix of the ranking: it starts inside the ranking and
        // ends at its end, and its chosen group fits.
        if !events.iter().all(|e| {
            let (a, b) = (e.start as usize, e.end as usize);
            a >= base && b == base + m_r && a < b && e.chosen >= 1 && e.chosen as usize <= b - a
        }) {
            return false;
        }
        let stride = t_all + 1;
        let mut xs = [[0.0f64; MAX_M]; 3];
        let mut th = [0.0f64; MAX_M];
        for (p, &i) in members.iter().enumerate() {
            let i = i as usize;
            // `HYPOTHETICAL` (u32::MAX) and anything else without its own parameter.
            let Some(row) = self.yi.get(i * stride..(i + 1) * stride).filter(|_| i < n) else {
                return false;
            };
            for o in 0..t_all {
                xs[o][p] = row[o];
            }
            th[p] = row[t_all];
        }
        // The general path rescales an event whose worths all underflow; the smallest choice
        // set (the last event's) has the smallest largest worth.
        let mut ymax = 0.0f64;
        for p in last.start as usize - base..m_r {
            if xs[0][p] > ymax {
                ymax = xs[0][p];
            }
        }
        if ymax <= 1e-250 {
            return false;
        }
        // Suffix sums strictly after each position: e_1 (orders 2 and 3) and e_2 (order 3).
        let mut s1 = [[0.0f64; MAX_M]; 3];
        let mut s2 = [0.0f64; MAX_M];
        for o in 0..t_all {
            match self.orders[o] {
                2 => {
                    let mut suf = 0.0;
                    for p in (0..m_r).rev() {
                        s1[o][p] = suf;
                        suf += xs[o][p];
                    }
                }
                3 => {
                    let (mut a, mut b) = (0.0, 0.0);
                    for p in (0..m_r).rev() {
                        s1[o][p] = a;
                        s2[p] = b;
                        let x = xs[o][p];
                        b += x * a;
                        a += x;
                    }
                }
                _ => {}
            }
        }
        let full = mode == Mode::Full;
        let nt = t_all - 1;
        let mut lg = [0.0f64; MAX_M];
        let mut lh = [0.0f64; MAX_M * MAX_M];
        let mut lt = [0.0f64; 2];
        let mut lht = [0.0f64; 2 * MAX_M];
        let mut ltt = [0.0f64; 4];
        let mut q = [[0.0f64; MAX_M]; 3];
        let mut g = [0.0f64; MAX_M];
        let mut pre3 = [0.0f64; MAX_M];
        for e in events {
            let off = e.start as usize - base;
            let m = m_r - off;
            let c = e.chosen as usize;
            let w = e.weight;
            let t = self.orders.iter().take_while(|&&k| k <= m).count();
            let c_o = self.order_index.get(c).copied().unwrap_or(usize::MAX);
            let mut sum_c = 0.0;
            for p in off..off + c {
                sum_c += th[p];
            }
            let ld_c = if c_o == usize::MAX {
                f64::NEG_INFINITY
            } else {
                self.log_delta[c_o]
            };
            let mut es = [0.0f64; 3];
            let mut d = 0.0;
            for o in 0..t {
                let x = &xs[o];
                match self.orders[o] {
                    1 => {
                        let mut s = 0.0;
                        for p in off..m_r {
                            s += x[p];
                            q[o][p] = x[p];
                        }
                        es[o] = s;
                    }
                    2 => {
                        let (mut pre, mut e2) = (0.0, 0.0);
                        for p in off..m_r {
                            let xv = x[p];
                            e2 += xv * pre;
                            q[o][p] = xv * (pre + s1[o][p]) * 0.5;
                            pre += xv;
                        }
                        es[o] = e2;
                    }
                    _ => {
                        let (mut p1, mut p2, mut e3) = (0.0, 0.0, 0.0);
                        for p in off..m_r {
                            let xv = x[p];
                            pre3[p] = p1;
                            e3 += xv * p2;
                            let a = p2 + p1 * s1[o][p] + s2[p];
                            q[o][p] = xv * a * (1.0 / 3.0);
                            p2 += xv * p1;
                            p1 += xv;
                        }
                        es[o] = e3;
                    }
                }
                d += self.delta[o] * es[o];
            }
            let inv_d = 1.0 / d;
            let mut pr = [0.0f64; 3];
            for p in off..m_r {
                g[p] = 0.0;
            }
            for o in 0..t {
                pr[o] = self.delta[o] * es[o] * inv_d;
                let f = self.delta[o] * inv_d;
                for p in off..m_r {
                    let v = q[o][p] * f;
                    q[o][p] = v;
                    g[p] += v;
                }
            }
            acc.loglik += w * (ld_c + sum_c / c as f64 - self.shift - libm::log(d));
            let o2 = self.order_index.get(2).copied().filter(|&o| o < t);
            let o3 = self.order_index.get(3).copied().filter(|&o| o < t);
            let f2 = o2.map_or(0.0, |o| self.delta[o] * inv_d * 0.25);
            let f3 = o3.map_or(0.0, |o| self.delta[o] * inv_d * (1.0 / 9.0));
            let inv_c = 1.0 / c as f64;
            for l in off..m_r {
                let ind = if l - off < c { inv_c } else { 0.0 };
                lg[l] += w * (ind - g[l]);
                if !full {
                    continue;
                }
                let mut dd = 0.0;
                for o in 0..t {
                    dd += q[o][l] * self.inv_orders[o];
                }
                let gl = g[l];
                lh[l * m_r + l] += w * (dd - gl * gl);
                let mut mid3 = 0.0;
                for j in l + 1..m_r {
                    let mut pair = 0.0;
                    if let Some(o) = o2 {
                        pair += f2 * xs[o][l] * xs[o][j];
                    }
                    if let Some(o) = o3 {
                        let (x3l, x3j) = (xs[o][l], xs[o][j]);
                        pair += f3 * x3l * x3j * (pre3[l] + mid3 + s1[o][j]);
                        mid3 += x3j;
                    }
                    lh[l * m_r + j] += w * (pair - gl * g[j]);
                }
            }
            for o in 1..t {
                let ind = if o == c_o { 1.0 } else { 0.0 };
                lt[o - 1] += w * (ind - pr[o]);
                if !full {
                    continue;
                }
                for l in off..m_r {
                    lht[(o - 1) * m_r + l] += w * (q[o][l] - pr[o] * g[l]);
                }
                for o2 in 1..=o {
                    let diag = if o2 == o { pr[o] } else { 0.0 };
                    ltt[(o - 1) * nt + (o2 - 1)] += w * (diag - pr[o] * pr[o2]);
                }
            }
        }
        // Scatter: every entry of `acc` gets at most one addition per ranking (its members
        // are distinct), so the order of these writes does not matter.
        for (a, &ia) in members.iter().enumerate() {
            let pa = ia as usize;
            acc.grad[pa] += lg[a];
            if full {
                for (b, &ib) in members.iter().enumerate().skip(a) {
                    add_lower(&mut acc.info, pa, ib as usize, lh[a * m_r + b]);
                }
            }
        }
        for o in 0..nt {
            let po = n + o;
            acc.grad[po] += lt[o];
            if !full {
                continue;
            }
            for (a, &ia) in members.iter().enumerate() {
                add_lower(&mut acc.info, po, ia as usize, lht[o * m_r + a]);
            }
            for o2 in 0..=o {
                add_lower(&mut acc.info, po, n + o2, ltt[o * nt + o2]);
            }
        }
        true
    }
}
