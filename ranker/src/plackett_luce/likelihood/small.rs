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

/// One ranking's working arrays, by position in the ranking; slots 0, 1, 2 are the observed
/// tie orders in ascending order. Allocated once per pass and reused: only what a ranking
/// reads before writing is cleared for it.
pub(super) struct Scratch {
    xs: [[f64; MAX_M]; 3],
    th: [f64; MAX_M],
    /// e_1 of the members strictly after a position (orders 2 and 3).
    s1: [[f64; MAX_M]; 3],
    /// e_2 of the members strictly after a position (order 3).
    s2: [f64; MAX_M],
    q: [[f64; MAX_M]; 3],
    g: [f64; MAX_M],
    pre3: [f64; MAX_M],
    lg: [f64; MAX_M],
    lh: [f64; MAX_M * MAX_M],
    lt: [f64; 2],
    lht: [f64; 2 * MAX_M],
    ltt: [f64; 4],
    /// Each event's log-likelihood term, added to the total in event order by the scatter.
    ll: [f64; MAX_M],
}

impl Scratch {
    pub(super) fn new() -> Box<Self> {
        Box::new(Scratch {
            xs: [[0.0; MAX_M]; 3],
            th: [0.0; MAX_M],
            s1: [[0.0; MAX_M]; 3],
            s2: [0.0; MAX_M],
            q: [[0.0; MAX_M]; 3],
            g: [0.0; MAX_M],
            pre3: [0.0; MAX_M],
            lg: [0.0; MAX_M],
            lh: [0.0; MAX_M * MAX_M],
            lt: [0.0; 2],
            lht: [0.0; 2 * MAX_M],
            ltt: [0.0; 4],
            ll: [0.0; MAX_M],
        })
    }
}

impl Evaluator {
    /// Accumulate one ranking (its members and choice events, as in
    /// [`Evaluator::add_rankings`]) into `acc` and return true, or return false having done
    /// nothing when it is not of the kind this path takes (the general path then evaluates it).
    /// `repeat`: `sc` holds the contributions of a ranking identical to this one, which this
    /// path took last in the same pass; they are added again instead of recomputed.
    pub(super) fn ranking_small(
        &self,
        sc: &mut Scratch,
        members: &[u32],
        events: &[Event],
        mode: Mode,
        repeat: bool,
        acc: &mut Accum,
    ) -> bool {
        if !repeat && !self.compute_small(sc, members, events, mode) {
            return false;
        }
        let (m, nt, ne) = (members.len(), self.orders.len() - 1, events.len());
        let local = Local {
            lg: &sc.lg[..m],
            lh: &sc.lh[..m * m],
            lt: &sc.lt[..nt],
            lht: &sc.lht[..nt * m],
            ltt: &sc.ltt[..nt * nt],
            ll: &sc.ll[..ne],
        };
        self.scatter_small(&local, members, mode, acc);
        true
    }

