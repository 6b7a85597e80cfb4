//! Initial guess of each pressure solve (`numerics.guess`, `numerics.guess_order`). It changes
//! only the iterations of an iterative solver, which converges to its tolerance from any guess;
//! a direct solver ignores it.
//!
//! `polynomial` (default): the polynomial of degree `guess_order` through the last solutions, evaluated at
//! the new time (0 = the last solution). The pressure moves smoothly in time while fronts sweep
//! through cells, so each degree starts an iterative solver closer (docs/performance.md has the
//! iterations per solve by degree).
//!
//! `projection`: the combination of the last solution and up to three older ones
//! with the least error in the energy norm of the current matrix, ||x - A^-1 b||_A: a Galerkin
//! projection of A x = b onto their span, after Fischer, "Projection techniques for iterative
//! solution of Ax = b with successive right-hand sides", Comput. Methods Appl. Mech. Engrg. 163
//! (1998) 193-204, here with the matrix of each step. The span contains the polynomial
//! extrapolation of degree <= 3 through the same solutions, so the projected guess is never
//! worse in that norm, and it also weighs the trend by the current matrix where the
//! extrapolation over- or undershoots (a gravity current's step-to-step changes, a pack that
//! grows). The basis is the last solution and the differences of consecutive solutions (not
//! the solutions themselves, which are nearly parallel: the differences keep the 4 x 4 Gram
//! matrix well scaled). V^T A V and V^T b come from one pass over the faces, the energy as
//! sum_f t_f (jump of v_a)(jump of v_b) over the five-point transmissibilities (a boundary
//! face's conductance with the cell value as the jump), and the guess from one more pass that
//! also stores the solution: seven vectors read, where the polynomial reads four; about one
//! CG + multigrid iteration at 301 x 101. The simulation therefore uses the polynomial after a
//! solve of three iterations or fewer (`Simulation::solve_assembled`).

use serde::{Deserialize, Serialize};

use crate::linsolve::FivePoint;

/// Highest `numerics.guess_order` (the Lagrange weights live in a fixed array).
pub const MAX_GUESS_ORDER: usize = 5;

#[derive(Debug, Clone, Serialize, Deserialize)]
pub(crate) struct Guess {
    /// Earlier solutions, newest first (`order` buffers), and the times of the current one and
    /// of them.
    older: Vec<Vec<f64>>,
    times: Vec<f64>,
    /// Solves so far (the current pressure is a solution once this is >= 1).
    solves: usize,
    /// Row buffers of the projection (sized at its first use; scratch, not state).
    #[serde(skip)]
    rows: Vec<f64>,
}

impl Guess {
    pub fn new(order: usize, n: usize) -> Self {
        Self {
            older: vec![vec![0.0; n]; order],
            times: vec![0.0; order + 1],
            solves: 0,
            rows: Vec::new(),
        }
    }

    /// Replaces the last solution `p` (at `times[0]`) by its extrapolation to `t`, and keeps it
    /// among the older ones.
    pub fn extrapolate(&mut self, t: f64, p: &mut [f64]) {
        let order = self.older.len();
        if self.solves == 0 || order == 0 {
            self.solves += 1;
            self.times[0] = t;
            return;
        }
        // Degree m: as many older solutions as exist, at distinct earlier times.
        let mut m = (self.solves - 1).min(order);
        while m > 0 && !(self.times[..=m].windows(2).all(|w| w[0] > w[1]) && t > self.times[0]) {
            m -= 1;
        }
        // Lagrange weights of the m + 1 points at t.
        let ts = &self.times[..=m];
        let mut w = [0.0; MAX_GUESS_ORDER + 1];
        for (k, wk) in w.iter_mut().enumerate().take(m + 1) {
            *wk = (0..=m)
                .filter(|&i| i != k)
                .map(|i| (t - ts[i]) / (ts[k] - ts[i]))
                .product();
        }
        // The oldest buffer is read, then receives the current solution, and becomes the newest
        // (its weight is 0 while it holds no solution yet). With one or two buffers between them
        // (degree 2, the paper scenes', or 3, the default) all in one pass; otherwise one pass
        // per buffer. The sums run in the same order either way, and these loops vectorise.
        let (last, rest) = self.older.split_last_mut().expect("order >= 1");
        let wl = if m == order { w[order] } else { 0.0 };
        let used = m.min(order - 1);
        if used == 1 {
            let (w0, w1) = (w[0], w[1]);
            for ((pi, li), o) in p.iter_mut().zip(last.iter_mut()).zip(&rest[0]) {
                let cur = *pi;
                *pi = (w0 * cur + wl * *li) + w1 * o;
                *li = cur;
            }
        } else if used == 2 {
            let (w0, w1, w2) = (w[0], w[1], w[2]);
            let (o1, o2) = (&rest[0], &rest[1]);
            for (((pi, li), a), b) in p.iter_mut().zip(last.iter_mut()).zip(o1).zip(o2) {
                let cur = *pi;
                *pi = ((w0 * cur + wl * *li) + w1 * a) + w2 * b;
                *li = cur;
            }
        } else {
            for (pi, li) in p.iter_mut().zip(last.iter_mut()) {
                let cur = *pi;
                *pi = w[0] * cur + wl * *li;
                *li = cur;
            }
            for (k, older) in rest.iter().enumerate().take(used) {
                let wk = w[k + 1];
                for (pi, o) in p.iter_mut().zip(older) {
                    *pi += wk * o;
                }
            }
        }
        self.older.rotate_right(1);
        self.times.rotate_right(1);
        self.times[0] = t;
        self.solves += 1;
    }

