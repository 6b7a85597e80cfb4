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
//! (one fused multiply-add per cell in sequence). What the cycle streams through is kept in
//! red-black split storage (`split::Split`): each colour's cells of a row contiguous, so a smoothing
//! step touches only the cells it updates.

mod banded;
mod cycle;
mod level;
mod real;
mod split;

use banded::Banded;
use level::Level;
use real::Real;

use crate::kernels::{Lanes, copy_dot2};
use crate::linsolve::{LagMemory, Operator, Preconditioner, PreconditionerSpec, SystemMatrix};

/// Geometric multigrid V-cycle (see the module docs).
#[crate::params]
#[derive(Debug, Clone)]
pub struct Multigrid {
    /// Stop coarsening below this many unknowns (solved exactly).
    #[param(default = 400, min = 1)]
    pub coarsest: usize,
    /// Gauss-Seidel sweeps before and after the coarse correction (docs/performance.md has
    /// the measurements behind the default).
    #[param(default = 3, min = 1, max = 100)]
    pub sweeps: usize,
    /// Scaling of the coarse correction (docs/performance.md has the measurements behind the
    /// default).
    #[param(default = 1.9, unit = "-", above = 0.0, below = 2.0)]
    pub overcorrection: f64,
    /// Coarse cycles per level: 1 = V-cycle (the fastest at the paper's 30k unknowns), 2 =
    /// W-cycle (iterations flat from 30k to 1e6 unknowns, faster at 1e6).
    #[param(default = 1, min = 1, max = 2)]
    pub cycle_index: usize,
    /// K-cycle (Notay & Vassilevski, Numer. Linear Algebra Appl. 15 (2008) 473-487): on every
    /// coarse level but the coarsest, the coarse correction is up to two flexible-CG steps
    /// preconditioned by the next level's cycle, instead of one scaled cycle (the CG step sizes
    /// replace the over-correction). The preconditioner is then nonlinear: for `cg` (flexible,
    /// Polak-Ribiere), not for BiCGStab or GMRES. The CG steps run in f64 with the f64 operator
    /// whatever `precision` says (the rounded f32 operator loses the packed states).
    #[param(default = false)]
    pub kcycle: bool,
    /// Arithmetic of the cycle: `f32` (half the memory traffic; for CG and GMRES) or `f64` (an
    /// exactly linear preconditioner, which BiCGStab's short recurrences need on packed states).
    #[param]
    pub precision: Precision,
    /// Lagged hierarchy: keep the coarse levels (Galerkin operators, their smoothers, the
    /// coarsest factor) of an earlier step's matrix, and rebuild them only after a solve took at
    /// least `lag` iterations more than the first solve after the last rebuild. The finest level
    /// always smooths with the current matrix and CG multiplies by it, so the answer meets the
    /// tolerance either way; only the iteration count can grow. 0: rebuild at every setup.
    #[param(default = 0)]
    pub lag: usize,
    /// Pair cells along one direction only while its couplings are at least twice as strong
    /// as the other's, then 2 x 2; the direction is read from the first matrix. false: 2 x 2 on
    /// every level.
    #[param(default = false)]
    pub semicoarsening: bool,
}

crate::choice! {
    /// Floating-point type of the multigrid cycle.
    #[derive(Default)]
    pub enum Precision {
        /// Single precision.
        #[default]
        F32 = "f32",
        /// Double precision.
        F64 = "f64",
    }
}

struct MgPc<T: Real> {
    overcorrection: f64,
    levels: Vec<Level<T>>,
    coarse: Banded,
    /// f64 right-hand side and solution of the coarsest solve.
    cb: Vec<f64>,
    cx: Vec<f64>,
    sweeps: usize,
    cycle_index: usize,
    kcycle: bool,
    /// See [`Multigrid::lag`]; `stale` is set when the next setup must rebuild.
    lag: usize,
    base_iterations: Option<usize>,
    stale: bool,
    /// Whether the coarse levels exist (they are shaped by the first matrix's values).
    shaped: bool,
    /// With a lag: the matrix the coarse levels were last built from (x- and y-face
    /// transmissibilities), for a checkpoint.
    from: (Vec<f64>, Vec<f64>),
    coarsest: usize,
    semicoarsening: bool,
}