    /// A ranking's contributions into `sc` (its local sums by position, and each event's
    /// log-likelihood term), or false having done nothing when this path does not take it.
    // Positions index several parallel per-member arrays at once.
    #[allow(clippy::needless_range_loop)]
    pub(super) fn compute_small(
        &self,
        sc: &mut Scratch,
        members: &[u32],
        events: &[Event],
        mode: Mode,
    ) -> bool {
        let m_r = members.len();
        let t_all = self.orders.len();
        let n = self.n_items;
        if mode == Mode::Loglik
            || m_r > MAX_M
            || events.len() > MAX_M
            || t_all > 3
            || self.orders.last().is_none_or(|&k| k > 3)
        {
            return false;
        }
        let Some(first) = events.first() else {
            return false;
        };
        let base = first.start as usize;
        // Every event chooses from a suffix of the ranking of at least two members: it starts
        // inside the ranking and ends at its end, and its chosen group fits.
        if !events.iter().all(|e| {
            let (a, b) = (e.start as usize, e.end as usize);
            a >= base
                && b == base + m_r
                && a + 2 <= b
                && e.chosen >= 1
                && e.chosen as usize <= b - a
        }) {
            return false;
        }
        let stride = t_all + 1;
        for (p, &i) in members.iter().enumerate() {
            let i = i as usize;
            // `HYPOTHETICAL` (u32::MAX) and anything else without its own parameter.
            let Some(row) = self.yi.get(i * stride..(i + 1) * stride).filter(|_| i < n) else {
                return false;
            };
            for o in 0..t_all {
                sc.xs[o][p] = row[o];
            }
            sc.th[p] = row[t_all];
        }
        // The general path rescales an event whose worths all underflow; the smallest choice
        // set (the last event's in a canonical ranking) has the smallest largest worth.
        let last_start = events
            .iter()
            .map(|e| e.start as usize)
            .max()
            .unwrap_or(base);
        let mut ymax = 0.0f64;
        for p in last_start - base..m_r {
            if sc.xs[0][p] > ymax {
                ymax = sc.xs[0][p];
            }
        }
        if ymax <= 1e-250 {
            return false;
        }
        // Suffix sums strictly after each position, shared by all the ranking's events.
        for o in 0..t_all {
            match self.orders[o] {
                2 => {
                    let mut suf = 0.0;
                    for p in (0..m_r).rev() {
                        sc.s1[o][p] = suf;
                        suf += sc.xs[o][p];
                    }
                }
                3 => {
                    let (mut a, mut b) = (0.0, 0.0);
                    for p in (0..m_r).rev() {
                        sc.s1[o][p] = a;
                        sc.s2[p] = b;
                        let x = sc.xs[o][p];
                        b += x * a;
                        a += x;
                    }
                }
                _ => {}
            }
        }
        let full = mode == Mode::Full;
        let nt = t_all - 1;
        sc.lg[..m_r].fill(0.0);
        sc.lt = [0.0; 2];
        if full {
            sc.lh[..m_r * m_r].fill(0.0);
            sc.lht[..nt * m_r].fill(0.0);
            sc.ltt = [0.0; 4];
        }
        let has2 = self.order_index.get(2).is_some_and(|&o| o != usize::MAX);
        let has3 = self.order_index.get(3).is_some_and(|&o| o != usize::MAX);
        for (k, e) in events.iter().enumerate() {
            let off = e.start as usize - base;
            // Order 2 fits every choice set (at least 2 members); order 3 needs 3.
            let k3 = has3 && m_r - off >= 3;
            let ev = Ev {
                m_r,
                off,
                c: e.chosen as usize,
                w: e.weight,
            };
            sc.ll[k] = match (full, has2, k3) {
                (true, false, false) => self.event_small::<false, false, true>(sc, ev),
                (true, true, false) => self.event_small::<true, false, true>(sc, ev),
                (true, false, true) => self.event_small::<false, true, true>(sc, ev),
                (true, true, true) => self.event_small::<true, true, true>(sc, ev),
                (false, false, false) => self.event_small::<false, false, false>(sc, ev),
                (false, true, false) => self.event_small::<true, false, false>(sc, ev),
                (false, false, true) => self.event_small::<false, true, false>(sc, ev),
                (false, true, true) => self.event_small::<true, true, false>(sc, ev),
            };
        }
        true
    }

    /// Add a ranking's contributions to `acc`: the events' log-likelihood terms in event
    /// order, then the local sums. Every entry of `acc` gets at most one addition per ranking
    /// (its members are distinct), so the order of those writes does not matter.
    pub(super) fn scatter_small(
        &self,
        local: &Local,
        members: &[u32],
        mode: Mode,
        acc: &mut Accum,
    ) {
        let (n, nt, m_r) = (self.n_items, self.orders.len() - 1, members.len());
        let full = mode == Mode::Full;
        let Local {
            lg,
            lh,
            lt,
            lht,
            ltt,
            ll,
        } = *local;
        for &v in ll {
            acc.loglik += v;
        }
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
    }

