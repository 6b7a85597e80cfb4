//! Geometric multigrid preconditioner for the five-point pressure matrix: 2 x 2 cell aggregation,
//! Galerkin coarse operators A_c = P^T A P (so the 1e6 mobility contrast of packed bands is
//! carried to every level by the operator itself, not by interpolated coefficients), red-black
//! Gauss-Seidel smoothing (red then black before, black then red after the coarse correction: the
//! two smoothers are adjoint, so the V-cycle is a symmetric preconditioner usable with CG), and an
//! exact banded Cholesky solve on the coarsest level. Piecewise-constant prolongation
//! under-corrects smooth errors, so the coarse correction is scaled by an over-correction factor
//! (Vanek's remedy for plain aggregation; symmetric, so the cycle stays a valid CG
//! preconditioner).
//!
//! With piecewise-constant P the Galerkin product of a five-point operator is again five-point, so
//! every level is stored as three diagonals (centre, east, north) instead of compressed rows: no
//! index arrays and unit-stride, vectorised loops. Red-black ordering (rather than lexicographic)
//! removes the serial dependence along a row, which made a lexicographic sweep latency-bound
//! (one fused multiply-add per cell in sequence).

use serde::{Deserialize, Serialize};

use super::{CsrMatrix, Preconditioner, PreconditionerSpec};
use crate::registry::Kind;

/// Geometric multigrid V-cycle (see the module docs).
#[derive(Debug, Clone, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Multigrid {
    /// Stop coarsening below this many unknowns (solved exactly).
    #[serde(default = "default_coarse")]
    pub coarsest: usize,
    /// Gauss-Seidel sweeps before and after the coarse correction.
    #[serde(default = "default_sweeps")]
    pub sweeps: usize,
    /// Scaling of the coarse correction, in (0, 2); 1.8 measured best on the paper's scenes.
    #[serde(default = "default_over")]
    pub overcorrection: f64,
    /// Coarse cycles per level: 1 = V-cycle, 2 = W-cycle.
    #[serde(default = "default_cycle_index")]
    pub cycle_index: usize,
}

fn default_cycle_index() -> usize {
    1
}

fn default_over() -> f64 {
    1.8
}

fn default_coarse() -> usize {
    400
}
fn default_sweeps() -> usize {
    2
}

impl Default for Multigrid {
    fn default() -> Self {
        Self {
            coarsest: default_coarse(),
            sweeps: default_sweeps(),
            overcorrection: default_over(),
            cycle_index: default_cycle_index(),
        }
    }
}

/// A five-point symmetric operator on an nx x ny grid (x fastest): `d` the diagonal, `e[k]` the
/// coupling of k and k + 1 (zero in the last column), `n[k]` that of k and k + nx (zero in the
/// top row).
#[derive(Debug, Clone)]
struct Stencil<T = f64> {
    nx: usize,
    ny: usize,
    d: Vec<T>,
    e: Vec<T>,
    n: Vec<T>,
}

/// f64 for the operator and the Galerkin sums, f32 for what the cycle streams through.
trait Real:
    Copy
    + Default
    + std::ops::Add<Output = Self>
    + std::ops::Sub<Output = Self>
    + std::ops::Mul<Output = Self>
    + std::ops::SubAssign
{
}
impl Real for f64 {}
impl Real for f32 {}

impl<T: Real> Stencil<T> {
    fn zeros(nx: usize, ny: usize) -> Self {
        let len = nx * ny;
        Self {
            nx,
            ny,
            d: vec![T::default(); len],
            e: vec![T::default(); len],
            n: vec![T::default(); len],
        }
    }

    fn len(&self) -> usize {
        self.nx * self.ny
    }

