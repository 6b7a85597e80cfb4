//! Linear solvers of the pressure equation, in PETSc's shape: a serialisable spec chosen by name
//! builds a solver for the grid's five-point pattern once (symbolic analysis, hierarchy); the
//! built solver takes each step's values in [`LinearSolver::setup`] and solves with a warm start.
//! Direct solvers are in `linsolve/direct.rs`; Krylov methods (KSP) and preconditioners (PC) are
//! separate choices in separate folders, `linsolve/ksp` and [`pc`]. A solver is given the matrix as a
//! [`SystemMatrix`]: its five-point form on the grid, and its compressed rows on request. A
//! preconditioner that holds a cheaper copy of the matrix (multigrid's finest level) offers it as
//! the Krylov method's [`Operator`].

use std::time::Instant;

use crate::ParamError;

pub(crate) mod direct;
pub(crate) mod ksp;
mod matrix;
pub mod pc;
pub(crate) mod stencil;

pub use direct::{Cholesky, Lu};
pub use ksp::{BiCgStab, Cg, Gmres};
pub use matrix::{CsrMatrix, FivePoint, FivePointMatrix, SystemMatrix};
pub use pc::{Ic0, Jacobi, LaggedCholesky, Multigrid, NoPreconditioner, Precision, Ssor};

/// A linear operator y = A x (PETSc's Mat): the compressed rows, or a preconditioner's own
/// five-point copy of them.
/// ```
/// use proppant::linsolve::Operator;
///
/// /// A diagonal matrix.
/// struct Diagonal(Vec<f64>);
///
/// impl Operator for Diagonal {
///     fn apply(&self, x: &[f64], y: &mut [f64]) {
///         for ((y, x), d) in y.iter_mut().zip(x).zip(&self.0) {
///             *y = d * x;
///         }
///     }
///     fn inf_norm(&self) -> f64 {
///         self.0.iter().fold(0.0, |m, d| m.max(d.abs()))
///     }
/// }
///
/// let a = Diagonal(vec![2.0, -3.0]);
/// let mut y = [0.0; 2];
/// assert_eq!(a.apply_dot(&[1.0, 1.0], &mut y), -1.0); // x . A x
/// assert_eq!((y, a.inf_norm()), ([2.0, -3.0], 3.0));
/// ```
pub trait Operator {
    /// y = A x.
    fn apply(&self, x: &[f64], y: &mut [f64]);
    /// y = A x, returning x . y (from the same pass where the operator has one).
    fn apply_dot(&self, x: &[f64], y: &mut [f64]) -> f64 {
        self.apply(x, y);
        crate::kernels::dot(x, y)
    }
    /// ||A||_inf.
    fn inf_norm(&self) -> f64;
}

/// Why a solve stopped.
#[derive(Debug, Clone, Copy, PartialEq, Eq, serde::Serialize)]
#[serde(rename_all = "snake_case")]
pub enum Converged {
    /// Direct solve.
    Direct,
    /// Relative residual below the tolerance.
    RelativeTolerance,
    /// Absolute residual below the tolerance (also: zero right-hand side).
    AbsoluteTolerance,
    /// Residual at the round-off floor 8 eps (||A|| ||x|| + ||b||) of a backward-stable solve.
    RoundOff,
}

/// Statistics of one solve.
#[derive(Debug, Clone, Copy, serde::Serialize)]
pub struct SolveStats {
    /// Iterations (1 for a direct solve).
    pub iterations: usize,
    /// Final ||b - A x|| / ||b||.
    pub relative_residual: f64,
    /// Seconds spent in `setup` (factorisation, preconditioner) for this solve.
    pub setup_s: f64,
    /// Seconds spent in the solve itself.
    pub solve_s: f64,
    /// Why it stopped.
    pub reason: Converged,
}

