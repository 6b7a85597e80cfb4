//! The pressure matrix as solvers see it: compressed rows ([`CsrMatrix`]), the five-point form
//! of face transmissibilities ([`FivePoint`]) from which the integrator assembles it, and the
//! [`SystemMatrix`] a solver is set up with, which holds the five-point form and fills the
//! compressed rows only for a solver that asks for them.

use super::Operator;

/// Symmetric sparse matrix in compressed rows (full storage, sorted columns). Since it is
/// symmetric the same arrays are its compressed columns, which is how faer sees it.
#[derive(Debug, Clone, Default)]
pub struct CsrMatrix {
    /// Dimension.
    pub n: usize,
    /// Row starts, length n + 1.
    pub row_ptr: Vec<usize>,
    /// Column of each stored entry.
    pub col_idx: Vec<usize>,
    /// Value of each stored entry.
    pub vals: Vec<f64>,
    /// Position of the diagonal entry of each row in `vals`.
    pub diag: Vec<usize>,
}

impl CsrMatrix {
    /// Builds the pattern from sorted, duplicate-free column lists per row (values zero).
    pub fn from_rows(rows: &[Vec<usize>]) -> Self {
        let n = rows.len();
        let mut row_ptr = Vec::with_capacity(n + 1);
        let mut col_idx = Vec::new();
        let mut diag = Vec::with_capacity(n);
        row_ptr.push(0);
        for (i, r) in rows.iter().enumerate() {
            for &j in r {
                if j == i {
                    diag.push(col_idx.len());
                }
                col_idx.push(j);
            }
            row_ptr.push(col_idx.len());
        }
        let nnz = col_idx.len();
        Self {
            n,
            row_ptr,
            col_idx,
            vals: vec![0.0; nnz],
            diag,
        }
    }

    /// y = A x.
    pub fn spmv(&self, x: &[f64], y: &mut [f64]) {
        for (i, yi) in y.iter_mut().enumerate().take(self.n) {
            let (lo, hi) = (self.row_ptr[i], self.row_ptr[i + 1]);
            *yi = self.col_idx[lo..hi]
                .iter()
                .zip(&self.vals[lo..hi])
                .map(|(c, v)| v * x[*c])
                .sum();
        }
    }

    /// ||b - A x||_2 / ||b||_2 (or ||b - A x|| if b = 0).
    pub fn relative_residual(&self, b: &[f64], x: &[f64]) -> f64 {
        let (mut r2, mut b2) = (0.0, 0.0);
        for i in 0..self.n {
            let mut s = b[i];
            for k in self.row_ptr[i]..self.row_ptr[i + 1] {
                s -= self.vals[k] * x[self.col_idx[k]];
            }
            r2 += s * s;
            b2 += b[i] * b[i];
        }
        if b2 > 0.0 {
            (r2 / b2).sqrt()
        } else {
            r2.sqrt()
        }
    }

    /// ||A||_inf: the largest absolute row sum.
    pub fn inf_norm(&self) -> f64 {
        (0..self.n)
            .map(|i| {
                self.vals[self.row_ptr[i]..self.row_ptr[i + 1]]
                    .iter()
                    .map(|v| v.abs())
                    .sum::<f64>()
            })
            .fold(0.0, f64::max)
    }

    /// The faer view of the matrix (as compressed columns, valid because it is symmetric).
    pub fn as_faer(&self) -> Result<faer::sparse::SparseColMatRef<'_, usize, f64>, String> {
        let sym = faer::sparse::SymbolicSparseColMatRef::new_checked(
            self.n,
            self.n,
            &self.row_ptr,
            None,
            &self.col_idx,
        );
        Ok(faer::sparse::SparseColMatRef::new(sym, &self.vals))
    }
}

/// A five-point matrix on an nx x ny grid (cells x fastest) given by its face
/// transmissibilities, the form the pressure assembly computes: `tx` on the x-faces
/// ((nx + 1) per row, `Grid::xface` order), `ty` on the y-faces (nx per row, ny + 1 rows,
/// `Grid::yface` order). Row k = j nx + i holds `-ty[south]` at k - nx, `-tx[west]` at k - 1, the
/// sum ts + tw + te + tn (in that order) at k, `-tx[east]` at k + 1 and `-ty[north]` at k + nx; a
/// neighbour outside the grid has no entry, and its face's value (the outlet's Dirichlet
/// half-cell term, 0 on the inlet and the walls) enters the diagonal only. Symmetric by
/// construction.
#[derive(Debug, Clone, Copy)]
pub struct FivePoint<'a> {
    /// Cells along x.
    pub nx: usize,
    /// Cells along y.
    pub ny: usize,
    /// x-face transmissibilities.
    pub tx: &'a [f64],
    /// y-face transmissibilities.
    pub ty: &'a [f64],
}