    /// Row j of A x into `out`: the row's own couplings, then those to the rows below and above.
    fn row_product(&self, j: usize, x: &[T], out: &mut [T]) {
        let (nx, ny) = (self.nx, self.ny);
        let o = j * nx;
        let xr = &x[o..o + nx];
        let (d, e) = (&self.d[o..o + nx], &self.e[o..o + nx]);
        out[0] = d[0] * xr[0];
        for i in 1..nx {
            out[i] = d[i] * xr[i] + e[i - 1] * xr[i - 1];
        }
        for i in 0..nx - 1 {
            out[i] = out[i] + e[i] * xr[i + 1];
        }
        if j > 0 {
            let (xs, ns) = (&x[o - nx..o], &self.n[o - nx..o]);
            for i in 0..nx {
                out[i] = out[i] + ns[i] * xs[i];
            }
        }
        if j + 1 < ny {
            let (xs, ns) = (&x[o + nx..o + 2 * nx], &self.n[o..o + nx]);
            for i in 0..nx {
                out[i] = out[i] + ns[i] * xs[i];
            }
        }
    }

    /// y = A x.
    fn product(&self, x: &[T], y: &mut [T]) {
        let nx = self.nx;
        for j in 0..self.ny {
            self.row_product(j, x, &mut y[j * nx..(j + 1) * nx]);
        }
    }

    /// r = b - A x.
    fn residual(&self, b: &[T], x: &[T], r: &mut [T]) {
        let nx = self.nx;
        for j in 0..self.ny {
            let rr = &mut r[j * nx..(j + 1) * nx];
            self.row_product(j, x, rr);
            for (ri, bi) in rr.iter_mut().zip(&b[j * nx..(j + 1) * nx]) {
                *ri = *bi - *ri;
            }
        }
    }
}

impl Stencil<f64> {
    /// The Galerkin operator of 2 x 2 aggregation (cells (2I, 2J) .. (2I + 1, 2J + 1)).
    fn coarsen_into(&self, c: &mut Stencil) {
        let (nx, ny, cx) = (self.nx, self.ny, c.nx);
        c.d.fill(0.0);
        c.e.fill(0.0);
        c.n.fill(0.0);
        for j in 0..ny {
            for i in 0..nx {
                let k = j * nx + i;
                let ci = (j / 2) * cx + i / 2;
                c.d[ci] += self.d[k];
                if i + 1 < nx {
                    // Inside the aggregate the coupling enters the coarse diagonal twice (A is
                    // symmetric); across it, the coarse east coupling.
                    if i % 2 == 0 {
                        c.d[ci] += 2.0 * self.e[k];
                    } else {
                        c.e[ci] += self.e[k];
                    }
                }
                if j + 1 < ny {
                    if j % 2 == 0 {
                        c.d[ci] += 2.0 * self.n[k];
                    } else {
                        c.n[ci] += self.n[k];
                    }
                }
            }
        }
    }
}

/// A validated five-point CSR pattern: every row holds exactly its existing neighbours, in
/// column order south (k - nx), west (k - 1), centre, east (k + 1), north (k + nx).
struct CsrMap {
    nx: usize,
    ny: usize,
}

impl CsrMap {
    /// Checks that `a` has the five-point pattern of an nx x ny grid.
    fn new(a: &CsrMatrix, nx: usize) -> Result<Self, String> {
        let ny = a.n / nx;
        for k in 0..a.n {
            let (i, j) = (k % nx, k / nx);
            let mut want = Vec::with_capacity(5);
            if j > 0 {
                want.push(k - nx);
            }
            if i > 0 {
                want.push(k - 1);
            }
            want.push(k);
            if i + 1 < nx {
                want.push(k + 1);
            }
            if j + 1 < ny {
                want.push(k + nx);
            }
            if a.col_idx[a.row_ptr[k]..a.row_ptr[k + 1]] != want[..] {
                return Err(String::new());
            }
        }
        Ok(CsrMap { nx, ny })
    }