    /// `numerics.guess = "projection"`: replaces the last solution `p` (at `times[0]`) by the
    /// projection of the module docs for the matrix `fp` and right-hand side `b`, over the
    /// span of `p` and the last three older solutions at most (which contains their
    /// polynomial extrapolation, so it need not be formed), and keeps `p` among the older
    /// ones. Falls back to `extrapolate` when the small system gives no better guess than `p`.
    pub fn project(&mut self, t: f64, fp: &FivePoint<'_>, b: &[f64], p: &mut [f64]) {
        let order = self.older.len();
        let stored = self.solves.saturating_sub(1).min(order).min(B - 1);
        if stored == 0 {
            return self.extrapolate(t, p);
        }
        let (g, h) = gram(&mut self.rows, &self.older[..stored], fp, b, p);
        // Energy functional phi(V c) = c^T G c / 2 - c^T h (the squared A-norm error up to a
        // constant): the projection must lower it below that of p (c = e_0).
        let phi = |c: &[f64; B]| {
            let mut v = 0.0;
            for a in 0..B {
                let gc: f64 = g[a].iter().zip(c).map(|(g, c)| g * c).sum();
                v += c[a] * (0.5 * gc - h[a]);
            }
            v
        };
        let mut e0 = [0.0; B];
        e0[0] = 1.0;
        let Some(c) = solve_dropping(&g, &h).filter(|c| phi(c) <= phi(&e0)) else {
            return self.extrapolate(t, p);
        };
        // V c in the stored vectors: v_0 = u_0 = p, v_r = u_(r-1) - u_r (u_r = older[r - 1];
        // the coefficients of missing ones are 0).
        let mut w = [0.0; B];
        w[0] = c[0];
        for r in 1..B {
            w[r - 1] += c[r];
            w[r] -= c[r];
        }
        // One pass in chunks (each in L1): the guess, and p into the oldest buffer (read before
        // it is overwritten when it is one of the three), which then becomes the newest.
        const CHUNK: usize = 256;
        let (last, rest) = self.older.split_last_mut().expect("order >= 1");
        let mut x = [0.0f64; CHUNK];
        for (k, (pc, lc)) in p.chunks_mut(CHUNK).zip(last.chunks_mut(CHUNK)).enumerate() {
            let x = &mut x[..pc.len()];
            let range = k * CHUNK..k * CHUNK + pc.len();
            for (xi, pi) in x.iter_mut().zip(pc.iter()) {
                *xi = w[0] * pi;
            }
            for r in 1..=stored {
                let u = if r == order {
                    &*lc
                } else {
                    &rest[r - 1][range.clone()]
                };
                for (xi, ui) in x.iter_mut().zip(u) {
                    *xi += w[r] * ui;
                }
            }
            lc.copy_from_slice(pc);
            pc.copy_from_slice(x);
        }
        self.older.rotate_right(1);
        self.times.rotate_right(1);
        self.times[0] = t;
        self.solves += 1;
    }
}