/// A solver built for one grid's five-point pattern.
/// Built by a [`LinearSolverSpec`], which has the example.
pub trait LinearSolver: Send {
    /// Takes the matrix values of this step (same pattern as at build time).
    fn setup(&mut self, a: &mut SystemMatrix<'_>) -> Result<(), String>;
    /// What a lagged part carries from solve to solve, for a checkpoint (None: nothing lagged).
    fn lag_memory(&self) -> Option<LagMemory> {
        None
    }
    /// Rebuilds the lagged part from a checkpoint's [`LagMemory`], whose matrix `a` holds, so
    /// that the run goes on as it would have without the interruption.
    fn restore_lag(&mut self, _a: &mut SystemMatrix<'_>, _m: &LagMemory) -> Result<(), String> {
        Ok(())
    }
    /// Solves A x = b with the matrix of the last `setup` (given again as `a`); `x` holds the
    /// initial guess on entry. Errors if it did not converge.
    fn solve(
        &mut self,
        a: &mut SystemMatrix<'_>,
        b: &[f64],
        x: &mut [f64],
    ) -> Result<SolveStats, String>;
}

/// Serialisable solver choice (`[linear_solver] type = "..."`).
/// A solver of your own: damped Jacobi iteration x += omega D^-1 (b - A x) to a relative
/// residual, built once for the pattern, set up with each step's values, and solved from the
/// initial guess it is given:
///
/// ```
/// use proppant::linsolve::{
///     Converged, FivePointMatrix, LinearSolver, LinearSolverSpec, SolveStats, SystemMatrix,
/// };
///
/// /// Damped Jacobi iteration (slow; an example, not a solver to use).
/// #[proppant::params]
/// #[derive(Debug, Clone)]
/// pub struct DampedJacobi {
///     /// Relative residual tolerance.
///     #[param(default = 1e-8, unit = "-", above = 0.0, below = 1.0)]
///     pub rtol: f64,
///     /// omega: damping.
///     #[param(default = 0.8, unit = "-", above = 0.0, max = 1.0)]
///     pub omega: f64,
/// }
///
/// struct Built {
///     spec: DampedJacobi,
///     inv_diag: Vec<f64>,
/// }
///
/// impl LinearSolver for Built {
///     fn setup(&mut self, a: &mut SystemMatrix<'_>) -> Result<(), String> {
///         let a = a.csr();
///         self.inv_diag = (0..a.n).map(|i| 1.0 / a.vals[a.diag[i]]).collect();
///         Ok(())
///     }
///     fn solve(
///         &mut self,
///         a: &mut SystemMatrix<'_>,
///         b: &[f64],
///         x: &mut [f64],
///     ) -> Result<SolveStats, String> {
///         let a = a.csr();
///         let mut r = vec![0.0; a.n];
///         for it in 0..100_000 {
///             a.spmv(x, &mut r);
///             for (r, b) in r.iter_mut().zip(b) {
///                 *r = b - *r;
///             }
///             let rel = r.iter().map(|v| v * v).sum::<f64>().sqrt()
///                 / b.iter().map(|v| v * v).sum::<f64>().sqrt();
///             if rel <= self.spec.rtol {
///                 return Ok(SolveStats {
///                     iterations: it,
///                     relative_residual: rel,
///                     setup_s: 0.0,
///                     solve_s: 0.0,
///                     reason: Converged::RelativeTolerance,
///                 });
///             }
///             for ((x, r), d) in x.iter_mut().zip(&r).zip(&self.inv_diag) {
///                 *x += self.spec.omega * d * r;
///             }
///         }
///         Err("damped Jacobi did not converge".into())
///     }
/// }
///
/// #[proppant::closure(tag = "doc_damped_jacobi")]
/// impl LinearSolverSpec for DampedJacobi {
///     fn label(&self) -> String {
///         "damped_jacobi".into()
///     }
///     fn build(&self, a: &mut SystemMatrix<'_>) -> Result<Box<dyn LinearSolver>, String> {
///         Ok(Box::new(Built { spec: self.clone(), inv_diag: vec![0.0; a.n()] }))
///     }
///     fn is_iterative(&self) -> bool {
///         true
///     }
/// }
///
/// // A 4 x 3 grid: unit transmissibilities on the interior faces and the outlet (its
/// // Dirichlet term), zero on the inlet and the walls.
/// let (nx, ny) = (4, 3);
/// let mut tx = vec![1.0; (nx + 1) * ny];
/// let mut ty = vec![1.0; nx * (ny + 1)];
/// for j in 0..ny {
///     tx[j * (nx + 1)] = 0.0;
/// }
/// for i in 0..nx {
///     ty[i] = 0.0;
///     ty[nx * ny + i] = 0.0;
/// }
/// let mut a = FivePointMatrix::new(nx, ny, tx, ty);
/// let b = vec![1.0; nx * ny];
/// let mut x = vec![0.0; nx * ny];
/// let mut solver = DampedJacobi::default().build(&mut a.view()).unwrap();
/// solver.setup(&mut a.view()).unwrap();
/// let stats = solver.solve(&mut a.view(), &b, &mut x).unwrap();
/// assert!(a.csr().relative_residual(&b, &x) <= 1e-8 && stats.iterations > 0);
/// ```
#[typetag::serde(tag = "type")]
pub trait LinearSolverSpec: Send + Sync + std::fmt::Debug {
    /// A short label with the preconditioner, e.g. `cg+ic0`.
    fn label(&self) -> String;
    /// Builds a solver for the pattern of `a` (values may be zero).
    fn build(&self, a: &mut SystemMatrix<'_>) -> Result<Box<dyn LinearSolver>, String>;
    /// Checks what the declared ranges cannot (relations between parameters).
    fn prepare(&mut self) -> Result<(), ParamError> {
        Ok(())
    }
    /// True if the solver is iterative (then equivalence tests use its tolerance).
    fn is_iterative(&self) -> bool {
        false
    }
    /// The relative residual tolerance of an iterative solver (`linear_solver.rtol`; None: a
    /// direct solver), which `--estimate-solver-error` tightens.
    fn rtol(&self) -> Option<f64> {
        None
    }
    /// Work vectors of the unknowns' length a Krylov method keeps, for the memory estimate
    /// (`run::memory_estimate`; None: not a Krylov method).
    fn work_vectors(&self) -> Option<usize> {
        None
    }
}

/// A preconditioner built for one pattern (PETSc's PC).
/// Built by a [`PreconditionerSpec`], which has the example.
pub trait Preconditioner: Send {
    /// Takes new matrix values.
    fn setup(&mut self, a: &mut SystemMatrix<'_>) -> Result<(), String>;
    /// z = M^{-1} r.
    fn apply(&mut self, r: &[f64], z: &mut [f64]);
    /// z = M^{-1} r, returning also (z . r, z . q) (CG's flexible beta), from the pass that
    /// writes z where the preconditioner has one.
    fn apply_dot2(&mut self, r: &[f64], z: &mut [f64], q: &[f64]) -> (f64, f64) {
        self.apply(r, z);
        crate::kernels::dot2(r, z, q)
    }
    /// The copy of the matrix (from `setup`) the preconditioner holds, if it holds a cheaper
    /// form than compressed rows: the Krylov method multiplies by it.
    fn operator(&self) -> Option<&dyn Operator> {
        None
    }
    /// Told the iteration count of each solve (lagged preconditioners refresh on it).
    fn feedback(&mut self, _iterations: usize) {}
    /// What a lagged part carries from solve to solve, for a checkpoint (None: nothing lagged).
    fn lag_memory(&self) -> Option<LagMemory> {
        None
    }
    /// Rebuilds the lagged part from a checkpoint's [`LagMemory`] (its matrix in `a`).
    fn restore_lag(&mut self, _a: &mut SystemMatrix<'_>, _m: &LagMemory) -> Result<(), String> {
        Ok(())
    }
}

/// The memory of a lagged preconditioner, for a checkpoint: the matrix its lagged part was last
/// built from (five-point transmissibilities, [`FivePoint`]) and its counters, which only it
/// reads. A resumed run rebuilds the lagged part from that matrix, exactly as it was.
#[derive(Debug, Clone, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct LagMemory {
    /// x-face transmissibilities of the matrix.
    pub tx: Vec<f64>,
    /// y-face transmissibilities.
    pub ty: Vec<f64>,
    /// The preconditioner's counters and flags.
    pub counters: Vec<u64>,
}

/// Copies the transmissibilities of `fp` into `into` (x-faces, y-faces): the matrix a lagged
/// part is built from, kept for a checkpoint's [`LagMemory`].
pub(crate) fn keep_matrix(fp: &FivePoint<'_>, into: &mut (Vec<f64>, Vec<f64>)) {
    into.0.clear();
    into.0.extend_from_slice(fp.tx);
    into.1.clear();
    into.1.extend_from_slice(fp.ty);
}

impl crate::registry::ClosureKind for dyn LinearSolverSpec {
    const KIND: crate::registry::Kind = crate::registry::Kind::LinearSolver;
}

impl crate::registry::ClosureKind for dyn PreconditionerSpec {
    const KIND: crate::registry::Kind = crate::registry::Kind::Preconditioner;
}

/// Serialisable preconditioner choice (`[linear_solver.preconditioner] type = "..."`).
/// A preconditioner of your own (the diagonal of A, as `jacobi` does), used by the registered
/// CG:
///
/// ```
/// use proppant::linsolve::{
///     Cg, FivePointMatrix, LinearSolverSpec, Preconditioner, PreconditionerSpec, SystemMatrix,
/// };
///
/// /// z = r / diag(A).
/// #[proppant::params]
/// #[derive(Debug, Clone)]
/// pub struct Diagonal {}
///
/// struct Built(Vec<f64>);
///
/// impl Preconditioner for Built {
///     fn setup(&mut self, a: &mut SystemMatrix<'_>) -> Result<(), String> {
///         let a = a.csr();
///         self.0 = (0..a.n).map(|i| 1.0 / a.vals[a.diag[i]]).collect();
///         Ok(())
///     }
///     fn apply(&mut self, r: &[f64], z: &mut [f64]) {
///         for ((z, r), d) in z.iter_mut().zip(r).zip(&self.0) {
///             *z = r * d;
///         }
///     }
/// }
///
/// #[proppant::closure(tag = "doc_diagonal")]
/// impl PreconditionerSpec for Diagonal {
///     fn label(&self) -> String {
///         "diagonal".into()
///     }
///     fn build(&self, a: &mut SystemMatrix<'_>) -> Result<Box<dyn Preconditioner>, String> {
///         Ok(Box::new(Built(vec![0.0; a.n()])))
///     }
/// }
///
/// // A 6 x 4 grid, transmissibilities as in the example of `LinearSolverSpec`.
/// let (nx, ny) = (6, 4);
/// let mut tx = vec![1.0; (nx + 1) * ny];
/// let mut ty = vec![1.0; nx * (ny + 1)];
/// for j in 0..ny {
///     tx[j * (nx + 1)] = 0.0;
/// }
/// for i in 0..nx {
///     ty[i] = 0.0;
///     ty[nx * ny + i] = 0.0;
/// }
/// let mut a = FivePointMatrix::new(nx, ny, tx, ty);
/// let cg = Cg { preconditioner: Box::new(Diagonal {}), ..Cg::default() };
/// let mut solver = cg.build(&mut a.view()).unwrap();
/// solver.setup(&mut a.view()).unwrap();
/// let (b, mut x) = (vec![1.0; nx * ny], vec![0.0; nx * ny]);
/// let stats = solver.solve(&mut a.view(), &b, &mut x).unwrap();
/// assert!(stats.relative_residual <= cg.rtol);
/// assert_eq!(cg.label(), "cg+diagonal");
/// ```
#[typetag::serde(tag = "type")]
pub trait PreconditionerSpec: Send + Sync + std::fmt::Debug {
    /// Short name.
    fn label(&self) -> String;
    /// Builds for the pattern (and grid) of `a`.
    fn build(&self, a: &mut SystemMatrix<'_>) -> Result<Box<dyn Preconditioner>, String>;
}

/// Times `f`.
pub(crate) fn timed<T>(f: impl FnOnce() -> T) -> (T, f64) {
    let t = Instant::now();
    let v = f();
    (v, t.elapsed().as_secs_f64())
}

/// Every solver configuration in the registry: each solver's default, and Krylov solvers (those
/// with a `preconditioner` parameter) with every registered preconditioner.
pub fn configurations() -> Vec<Box<dyn LinearSolverSpec>> {
    configurations_with(|_| {})
}

/// The same, with `edit` applied to each configuration's TOML table of a Krylov solver first
/// (e.g. to set `rtol`).
pub fn configurations_with(edit: impl Fn(&mut toml::Table)) -> Vec<Box<dyn LinearSolverSpec>> {
    let mut out = Vec::new();
    for e in crate::registry::of_kind(crate::registry::Kind::LinearSolver) {
        let base = (e.default)();
        let tables: Vec<toml::Table> = if base.contains_key("preconditioner") {
            crate::registry::of_kind(crate::registry::Kind::Preconditioner)
                .iter()
                .map(|pc| {
                    let mut t = base.clone();
                    t.insert("preconditioner".into(), toml::Value::Table((pc.default)()));
                    edit(&mut t);
                    t
                })
                .collect()
        } else {
            vec![base]
        };
        out.extend(
            tables
                .into_iter()
                .filter_map(|t| toml::Value::Table(t).try_into().ok()),
        );
    }
    out
}