    /// Reads the values of `a` (the validated pattern) into `s`, row by row in storage order;
    /// errors if `a` is not symmetric.
    fn load(&self, a: &CsrMatrix, s: &mut Stencil) -> Result<(), String> {
        let (nx, ny, v) = (self.nx, self.ny, &a.vals);
        let asym = |k: usize, other: usize, x: f64, y: f64| {
            format!(
                "multigrid needs a symmetric matrix: A[{k},{other}] = {x} but A[{other},{k}] = {y}"
            )
        };
        let close = |x: f64, y: f64| (x - y).abs() <= 1e-12 * x.abs().max(y.abs());
        for j in 0..ny {
            for i in 0..nx {
                let k = j * nx + i;
                let mut p = a.row_ptr[k];
                if j > 0 {
                    if !close(v[p], s.n[k - nx]) {
                        return Err(asym(k - nx, k, s.n[k - nx], v[p]));
                    }
                    p += 1;
                }
                if i > 0 {
                    if !close(v[p], s.e[k - 1]) {
                        return Err(asym(k - 1, k, s.e[k - 1], v[p]));
                    }
                    p += 1;
                }
                s.d[k] = v[p];
                p += 1;
                s.e[k] = if i + 1 < nx {
                    p += 1;
                    v[p - 1]
                } else {
                    0.0
                };
                s.n[k] = if j + 1 < ny { v[p] } else { 0.0 };
            }
        }
        Ok(())
    }
}

/// Banded Cholesky factor (bandwidth nx, lexicographic order) of the coarsest operator.
struct Banded {
    n: usize,
    bw: usize,
    /// Row k holds L[k][k - bw ..= k] at l[k * (bw + 1) ..].
    l: Vec<f64>,
}

impl Banded {
    fn new(n: usize, bw: usize) -> Self {
        Self {
            n,
            bw,
            l: vec![0.0; n * (bw + 1)],
        }
    }

    /// L[k][j] for j in [k - bw, k].
    fn at(&self, k: usize, j: usize) -> usize {
        k * (self.bw + 1) + (j + self.bw - k)
    }

    fn factor(&mut self, s: &Stencil) -> Result<(), String> {
        let (n, bw) = (self.n, self.bw);
        self.l.fill(0.0);
        for k in 0..n {
            let d = self.at(k, k);
            self.l[d] = s.d[k];
            if k >= 1 && (k % s.nx) != 0 {
                let p = self.at(k, k - 1);
                self.l[p] = s.e[k - 1];
            }
            if k >= s.nx {
                let p = self.at(k, k - s.nx);
                self.l[p] = s.n[k - s.nx];
            }
        }
        for k in 0..n {
            let lo = k.saturating_sub(bw);
            for j in lo..=k {
                let jlo = j.saturating_sub(bw).max(lo);
                let mut sum = self.l[self.at(k, j)];
                for m in jlo..j {
                    sum -= self.l[self.at(k, m)] * self.l[self.at(j, m)];
                }
                let p = self.at(k, j);
                if j == k {
                    if !(sum > 0.0) {
                        return Err(format!(
                            "multigrid: the coarsest operator is not positive definite (pivot {k}: {sum})"
                        ));
                    }
                    self.l[p] = sum.sqrt();
                } else {
                    self.l[p] = sum / self.l[self.at(j, j)];
                }
            }
        }
        Ok(())
    }

    fn solve(&self, b: &[f64], x: &mut [f64]) {
        let (n, bw) = (self.n, self.bw);
        for k in 0..n {
            let mut s = b[k];
            for m in k.saturating_sub(bw)..k {
                s -= self.l[self.at(k, m)] * x[m];
            }
            x[k] = s / self.l[self.at(k, k)];
        }
        for k in (0..n).rev() {
            let mut s = x[k];
            for m in k + 1..(k + bw + 1).min(n) {
                s -= self.l[self.at(m, k)] * x[m];
            }
            x[k] = s / self.l[self.at(k, k)];
        }
    }
}

