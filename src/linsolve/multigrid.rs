//! Geometric multigrid preconditioner for the five-point pressure matrix: 2 x 2 cell aggregation,
//! Galerkin coarse operators A_c = P^T A P (so the 1e6 mobility contrast of packed bands is
//! carried to every level by the operator itself, not by interpolated coefficients), symmetric
//! Gauss-Seidel smoothing (forward before, backward after the coarse correction, so the V-cycle
//! is a symmetric preconditioner usable with CG), and an exact Cholesky solve on the coarsest
//! level. Piecewise-constant prolongation under-corrects smooth errors, so the coarse correction
//! is scaled by an over-correction factor (Vanek's remedy for plain aggregation; symmetric, so
//! the cycle stays a valid CG preconditioner). The hierarchy's patterns are built once; `setup`
//! only re-sums values.

use serde::{Deserialize, Serialize};

use super::{
    Cholesky, CsrMatrix, LinearSolver, LinearSolverSpec, Preconditioner, PreconditionerSpec,
};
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
        }
    }
}

struct Level {
    a: CsrMatrix,
    inv_diag: Vec<f64>,
    /// Coarse index of every fine unknown of this level (to the next level).
    agg: Vec<usize>,
    /// For every stored entry of `a`, its position in the next level's values.
    to_coarse: Vec<usize>,
    x: Vec<f64>,
    b: Vec<f64>,
    r: Vec<f64>,
}

struct MgPc {
    overcorrection: f64,
    levels: Vec<Level>,
    coarse: Box<dyn LinearSolver>,
    sweeps: usize,
}

/// nx of a five-point matrix on an nx x ny grid numbered x fastest (row 0 = [0, 1, nx]).
fn infer_nx(a: &CsrMatrix) -> Option<usize> {
    let r0 = &a.col_idx[a.row_ptr[0]..a.row_ptr[1]];
    let nx = match r0 {
        [0, 1, nx] => *nx,
        [0, 1] => a.n,
        [0, nx] => 1.max(*nx),
        _ => return None,
    };
    (nx > 0 && a.n % nx == 0).then_some(nx)
}

/// The Galerkin pattern of 2 x 2 aggregation of an nx x ny grid operator.
fn coarsen(a: &CsrMatrix, nx: usize) -> (CsrMatrix, Vec<usize>, Vec<usize>, usize) {
    let ny = a.n / nx;
    let (cx, cy) = (nx.div_ceil(2), ny.div_ceil(2));
    let agg: Vec<usize> = (0..a.n).map(|k| (k / nx / 2) * cx + (k % nx) / 2).collect();
    let mut rows: Vec<Vec<usize>> = vec![Vec::new(); cx * cy];
    for i in 0..a.n {
        for p in a.row_ptr[i]..a.row_ptr[i + 1] {
            rows[agg[i]].push(agg[a.col_idx[p]]);
        }
    }
    for r in &mut rows {
        r.sort_unstable();
        r.dedup();
    }
    let c = CsrMatrix::from_rows(&rows);
    let mut to_coarse = vec![0; a.vals.len()];
    for i in 0..a.n {
        let ci = agg[i];
        let cols = &c.col_idx[c.row_ptr[ci]..c.row_ptr[ci + 1]];
        for p in a.row_ptr[i]..a.row_ptr[i + 1] {
            let cj = agg[a.col_idx[p]];
            to_coarse[p] = c.row_ptr[ci] + cols.binary_search(&cj).unwrap_or(0);
        }
    }
    (c, agg, to_coarse, cx)
}

/// One Gauss-Seidel sweep (forward or backward) with the inverse diagonal precomputed; slices
/// per row so the inner loop has no bounds checks.
fn gauss_seidel(a: &CsrMatrix, inv_diag: &[f64], b: &[f64], x: &mut [f64], forward: bool) {
    let mut row = |i: usize| {
        let (lo, hi) = (a.row_ptr[i], a.row_ptr[i + 1]);
        let mut s = b[i];
        for (c, v) in a.col_idx[lo..hi].iter().zip(&a.vals[lo..hi]) {
            s -= v * x[*c];
        }
        x[i] += s * inv_diag[i];
    };
    if forward {
        (0..a.n).for_each(&mut row);
    } else {
        (0..a.n).rev().for_each(&mut row);
    }
}

