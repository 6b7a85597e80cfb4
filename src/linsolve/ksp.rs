//! Krylov methods (PETSc's KSP), each in its own file, with a separately chosen preconditioner
//! (PETSc's PC, [`super::pc`]): CG for the SPD pressure matrix, BiCGStab (the paper's choice)
//! and restarted GMRES. All warm-start from the given x and stop on ||b - A x|| <= rtol ||b||,
//! or at attainable accuracy ||b - A x|| <= 8 eps (||A|| ||x|| + ||b||) (where a 1e6 mobility
//! contrast makes rtol ||b|| unreachable even for a direct solve); not converging within
//! `max_iterations` is an error. They multiply by the preconditioner's own operator where it
//! holds one ([`Preconditioner::operator`]: multigrid's finest level), else by the compressed
//! rows.

/// Declares a Krylov spec with the settings every Krylov method has, written once here: `rtol`,
/// `max_iterations`, the method's own `$extra` fields, and `preconditioner` (default `$pc`,
/// documented by `$pc_doc`), in that order (the resolved scene's key order).
macro_rules! krylov_solver {
    (
        $(#[$meta:meta])*
        pub struct $ty:ident {
            $($extra:tt)*
        }
        preconditioner = $pc:expr, $pc_doc:tt
    ) => {
        $(#[$meta])*
        #[crate::params]
        #[derive(Debug)]
        pub struct $ty {
            /// Relative residual tolerance ||b - A x|| / ||b|| (or the round-off floor,
            /// whichever is larger).
            #[param(default = 1e-6, unit = "-", above = 0.0, below = 1.0)]
            pub rtol: f64,
            /// Iteration limit (GMRES: total inner iterations); not converging is an error.
            #[param(default = 5000, min = 1)]
            pub max_iterations: usize,
            $($extra)*
            #[doc = $pc_doc]
            #[param(default = $pc)]
            pub preconditioner: Box<dyn $crate::linsolve::PreconditionerSpec>,
        }
    };
}

/// The `LinearSolverSpec` impl shared by the Krylov specs: `$label`, `$method` and `$vectors`
/// (the work vectors, for the memory estimate) read the spec through `$s`.
macro_rules! krylov_spec {
    ($ty:ident, $name:literal, $summary:literal, |$s:ident| $label:expr, $method:expr, $vectors:expr) => {
        #[crate::closure(tag = $name, summary = $summary)]
        impl $crate::linsolve::LinearSolverSpec for $ty {
            fn label(&self) -> String {
                let $s = self;
                $label
            }
            fn build(
                &self,
                a: &mut $crate::linsolve::SystemMatrix<'_>,
            ) -> Result<Box<dyn $crate::linsolve::LinearSolver>, String> {
                let $s = self;
                let pc = $s.preconditioner.build(a)?;
                Ok(Box::new($crate::linsolve::ksp::Krylov::new(
                    $method,
                    $s.rtol,
                    $s.max_iterations,
                    pc,
                    a.n(),
                )))
            }
            fn is_iterative(&self) -> bool {
                true
            }
            fn rtol(&self) -> Option<f64> {
                Some(self.rtol)
            }
            fn work_vectors(&self) -> Option<usize> {
                let $s = self;
                let _ = $s;
                Some($vectors)
            }
        }
    };
}

mod bicgstab;
mod cg;
mod gmres;

pub use bicgstab::BiCgStab;
pub use cg::Cg;
pub use gmres::{Gmres, MAX_CYCLE_BYTES};

use super::{
    Converged, CsrMatrix, LinearSolver, Operator, Preconditioner, SolveStats, SystemMatrix, timed,
};
use crate::kernels::{all_finite, norm};

/// The stopping test.
#[derive(Clone, Copy)]
pub(crate) struct Stop {
    /// rtol ||b||.
    rel: f64,
    /// ||A||_inf (>= ||A||_2 for a symmetric matrix).
    anorm: f64,
    /// ||b||_2.
    bn: f64,
}

impl Stop {
    /// Round-off floor of a backward-stable solve, given ||x||.
    fn floor_of(&self, xn: f64) -> f64 {
        let f = 8.0 * f64::EPSILON * (self.anorm * xn + self.bn);
        // An overflowing iterate is divergence, never convergence.
        if f.is_finite() { f } else { 0.0 }
    }
    fn floor(&self, x: &[f64]) -> f64 {
        self.floor_of(norm(x))
    }
    fn met(&self, rn: f64, x: &[f64]) -> bool {
        rn.is_finite() && (rn <= self.rel || rn <= self.floor(x))
    }
    /// `met` with ||x|| already known.
    fn met_with_xnorm(&self, rn: f64, xn: f64) -> bool {
        rn.is_finite() && (rn <= self.rel || rn <= self.floor_of(xn))
    }
}

/// Which method.
#[derive(Clone, Copy)]
pub(crate) enum Method {
    Cg,
    BiCgStab,
    Gmres(usize, usize),
}

/// A Krylov method built for one pattern: its preconditioner and work vectors.
pub(crate) struct Krylov {
    method: Method,
    rtol: f64,
    max_it: usize,
    pc: Box<dyn Preconditioner>,
    work: Vec<Vec<f64>>,
    /// Scratch for the true residual.
    tmp: Vec<f64>,
    setup_s: f64,
    anorm: f64,
    /// GMRES's basis and search directions, grown as its cycles lengthen.
    basis: Vec<Vec<f64>>,
    dirs: Vec<Vec<f64>>,
}

impl Krylov {
    pub(crate) fn new(
        method: Method,
        rtol: f64,
        max_it: usize,
        pc: Box<dyn Preconditioner>,
        n: usize,
    ) -> Self {
        let nvec = match method {
            Method::Cg => 4,
            Method::BiCgStab => 8,
            Method::Gmres(_, aug) => gmres::vectors(aug),
        };
        Self {
            method,
            rtol,
            max_it,
            pc,
            work: vec![vec![0.0; n]; nvec],
            tmp: vec![0.0; n],
            setup_s: 0.0,
            anorm: 0.0,
            basis: Vec::new(),
            dirs: Vec::new(),
        }
    }
}

/// y = A x: the preconditioner's operator where it holds one, else the compressed rows.
fn product(pc: &dyn Preconditioner, csr: Option<&CsrMatrix>, x: &[f64], y: &mut [f64]) {
    match (pc.operator(), csr) {
        (Some(op), _) => op.apply(x, y),
        (None, Some(a)) => a.apply(x, y),
        (None, None) => unreachable!("the solve takes the compressed rows when needed"),
    }
}

/// y = A x and x . y, in one pass where the operator has one.
fn apply_dot(pc: &dyn Preconditioner, csr: Option<&CsrMatrix>, x: &[f64], y: &mut [f64]) -> f64 {
    match (pc.operator(), csr) {
        (Some(op), _) => op.apply_dot(x, y),
        (None, Some(a)) => a.apply_dot(x, y),
        (None, None) => unreachable!("the solve takes the compressed rows when needed"),
    }
}

/// ||b - A x||.
fn true_residual(
    pc: &dyn Preconditioner,
    csr: Option<&CsrMatrix>,
    b: &[f64],
    x: &[f64],
    tmp: &mut [f64],
) -> f64 {
    product(pc, csr, x, tmp);
    for (t, b) in tmp.iter_mut().zip(b) {
        *t = b - *t;
    }
    norm(tmp)
}

impl LinearSolver for Krylov {
    fn setup(&mut self, a: &mut SystemMatrix<'_>) -> Result<(), String> {
        let (r, t) = timed(|| self.pc.setup(a));
        self.setup_s += t;
        r?;
        self.anorm = match self.pc.operator() {
            Some(op) => op.inf_norm(),
            None => a.csr().inf_norm(),
        };
        Ok(())
    }
    fn lag_memory(&self) -> Option<super::LagMemory> {
        self.pc.lag_memory()
    }
    fn restore_lag(
        &mut self,
        a: &mut SystemMatrix<'_>,
        m: &super::LagMemory,
    ) -> Result<(), String> {
        self.pc.restore_lag(a, m)
    }
    fn solve(
        &mut self,
        a: &mut SystemMatrix<'_>,
        b: &[f64],
        x: &mut [f64],
    ) -> Result<SolveStats, String> {
        // The compressed rows, where the preconditioner holds no operator of its own.
        let csr = if self.pc.operator().is_none() {
            Some(a.csr())
        } else {
            None
        };
        let bn = norm(b);
        let stop = Stop {
            rel: self.rtol * bn,
            anorm: self.anorm,
            bn,
        };
        if bn == 0.0 {
            x.fill(0.0);
        }
        // The recursive residual can drift from the true one (BiCGStab especially); restart from
        // the current x until the true residual meets the tolerance, so convergence is never
        // reported falsely.
        let (res, solve_s) = timed(|| {
            let mut total = 0;
            let mut last_err = String::new();
            for _ in 0..4 {
                // A breakdown restarts from the current x (a new shadow residual), as does a
                // drifted recursive residual; only the iteration limit or non-finite x end it.
                match match self.method {
                    Method::Cg => cg::iterate(self, csr, b, x, stop),
                    Method::BiCgStab => bicgstab::iterate(self, csr, b, x, stop),
                    Method::Gmres(m, aug) => gmres::iterate(self, csr, b, x, stop, (m, aug)),
                } {
                    Ok(it) => total += it,
                    Err(e) if e.contains("broke down") && x.iter().all(|v| v.is_finite()) => {
                        last_err = e;
                        continue;
                    }
                    Err(e) => return Err(e),
                }
                if !all_finite(x) {
                    return Err("the iterate became non-finite".to_string());
                }
                if bn == 0.0 {
                    return Ok((total, 0.0));
                }
                let tr = true_residual(self.pc.as_ref(), csr, b, x, &mut self.tmp);
                if tr <= 2.0 * stop.rel.max(stop.floor(x)) {
                    return Ok((total, tr / bn));
                }
            }
            Err(format!(
                "the true residual {:e} stays above the tolerance {:e} (and the round-off floor {:e}) after 4 restarts {last_err}",
                true_residual(self.pc.as_ref(), csr, b, x, &mut self.tmp) / bn,
                self.rtol,
                stop.floor(x) / bn
            ))
        });
        let (iterations, relative_residual) = res?;
        self.pc.feedback(iterations);
        Ok(SolveStats {
            iterations,
            relative_residual,
            setup_s: std::mem::take(&mut self.setup_s),
            solve_s,
            reason: if bn == 0.0 {
                Converged::AbsoluteTolerance
            } else if relative_residual <= 2.0 * self.rtol {
                Converged::RelativeTolerance
            } else {
                Converged::RoundOff
            },
        })
    }
}