/// Size of the projection's basis: the last solution and three differences (`add_faces` is
/// written for four).
const B: usize = 4;

/// G = V^T A V and h = V^T b for the basis of the module docs (v_0 = u_0 = p,
/// v_r = u_(r-1) - u_r with u_r = older[r - 1]; zero where fewer are stored), in one pass over
/// rows. Each row's basis values go to row buffers (in L1, zero-padded to whole lanes of four:
/// the zero after the last cell makes the outlet face's jump the cell value, and padded cells
/// add nothing), then [`add_faces`] adds the row's east faces and, separately, its south faces
/// (the bottom wall's for the first row; the top wall's follow the last row as a row of zeros
/// above it), and the inlet face is added per row.
fn gram(
    rows: &mut Vec<f64>,
    older: &[Vec<f64>],
    fp: &FivePoint<'_>,
    b: &[f64],
    p: &[f64],
) -> ([[f64; B]; B], [f64; B]) {
    let (nx, ny, tx, ty) = (fp.nx, fp.ny, fp.tx, fp.ty);
    let w = nx.div_ceil(4) * 4 + 4;
    rows.clear();
    rows.resize((2 * B + 2) * w, 0.0);
    let (cur, rest) = rows.split_at_mut(B * w);
    let (prev, rest) = rest.split_at_mut(B * w);
    let (te, ts) = rest.split_at_mut(w);
    let (mut cur, mut prev) = (cur, prev);
    let mut g = [[0.0f64; B]; B];
    let mut h = [0.0f64; B];
    let n = w - 4;
    for j in 0..=ny {
        let o = j * nx;
        if j < ny {
            let f = j * (nx + 1);
            // v_0 = p, v_1 = p - u_1, v_r = u_(r-1) - u_r; zero rows where none is stored.
            let raw = |r: usize| {
                if r == 0 {
                    &p[o..o + nx]
                } else {
                    &older[r - 1][o..o + nx]
                }
            };
            cur[..nx].copy_from_slice(raw(0));
            for r in 1..B {
                let row = &mut cur[r * w..r * w + nx];
                if r <= older.len() {
                    for ((v, x), y) in row.iter_mut().zip(raw(r - 1)).zip(raw(r)) {
                        *v = x - y;
                    }
                } else {
                    row.fill(0.0);
                }
            }
            for (a, ha) in h.iter_mut().enumerate() {
                *ha += crate::kernels::dot(&cur[a * w..a * w + nx], &b[o..o + nx]);
            }
            for a in 0..B {
                for bb in a..B {
                    g[a][bb] += tx[f] * cur[a * w] * cur[bb * w];
                }
            }
            te[..nx].copy_from_slice(&tx[f + 1..f + nx + 1]);
            let hi: [&[f64]; B] = std::array::from_fn(|a| &cur[a * w + 1..a * w + 1 + n]);
            let lo: [&[f64]; B] = std::array::from_fn(|a| &cur[a * w..a * w + n]);
            add_faces(&mut g, &te[..n], hi, lo);
        } else {
            cur.fill(0.0);
        }
        ts[..nx].copy_from_slice(&ty[o..o + nx]);
        let hi: [&[f64]; B] = std::array::from_fn(|a| &cur[a * w..a * w + n]);
        let lo: [&[f64]; B] = std::array::from_fn(|a| &prev[a * w..a * w + n]);
        add_faces(&mut g, &ts[..n], hi, lo);
        std::mem::swap(&mut cur, &mut prev);
    }
    for a in 0..B {
        for bb in 0..a {
            g[a][bb] = g[bb][a];
        }
    }
    (g, h)
}