    /// One choice event: members `off..m_r` of the ranking in `sc`, the first `c` chosen,
    /// weight `w`. `K2` / `K3`: orders 2 / 3 are observed and fit this choice set (slots 1
    /// and 1 or 2); `FULL`: also the information. The arithmetic of `Evaluator::event`,
    /// operation for operation, with the order branches resolved at compile time.
    #[allow(clippy::needless_range_loop)]
    #[inline(always)]
    fn event_small<const K2: bool, const K3: bool, const FULL: bool>(
        &self,
        sc: &mut Scratch,
        ev: Ev,
    ) -> f64 {
        let Ev { m_r, off, c, w } = ev;
        let t = 1 + usize::from(K2) + usize::from(K3);
        let s3 = if K2 { 2 } else { 1 };
        let c_o = self.order_index.get(c).copied().unwrap_or(usize::MAX);
        let mut sum_c = 0.0;
        for p in off..off + c {
            sum_c += sc.th[p];
        }
        let ld_c = if c_o == usize::MAX {
            f64::NEG_INFINITY
        } else {
            self.log_delta[c_o]
        };
        // The orders' sums in one loop: three independent chains of additions run side by
        // side instead of one after the other (each chain keeps its order of operations).
        let (mut e1, mut pre, mut e2) = (0.0, 0.0, 0.0);
        let (mut p1, mut p2, mut e3) = (0.0, 0.0, 0.0);
        for p in off..m_r {
            let x = sc.xs[0][p];
            e1 += x;
            sc.q[0][p] = x;
            if K2 {
                let xv = sc.xs[1][p];
                e2 += xv * pre;
                sc.q[1][p] = xv * (pre + sc.s1[1][p]) * 0.5;
                pre += xv;
            }
            if K3 {
                let xv = sc.xs[s3][p];
                sc.pre3[p] = p1;
                e3 += xv * p2;
                let a = p2 + p1 * sc.s1[s3][p] + sc.s2[p];
                sc.q[s3][p] = xv * a * (1.0 / 3.0);
                p2 += xv * p1;
                p1 += xv;
            }
        }
        let mut es = [0.0f64; 3];
        let mut d = 0.0;
        es[0] = e1;
        d += self.delta[0] * es[0];
        if K2 {
            es[1] = e2;
            d += self.delta[1] * es[1];
        }
        if K3 {
            es[s3] = e3;
            d += self.delta[s3] * es[s3];
        }
        let inv_d = 1.0 / d;
        let mut pr = [0.0f64; 3];
        let mut f = [0.0f64; 3];
        for o in 0..t {
            pr[o] = self.delta[o] * es[o] * inv_d;
            f[o] = self.delta[o] * inv_d;
        }
        for p in off..m_r {
            let v0 = sc.q[0][p] * f[0];
            sc.q[0][p] = v0;
            let mut gp = 0.0 + v0;
            if K2 {
                let v = sc.q[1][p] * f[1];
                sc.q[1][p] = v;
                gp += v;
            }
            if K3 {
                let v = sc.q[s3][p] * f[s3];
                sc.q[s3][p] = v;
                gp += v;
            }
            sc.g[p] = gp;
        }
        let loglik = w * (ld_c + sum_c / c as f64 - self.shift - libm::log(d));
        let f2 = if K2 {
            self.delta[1] * inv_d * 0.25
        } else {
            0.0
        };
        let f3 = if K3 {
            self.delta[s3] * inv_d * (1.0 / 9.0)
        } else {
            0.0
        };
        let inv_c = 1.0 / c as f64;
        for l in off..m_r {
            let ind = if l - off < c { inv_c } else { 0.0 };
            sc.lg[l] += w * (ind - sc.g[l]);
            if !FULL {
                continue;
            }
            let mut dd = 0.0;
            dd += sc.q[0][l] * self.inv_orders[0];
            if K2 {
                dd += sc.q[1][l] * self.inv_orders[1];
            }
            if K3 {
                dd += sc.q[s3][l] * self.inv_orders[s3];
            }
            let gl = sc.g[l];
            sc.lh[l * m_r + l] += w * (dd - gl * gl);
            let mut mid3 = 0.0;
            for j in l + 1..m_r {
                let mut pair = 0.0;
                if K2 {
                    pair += f2 * sc.xs[1][l] * sc.xs[1][j];
                }
                if K3 {
                    let (x3l, x3j) = (sc.xs[s3][l], sc.xs[s3][j]);
                    pair += f3 * x3l * x3j * (sc.pre3[l] + mid3 + sc.s1[s3][j]);
                    mid3 += x3j;
                }
                sc.lh[l * m_r + j] += w * (pair - gl * sc.g[j]);
            }
        }
        let nt = self.orders.len() - 1;
        for o in 1..t {
            let ind = if o == c_o { 1.0 } else { 0.0 };
            sc.lt[o - 1] += w * (ind - pr[o]);
            if !FULL {
                continue;
            }
            for l in off..m_r {
                sc.lht[(o - 1) * m_r + l] += w * (sc.q[o][l] - pr[o] * sc.g[l]);
            }
            for o2 in 1..=o {
                let diag = if o2 == o { pr[o] } else { 0.0 };
                sc.ltt[(o - 1) * nt + (o2 - 1)] += w * (diag - pr[o] * pr[o2]);
            }
        }
        loglik
    }
}