impl<T: Real> MgPc<T> {
    /// `setup` after the finest operator was loaded.
    fn setup_loaded(&mut self) -> Result<(), String> {
        self.levels[0].refresh(0)?;
        if !self.stale {
            return Ok(());
        }
        self.stale = self.lag == 0;
        self.base_iterations = None;
        if !self.shaped {
            self.shape_as(None);
        }
        for l in 0..self.levels.len() - 1 {
            let (fine, coarse) = self.levels.split_at_mut(l + 1);
            let (fx, fy) = (fine[l].fx, fine[l].fy);
            fine[l].a64.coarsen_into(&mut coarse[0].a64, fx, fy);
        }
        for (l, lv) in self.levels.iter_mut().enumerate().skip(1) {
            lv.refresh(l)?;
        }
        let last = self.levels.last().ok_or("empty hierarchy")?;
        self.coarse.factor(&last.a64)
    }
}

impl<T: Real> Preconditioner for MgPc<T> {
    fn setup(&mut self, a: &mut SystemMatrix<'_>) -> Result<(), String> {
        // The finest operator and its smoother are always the current matrix's (CG multiplies
        // by it; a cell that packed is smoothed with its new coefficients); a lagged hierarchy
        // keeps only the coarse levels.
        self.levels[0].a64.load(a.five_point())?;
        if self.stale && self.lag > 0 {
            crate::linsolve::keep_matrix(a.five_point(), &mut self.from);
        }
        self.setup_loaded()
    }
    fn lag_memory(&self) -> Option<LagMemory> {
        if self.lag == 0 || !self.shaped {
            return None;
        }
        // base_iterations + 1 (0: none), stale, then each level's aggregation (fx, fy).
        let mut counters = vec![
            self.base_iterations.map_or(0, |b| b as u64 + 1),
            self.stale as u64,
        ];
        for lv in &self.levels {
            counters.extend([lv.fx as u64, lv.fy as u64]);
        }
        Some(LagMemory {
            tx: self.from.0.clone(),
            ty: self.from.1.clone(),
            counters,
        })
    }
    fn restore_lag(&mut self, a: &mut SystemMatrix<'_>, m: &LagMemory) -> Result<(), String> {
        let bad = || "multigrid: the checkpoint's lag memory does not fit".to_string();
        let (head, shape) = m.counters.split_at_checked(2).ok_or_else(bad)?;
        let factors: Vec<(usize, usize)> = shape
            .chunks_exact(2)
            .map(|f| (f[0] as usize, f[1] as usize))
            .collect();
        // The hierarchy as it was: the same levels, built from the same matrix.
        self.levels.truncate(1);
        self.shaped = false;
        self.levels[0].a64.load(a.five_point())?;
        self.shape_as(Some(&factors));
        if self.levels.len() != factors.len() {
            return Err(bad());
        }
        self.stale = true;
        self.setup_loaded()?;
        self.from = (m.tx.clone(), m.ty.clone());
        self.base_iterations = head[0].checked_sub(1).map(|b| b as usize);
        self.stale = head[1] != 0;
        Ok(())
    }
    fn apply(&mut self, r: &[f64], z: &mut [f64]) {
        self.cycle_on(r);
        let lv = &mut self.levels[0];
        lv.x.get(z, &mut lv.t);
    }
    fn operator(&self) -> Option<&dyn Operator> {
        Some(&self.levels[0])
    }
    fn apply_dot2(&mut self, r: &[f64], z: &mut [f64], q: &[f64]) -> (f64, f64) {
        self.cycle_on(r);
        // z from the cycle's solution row by row, with z . r and z . q in the same pass.
        let lv = &mut self.levels[0];
        let nx = lv.x.nx;
        let (mut zr, mut zq) = (Lanes::default(), Lanes::default());
        for j in 0..lv.x.ny {
            lv.x.get_row(j, &mut lv.t);
            let o = j * nx;
            copy_dot2(
                &lv.t[..nx],
                &r[o..o + nx],
                &q[o..o + nx],
                &mut z[o..o + nx],
                &mut zr,
                &mut zq,
            );
        }
        (zr.total(), zq.total())
    }
    fn feedback(&mut self, iterations: usize) {
        if self.lag == 0 {
            return;
        }
        match self.base_iterations {
            None => self.base_iterations = Some(iterations),
            Some(base) => self.stale |= iterations >= base + self.lag,
        }
    }
}