/// G += sum_i t_i d_i d_i^T with the jumps d_i = hi_i - lo_i of the four basis rows (the upper
/// triangle; `t.len()` a multiple of 4), four faces per lane, the ten sums written out so that
/// they stay in registers (nested array closures keep them on the stack).
fn add_faces(g: &mut [[f64; B]; B], t: &[f64], hi: [&[f64]; B], lo: [&[f64]; B]) {
    let n = t.len();
    fn c(s: &[f64], n: usize) -> std::slice::ChunksExact<'_, f64> {
        s[..n].chunks_exact(4)
    }
    let mut acc = [[0.0f64; 4]; 10];
    let rows = c(t, n)
        .zip(c(hi[0], n).zip(c(lo[0], n)))
        .zip(c(hi[1], n).zip(c(lo[1], n)))
        .zip(c(hi[2], n).zip(c(lo[2], n)))
        .zip(c(hi[3], n).zip(c(lo[3], n)));
    for ((((tc, (h0, l0)), (h1, l1)), (h2, l2)), (h3, l3)) in rows {
        for l in 0..4 {
            let (d0, d1, d2, d3) = (h0[l] - l0[l], h1[l] - l1[l], h2[l] - l2[l], h3[l] - l3[l]);
            let (s0, s1, s2, s3) = (tc[l] * d0, tc[l] * d1, tc[l] * d2, tc[l] * d3);
            acc[0][l] += s0 * d0;
            acc[1][l] += s0 * d1;
            acc[2][l] += s0 * d2;
            acc[3][l] += s0 * d3;
            acc[4][l] += s1 * d1;
            acc[5][l] += s1 * d2;
            acc[6][l] += s1 * d3;
            acc[7][l] += s2 * d2;
            acc[8][l] += s2 * d3;
            acc[9][l] += s3 * d3;
        }
    }
    let mut k = 0;
    for a in 0..B {
        for gb in &mut g[a][a..] {
            *gb += acc[k].iter().sum::<f64>();
            k += 1;
        }
    }
}

/// Solves G c = h (G symmetric positive semidefinite) by Cholesky of the unit-diagonal scaling
/// of G, dropping each direction whose pivot falls below 1e-12 (nearly dependent on the ones
/// before it: two solutions equal to round-off); their coefficients stay 0. None if G has a
/// non-positive or non-finite diagonal entry in the first direction or the result is not finite.
fn solve_dropping(g: &[[f64; B]; B], h: &[f64; B]) -> Option<[f64; B]> {
    let s: [f64; B] = std::array::from_fn(|a| {
        if g[a][a] > 0.0 && g[a][a].is_finite() {
            1.0 / g[a][a].sqrt()
        } else {
            0.0
        }
    });
    if s[0] == 0.0 {
        return None;
    }
    let mut l = [[0.0; B]; B];
    let mut keep = [false; B];
    for j in 0..B {
        if s[j] == 0.0 {
            continue;
        }
        let mut d = g[j][j] * s[j] * s[j];
        for k in 0..j {
            d -= l[j][k] * l[j][k];
        }
        if !(d > 1e-12) {
            continue;
        }
        keep[j] = true;
        l[j][j] = d.sqrt();
        for i in j + 1..B {
            let mut v = g[i][j] * s[i] * s[j];
            for k in 0..j {
                v -= l[i][k] * l[j][k];
            }
            l[i][j] = v / l[j][j];
        }
    }
    // Dropped directions have zero rows and columns in L: skipping them solves the kept block.
    let mut y = [0.0; B];
    for i in (0..B).filter(|&i| keep[i]) {
        let mut v = h[i] * s[i];
        for k in 0..i {
            v -= l[i][k] * y[k];
        }
        y[i] = v / l[i][i];
    }
    let mut c = [0.0; B];
    for i in (0..B).rev().filter(|&i| keep[i]) {
        let mut v = y[i];
        for k in i + 1..B {
            v -= l[k][i] * c[k];
        }
        c[i] = v / l[i][i];
    }
    let c: [f64; B] = std::array::from_fn(|a| c[a] * s[a]);
    c.iter().all(|v| v.is_finite()).then_some(c)
}

#[cfg(test)]
mod tests {
    use super::Guess;
    use crate::grid::Grid;
    use crate::linsolve::{CsrMatrix, FivePoint};

    /// A five-point system on 13 x 7 cells with transmissibilities spread over six decades
    /// (a packed band's contrast), nonzero on every boundary face (each acts as a Dirichlet
    /// face of the deviation, as the outlet does), and a pseudo-random right-hand side.
    fn system() -> (usize, usize, Vec<f64>, Vec<f64>) {
        let (nx, ny) = (13, 7);
        let mut seed = 12345u64;
        let mut rnd = move || {
            seed = seed
                .wrapping_mul(6364136223846793005)
                .wrapping_add(1442695040888963407);
            (seed >> 11) as f64 / (1u64 << 53) as f64
        };
        let tx = (0..(nx + 1) * ny)
            .map(|_| 10f64.powf(-6.0 * rnd()))
            .collect();
        let ty = (0..nx * (ny + 1))
            .map(|_| 10f64.powf(-6.0 * rnd()))
            .collect();
        (nx, ny, tx, ty)
    }

