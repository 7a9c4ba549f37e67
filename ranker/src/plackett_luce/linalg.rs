//! Small dense symmetric linear algebra (Cholesky, solve, inverse) written out by hand.
//!
//! Hand-written rather than a BLAS-backed crate so that every reduction has one fixed order
//! and no runtime SIMD dispatch: the same input gives the same bits on every machine.

/// Dense square matrix, row-major.
#[derive(Debug, Clone, PartialEq)]
pub(crate) struct Mat {
    pub n: usize,
    pub a: Vec<f64>,
}

impl Mat {
    pub fn zeros(n: usize) -> Self {
        Mat {
            n,
            a: vec![0.0; n * n],
        }
    }
    #[inline]
    pub fn get(&self, i: usize, j: usize) -> f64 {
        self.a[i * self.n + j]
    }
    #[inline]
    pub fn set(&mut self, i: usize, j: usize, v: f64) {
        self.a[i * self.n + j] = v;
    }
    /// Copy the lower triangle onto the upper one, by square blocks (a column of the upper
    /// triangle is written a block at a time instead of one cache line per entry).
    pub fn symmetrize_from_lower(&mut self) {
        const B: usize = 32;
        let n = self.n;
        for i0 in (0..n).step_by(B) {
            for j0 in (0..=i0).step_by(B) {
                for i in i0..(i0 + B).min(n) {
                    for j in j0..(j0 + B).min(i) {
                        self.a[j * n + i] = self.a[i * n + j];
                    }
                }
            }
        }
    }
}

/// Dot product with four accumulators in a fixed pattern (deterministic, pipelines well).
#[inline]
pub(crate) fn dot(x: &[f64], y: &[f64]) -> f64 {
    let len = x.len().min(y.len());
    let (x, y) = (&x[..len], &y[..len]);
    let mut s = [0.0f64; 4];
    let chunks = len / 4;
    for c in 0..chunks {
        let k = 4 * c;
        s[0] += x[k] * y[k];
        s[1] += x[k + 1] * y[k + 1];
        s[2] += x[k + 2] * y[k + 2];
        s[3] += x[k + 3] * y[k + 3];
    }
    let mut t = (s[0] + s[1]) + (s[2] + s[3]);
    for k in 4 * chunks..len {
        t += x[k] * y[k];
    }
    t
}

/// [`dot`] of each of `R` rows with one `y` (every row at least as long as `y`), the rows'
/// products taken together so `y` is loaded once for all of them: each result is the same
/// bits as `dot(&xs[r][..y.len()], y)` (same lanes, same order), only the memory traffic
/// differs.
#[inline]
pub(crate) fn dot_rows<const R: usize>(xs: [&[f64]; R], y: &[f64]) -> [f64; R] {
    let len = y.len();
    let xs = xs.map(|x| &x[..len]);
    let mut s = [[0.0f64; 4]; R];
    let chunks = len / 4;
    let (yc, ytail) = y.split_at(4 * chunks);
    for (c, yk) in yc.chunks_exact(4).enumerate() {
        let k = 4 * c;
        for r in 0..R {
            let xk = &xs[r][k..k + 4];
            s[r][0] += xk[0] * yk[0];
            s[r][1] += xk[1] * yk[1];
            s[r][2] += xk[2] * yk[2];
            s[r][3] += xk[3] * yk[3];
        }
    }
    let mut t = [0.0f64; R];
    for r in 0..R {
        let mut v = (s[r][0] + s[r][1]) + (s[r][2] + s[r][3]);
        for (x, y) in xs[r][4 * chunks..].iter().zip(ytail) {
            v += x * y;
        }
        t[r] = v;
    }
    t
}