#[crate::closure(
    tag = "multigrid",
    summary = "geometric multigrid V-cycle: 2 x 2 aggregation, Galerkin coarse operators, red-black Gauss-Seidel"
)]
impl PreconditionerSpec for Multigrid {
    fn label(&self) -> String {
        "multigrid".into()
    }
    fn build(&self, a: &mut SystemMatrix<'_>) -> Result<Box<dyn Preconditioner>, String> {
        let (nx, ny) = (a.five_point().nx, a.five_point().ny);
        Ok(match self.precision {
            Precision::F32 => self.hierarchy::<f32>(nx, ny),
            Precision::F64 => self.hierarchy::<f64>(nx, ny),
        })
    }
}

impl Multigrid {
    fn hierarchy<T: Real>(&self, nx: usize, ny: usize) -> Box<dyn Preconditioner> {
        Box::new(self.hierarchy_of::<T>(nx, ny))
    }

    /// The preconditioner for an nx x ny grid, before its first setup.
    fn hierarchy_of<T: Real>(&self, nx: usize, ny: usize) -> MgPc<T> {
        MgPc {
            overcorrection: self.overcorrection,
            levels: vec![Level::<T>::new(nx, ny)],
            coarse: Banded::new(0, 0),
            cb: Vec::new(),
            cx: Vec::new(),
            cycle_index: self.cycle_index,
            kcycle: self.kcycle,
            sweeps: self.sweeps,
            lag: self.lag,
            base_iterations: None,
            stale: true,
            shaped: false,
            from: (Vec::new(), Vec::new()),
            coarsest: self.coarsest,
            semicoarsening: self.semicoarsening,
        }
    }
}

impl<T: Real> MgPc<T> {
    /// The coarse levels, shaped by the first matrix's anisotropy r = sum |n| / sum |e|: where
    /// one direction couples at least twice as strongly, cells are paired along that direction
    /// only (r halves or doubles; 2 x 2 aggregation keeps it), so the coarse grids become
    /// near-isotropic, where point smoothing and aggregation work best.
    /// With `given`, the levels' aggregations of a checkpoint instead (the first matrix, which
    /// chose them, is gone by then).
    fn shape_as(&mut self, given: Option<&[(usize, usize)]>) {
        let (mut nx, mut ny) = (self.levels[0].a64.nx, self.levels[0].a64.ny);
        let mut r = self.levels[0].a64.anisotropy();
        while nx * ny > self.coarsest.max(4) && (nx > 1 || ny > 1) && self.levels.len() < 30 {
            let semi = self.semicoarsening;
            let (fx, fy) = if let Some(g) = given {
                match g.get(self.levels.len() - 1) {
                    Some(&f) if f.0 * f.1 > 1 => f,
                    _ => break,
                }
            } else if ny == 1 || (semi && r <= 0.5 && nx > 1) {
                (2, 1)
            } else if nx == 1 || (semi && r >= 2.0) {
                (1, 2)
            } else {
                (2, 2)
            };
            r *= fx as f64 / fy as f64;
            let last = self.levels.len() - 1;
            (self.levels[last].fx, self.levels[last].fy) = (fx, fy);
            (nx, ny) = (nx.div_ceil(fx), ny.div_ceil(fy));
            self.levels.push(Level::new(nx, ny));
        }
        self.coarse = Banded::new(nx, ny);
        self.cb = vec![0.0; nx * ny];
        self.cx = vec![0.0; nx * ny];
        self.shaped = true;
    }
}

#[cfg(test)]
mod tests {
    use super::split::Split;
    use super::*;
    use crate::linsolve::stencil::Stencil;