    fn matrix(nx: usize, ny: usize, tx: &[f64], ty: &[f64]) -> CsrMatrix {
        let g = Grid::new(nx, ny, 1.0);
        let mut a = CsrMatrix::from_rows(&g.five_point_rows());
        FivePoint { nx, ny, tx, ty }.fill(&mut a);
        a
    }

    /// ||x - y||_A^2.
    fn energy(a: &CsrMatrix, x: &[f64], y: &[f64]) -> f64 {
        let d: Vec<f64> = x.iter().zip(y).map(|(x, y)| x - y).collect();
        let mut ad = vec![0.0; d.len()];
        a.spmv(&d, &mut ad);
        d.iter().zip(&ad).map(|(d, q)| d * q).sum()
    }

    /// History u_k = x* + s_k z at times k, fed to two guesses as solves would.
    fn history(n: usize, s: &[f64], z: &[f64], xs: &[f64]) -> (Guess, Guess, Vec<f64>) {
        let (mut proj, mut poly) = (Guess::new(3, n), Guess::new(3, n));
        let u = |k: usize| -> Vec<f64> { xs.iter().zip(z).map(|(x, z)| x + s[k] * z).collect() };
        let mut p = u(0);
        let mut q = p.clone();
        for k in 0..s.len() - 1 {
            poly.extrapolate(k as f64, &mut q);
            proj.extrapolate(k as f64, &mut p);
            p = u(k + 1);
            q.clone_from(&p);
        }
        (proj, poly, p)
    }

    /// The solution lies in the span of two stored solutions (x* + s z for two s): the
    /// projection recovers it to round-off (its Gram matrix, from face jumps, is V^T A V and
    /// its right-hand side V^T b), while the cubic extrapolation of the same history misses
    /// it by its error in s, and is never better in the energy norm.
    #[test]
    fn projection_recovers_a_solution_in_the_span_of_the_history() {
        let (nx, ny, tx, ty) = system();
        let n = nx * ny;
        let a = matrix(nx, ny, &tx, &ty);
        let xs: Vec<f64> = (0..n)
            .map(|k| ((k * 7919) % 101) as f64 / 10.0 - 3.0)
            .collect();
        let z: Vec<f64> = (0..n).map(|k| ((k * 104729) % 89) as f64 / 89.0).collect();
        let mut b = vec![0.0; n];
        a.spmv(&xs, &mut b);
        let fp = FivePoint {
            nx,
            ny,
            tx: &tx,
            ty: &ty,
        };
        // Not a cubic in time: the polynomial cannot hit s = 0 at t = 4.
        let (mut proj, mut poly, mut p) = history(n, &[0.9, -0.4, 0.7, 0.2, 0.5], &z, &xs);
        let mut q = p.clone();
        poly.extrapolate(4.0, &mut q);
        proj.project(4.0, &fp, &b, &mut p);
        let scale = energy(&a, &xs, &vec![0.0; n]);
        let (e_proj, e_poly) = (energy(&a, &p, &xs) / scale, energy(&a, &q, &xs) / scale);
        assert!(
            e_proj < 1e-20,
            "projection: relative energy error {e_proj:e}"
        );
        assert!(e_poly > 1e-4, "polynomial: {e_poly:e}");
        // Both guesses stored the same solution and advanced the same way.
        assert_eq!(proj.older, poly.older);
        assert_eq!(proj.times, poly.times);
    }