/// `dot(&y[j0 + 4s..i], &xs[s][j0 + 4s..i])` for s = 0..4 (row s's dot starts 4 s later),
/// same bits as four [`dot`] calls: the four dots' 4-lane chunks line up, so a chunk of `y`
/// is loaded once for every dot that covers it, and the tails (all the same length) come last.
#[inline]
fn dot_staggered(xs: &[&mut [f64]; 4], y: &[f64], j0: usize, i: usize) -> [f64; 4] {
    let len3 = i - (j0 + 12);
    let chunks3 = len3 / 4;
    // Chunks relative to j0: row s covers s..s + chunks3 + (3 - s), all end at chunks3 + 3.
    let end = chunks3 + 3;
    let mut acc = [[0.0f64; 4]; 4];
    for c in 0..end {
        let k = j0 + 4 * c;
        let yk = &y[k..k + 4];
        for (s, a) in acc.iter_mut().enumerate().take((c + 1).min(4)) {
            let xk = &xs[s][k..k + 4];
            a[0] += xk[0] * yk[0];
            a[1] += xk[1] * yk[1];
            a[2] += xk[2] * yk[2];
            a[3] += xk[3] * yk[3];
        }
    }
    let tail = j0 + 4 * end;
    std::array::from_fn(|s| {
        let a = &acc[s];
        let mut t = (a[0] + a[1]) + (a[2] + a[3]);
        for k in tail..i {
            t += xs[s][k] * y[k];
        }
        t
    })
}

/// Rows processed together by [`dot_rows`] in the factorisations and products.
const TILE: usize = 4;

/// Columns per panel of the blocked Cholesky factorisation: the panel's rows of L (at most
/// 64 x n) stay in cache while every later row is updated against them.
const PANEL: usize = 64;
/// Below this order the factorisations run on one thread (spawning costs more than it saves).
const PARALLEL_MIN_N: usize = super::solver::PARALLEL_MIN_PARAMS;

/// Run `f(first_row, rows)` over `rows` (a row-major block of rows of width `n`) cut into at
/// most `threads` contiguous pieces of about equal `cost(row)`. Each row is computed by the
/// same arithmetic whichever piece it falls in, so the result does not depend on `threads`.
fn for_row_pieces<F>(
    rows: &mut [f64],
    n: usize,
    first_row: usize,
    threads: usize,
    cost: impl Fn(usize) -> usize,
    f: F,
) where
    F: Fn(usize, &mut [f64]) + Sync,
{
    let n_rows = rows.len().checked_div(n).unwrap_or(0);
    if threads <= 1 || n_rows < 2 {
        f(first_row, rows);
        return;
    }
    let total: usize = (0..n_rows).map(|r| cost(first_row + r)).sum();
    let mut cuts = Vec::with_capacity(threads + 1);
    cuts.push(0);
    let mut acc = 0;
    for r in 0..n_rows {
        acc += cost(first_row + r);
        if cuts.len() < threads && acc * threads >= total * cuts.len() {
            cuts.push(r + 1);
        }
    }
    cuts.push(n_rows);
    cuts.dedup();
    let f = &f;
    std::thread::scope(|s| {
        let mut rest = rows;
        for w in cuts.windows(2) {
            let (piece, tail) = rest.split_at_mut((w[1] - w[0]) * n);
            rest = tail;
            let start = first_row + w[0];
            s.spawn(move || f(start, piece));
        }
    });
}