impl MgPc {
    fn cycle(&mut self, l: usize) {
        if l == self.levels.len() - 1 {
            let lv = &mut self.levels[l];
            lv.x.fill(0.0);
            // The coarsest matrix is SPD (Galerkin of SPD); a failure would already show in setup.
            if self.coarse.solve(&lv.a, &lv.b, &mut lv.x).is_err() {
                lv.x.fill(0.0);
            }
            return;
        }
        {
            let lv = &mut self.levels[l];
            lv.x.fill(0.0);
            for _ in 0..self.sweeps {
                gauss_seidel(&lv.a, &lv.inv_diag, &lv.b, &mut lv.x, true);
            }
            lv.a.spmv(&lv.x, &mut lv.r);
            for i in 0..lv.a.n {
                lv.r[i] = lv.b[i] - lv.r[i];
            }
        }
        let (fine, coarse) = self.levels.split_at_mut(l + 1);
        let (f, c) = (&fine[l], &mut coarse[0]);
        c.b.fill(0.0);
        for i in 0..f.a.n {
            c.b[f.agg[i]] += f.r[i];
        }
        self.cycle(l + 1);
        let (fine, coarse) = self.levels.split_at_mut(l + 1);
        let (f, c) = (&mut fine[l], &coarse[0]);
        let w = self.overcorrection;
        for i in 0..f.a.n {
            f.x[i] += w * c.x[f.agg[i]];
        }
        for _ in 0..self.sweeps {
            gauss_seidel(&f.a, &f.inv_diag, &f.b, &mut f.x, false);
        }
    }
}

impl Preconditioner for MgPc {
    fn setup(&mut self, a: &CsrMatrix) -> Result<(), String> {
        self.levels[0].a.vals.copy_from_slice(&a.vals);
        for l in 0..self.levels.len() - 1 {
            let (fine, coarse) = self.levels.split_at_mut(l + 1);
            let (f, c) = (&fine[l], &mut coarse[0]);
            c.a.vals.fill(0.0);
            for (p, &q) in f.to_coarse.iter().enumerate() {
                c.a.vals[q] += f.a.vals[p];
            }
        }
        for (l, lv) in self.levels.iter_mut().enumerate() {
            for i in 0..lv.a.n {
                let d = lv.a.vals[lv.a.diag[i]];
                if !(d > 0.0) {
                    return Err(format!("multigrid level {l}: diagonal {i} is {d}, not > 0"));
                }
                lv.inv_diag[i] = 1.0 / d;
            }
        }
        let last = self.levels.last().ok_or("empty hierarchy")?;
        self.coarse.setup(&last.a)
    }
    fn apply(&mut self, r: &[f64], z: &mut [f64]) {
        self.levels[0].b.copy_from_slice(r);
        self.cycle(0);
        z.copy_from_slice(&self.levels[0].x);
    }
}

#[typetag::serde(name = "multigrid")]
impl PreconditionerSpec for Multigrid {
    fn label(&self) -> String {
        "multigrid".into()
    }
    fn build(&self, a: &CsrMatrix) -> Result<Box<dyn Preconditioner>, String> {
        if !(self.overcorrection > 0.0 && self.overcorrection < 2.0) || self.sweeps == 0 {
            return Err(format!(
                "multigrid: overcorrection must be in (0, 2) and sweeps >= 1, got {} and {}",
                self.overcorrection, self.sweeps
            ));
        }
        let mut nx =
            infer_nx(a).ok_or("multigrid needs the five-point matrix of an nx x ny grid")?;
        let mut levels = Vec::new();
        let mut cur = a.clone();
        loop {
            let n = cur.n;
            if n <= self.coarsest.max(4) || levels.len() >= 20 {
                levels.push(Level {
                    agg: Vec::new(),
                    to_coarse: Vec::new(),
                    x: vec![0.0; n],
                    b: vec![0.0; n],
                    r: vec![0.0; n],
                    inv_diag: vec![0.0; n],
                    a: cur,
                });
                break;
            }
            let (c, agg, to_coarse, cx) = coarsen(&cur, nx);
            levels.push(Level {
                agg,
                to_coarse,
                x: vec![0.0; n],
                b: vec![0.0; n],
                r: vec![0.0; n],
                inv_diag: vec![0.0; n],
                a: cur,
            });
            cur = c;
            nx = cx;
        }
        let coarse = Cholesky::default().build(&levels[levels.len() - 1].a)?;
        Ok(Box::new(MgPc {
            overcorrection: self.overcorrection,
            levels,
            coarse,
            sweeps: self.sweeps.max(1),
        }))
    }
}

crate::register_closure!(
    Kind::Preconditioner,
    dyn PreconditionerSpec,
    Multigrid,
    "multigrid",
    "geometric V-cycle: 2x2 aggregation, Galerkin coarse operators, symmetric Gauss-Seidel",
    [
        (
            "coarsest",
            "unknowns of the coarsest level (solved exactly)"
        ),
        ("sweeps", "smoothing sweeps per level"),
        (
            "overcorrection",
            "scaling of the coarse correction, in (0, 2)"
        )
    ]
);