impl FivePoint<'_> {
    /// Writes the values into `a`, which must have the five-point pattern of the grid
    /// (`Grid::five_point_rows`).
    pub fn fill(&self, a: &mut CsrMatrix) {
        let (nx, ny, tx, ty) = (self.nx, self.ny, self.tx, self.ty);
        let cell = |vals: &mut [f64], i: usize, j: usize| {
            let k = j * nx + i;
            let (fs, fw) = (k, k + j);
            let (ts, tw, te, tn) = (ty[fs], tx[fw], tx[fw + 1], ty[fs + nx]);
            let mut pos = a.row_ptr[k];
            if j > 0 {
                vals[pos] = -ts;
                pos += 1;
            }
            if i > 0 {
                vals[pos] = -tw;
                pos += 1;
            }
            vals[pos] = ts + tw + te + tn;
            pos += 1;
            if i + 1 < nx {
                vals[pos] = -te;
                pos += 1;
            }
            if j + 1 < ny {
                vals[pos] = -tn;
            }
        };
        let mut vals = std::mem::take(&mut a.vals);
        for j in 0..ny {
            cell(&mut vals, 0, j);
            if nx > 2 {
                // Interior cells of a row all hold west, centre and east: fixed-size chunks, no
                // per-entry branches.
                let (south, north) = (usize::from(j > 0), j + 1 < ny);
                let (o, f) = (j * nx, j * (nx + 1));
                let len = 3 + south + usize::from(north);
                let row = &mut vals[a.row_ptr[o + 1]..a.row_ptr[o + nx - 1]];
                let (tw, te) = (&tx[f + 1..f + nx - 1], &tx[f + 2..f + nx]);
                let (ts, tn) = (&ty[o + 1..o + nx - 1], &ty[o + nx + 1..o + 2 * nx - 1]);
                for ((c, (tw, te)), (ts, tn)) in row
                    .chunks_exact_mut(len)
                    .zip(tw.iter().zip(te))
                    .zip(ts.iter().zip(tn))
                {
                    if south == 1 {
                        c[0] = -ts;
                    }
                    c[south] = -tw;
                    c[south + 1] = ts + tw + te + tn;
                    c[south + 2] = -te;
                    if north {
                        c[south + 3] = -tn;
                    }
                }
            }
            if nx > 1 {
                cell(&mut vals, nx - 1, j);
            }
        }
        a.vals = vals;
    }
}

impl Operator for CsrMatrix {
    fn apply(&self, x: &[f64], y: &mut [f64]) {
        self.spmv(x, y);
    }
    fn inf_norm(&self) -> f64 {
        CsrMatrix::inf_norm(self)
    }
}

/// The matrix of one solve: the five-point form on its nx x ny grid (the grid explicit, for a
/// solver that uses the structure: multigrid) and the compressed rows of the same values,
/// filled on the first [`csr`](Self::csr) after the values changed (so a solver that never asks
/// for them costs no fill).
pub struct SystemMatrix<'a> {
    five_point: FivePoint<'a>,
    csr: &'a mut CsrMatrix,
    stale: &'a mut bool,
}

impl<'a> SystemMatrix<'a> {
    /// The matrix `five_point`; `csr` has its pattern (`Grid::five_point_rows`), and `stale`
    /// says whether its values are not yet those of `five_point` (set it when they changed).
    pub fn new(five_point: FivePoint<'a>, csr: &'a mut CsrMatrix, stale: &'a mut bool) -> Self {
        Self {
            five_point,
            csr,
            stale,
        }
    }

    /// The five-point form.
    pub fn five_point(&self) -> &FivePoint<'a> {
        &self.five_point
    }

    /// Dimension.
    pub fn n(&self) -> usize {
        self.five_point.nx * self.five_point.ny
    }

    /// The compressed rows, filled from the five-point form if they are stale.
    pub fn csr(&mut self) -> &CsrMatrix {
        if *self.stale {
            self.five_point.fill(self.csr);
            *self.stale = false;
        }
        self.csr
    }
}