/// One ranking's contributions by position (as `Scratch` holds them): item gradient, item information (m x m, upper triangle read), tie gradient,
/// tie-item and tie-tie information, and each event's log-likelihood term.
#[derive(Clone, Copy)]
pub(super) struct Local<'a> {
    pub lg: &'a [f64],
    pub lh: &'a [f64],
    pub lt: &'a [f64],
    pub lht: &'a [f64],
    pub ltt: &'a [f64],
    pub ll: &'a [f64],
}

/// The position of one choice event in its ranking.
#[derive(Clone, Copy)]
struct Ev {
    m_r: usize,
    off: usize,
    c: usize,
    w: f64,
}

#[cfg(test)]
#[allow(
    clippy::unwrap_used,
    clippy::indexing_slicing,
    clippy::needless_range_loop
)]
mod tests {
    use super::super::super::data::{Canonical, Rankings};
    use super::super::{Accum, Evaluator, Mode};
    use rand::{Rng, SeedableRng};

    /// Random rankings of 2..=18 items (some above `MAX_M`) in groups whose sizes are drawn
    /// from `sizes` (1 most often), weights 1, 2.5 or 0.25.
    fn rankings(seed: u64, n: usize, sizes: &[usize]) -> Rankings {
        let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(seed);
        let mut set = Rankings::new((0..n).map(|i| format!("i{i:02}")).collect()).unwrap();
        for _ in 0..300 {
            let size = rng.gen_range(2..=18usize.min(n));
            let mut items: Vec<usize> = Vec::new();
            while items.len() < size {
                let i = rng.gen_range(0..n);
                if !items.contains(&i) {
                    items.push(i);
                }
            }
            let mut groups: Vec<Vec<usize>> = Vec::new();
            let mut rest = &items[..];
            while !rest.is_empty() {
                let k = if rng.gen_bool(0.6) {
                    1
                } else {
                    sizes[rng.gen_range(0..sizes.len())]
                };
                let (g, r) = rest.split_at(k.min(rest.len()));
                groups.push(g.to_vec());
                rest = r;
            }
            let w = [1.0, 2.5, 0.25][rng.gen_range(0..3)];
            set.push(&groups, w).unwrap();
        }
        set
    }

    /// An evaluator for `n` items and tie `orders`, set at log-worths in [-3, 3) and tie
    /// parameters in [-1, 1) drawn from `seed`.
    fn evaluator_at_random_point(n: usize, orders: &[usize], seed: u64) -> Evaluator {
        let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(seed);
        let mut eval = Evaluator::new(n, orders.to_vec());
        let theta: Vec<f64> = (0..n).map(|_| rng.gen_range(-3.0..3.0)).collect();
        let ld: Vec<f64> = (1..orders.len())
            .map(|_| rng.gen_range(-1.0..1.0))
            .collect();
        eval.set_point(&theta, &ld);
        eval
    }

    fn bits(a: &Accum) -> (u64, Vec<u64>, Vec<u64>) {
        (
            a.loglik.to_bits(),
            a.grad.iter().map(|v| v.to_bits()).collect(),
            a.info.a.iter().map(|v| v.to_bits()).collect(),
        )
    }