struct Level {
    /// The operator in f64: the Galerkin sums are formed from it (its rows sum to zero inside
    /// the channel, so they cancel), and on the finest level it is the matrix itself.
    a64: Stencil,
    /// Its f32 copy, which the cycle streams through (half the bytes of the f64 one).
    a: Stencil<f32>,
    inv_d: Vec<f32>,
    x: Vec<f32>,
    b: Vec<f32>,
    r: Vec<f32>,
    /// The W-cycle's running coarse solution.
    acc: Vec<f32>,
    /// One grid row of partial sums, and one of zeros (the neighbours beyond a wall).
    t: Vec<f32>,
    zeros: Vec<f32>,
}

impl Level {
    fn new(nx: usize, ny: usize) -> Self {
        let len = nx * ny;
        Self {
            a64: Stencil::zeros(nx, ny),
            a: Stencil::zeros(nx, ny),
            inv_d: vec![0.0; len],
            x: vec![0.0; len],
            b: vec![0.0; len],
            r: vec![0.0; len],
            acc: vec![0.0; len],
            t: vec![0.0; nx],
            zeros: vec![0.0; nx],
        }
    }

    /// Rounds the operator to f32 so that it stays (weakly) diagonally dominant: the diagonal is
    /// the sum of the rounded couplings' magnitudes plus the f64 excess d - sum |couplings|,
    /// rounded up. A rounded diagonal alone could fall below the couplings in the rows that sum to
    /// zero and make the smoothed operator indefinite.
    fn refresh(&mut self, l: usize) -> Result<(), String> {
        let (nx, ny, s) = (self.a64.nx, self.a64.ny, &self.a64);
        for k in 0..s.len() {
            self.a.e[k] = s.e[k] as f32;
            self.a.n[k] = s.n[k] as f32;
        }
        for j in 0..ny {
            for i in 0..nx {
                let k = j * nx + i;
                let d = s.d[k];
                if !(d > 0.0) {
                    return Err(format!("multigrid level {l}: diagonal {k} is {d}, not > 0"));
                }
                let mut off64 = s.e[k].abs() + s.n[k].abs();
                let mut off32 = f64::from(self.a.e[k].abs()) + f64::from(self.a.n[k].abs());
                if i > 0 {
                    off64 += s.e[k - 1].abs();
                    off32 += f64::from(self.a.e[k - 1].abs());
                }
                if j > 0 {
                    off64 += s.n[k - nx].abs();
                    off32 += f64::from(self.a.n[k - nx].abs());
                }
                let d32 = ((off32 + (d - off64).max(0.0)) as f32).next_up();
                self.a.d[k] = d32;
                self.inv_d[k] = 1.0 / d32;
            }
        }
        Ok(())
    }

    /// Updates the cells of one colour ((i + j) % 2 == colour) of row j from their neighbours,
    /// all of the other colour: the whole row is computed with unit stride (vectorised) and only
    /// that colour is stored. `zero_start`: x = 0 so far, the neighbours contribute nothing.
    fn colour_row(&mut self, j: usize, colour: usize, zero_start: bool) {
        let (nx, ny) = (self.a.nx, self.a.ny);
        let (a, x, b, t, z) = (&self.a, &mut self.x, &self.b, &mut self.t, &self.zeros);
        let o = j * nx;
        let (br, inv) = (&b[o..o + nx], &self.inv_d[o..o + nx]);
        let first = (j + colour) % 2;
        if zero_start {
            for i in (first..nx).step_by(2) {
                x[o + i] = br[i] * inv[i];
            }
            return;
        }
        let (xb, nb) = if j > 0 {
            (&x[o - nx..o], &a.n[o - nx..o])
        } else {
            (&z[..], &z[..])
        };
        let (xa, na) = if j + 1 < ny {
            (&x[o + nx..o + 2 * nx], &a.n[o..o + nx])
        } else {
            (&z[..], &z[..])
        };
        for i in 0..nx {
            t[i] = br[i] - nb[i] * xb[i] - na[i] * xa[i];
        }
        let (xr, e) = (&x[o..o + nx], &a.e[o..o + nx]);
        if nx > 1 {
            t[0] -= e[0] * xr[1];
            t[nx - 1] -= e[nx - 2] * xr[nx - 2];
            let (tm, em) = (&mut t[1..nx - 1], &e[..nx - 2]);
            let (ec, xw, xe) = (&e[1..nx - 1], &xr[..nx - 2], &xr[2..]);
            for i in 0..nx - 2 {
                tm[i] -= em[i] * xw[i] + ec[i] * xe[i];
            }
        }
        // A select over the whole row vectorises; a stride-2 store does not.
        let xr = &mut x[o..o + nx];
        for i in 0..nx {
            let v = t[i] * inv[i];
            xr[i] = if (i & 1) == first { v } else { xr[i] };
        }
    }

