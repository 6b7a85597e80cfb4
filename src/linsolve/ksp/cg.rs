//! Preconditioned conjugate gradients (Hestenes and Stiefel 1952), with the flexible
//! (Polak-Ribiere) beta.

use super::{Krylov, Stop, apply_dot, product};
use crate::kernels::{cg_update, dot, norm};
use crate::linsolve::{CsrMatrix, Multigrid};

krylov_solver! {
    /// Preconditioned conjugate gradients (SPD matrices, SPD preconditioners): the default solver,
    /// with the multigrid preconditioner.
    pub struct Cg {}
    preconditioner = Box::new(Multigrid::default()),
    "Preconditioner (`[linear_solver.preconditioner] type = ...`)."
}

/// The iterations from the given x.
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
    let [r, z, p, q] = &mut work[..] else {
        unreachable!()
    };
    product(pc.as_ref(), csr, x, q);
    // Zipped, so that it vectorises (indexed, its bounds checks kept it scalar).
    for ((r, b), q) in r.iter_mut().zip(&b[..n]).zip(&q[..n]) {
        *r = b - q;
    }
    if stop.met(norm(r), x) {
        return Ok(0);
    }
    pc.apply(r, z);
    p.copy_from_slice(z);
    let mut rz = dot(r, z);
    for it in 1..=*max_it {
        // The product and p . A p in one pass where the operator has one.
        let pq = apply_dot(pc.as_ref(), csr, p, q);
        if !(pq > 0.0) {
            return Err(format!(
                "CG: p^T A p = {pq} at iteration {it}: the matrix or preconditioner is not SPD"
            ));
        }
        let alpha = rz / pq;
        // One pass: the updates, ||r|| and ||x|| (for the round-off floor).
        let (rn, xn) = cg_update(x, r, p, q, alpha);
        if stop.met_with_xnorm(rn, xn) {
            return Ok(it);
        }
        // Flexible (Polak-Ribiere) beta = (z', r' - r) / (z, r) = -alpha (z', q) / (z, r): equal
        // to Fletcher-Reeves' (z', r') / (z, r) for an exactly linear preconditioner, and
        // robust when it is not (the f32 multigrid cycle), where the latter stagnates.
        let (rz_new, zq) = pc.apply_dot2(r, z, q);
        let beta = -alpha * zq / rz;
        rz = rz_new;
        for (pi, zi) in p.iter_mut().zip(z.iter()) {
            *pi = zi + beta * *pi;
        }
    }
    Err(format!("CG did not converge in {max_it} iterations"))
}

krylov_spec!(
    Cg,
    "cg",
    "preconditioned conjugate gradients (SPD)",
    |s| format!("cg+{}", s.preconditioner.label()),
    super::Method::Cg,
    10
);
