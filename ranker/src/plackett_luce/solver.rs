//! Newton's method with backtracking line search on the concave log-likelihood, in the
//! parameters (log-worth, log-delta).
//!
//! The log-likelihood is concave in these parameters (each term is linear minus a
//! log-sum-exp of linear functions), so Newton with an Armijo line search converges from the
//! all-equal start whenever the maximum exists; near the optimum it converges quadratically,
//! which is why a few passes over the data suffice even for 200,000 rankings.

use super::data::{Canonical, Event};
use super::error::PlError;
use super::likelihood::{Accum, Evaluator, HYPOTHETICAL, Mode};
use super::linalg::{Mat, cholesky, cholesky_solve, dot, pcg_solve};

/// Solver settings.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct SolverOptions {
    pub max_iter: usize,
    /// Stop when the largest Newton step component is at most this (the estimates are then
    /// within about this distance of the optimum, in fact much closer: convergence is quadratic).
    pub step_tol: f64,
    /// From this many free parameters on, Newton systems are solved by conjugate gradients
    /// and chord steps are used near the optimum (see `solve`); below it, dense Cholesky and
    /// full Newton steps throughout.
    pub large_min_params: usize,
    /// Worker threads for the passes over the data and the dense factorisations (0 = the
    /// machine's available parallelism). The result is bit-identical for every value: the
    /// work is cut into pieces fixed by the data alone and reduced in one fixed order.
    pub threads: usize,
}

impl Default for SolverOptions {
    fn default() -> Self {
        SolverOptions {
            max_iter: 200,
            step_tol: 1e-10,
            large_min_params: 128,
            threads: 0,
        }
    }
}

/// Result of the optimisation, in the canonical item order.
#[derive(Debug, Clone)]
pub(crate) struct Solution {
    pub theta: Vec<f64>,
    pub log_delta: Vec<f64>,
    /// Data-only accumulation at the solution (loglik, gradient, information).
    pub data: Accum,
    pub iterations: usize,
}

pub(crate) struct Problem<'a> {
    pub canon: &'a Canonical,
    pub eval: Evaluator,
    pub npseudo: f64,
    pseudo_members: Vec<[u32; 2]>,
    pseudo_events: Vec<Event>,
    /// A normal prior on the log-worths (canonical order), added to the objective.
    prior: Option<PriorTerm>,
    /// The data's rankings cut into pieces (ranges of ranking indices) fixed by the data alone.
    chunks: Vec<std::ops::Range<usize>>,
    /// One accumulator per piece, reused by every pass.
    parts: Vec<Accum>,
    threads: usize,
}

/// A piece of the data pass is at least this many ranking members (smaller data sets run in
/// one piece, on one thread).
const CHUNK_MIN_MEMBERS: usize = 16_384;
/// At most this many pieces: each holds its own accumulator (a dense information matrix in
/// full passes) until it is added to the total in piece order.
const MAX_CHUNKS: usize = 4;

impl<'a> Problem<'a> {
    pub fn new(canon: &'a Canonical, eval: Evaluator, npseudo: f64, threads: usize) -> Self {
        let n = eval.n_items;
        let mut pseudo_members = Vec::new();
        let mut pseudo_events = Vec::new();
        if npseudo > 0.0 {
            for i in 0..n as u32 {
                // Hypothetical item wins, then loses, one paired comparison each (weight npseudo).
                pseudo_members.push([HYPOTHETICAL, i]);
                pseudo_members.push([i, HYPOTHETICAL]);
            }
            pseudo_events.push(Event {
                start: 0,
                end: 2,
                chosen: 1,
                weight: npseudo,
            });
        }
        let chunks = chunks(canon);
        let large = chunks.len() > 1 || eval.n_params() >= PARALLEL_MIN_PARAMS;
        Problem {
            canon,
            eval,
            npseudo,
            pseudo_members,
            pseudo_events,
            prior: None,
            chunks,
            parts: Vec::new(),
            threads: resolve_threads(threads, large),
        }
    }