    /// On a random-coefficient five-point SPD stencil: coarsening equals P^T A P computed entry by
    /// entry, and the banded Cholesky factor solves the stencil to round-off.
    #[test]
    fn galerkin_and_coarse_solve() {
        // Odd and even sizes: one-cell last aggregates in x, in y, and none.
        for (nx, ny) in [(7, 5), (8, 6), (6, 7)] {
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
            // 2 x 2 aggregates and the semi-coarsening pairs along y and along x.
            for (fx, fy) in [(2, 2), (1, 2), (2, 1)] {
                let (cx, cy) = (nx.div_ceil(fx), ny.div_ceil(fy));
                let mut c = Stencil::zeros(cx, cy);
                s.coarsen_into(&mut c, fx, fy);
                let (a, ac) = (dense(&s), dense(&c));
                let agg = |k: usize| (k / nx / fy) * cx + (k % nx) / fx;
                let mut ptap = vec![vec![0.0; cx * cy]; cx * cy];
                for i in 0..nx * ny {
                    for j in 0..nx * ny {
                        ptap[agg(i)][agg(j)] += a[i][j];
                    }
                }
                for i in 0..cx * cy {
                    for j in 0..cx * cy {
                        assert!(
                            (ptap[i][j] - ac[i][j]).abs() < 1e-14,
                            "{fx}x{fy}: ({i},{j})"
                        );
                    }
                }
                // The storage convention that the next coarsening relies on.
                for k in 0..cx * cy {
                    assert!(
                        k % cx + 1 < cx || c.e[k] == 0.0,
                        "e[{k}] in the last column"
                    );
                    assert!(k / cx + 1 < cy || c.n[k] == 0.0, "n[{k}] in the top row");
                }
            }
            // The banded factor solves the fine operator exactly (to round-off).
            let mut ch = Banded::new(nx, ny);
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

    /// Split storage round-trips natural rows (the vector path for 8-pair blocks and the scalar
    /// tails, even and odd nx), puts cell (i, j) in colour (i + j) % 2 at m = i / 2, and keeps
    /// the pads zero.
    #[test]
    fn split_storage_round_trip() {
        for nx in [1, 2, 3, 15, 16, 17, 33, 40] {
            let ny = 3;
            let nat: Vec<f64> = (0..nx * ny).map(|k| 1.0 + k as f64).collect();
            for padded in [false, true] {
                let mut sp = Split::<f32>::new(nx, ny, padded);
                let mut row = vec![0.0f32; nx];
                sp.set(&nat, |v| v, &mut row);
                for k in 0..nx * ny {
                    let (i, j) = (k % nx, k / nx);
                    assert_eq!(
                        sp.v[(i + j) % 2][sp.at(j) + i / 2],
                        nat[k] as f32,
                        "{nx} {k}"
                    );
                }
                let mut back = vec![0.0; nx * ny];
                sp.get(&mut back, &mut row);
                assert_eq!(back, nat, "nx = {nx}");
                // Every stored value is a cell's: the rest (pads, zero rows) is zero.
                let stored = sp.v.iter().flatten().filter(|v| **v != 0.0).count();
                assert_eq!(stored, nx * ny, "nx = {nx}");
            }
        }
    }

    /// The pressure matrix of a smooth mobility on 7 x 5 cells and the multigrid set up on it.
    fn small_system() -> (crate::linsolve::FivePointMatrix, MgPc<f32>) {
        let g = crate::grid::Grid::new(7, 5, 0.2);
        let mob: Vec<f64> = (0..g.cells()).map(|k| 1.0 + 0.1 * k as f64).collect();
        let inlet = vec![g.dy; g.ny];
        let (mut a, _) = crate::impes::pressure::system_without_gravity(&g, &mob, &inlet, None);
        let mut pc = Multigrid::default().hierarchy_of::<f32>(7, 5);
        pc.setup(&mut a.view()).unwrap();
        (a, pc)
    }

    /// A diagonal that is not > 0 (zero, negative, NaN), in the lanes or the row's tail, is
    /// named in the setup's error, and a good matrix sets up again afterwards.
    #[test]
    fn bad_diagonal_is_an_error() {
        let (mut a, mut pc) = small_system();
        for k in [9, 13] {
            for bad in [0.0, -1.0, f64::NAN] {
                pc.levels[0].a64.load(a.view().five_point()).unwrap();
                pc.levels[0].a64.d[k] = bad;
                let e = pc.levels[0].refresh(0).unwrap_err();
                assert!(e.contains(&format!("diagonal {k} is")), "{e}");
                pc.setup(&mut a.view()).unwrap();
            }
        }
    }

    /// The infinity norm handed to the Krylov stop is the matrix's, to round-off.
    #[test]
    fn operator_inf_norm_is_the_matrix_norm() {
        let g = crate::grid::Grid::new(9, 4, 0.2);
        let mob: Vec<f64> = (0..g.cells())
            .map(|k| 1.0 + (k as f64).sin().abs())
            .collect();
        let inlet = vec![g.dy; g.ny];
        let (mut a, _) = crate::impes::pressure::system_without_gravity(&g, &mob, &inlet, None);
        let mut pc = Multigrid::default().build(&mut a.view()).unwrap();
        pc.setup(&mut a.view()).unwrap();
        let exact = a.csr().inf_norm();
        let got = pc.operator().unwrap().inf_norm();
        // Five positive terms summed in another order: each sum is within 4 eps of the exact.
        assert!(
            (got - exact).abs() <= 8.0 * f64::EPSILON * exact,
            "{got} vs {exact}"
        );
    }
}