    /// One red-black Gauss-Seidel sweep, `first` colour first. The second colour of row j - 1
    /// only needs the first colour of rows j - 2 .. j, so both colours are done in one pass over
    /// the rows (the three rows in use stay in cache).
    fn sweep(&mut self, first: usize, zero_start: bool) {
        let ny = self.a.ny;
        for j in 0..ny {
            self.colour_row(j, first, zero_start);
            if j > 0 {
                self.colour_row(j - 1, 1 - first, false);
            }
        }
        self.colour_row(ny - 1, 1 - first, false);
    }
}

struct MgPc {
    overcorrection: f64,
    map: CsrMap,
    levels: Vec<Level>,
    coarse: Banded,
    /// f64 right-hand side and solution of the coarsest solve.
    cb: Vec<f64>,
    cx: Vec<f64>,
    sweeps: usize,
    cycle_index: usize,
}

/// nx of a five-point matrix on an nx x ny grid numbered x fastest (row 0 = [0, 1, nx]).
fn infer_nx(a: &CsrMatrix) -> Option<usize> {
    if a.n == 0 {
        return None;
    }
    let r0 = &a.col_idx[a.row_ptr[0]..a.row_ptr[1]];
    let nx = match r0 {
        [0, 1, nx] => *nx,
        [0, 1] => a.n,
        [0, nx] => 1.max(*nx),
        [0] => 1,
        _ => return None,
    };
    (nx > 0 && a.n % nx == 0).then_some(nx)
}

impl MgPc {
    fn cycle(&mut self, l: usize) {
        if l == self.levels.len() - 1 {
            let lv = &mut self.levels[l];
            for (c, b) in self.cb.iter_mut().zip(&lv.b) {
                *c = f64::from(*b);
            }
            self.coarse.solve(&self.cb, &mut self.cx);
            for (x, c) in lv.x.iter_mut().zip(&self.cx) {
                *x = *c as f32;
            }
            return;
        }
        {
            let lv = &mut self.levels[l];
            lv.x.fill(0.0);
            // Red then black before, black then red after: the two smoothers are adjoint, so
            // the cycle is symmetric.
            for s in 0..self.sweeps {
                lv.sweep(0, s == 0);
            }
            lv.a.residual(&lv.b, &lv.x, &mut lv.r);
        }
        let (fine, coarse) = self.levels.split_at_mut(l + 1);
        let (f, c) = (&fine[l], &mut coarse[0]);
        restrict(f.a.nx, f.a.ny, c.a.nx, &f.r, &mut c.b);
        self.cycle(l + 1);
        // W-cycle (cycle_index 2): further coarse cycles on the coarse residual equation. Two
        // steps of a symmetric iteration from zero are again a symmetric operator.
        if l + 2 < self.levels.len() {
            for _ in 1..self.cycle_index {
                let c = &mut self.levels[l + 1];
                c.acc.copy_from_slice(&c.x);
                c.a.residual(&c.b, &c.acc, &mut c.r);
                std::mem::swap(&mut c.b, &mut c.r);
                self.cycle(l + 1);
                let c = &mut self.levels[l + 1];
                std::mem::swap(&mut c.b, &mut c.r);
                for (x, a) in c.x.iter_mut().zip(&c.acc) {
                    *x += a;
                }
            }
        }
        let (fine, coarse) = self.levels.split_at_mut(l + 1);
        let (f, c) = (&mut fine[l], &coarse[0]);
        let w = self.overcorrection as f32;
        let (nx, cx) = (f.a.nx, c.a.nx);
        for j in 0..f.a.ny {
            let xc = &c.x[(j / 2) * cx..(j / 2) * cx + cx];
            let xr = &mut f.x[j * nx..(j + 1) * nx];
            for (i, x) in xr.iter_mut().enumerate() {
                *x += w * xc[i / 2];
            }
        }
        for _ in 0..self.sweeps {
            f.sweep(1, false);
        }
    }
}