    /// Add a normal prior on the log-worths: every log-worth becomes free (the prior fixes the
    /// level the likelihood leaves open). Used only with `npseudo` = 0.
    pub fn with_prior(mut self, prior: PriorTerm) -> Self {
        self.prior = Some(prior);
        self
    }

    /// The pseudo-rankings' or the prior's contribution at a point (never both: a prior is
    /// only used without pseudo-rankings).
    fn extra_pass(&mut self, theta: &[f64], mode: Mode) -> Option<Accum> {
        let p = self.eval.n_params();
        self.pseudo_pass(mode)
            .or_else(|| self.prior.as_ref().map(|t| t.accum(theta, p, mode)))
    }

    /// One pass over the data: the pieces are evaluated `threads` at a time, each into its
    /// own accumulator, and added to the total in piece order, so the sums (and the fit) are
    /// the same bits for any number of threads.
    fn data_pass(&mut self, mode: Mode) -> Accum {
        let canon = self.canon;
        let rankings = |range: std::ops::Range<usize>| range.map(move |r| canon.ranking(r));
        if let [only] = self.chunks.as_slice() {
            return self.eval.pass(rankings(only.clone()), mode);
        }
        let p = self.eval.n_params();
        // The first piece is summed straight into the (zero) total, which is the same bits as
        // summing it apart and adding it to zero; the others' accumulators are kept from pass
        // to pass (a full pass's are dense information matrices: allocating and faulting them
        // in anew each time costs more than clearing them).
        let mut total = Accum::empty(p, mode);
        self.parts
            .resize_with(self.chunks.len() - 1, || Accum::empty(0, Mode::Loglik));
        for part in &mut self.parts {
            part.reset(p, mode);
        }
        let mut targets: Vec<&mut Accum> = std::iter::once(&mut total)
            .chain(self.parts.iter_mut())
            .collect();
        if self.threads <= 1 {
            for (range, target) in self.chunks.iter().zip(targets.iter_mut()) {
                self.eval
                    .add_rankings(rankings(range.clone()), mode, target);
            }
        } else {
            let eval = &self.eval;
            for (round, round_targets) in self
                .chunks
                .chunks(self.threads)
                .zip(targets.chunks_mut(self.threads))
            {
                std::thread::scope(|s| {
                    let mut jobs = round.iter().zip(round_targets.iter_mut());
                    let first = jobs.next();
                    let handles: Vec<_> = jobs
                        .map(|(range, target)| {
                            let mut eval = eval.clone();
                            let range = range.clone();
                            s.spawn(move || eval.add_rankings(rankings(range), mode, target))
                        })
                        .collect();
                    if let Some((range, target)) = first {
                        eval.clone()
                            .add_rankings(rankings(range.clone()), mode, target);
                    }
                    for h in handles {
                        h.join().unwrap_or_else(|e| std::panic::resume_unwind(e));
                    }
                });
            }
        }
        drop(targets);
        for part in &self.parts {
            total.add(part);
        }
        total
    }

    fn pseudo_pass(&mut self, mode: Mode) -> Option<Accum> {
        if self.pseudo_members.is_empty() {
            return None;
        }
        let pm = std::mem::take(&mut self.pseudo_members);
        let pe = std::mem::take(&mut self.pseudo_events);
        let acc = self.eval.pass(pm.iter().map(|p| (&p[..], &pe[..])), mode);
        self.pseudo_members = pm;
        self.pseudo_events = pe;
        Some(acc)
    }