/// Lower Cholesky factor of a symmetric positive definite matrix (only the lower triangle of
/// `a` is read). Fails with the pivot index when a pivot is not finite or not above
/// `rel_tol` times the matrix's own diagonal entry there (numerically singular).
///
/// Every entry is `L_ij = (a_ij - dot(L_i[..j], L_j[..j])) / L_jj` with the fixed 4-lane
/// [`dot`]; the factorisation runs by panels of `PANEL` columns (the panel's own rows first,
/// then every later row against them, split over `threads`), which changes which thread
/// computes an entry and the cache traffic, never the arithmetic: the factor is the same bits
/// for any `threads`.
pub(crate) fn cholesky(a: &Mat, rel_tol: f64, threads: usize) -> Result<Mat, usize> {
    let n = a.n;
    let threads = if n < PARALLEL_MIN_N { 1 } else { threads };
    let mut l = Mat::zeros(n);
    let entry = |a: &Mat, li: &[f64], lj: &[f64], i: usize, j: usize| -> f64 {
        (a.get(i, j) - dot(&li[..j], &lj[..j])) / lj[j]
    };
    let mut j0 = 0;
    while j0 < n {
        let j1 = (j0 + PANEL).min(n);
        // The panel's own rows, in order (each needs the ones before it).
        for i in j0..j1 {
            let (before, row) = l.a.split_at_mut(i * n);
            let row = &mut row[..n];
            for j in j0..i {
                row[j] = entry(a, row, &before[j * n..(j + 1) * n], i, j);
            }
            let s = a.get(i, i) - dot(&row[..i], &row[..i]);
            let d = a.get(i, i);
            if !(s.is_finite() && s > rel_tol * d.abs() && s > 0.0) {
                return Err(i);
            }
            row[i] = s.sqrt();
        }
        // Every later row against the panel.
        let (top, below) = l.a.split_at_mut(j1 * n);
        let panel = &top[j0 * n..];
        for_row_pieces(
            below,
            n,
            j1,
            threads,
            |_| 1,
            |first, rows| {
                let mut i = first;
                for tile in rows.chunks_mut(TILE * n) {
                    if tile.len() < TILE * n {
                        for row in tile.chunks_mut(n) {
                            for j in j0..j1 {
                                let lj = &panel[(j - j0) * n..(j - j0 + 1) * n];
                                row[j] = entry(a, row, lj, i, j);
                            }
                            i += 1;
                        }
                        continue;
                    }
                    // TILE rows against each panel column at once (same entries, same bits).
                    let (r0, rest) = tile.split_at_mut(n);
                    let (r1, rest) = rest.split_at_mut(n);
                    let (r2, r3) = rest.split_at_mut(n);
                    for j in j0..j1 {
                        let lj = &panel[(j - j0) * n..(j - j0 + 1) * n];
                        let d = dot_rows([&r0[..j], &r1[..j], &r2[..j], &r3[..j]], &lj[..j]);
                        r0[j] = (a.get(i, j) - d[0]) / lj[j];
                        r1[j] = (a.get(i + 1, j) - d[1]) / lj[j];
                        r2[j] = (a.get(i + 2, j) - d[2]) / lj[j];
                        r3[j] = (a.get(i + 3, j) - d[3]) / lj[j];
                    }
                    i += TILE;
                }
            },
        );
        j0 = j1;
    }
    Ok(l)
}

/// Solve (L L^T) x = b.
pub(crate) fn cholesky_solve(l: &Mat, b: &[f64]) -> Vec<f64> {
    let n = l.n;
    let mut y = vec![0.0; n];
    for i in 0..n {
        y[i] = (b[i] - dot(&l.a[i * n..i * n + i], &y[..i])) / l.a[i * n + i];
    }
    // Back substitution with L^T, column-oriented so L is read by rows.
    let mut x = y;
    for i in (0..n).rev() {
        let xi = x[i] / l.a[i * n + i];
        x[i] = xi;
        let row = &l.a[i * n..i * n + i];
        for (k, &lik) in row.iter().enumerate() {
            x[k] -= lik * xi;
        }
    }
    x
}