/// b_c = P^T r: the sum over each 2 x 2 aggregate.
fn restrict(nx: usize, ny: usize, cx: usize, r: &[f32], bc: &mut [f32]) {
    bc.fill(0.0);
    for j in 0..ny {
        let row = &r[j * nx..(j + 1) * nx];
        let out = &mut bc[(j / 2) * cx..(j / 2) * cx + cx];
        for (i, v) in row.iter().enumerate() {
            out[i / 2] += v;
        }
    }
}

impl Preconditioner for MgPc {
    fn setup(&mut self, a: &CsrMatrix) -> Result<(), String> {
        self.map.load(a, &mut self.levels[0].a64)?;
        for l in 0..self.levels.len() - 1 {
            let (fine, coarse) = self.levels.split_at_mut(l + 1);
            fine[l].a64.coarsen_into(&mut coarse[0].a64);
        }
        for (l, lv) in self.levels.iter_mut().enumerate() {
            lv.refresh(l)?;
        }
        let last = self.levels.last().ok_or("empty hierarchy")?;
        self.coarse.factor(&last.a64)
    }
    fn apply(&mut self, r: &[f64], z: &mut [f64]) {
        // The cycle runs in f32: a preconditioner only needs a few digits, and the Krylov
        // method, in f64, still converges to its tolerance.
        for (b, r) in self.levels[0].b.iter_mut().zip(r) {
            *b = *r as f32;
        }
        self.cycle(0);
        for (z, x) in z.iter_mut().zip(&self.levels[0].x) {
            *z = f64::from(*x);
        }
    }
    fn apply_operator(&self, x: &[f64], y: &mut [f64]) -> bool {
        self.levels[0].a64.product(x, y);
        true
    }
}

#[typetag::serde(name = "multigrid")]
impl PreconditionerSpec for Multigrid {
    fn label(&self) -> String {
        "multigrid".into()
    }
    fn build(&self, a: &CsrMatrix) -> Result<Box<dyn Preconditioner>, String> {
        if !(self.overcorrection > 0.0 && self.overcorrection < 2.0)
            || self.sweeps == 0
            || !(1..=2).contains(&self.cycle_index)
        {
            return Err(format!(
                "multigrid: overcorrection must be in (0, 2), sweeps >= 1 and cycle_index 1 or 2, got {}, {} and {}",
                self.overcorrection, self.sweeps, self.cycle_index
            ));
        }
        let shape = "multigrid needs the five-point matrix of an nx x ny grid";
        let nx = infer_nx(a).ok_or(shape)?;
        let map = CsrMap::new(a, nx).map_err(|_| shape.to_string())?;
        let (mut nx, mut ny) = (nx, a.n / nx);
        let mut levels = vec![Level::new(nx, ny)];
        while nx * ny > self.coarsest.max(4) && (nx > 1 || ny > 1) && levels.len() < 30 {
            (nx, ny) = (nx.div_ceil(2), ny.div_ceil(2));
            levels.push(Level::new(nx, ny));
        }
        let coarse = Banded::new(nx * ny, nx);
        Ok(Box::new(MgPc {
            overcorrection: self.overcorrection,
            map,
            levels,
            coarse,
            cb: vec![0.0; nx * ny],
            cx: vec![0.0; nx * ny],
            cycle_index: self.cycle_index,
            sweeps: self.sweeps,
        }))
    }
}