    /// Starting log-worths: the log ratio of (smoothed) choices to non-choices, a cheap,
    /// deterministic guess that saves the first Newton iterations on far-out items.
    fn start(&self) -> Vec<f64> {
        let n = self.eval.n_items;
        let mut won = vec![0.5; n];
        let mut lost = vec![0.5; n];
        let canon = self.canon;
        for e in &canon.events {
            let ms = &canon.members[e.start as usize..e.end as usize];
            let c = e.chosen as usize;
            for &i in &ms[..c] {
                won[i as usize] += e.weight;
            }
            for &i in &ms[c..] {
                lost[i as usize] += e.weight;
            }
        }
        let mut theta: Vec<f64> = (0..n).map(|i| libm::log(won[i] / lost[i])).collect();
        if self.npseudo == 0.0 && self.prior.is_none() && n > 0 {
            let t0 = theta[0];
            for v in theta.iter_mut() {
                *v -= t0;
            }
        }
        theta
    }

    /// Data and pseudo accumulations at a point.
    fn at(&mut self, theta: &[f64], ld: &[f64], mode: Mode) -> (Accum, Option<Accum>) {
        self.eval.set_point(theta, ld);
        let d = self.data_pass(mode);
        let p = self.extra_pass(theta, mode);
        (d, p)
    }

    fn objective_only(&mut self, theta: &[f64], ld: &[f64]) -> f64 {
        self.eval.set_point(theta, ld);
        let d = self.data_pass(Mode::Loglik).loglik;
        let p = self
            .extra_pass(theta, Mode::Loglik)
            .map_or(0.0, |a| a.loglik);
        d + p
    }

    /// Free parameters in the full layout: without pseudo-rankings θ of canonical item 0 is
    /// fixed at 0 (the likelihood is invariant to a common shift); pseudo-rankings or a prior
    /// fix the level, and then every parameter is free.
    fn free(&self) -> Vec<usize> {
        let p = self.eval.n_params();
        let skip_first = self.npseudo == 0.0 && self.prior.is_none();
        (0..p).filter(|&i| !(skip_first && i == 0)).collect()
    }