/// (L L^T)^{-1}, full symmetric. Rows of L^{-1}'s transpose and then of the inverse are
/// independent computations with fixed sums, split over `threads` (same bits for any count).
pub(crate) fn cholesky_inverse(l: &Mat, threads: usize) -> Mat {
    let n = l.n;
    let threads = if n < PARALLEL_MIN_N { 1 } else { threads };
    // u row j = column j of L^{-1} (zero before j): forward substitution from j.
    let mut u = Mat::zeros(n);
    for_row_pieces(
        &mut u.a,
        n,
        0,
        threads,
        |j| (n - j) * (n - j),
        |first, rows| {
            let one = |j: usize, x: &mut [f64], i: usize| {
                let rhs = if i == j { 1.0 } else { 0.0 };
                let s = dot(&l.a[i * n + j..i * n + i], &x[j..i]);
                x[i] = (rhs - s) / l.a[i * n + i];
            };
            let mut j = first;
            for block in rows.chunks_mut(TILE * TILE * n) {
                if block.len() < TILE * TILE * n {
                    for x in block.chunks_mut(n) {
                        for i in j..n {
                            one(j, x, i);
                        }
                        j += 1;
                    }
                    continue;
                }
                // Rows j + t, j + t + 4, j + t + 8, j + t + 12 together: their dots start 4
                // apart, so their 4-lane chunks line up and each chunk of L's row is loaded
                // once for all of them (each row's sum keeps its own order).
                let mut x: Vec<&mut [f64]> = block.chunks_mut(n).collect();
                for t in 0..TILE {
                    let js: [usize; TILE] = std::array::from_fn(|s| j + t + TILE * s);
                    let mut xs: [&mut [f64]; TILE] =
                        std::array::from_fn(|s| std::mem::take(&mut x[t + TILE * s]));
                    for i in js[0]..js[TILE - 1] {
                        for (s, xr) in xs.iter_mut().enumerate() {
                            if i >= js[s] {
                                one(js[s], xr, i);
                            }
                        }
                    }
                    for i in js[TILE - 1]..n {
                        let li = &l.a[i * n..(i + 1) * n];
                        let d = dot_staggered(&xs, li, js[0], i);
                        for (s, xr) in xs.iter_mut().enumerate() {
                            let rhs = if i == js[s] { 1.0 } else { 0.0 };
                            xr[i] = (rhs - d[s]) / li[i];
                        }
                    }
                }
                j += TILE * TILE;
            }
        },
    );
    // Upper triangle of the inverse by rows, then mirrored.
    let mut v = Mat::zeros(n);
    let ua = &u.a;
    for_row_pieces(
        &mut v.a,
        n,
        0,
        threads,
        |i| (n - i) * (n - i),
        |first, rows| {
            let entry =
                |i: usize, j: usize| dot(&ua[i * n + j..(i + 1) * n], &ua[j * n + j..(j + 1) * n]);
            let mut i = first;
            for tile in rows.chunks_mut(TILE * n) {
                if tile.len() < TILE * n {
                    for row in tile.chunks_mut(n) {
                        for (j, v) in row.iter_mut().enumerate().skip(i) {
                            *v = entry(i, j);
                        }
                        i += 1;
                    }
                    continue;
                }
                // Rows i..i+TILE: their first columns one by one, then every later column
                // for all of them at once against row j of u (same entries, same bits).
                for (r, row) in tile.chunks_mut(n).enumerate() {
                    for (j, v) in row.iter_mut().enumerate().take(i + TILE).skip(i + r) {
                        *v = entry(i + r, j);
                    }
                }
                let (r0, rest) = tile.split_at_mut(n);
                let (r1, rest) = rest.split_at_mut(n);
                let (r2, r3) = rest.split_at_mut(n);
                let u = |r: usize| &ua[r * n..(r + 1) * n];
                let (u0, u1, u2, u3) = (u(i), u(i + 1), u(i + 2), u(i + 3));
                for j in i + TILE..n {
                    let d = dot_rows([&u0[j..], &u1[j..], &u2[j..], &u3[j..]], &u(j)[j..]);
                    r0[j] = d[0];
                    r1[j] = d[1];
                    r2[j] = d[2];
                    r3[j] = d[3];
                }
                i += TILE;
            }
        },
    );
    for i in 0..n {
        for j in i + 1..n {
            v.a[j * n + i] = v.a[i * n + j];
        }
    }
    v
}