/// A five-point matrix that owns its transmissibilities and compressed rows (captured systems,
/// benchmarks, tests); [`view`](Self::view) is what a solver takes.
#[derive(Debug, Clone)]
pub struct FivePointMatrix {
    /// Cells along x.
    pub nx: usize,
    /// Cells along y.
    pub ny: usize,
    /// x-face transmissibilities ([`FivePoint::tx`]).
    pub tx: Vec<f64>,
    /// y-face transmissibilities ([`FivePoint::ty`]).
    pub ty: Vec<f64>,
    csr: CsrMatrix,
    stale: bool,
}

impl FivePointMatrix {
    /// From face transmissibilities.
    pub fn new(nx: usize, ny: usize, tx: Vec<f64>, ty: Vec<f64>) -> Self {
        let csr = CsrMatrix::from_rows(&crate::grid::five_point_rows(nx, ny));
        Self {
            nx,
            ny,
            tx,
            ty,
            csr,
            stale: true,
        }
    }

    /// The five-point matrix with the values of compressed rows `a` on an nx x ny grid: the
    /// couplings give the interior faces, and what a row's diagonal holds beyond its couplings
    /// is a boundary face's term (the outlet's Dirichlet term in the last column; nowhere else
    /// may a row have one). Errors if `a` is not five-point or not symmetric (to 1e-12 relative).
    pub fn from_csr(a: &CsrMatrix, nx: usize) -> Result<Self, String> {
        if nx == 0 || !a.n.is_multiple_of(nx) {
            return Err(format!("{} unknowns are not a grid with nx = {nx}", a.n));
        }
        let ny = a.n / nx;
        let at = |k: usize, c: usize| -> Option<f64> {
            let cols = &a.col_idx[a.row_ptr[k]..a.row_ptr[k + 1]];
            cols.iter()
                .position(|&j| j == c)
                .map(|p| a.vals[a.row_ptr[k] + p])
        };
        let close = |x: f64, y: f64| (x - y).abs() <= 1e-12 * x.abs().max(y.abs());
        let (mut tx, mut ty) = (vec![0.0; (nx + 1) * ny], vec![0.0; nx * (ny + 1)]);
        for k in 0..a.n {
            let (i, j) = (k % nx, k / nx);
            let want = usize::from(j > 0)
                + usize::from(i > 0)
                + 1
                + usize::from(i + 1 < nx)
                + usize::from(j + 1 < ny);
            if a.row_ptr[k + 1] - a.row_ptr[k] != want {
                return Err(format!(
                    "row {k} is not a five-point row of a {nx} x {ny} grid"
                ));
            }
            for (other, face) in [
                (i + 1 < nx).then(|| (k + 1, (true, j * (nx + 1) + i + 1))),
                (j + 1 < ny).then(|| (k + nx, (false, (j + 1) * nx + i))),
            ]
            .into_iter()
            .flatten()
            {
                let (Some(x), Some(y)) = (at(k, other), at(other, k)) else {
                    return Err(format!("row {k} lacks its neighbour {other}"));
                };
                if !close(x, y) {
                    return Err(format!(
                        "the matrix is not symmetric: A[{k},{other}] = {x} but A[{other},{k}] = {y}"
                    ));
                }
                match face {
                    (true, f) => tx[f] = -x,
                    (false, f) => ty[f] = -x,
                }
            }
        }
        for k in 0..a.n {
            let (i, j) = (k % nx, k / nx);
            let fw = j * (nx + 1) + i;
            let (ts, tw, tn) = (ty[j * nx + i], tx[fw], ty[(j + 1) * nx + i]);
            let te = tx[fw + 1];
            let d = at(k, k).ok_or_else(|| format!("row {k} has no diagonal"))?;
            if i + 1 == nx {
                tx[fw + 1] = d - ts - tw - tn;
            } else if !close(d, ts + tw + te + tn) {
                return Err(format!(
                    "row {k}: the diagonal {d} is not the sum of its couplings {} (a boundary term away from the outlet column)",
                    ts + tw + te + tn
                ));
            }
        }
        Ok(Self::new(nx, ny, tx, ty))
    }

    /// The view a solver takes.
    pub fn view(&mut self) -> SystemMatrix<'_> {
        SystemMatrix::new(
            FivePoint {
                nx: self.nx,
                ny: self.ny,
                tx: &self.tx,
                ty: &self.ty,
            },
            &mut self.csr,
            &mut self.stale,
        )
    }

    /// The compressed rows.
    pub fn csr(&mut self) -> &CsrMatrix {
        let mut v = self.view();
        v.csr();
        &self.csr
    }
}