    /// Maximise. With `need_info` the returned data accumulation carries the information
    /// matrix at the solution.
    ///
    /// Large problems (many free parameters) switch to chord steps near the optimum: the last
    /// information matrix is reused and only the gradient is recomputed, which avoids the
    /// scattered writes of the dense information (the costly part of a pass) while keeping a
    /// fast linear convergence; a full Newton step is taken again if it slows down.
    pub fn solve(mut self, opts: &SolverOptions, need_info: bool) -> Result<Solution, PlError> {
        let n = self.eval.n_items;
        let t = self.eval.orders.len() - 1;
        let mut theta = self.start();
        let mut ld = vec![0.0; t];
        let free = self.free();
        let large = free.len() >= opts.large_min_params;
        let (mut data, mut pseudo) = self.at(&theta, &ld, Mode::Full);
        let mut fresh = true; // `data` carries the information at `theta`
        let mut h: Option<Mat> = None;
        let mut f = total(&data, &pseudo);
        if !f.is_finite() {
            return Err(PlError::NonFinite);
        }
        let mut iterations = 0;
        let mut prev_step = f64::INFINITY;
        loop {
            if free.is_empty() {
                break;
            }
            if iterations >= opts.max_iter {
                return Err(PlError::NotConverged { iterations });
            }
            iterations += 1;
            let g = reduced_gradient(&data, pseudo.as_ref(), &free);
            if fresh || h.is_none() {
                h = Some(reduced_system(&data, pseudo.as_ref(), &free).0);
            }
            let hm = h.as_ref().ok_or(PlError::NonFinite)?;
            let dir = newton_direction(hm, &g, large, self.threads).ok_or(PlError::NonFinite)?;
            let dec: f64 = g.iter().zip(&dir).map(|(a, b)| a * b).sum();
            let max_step = dir.iter().fold(0.0f64, |a, &b| a.max(b.abs()));
            if !max_step.is_finite() {
                return Err(PlError::NonFinite);
            }
            if max_step <= opts.step_tol || dec <= 0.0 {
                break;
            }
            // Chord step next (gradient-only pass) when close and converging well.
            let chord = large && max_step < CHORD_SWITCH && (fresh || max_step < 0.25 * prev_step);
            prev_step = max_step;
            let mode = if chord { Mode::Grad } else { Mode::Full };
            let trial = |step: f64, theta: &[f64], ld: &[f64]| {
                let mut th = theta.to_vec();
                let mut l = ld.to_vec();
                for (&p, &d) in free.iter().zip(&dir) {
                    if p < n {
                        th[p] += step * d;
                    } else {
                        l[p - n] += step * d;
                    }
                }
                (th, l)
            };
            // Full step first (one pass gives everything), then backtrack on the objective.
            let (th1, l1) = trial(1.0, &theta, &ld);
            let (d1, p1) = self.at(&th1, &l1, mode);
            let f1 = total(&d1, &p1);
            // Once the predicted gain is below what f can resolve, the line search would only
            // see rounding noise: in this (quadratic) regime the full Newton step is taken.
            let tiny = dec <= 1e-11 * (1.0 + f.abs());
            let ok = if tiny {
                f1.is_finite() && f1 >= f - 1e-9 * (1.0 + f.abs())
            } else {
                f1.is_finite() && f1 >= f + 1e-4 * dec
            };
            if ok {
                theta = th1;
                ld = l1;
                data = d1;
                pseudo = p1;
                f = f1;
                fresh = !chord;
                continue;
            }
            let mut step = 0.5;
            let accepted = loop {
                if step < 1e-12 {
                    break None;
                }
                let (th, l) = trial(step, &theta, &ld);
                let fs = self.objective_only(&th, &l);
                if fs.is_finite() && fs >= f + 1e-4 * step * dec {
                    break Some((th, l));
                }
                step *= 0.5;
            };
            match accepted {
                Some((th, l)) => {
                    let (d, p) = self.at(&th, &l, Mode::Full);
                    f = total(&d, &p);
                    theta = th;
                    ld = l;
                    data = d;
                    pseudo = p;
                    fresh = true;
                }
                None => {
                    // No ascent possible within floating-point resolution: at the optimum.
                    if dec <= 1e-12 * (1.0 + f.abs()) {
                        break;
                    }
                    return Err(PlError::NotConverged { iterations });
                }
            }
        }
        if need_info && !fresh {
            self.eval.set_point(&theta, &ld);
            data = self.data_pass(Mode::Full);
        }
        Ok(Solution {
            theta,
            log_delta: ld,
            data,
            iterations,
        })
    }
}

/// A normal prior on the log-worths in canonical item order: `−½ (θ − μ)ᵀ K (θ − μ)` with
/// K = Σ⁻¹ (see `prior`).
#[derive(Debug, Clone)]
pub(crate) struct PriorTerm {
    pub mu: Vec<f64>,
    /// K, full (both triangles).
    pub precision: Mat,
}

impl PriorTerm {
    /// The prior's log density (without its constant), gradient and information (K on the
    /// log-worth block, zero for the tie parameters) at θ, in the full parameter layout.
    pub fn accum(&self, theta: &[f64], p: usize, mode: Mode) -> Accum {
        let n = self.mu.len();
        let d: Vec<f64> = theta.iter().zip(&self.mu).map(|(t, m)| t - m).collect();
        let kd: Vec<f64> = (0..n)
            .map(|i| dot(&self.precision.a[i * n..(i + 1) * n], &d))
            .collect();
        let mut acc = Accum::empty(p, mode);
        acc.loglik = -0.5 * dot(&d, &kd);
        if mode != Mode::Loglik {
            for (g, k) in acc.grad.iter_mut().zip(&kd) {
                *g = -k;
            }
        }
        if mode == Mode::Full {
            for i in 0..n {
                for j in 0..=i {
                    acc.info.set(i, j, self.precision.get(i, j));
                }
            }
        }
        acc
    }
}

/// From this many parameters on, the dense factorisations use threads (see `linalg`).
pub(crate) const PARALLEL_MIN_PARAMS: usize = 256;