/// `out = h x`, each entry `dot(row i of h, x)`, rows taken [`TILE`] at a time.
fn mat_vec(h: &Mat, x: &[f64], out: &mut [f64]) {
    let n = h.n;
    let row = |i: usize| &h.a[i * n..(i + 1) * n];
    let mut tiles = out.chunks_exact_mut(TILE);
    for (t, v) in tiles.by_ref().enumerate() {
        let i = TILE * t;
        let d = dot_rows([row(i), row(i + 1), row(i + 2), row(i + 3)], x);
        v.copy_from_slice(&d);
    }
    let done = n - n % TILE;
    for (r, v) in tiles.into_remainder().iter_mut().enumerate() {
        *v = dot(row(done + r), x);
    }
}

/// Jacobi-preconditioned conjugate gradients for a full symmetric positive definite `h`:
/// O(n²) per iteration instead of the O(n³) of a factorisation, and few iterations for the
/// well-conditioned (diagonally dominant, Laplacian-like) PL information. Returns None on
/// non-positive curvature or when `max_iter` iterations do not reach `||r|| <= tol ||b||`.
pub(crate) fn pcg_solve(h: &Mat, b: &[f64], tol: f64, max_iter: usize) -> Option<Vec<f64>> {
    let n = h.n;
    let diag: Vec<f64> = (0..n).map(|i| h.get(i, i)).collect();
    if diag.iter().any(|&d| !(d.is_finite() && d > 0.0)) {
        return None;
    }
    let mut x = vec![0.0; n];
    let mut r = b.to_vec();
    let bnorm = dot(b, b).sqrt();
    if bnorm == 0.0 {
        return Some(x);
    }
    let mut z: Vec<f64> = r.iter().zip(&diag).map(|(a, d)| a / d).collect();
    let mut p = z.clone();
    let mut rz = dot(&r, &z);
    let mut hp = vec![0.0; n];
    for _ in 0..max_iter {
        mat_vec(h, &p, &mut hp);
        let php = dot(&p, &hp);
        if !(php.is_finite() && php > 0.0) {
            return None;
        }
        let alpha = rz / php;
        for i in 0..n {
            x[i] += alpha * p[i];
            r[i] -= alpha * hp[i];
        }
        if dot(&r, &r).sqrt() <= tol * bnorm {
            return Some(x);
        }
        for i in 0..n {
            z[i] = r[i] / diag[i];
        }
        let rz_new = dot(&r, &z);
        let beta = rz_new / rz;
        rz = rz_new;
        for i in 0..n {
            p[i] = z[i] + beta * p[i];
        }
    }
    None
}

#[cfg(test)]
#[allow(clippy::needless_range_loop)]
mod tests {
    use super::*;

    #[test]
    fn inverse_and_solve_small() {
        let mut a = Mat::zeros(3);
        let vals = [[4.0, 1.0, 0.5], [1.0, 3.0, 0.2], [0.5, 0.2, 2.0]];
        for i in 0..3 {
            for j in 0..3 {
                a.set(i, j, vals[i][j]);
            }
        }
        let l = cholesky(&a, 1e-12, 1).unwrap();
        let v = cholesky_inverse(&l, 1);
        for i in 0..3 {
            for j in 0..3 {
                let mut s = 0.0;
                for k in 0..3 {
                    s += vals[i][k] * v.get(k, j);
                }
                let want = if i == j { 1.0 } else { 0.0 };
                assert!((s - want).abs() < 1e-14, "{i} {j} {s}");
            }
        }
        let mut full = a.clone();
        full.symmetrize_from_lower();
        let y = pcg_solve(&full, &[1.0, 2.0, 3.0], 1e-15, 50).unwrap();
        let x = cholesky_solve(&l, &[1.0, 2.0, 3.0]);
        for i in 0..3 {
            assert!((x[i] - y[i]).abs() < 1e-13);
        }
        for i in 0..3 {
            let s: f64 = (0..3).map(|k| vals[i][k] * x[k]).sum();
            assert!((s - [1.0, 2.0, 3.0][i]).abs() < 1e-14);
        }
    }

