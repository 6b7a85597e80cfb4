//! BiCGStab (van der Vorst, SIAM J. Sci. Stat. Comput. 13, 1992), right-preconditioned.

use super::{Krylov, Stop, product};
use crate::kernels::{dot, norm};
use crate::linsolve::CsrMatrix;

krylov_solver! {
    /// BiCGStab (van der Vorst), right-preconditioned; the paper's solver.
    pub struct BiCgStab {}
    preconditioner = Box::new(crate::linsolve::Multigrid {
        precision: crate::linsolve::Precision::F64,
        ..Default::default()
    }),
    "Preconditioner: by default multigrid in f64 arithmetic, the fastest robust one \
     (docs/guide.md \"Choosing a linear solver\"; the f32 cycle is not exactly linear, which \
     BiCGStab's short recurrences need on packed states)."
}

pub(super) fn iterate(
    k: &mut Krylov,
    csr: Option<&CsrMatrix>,
    b: &[f64],
    x: &mut [f64],
    stop: Stop,
) -> Result<usize, String> {
    let n = x.len();
    let Krylov {
        work, pc, max_it, ..
    } = k;
    let [r, r0, p, v, s, t, ph, sh] = &mut work[..] else {
        unreachable!()
    };
    product(pc.as_ref(), csr, x, v);
    for i in 0..n {
        r[i] = b[i] - v[i];
    }
    if stop.met(norm(r), x) {
        return Ok(0);
    }
    r0.copy_from_slice(r);
    let (mut rho, mut alpha, mut omega) = (1.0, 1.0, 1.0);
    v.fill(0.0);
    p.fill(0.0);
    for it in 1..=*max_it {
        let rho_new = dot(r0, r);
        if rho_new == 0.0 || omega == 0.0 || !rho_new.is_finite() {
            return Err(format!(
                "BiCGStab broke down at iteration {it} (rho = {rho_new}, omega = {omega})"
            ));
        }
        let beta = (rho_new / rho) * (alpha / omega);
        rho = rho_new;
        for i in 0..n {
            p[i] = r[i] + beta * (p[i] - omega * v[i]);
        }
        pc.apply(p, ph);
        product(pc.as_ref(), csr, ph, v);
        alpha = rho / dot(r0, v);
        if !alpha.is_finite() {
            return Err(format!(
                "BiCGStab broke down at iteration {it} (alpha = {alpha})"
            ));
        }
        for i in 0..n {
            s[i] = r[i] - alpha * v[i];
        }
        if stop.met(norm(s), x) {
            for i in 0..n {
                x[i] += alpha * ph[i];
            }
            return Ok(it);
        }
        pc.apply(s, sh);
        product(pc.as_ref(), csr, sh, t);
        omega = dot(t, s) / dot(t, t);
        if !omega.is_finite() {
            // Keep the half step, so a restart continues from a better x.
            for i in 0..n {
                x[i] += alpha * ph[i];
            }
            return Err(format!(
                "BiCGStab broke down at iteration {it} (omega = {omega})"
            ));
        }
        for i in 0..n {
            x[i] += alpha * ph[i] + omega * sh[i];
            r[i] = s[i] - omega * t[i];
        }
        if stop.met(norm(r), x) {
            return Ok(it);
        }
    }
    Err(format!(
        "BiCGStab did not converge in {} iterations",
        *max_it
    ))
}

krylov_spec!(
    BiCgStab,
    "bicgstab",
    "BiCGStab, right-preconditioned (the paper's solver)",
    |s| format!("bicgstab+{}", s.preconditioner.label()),
    super::Method::BiCgStab,
    10
);