crate::register_closure!(
    Kind::Preconditioner,
    dyn PreconditionerSpec,
    Multigrid,
    "multigrid",
    "geometric V-cycle: 2x2 aggregation, Galerkin coarse operators, red-black Gauss-Seidel",
    [
        (
            "coarsest",
            "unknowns of the coarsest level (solved exactly)"
        ),
        ("sweeps", "smoothing sweeps per level"),
        (
            "overcorrection",
            "scaling of the coarse correction, in (0, 2)"
        ),
        (
            "cycle_index",
            "coarse cycles per level: 1 = V-cycle, 2 = W-cycle"
        )
    ]
);

#[cfg(test)]
mod tests {
    use super::*;

    /// A random-coefficient five-point SPD stencil, its CSR form, and a check that coarsening the
    /// stencil equals P^T A P computed entry by entry.
    #[test]
    fn galerkin_and_coarse_solve() {
        let (nx, ny) = (7, 5);
        let mut s = Stencil::zeros(nx, ny);
        let mut seed = 1u64;
        let mut rnd = || {
            seed = seed
                .wrapping_mul(6364136223846793005)
                .wrapping_add(1442695040888963407);
            ((seed >> 11) as f64) / ((1u64 << 53) as f64)
        };
        for k in 0..nx * ny {
            if k % nx + 1 < nx {
                s.e[k] = -(0.1 + rnd());
            }
            if k / nx + 1 < ny {
                s.n[k] = -(0.1 + rnd());
            }
        }
        for k in 0..nx * ny {
            let mut d = 0.5 - s.e[k] - s.n[k];
            if k % nx > 0 {
                d -= s.e[k - 1];
            }
            if k >= nx {
                d -= s.n[k - nx];
            }
            s.d[k] = d;
        }
        let dense = |s: &Stencil| {
            let n = s.len();
            let mut m = vec![vec![0.0; n]; n];
            for k in 0..n {
                m[k][k] = s.d[k];
                if k % s.nx + 1 < s.nx {
                    m[k][k + 1] = s.e[k];
                    m[k + 1][k] = s.e[k];
                }
                if k + s.nx < n {
                    m[k][k + s.nx] = s.n[k];
                    m[k + s.nx][k] = s.n[k];
                }
            }
            m
        };
        let (cx, cy) = (nx.div_ceil(2), ny.div_ceil(2));
        let mut c = Stencil::zeros(cx, cy);
        s.coarsen_into(&mut c);
        let (a, ac) = (dense(&s), dense(&c));
        let agg = |k: usize| (k / nx / 2) * cx + (k % nx) / 2;
        let mut ptap = vec![vec![0.0; cx * cy]; cx * cy];
        for i in 0..nx * ny {
            for j in 0..nx * ny {
                ptap[agg(i)][agg(j)] += a[i][j];
            }
        }
        for i in 0..cx * cy {
            for j in 0..cx * cy {
                assert!((ptap[i][j] - ac[i][j]).abs() < 1e-14, "({i},{j})");
            }
        }
        // The banded factor solves the fine operator exactly (to round-off).
        let mut ch = Banded::new(nx * ny, nx);
        ch.factor(&s).unwrap();
        let b: Vec<f64> = (0..nx * ny).map(|k| (k as f64).sin()).collect();
        let mut x = vec![0.0; nx * ny];
        ch.solve(&b, &mut x);
        let mut r = vec![0.0; nx * ny];
        s.residual(&b, &x, &mut r);
        let rn = r.iter().map(|v| v * v).sum::<f64>().sqrt();
        assert!(rn < 1e-13, "{rn}");
    }
}