    /// A history that does not contain the solution (each solve off in its own random
    /// direction): the projected guess is at least as close in the energy norm as the
    /// polynomial one (round-off allowed: 1e-12 of it), over several histories.
    #[test]
    fn projection_is_never_worse_than_the_polynomial() {
        let (nx, ny, tx, ty) = system();
        let n = nx * ny;
        let a = matrix(nx, ny, &tx, &ty);
        let fp = FivePoint {
            nx,
            ny,
            tx: &tx,
            ty: &ty,
        };
        let xs: Vec<f64> = (0..n).map(|k| (k as f64 * 0.37).sin()).collect();
        let mut b = vec![0.0; n];
        a.spmv(&xs, &mut b);
        for trial in 0..5 {
            let (mut proj, mut poly) = (Guess::new(3, n), Guess::new(3, n));
            let mut p = vec![0.0; n];
            for k in 0..6 {
                // A solution drifting in time plus noise of its own.
                for (i, v) in p.iter_mut().enumerate() {
                    let noise = ((i * 31 + k * 17 + trial * 7) % 23) as f64 / 23.0 - 0.5;
                    *v = xs[i] * (1.0 + 0.1 * k as f64) + 0.05 * noise;
                }
                let mut q = p.clone();
                poly.extrapolate(k as f64, &mut q);
                if k < 5 {
                    proj.extrapolate(k as f64, &mut p);
                } else {
                    proj.project(k as f64, &fp, &b, &mut p);
                    let (e_proj, e_poly) = (energy(&a, &p, &xs), energy(&a, &q, &xs));
                    assert!(
                        e_proj <= e_poly * (1.0 + 1e-12),
                        "trial {trial}: {e_proj:e} > {e_poly:e}"
                    );
                    assert!(e_proj < 0.5 * e_poly, "trial {trial}: no gain, {e_proj:e}");
                }
            }
        }
    }

    /// Before any solution is stored, the projection leaves the guess alone (as the
    /// polynomial does).
    #[test]
    fn projection_without_history_keeps_the_guess() {
        let (nx, ny, tx, ty) = system();
        let fp = FivePoint {
            nx,
            ny,
            tx: &tx,
            ty: &ty,
        };
        let b = vec![1.0; nx * ny];
        let mut g = Guess::new(3, nx * ny);
        let mut p = vec![2.0; nx * ny];
        g.project(0.0, &fp, &b, &mut p);
        assert!(p.iter().all(|v| *v == 2.0));
    }

    /// A cubic in time is extrapolated exactly (to round-off) from four solves at uneven times,
    /// and lower degrees are used while fewer solves lie behind.
    #[test]
    fn guess_extrapolates_polynomials_exactly() {
        let f = |t: f64, i: usize| 1.0 + i as f64 - 0.5 * t + 0.25 * t * t - 0.125 * t * t * t;
        let times = [0.0, 0.3, 0.5, 1.1, 1.2, 1.7];
        let mut g = Guess::new(3, 2);
        let mut p = vec![0.0; 2];
        for (s, &t) in times.iter().enumerate() {
            let before = p.clone();
            g.extrapolate(t, &mut p);
            if s == 0 {
                // Nothing solved yet: the guess is left alone.
                assert_eq!(p, before);
            } else if s >= 4 {
                for (i, v) in p.iter().enumerate() {
                    let exact = f(t, i);
                    assert!(
                        (v - exact).abs() < 1e-13 * exact.abs().max(1.0),
                        "{s}: {v} {exact}"
                    );
                }
            } else if s == 2 {
                // Degree 1 < 3: not exact for the cubic, but exact for the line through the
                // last two.
                let (t0, t1) = (times[0], times[1]);
                let lin = |i| f(t1, i) + (f(t1, i) - f(t0, i)) * (t - t1) / (t1 - t0);
                assert!((p[0] - lin(0)).abs() < 1e-14 && (p[1] - lin(1)).abs() < 1e-14);
            }
            // The "solve": the exact solution at t.
            for (i, v) in p.iter_mut().enumerate() {
                *v = f(t, i);
            }
        }
    }

    /// Degree 0 keeps the last solution; a repeated time lowers the degree instead of dividing
    /// by zero.
    #[test]
    fn guess_degree_zero_and_repeated_times() {
        let mut g = Guess::new(0, 1);
        let mut p = vec![3.0];
        g.extrapolate(0.0, &mut p);
        g.extrapolate(1.0, &mut p);
        assert_eq!(p, [3.0]);
        let mut g = Guess::new(2, 1);
        let mut p = vec![1.0];
        g.extrapolate(0.0, &mut p);
        p[0] = 2.0;
        g.extrapolate(1.0, &mut p);
        // A second solve at t = 1: the points (0, 1) and (1, 2) give the guess 2 at t = 1.
        p[0] = 2.0;
        g.extrapolate(1.0, &mut p);
        assert!(p[0].is_finite() && (p[0] - 2.0).abs() < 1e-15, "{}", p[0]);
    }
}