    #[test]
    fn the_fast_path_gives_the_general_paths_bits() {
        let n = 24;
        for (seed, orders) in [
            (1, vec![1]),
            (2, vec![1, 2]),
            (3, vec![1, 3]),
            (4, vec![1, 2, 3]),
        ] {
            let set = rankings(seed, n, &orders);
            let canon = Canonical::build(&set).unwrap();
            let mut eval = evaluator_at_random_point(n, &orders, seed + 100);
            let mut sc = super::Scratch::new();
            let (mut fast_rankings, mut general_rankings) = (0, 0);
            for mode in [Mode::Grad, Mode::Full] {
                for r in 0..canon.n_rankings() {
                    let (members, events) = canon.ranking(r);
                    let mut fast = Accum::empty(eval.n_params(), mode);
                    let mut general = Accum::empty(eval.n_params(), mode);
                    if eval.ranking_small(&mut sc, members, events, mode, false, &mut fast) {
                        fast_rankings += 1;
                    } else {
                        general_rankings += 1;
                        assert!(
                            members.len() > super::MAX_M,
                            "ranking {r} left to the general path"
                        );
                        continue;
                    }
                    eval.ranking_general(members, events, mode, &mut general);
                    assert_eq!(
                        bits(&fast),
                        bits(&general),
                        "orders {orders:?}, ranking {r}, {mode:?}"
                    );
                }
            }
            assert!(
                fast_rankings > 400 && general_rankings > 0,
                "{fast_rankings} / {general_rankings}"
            );
        }
    }

    #[test]
    fn rankings_the_fast_path_does_not_take_are_left_untouched() {
        let n = 6;
        let set = rankings(7, n, &[1, 2, 3, 4]);
        let canon = Canonical::build(&set).unwrap();
        let mut sc = super::Scratch::new();
        // A tie order above 3, and worths so far apart that a choice set's all underflow.
        let mut eval = Evaluator::new(n, vec![1, 2, 3, 4]);
        eval.set_point(&[0.0; 6], &[0.0; 3]);
        let mut far = Evaluator::new(n, vec![1]);
        far.set_point(&[0.0, 0.0, 0.0, -800.0, -800.0, -800.0], &[]);
        let mut far_rankings = 0;
        for r in 0..canon.n_rankings() {
            let (members, events) = canon.ranking(r);
            let mut acc = Accum::empty(eval.n_params(), Mode::Full);
            assert!(!eval.ranking_small(&mut sc, members, events, Mode::Full, false, &mut acc));
            assert!(!eval.ranking_small(&mut sc, members, events, Mode::Loglik, false, &mut acc));
            assert_eq!(acc.loglik, 0.0);
            let last = events.last().unwrap();
            let tail = &members[(last.start - events[0].start) as usize..];
            let mut acc = Accum::empty(far.n_params(), Mode::Full);
            if tail.iter().all(|&i| i >= 3) {
                assert!(!far.ranking_small(&mut sc, members, events, Mode::Full, false, &mut acc));
                assert!(acc.grad.iter().all(|&g| g == 0.0));
                far_rankings += 1;
            }
        }
        assert!(far_rankings > 0);
    }

    #[test]
    fn repeated_rankings_add_the_bits_of_each_one_computed_alone() {
        // Every ranking three times over, in canonical order (so the repeats are adjacent):
        // one pass, which scatters a repeat without recomputing it, against the same
        // rankings added one call at a time (each computed afresh), into one accumulator.
        let n = 12;
        for (seed, orders) in [(11, vec![1]), (12, vec![1, 2]), (13, vec![1, 2, 3])] {
            let once = rankings(seed, n, &orders);
            let mut set = Rankings::new(once.items().to_vec()).unwrap();
            for r in 0..once.n_rankings() {
                let groups: Vec<Vec<usize>> = once
                    .groups(r)
                    .map(|g| g.iter().map(|&i| i as usize).collect())
                    .collect();
                for _ in 0..3 {
                    set.push(&groups, once.weight(r)).unwrap();
                }
            }
            let canon = Canonical::build(&set).unwrap();
            let mut eval = evaluator_at_random_point(n, &orders, seed);
            let all: Vec<_> = (0..canon.n_rankings()).map(|r| canon.ranking(r)).collect();
            for mode in [Mode::Grad, Mode::Full] {
                let mut pass = Accum::empty(eval.n_params(), mode);
                eval.add_rankings(all.iter().copied(), mode, &mut pass);
                let mut alone = Accum::empty(eval.n_params(), mode);
                for r in &all {
                    eval.add_rankings([*r], mode, &mut alone);
                }
                assert_eq!(bits(&pass), bits(&alone), "orders {orders:?}, {mode:?}");
            }
        }
    }
}