    /// A symmetric positive definite matrix with entries of every magnitude.
    fn spd(n: usize) -> Mat {
        let mut a = Mat::zeros(n);
        let mut x = 0.5f64;
        for i in 0..n {
            for j in 0..=i {
                x = (x * 3.7 + 0.31).fract();
                let v = (x - 0.5) * 10f64.powi((i * 7 + j) as i32 % 5 - 2);
                a.set(i, j, v);
                a.set(j, i, v);
            }
        }
        for i in 0..n {
            let row: f64 = (0..n).map(|j| a.get(i, j).abs()).sum();
            a.set(i, i, row + 1.0);
        }
        a
    }

    #[test]
    fn tiled_factorisations_are_the_entry_formulas_bit_for_bit() {
        // Above the threaded size, several panels, a row count that leaves partial tiles.
        let n = 263;
        let a = spd(n);
        // Reference: every entry by its defining formula with one `dot`, one at a time.
        let mut lr = Mat::zeros(n);
        for i in 0..n {
            for j in 0..i {
                let v = (a.get(i, j) - dot(&lr.a[i * n..i * n + j], &lr.a[j * n..j * n + j]))
                    / lr.get(j, j);
                lr.set(i, j, v);
            }
            let s = a.get(i, i) - dot(&lr.a[i * n..i * n + i], &lr.a[i * n..i * n + i]);
            lr.set(i, i, s.sqrt());
        }
        let mut u = Mat::zeros(n);
        for j in 0..n {
            for i in j..n {
                let rhs = if i == j { 1.0 } else { 0.0 };
                let s = dot(&lr.a[i * n + j..i * n + i], &u.a[j * n + j..j * n + i]);
                u.set(j, i, (rhs - s) / lr.get(i, i));
            }
        }
        let mut vr = Mat::zeros(n);
        for i in 0..n {
            for j in i..n {
                let v = dot(&u.a[i * n + j..(i + 1) * n], &u.a[j * n + j..(j + 1) * n]);
                vr.set(i, j, v);
                vr.set(j, i, v);
            }
        }
        let b: Vec<f64> = (0..n).map(|i| (i as f64 * 0.37).sin()).collect();
        let hp_ref: Vec<f64> = (0..n).map(|i| dot(&a.a[i * n..(i + 1) * n], &b)).collect();
        let bits = |m: &Mat| m.a.iter().map(|v| v.to_bits()).collect::<Vec<_>>();
        for threads in [1, 2, 3] {
            let l = cholesky(&a, 1e-12, threads).unwrap();
            assert_eq!(bits(&l), bits(&lr), "factor, {threads} threads");
            let v = cholesky_inverse(&l, threads);
            assert_eq!(bits(&v), bits(&vr), "inverse, {threads} threads");
        }
        let mut lower = a.clone();
        for i in 0..n {
            for j in i + 1..n {
                lower.set(i, j, f64::NAN);
            }
        }
        lower.symmetrize_from_lower();
        assert_eq!(bits(&lower), bits(&a), "symmetrized");
        let mut hp = vec![0.0; n];
        mat_vec(&a, &b, &mut hp);
        assert_eq!(
            hp.iter().map(|v| v.to_bits()).collect::<Vec<_>>(),
            hp_ref.iter().map(|v| v.to_bits()).collect::<Vec<_>>()
        );
    }

    #[test]
    fn singular_is_reported() {
        let mut a = Mat::zeros(2);
        a.set(0, 0, 1.0);
        a.set(1, 0, 1.0);
        a.set(0, 1, 1.0);
        a.set(1, 1, 1.0);
        assert_eq!(cholesky(&a, 1e-10, 1), Err(1));
    }
}