/// The thread count to use for a `SolverOptions::threads` value (0 = available parallelism,
/// asked of the OS only for `large` problems: small fits, such as the bootstrap's many
/// replicates, run on the calling thread and never ask).
pub(crate) fn resolve_threads(threads: usize, large: bool) -> usize {
    if !large {
        1
    } else if threads == 0 {
        std::thread::available_parallelism().map_or(1, |t| t.get())
    } else {
        threads
    }
}

/// Cut the rankings into at most `MAX_CHUNKS` pieces of about equal cost (members squared,
/// the size of a ranking's information block), each at least `CHUNK_MIN_MEMBERS` members.
/// Depends on the data only, never on the thread count.
fn chunks(canon: &Canonical) -> Vec<std::ops::Range<usize>> {
    let n_rankings = canon.n_rankings();
    let size = |r: usize| canon.ranking(r).0.len();
    let members: usize = (0..n_rankings).map(size).sum();
    let pieces = (members / CHUNK_MIN_MEMBERS).clamp(1, MAX_CHUNKS);
    let cost = |r: usize| {
        let m = size(r);
        m * m
    };
    let total: usize = (0..n_rankings).map(cost).sum();
    let mut out = Vec::with_capacity(pieces);
    let (mut start, mut acc) = (0, 0usize);
    for r in 0..n_rankings {
        acc += cost(r);
        // Close piece p once the running cost reaches p/pieces of the total.
        if out.len() + 1 < pieces && acc * pieces >= total * (out.len() + 1) {
            out.push(start..r + 1);
            start = r + 1;
        }
    }
    out.push(start..n_rankings);
    out
}

/// Largest Newton step component below which chord steps are used.
const CHORD_SWITCH: f64 = 1e-2;

fn reduced_gradient(data: &Accum, pseudo: Option<&Accum>, free: &[usize]) -> Vec<f64> {
    free.iter()
        .map(|&p| data.grad[p] + pseudo.map_or(0.0, |a| a.grad[p]))
        .collect()
}

fn total(d: &Accum, p: &Option<Accum>) -> f64 {
    d.loglik + p.as_ref().map_or(0.0, |a| a.loglik)
}

/// Information and gradient restricted to the free parameters (lower triangle filled).
pub(crate) fn reduced_system(
    data: &Accum,
    pseudo: Option<&Accum>,
    free: &[usize],
) -> (Mat, Vec<f64>) {
    let k = free.len();
    let mut h = Mat::zeros(k);
    let mut g = vec![0.0; k];
    for (a, &pa) in free.iter().enumerate() {
        g[a] = data.grad[pa] + pseudo.map_or(0.0, |p| p.grad[pa]);
        for (b, &pb) in free[..=a].iter().enumerate() {
            let v = data.info.get(pa, pb) + pseudo.map_or(0.0, |p| p.info.get(pa, pb));
            h.set(a, b, v);
        }
    }
    (h, g)
}

/// Solve H d = g (lower triangle of H given); if H is numerically not positive definite, add
/// a growing ridge.
fn newton_direction(h: &Mat, g: &[f64], use_pcg: bool, threads: usize) -> Option<Vec<f64>> {
    if use_pcg {
        let mut full = h.clone();
        full.symmetrize_from_lower();
        if let Some(d) = pcg_solve(&full, g, 1e-13, 1000) {
            return Some(d);
        }
    }
    if let Ok(l) = cholesky(h, 0.0, threads) {
        return Some(cholesky_solve(&l, g));
    }
    let n = h.n;
    let maxdiag = (0..n)
        .fold(0.0f64, |a, i| a.max(h.get(i, i).abs()))
        .max(1e-300);
    let mut mu = 1e-12 * maxdiag;
    for _ in 0..40 {
        let mut hr = h.clone();
        for i in 0..n {
            let v = hr.get(i, i) + mu;
            hr.set(i, i, v);
        }
        if let Ok(l) = cholesky(&hr, 0.0, threads) {
            return Some(cholesky_solve(&l, g));
        }
        mu *= 10.0;
    }
    None
}
