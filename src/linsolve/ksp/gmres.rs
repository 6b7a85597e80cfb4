//! Restarted GMRES(m) (Saad and Schultz, SIAM J. Sci. Stat. Comput. 7, 1986), right-preconditioned,
//! modified Gram-Schmidt with Givens rotations, augmented across restarts (LGMRES).

use super::{Krylov, Stop, product};
use crate::kernels::{dot, norm};
use crate::linsolve::CsrMatrix;

krylov_solver! {
    /// Restarted GMRES(m), right-preconditioned, modified Gram-Schmidt with Givens rotations, with
    /// each cycle's space augmented by the last `augment` cycles' updates (LGMRES(m, k)).
    pub struct Gmres {
        /// Restart length m: Arnoldi vectors per cycle (doubled after a cycle that reduced the
        /// residual by less than a factor of 2, up to the larger of m and the cycle whose vectors
        /// take 128 MB).
        #[param(default = 30, min = 1, max = 10_000)]
        pub restart: usize,
        /// Augmentation vectors k of LGMRES(m, k): the last k cycles' updates join each cycle's
        /// space (0: plain restarted GMRES(m), which can stagnate on these matrices).
        #[param(default = 3, max = 1_000)]
        pub augment: usize,
    }
    preconditioner = Box::new(crate::linsolve::Multigrid::default()),
    "Preconditioner: by default multigrid, the fastest robust one (docs/guide.md \"Choosing a \
     linear solver\")."
}

/// The work vectors GMRES keeps in the Krylov method's shared work: the augmentation vectors, r
/// and w (its basis and directions grow in [`Krylov::basis`] and [`Krylov::dirs`]).
pub(super) fn vectors(aug: usize) -> usize {
    aug + 2
}

/// The cycles from the given x. Each cycle is flexible GMRES over the directions
/// M^-1 v_1, ..., M^-1 v_m of the Arnoldi process followed by the `aug` most recent cycles'
/// updates x_j - x_(j-1) (LGMRES: Baker, Jessup and Manteuffel, SIAM J. Matrix Anal. Appl. 26,
/// 2005), which keep across a restart part of the Krylov space it throws away. Restarted GMRES
/// stagnates on these SPD matrices, whose packed bands give a few small eigenvalues that a
/// short cycle cannot resolve (GMRES(30) + IC(0) from x = 0 on the sand scene's first matrix at
/// 150 x 50: no convergence in 5000 iterations, where CG takes 149), so a cycle that reduces the
/// residual by less than a factor of 2 doubles the next cycle's length: GMRES then tends to the
/// unrestarted method, whose residual is never above CG's in the same space. The doubling stops
/// at [`MAX_CYCLE_BYTES`] of Arnoldi vectors: a cycle of m vectors costs m^2 n, and with a
/// weak preconditioner on a packed state unbounded doubling reached thousands of vectors.
/// Most bytes the Arnoldi vectors of one GMRES cycle may take.
pub const MAX_CYCLE_BYTES: usize = 128 << 20;

pub(super) fn iterate(
    k: &mut Krylov,
    csr: Option<&CsrMatrix>,
    b: &[f64],
    x: &mut [f64],
    stop: Stop,
    (restart, aug): (usize, usize),
) -> Result<usize, String> {
    let n = x.len();
    let Krylov {
        work,
        pc,
        max_it,
        basis,
        dirs,
        ..
    } = k;
    let max_it = *max_it;
    let (kept, rest) = work.split_at_mut(aug);
    let (r, w) = rest.split_at_mut(1);
    let (r, w) = (&mut r[0], &mut w[0]);
    let mut m = restart;
    // Two vectors per Arnoldi step (the basis and the preconditioned directions).
    let longest = restart.max(MAX_CYCLE_BYTES / (16 * n.max(1)));
    // The augmentation vectors held so far (newest last, at most `aug`).
    let mut held = 0;
    let mut total = 0;
    let mut last_beta = f64::INFINITY;
    loop {
        product(pc.as_ref(), csr, x, w);
        for i in 0..n {
            r[i] = b[i] - w[i];
        }
        let beta = norm(r);
        if stop.met(beta, x) {
            return Ok(total);
        }
        if beta > 0.5 * last_beta {
            m = (2 * m).min(max_it.max(restart)).min(longest);
        }
        last_beta = beta;
        let s = m + held;
        while basis.len() < s + 1 {
            basis.push(vec![0.0; n]);
        }
        while dirs.len() < s {
            dirs.push(vec![0.0; n]);
        }
        let mut h = vec![0.0; (s + 1) * s];
        let (mut cs, mut sn, mut g) = (vec![0.0; s], vec![0.0; s], vec![0.0; s + 1]);
        for i in 0..n {
            basis[0][i] = r[i] / beta;
        }
        g[0] = beta;
        let tol = stop.rel.max(stop.floor(x));
        let mut k_used = 0;
        for k in 0..s {
            total += 1;
            if k < m {
                pc.apply(&basis[k], &mut dirs[k]);
            } else {
                dirs[k].copy_from_slice(&kept[k - m]);
            }
            product(pc.as_ref(), csr, &dirs[k], w);
            for j in 0..=k {
                let hjk = dot(w, &basis[j]);
                h[j * s + k] = hjk;
                for i in 0..n {
                    w[i] -= hjk * basis[j][i];
                }
            }
            let hn = norm(w);
            h[(k + 1) * s + k] = hn;
            if hn > 0.0 {
                for i in 0..n {
                    basis[k + 1][i] = w[i] / hn;
                }
            }
            for j in 0..k {
                let (a1, a2) = (h[j * s + k], h[(j + 1) * s + k]);
                h[j * s + k] = cs[j] * a1 + sn[j] * a2;
                h[(j + 1) * s + k] = -sn[j] * a1 + cs[j] * a2;
            }
            let (a1, a2) = (h[k * s + k], h[(k + 1) * s + k]);
            let d = a1.hypot(a2);
            cs[k] = if d > 0.0 { a1 / d } else { 1.0 };
            sn[k] = if d > 0.0 { a2 / d } else { 0.0 };
            h[k * s + k] = d;
            h[(k + 1) * s + k] = 0.0;
            g[k + 1] = -sn[k] * g[k];
            g[k] *= cs[k];
            k_used = k + 1;
            if g[k + 1].abs() <= tol || hn == 0.0 || total >= max_it {
                break;
            }
        }
        // Back substitution for y, then the update Z y, kept (normalised) for the next cycles.
        let mut y = vec![0.0; k_used];
        for i in (0..k_used).rev() {
            let mut acc = g[i];
            for j in i + 1..k_used {
                acc -= h[i * s + j] * y[j];
            }
            y[i] = acc / h[i * s + i];
        }
        w.fill(0.0);
        for (j, yj) in y.iter().enumerate() {
            for i in 0..n {
                w[i] += yj * dirs[j][i];
            }
        }
        for i in 0..n {
            x[i] += w[i];
        }
        if aug > 0 {
            let wn = norm(w);
            if wn > 0.0 && wn.is_finite() {
                if held == aug {
                    kept.rotate_left(1);
                    held -= 1;
                }
                for (kv, wv) in kept[held].iter_mut().zip(w.iter()) {
                    *kv = wv / wn;
                }
                held += 1;
            }
        }
        if total >= max_it {
            product(pc.as_ref(), csr, x, w);
            let res: f64 = (0..n).map(|i| (b[i] - w[i]).powi(2)).sum::<f64>().sqrt();
            if stop.met(res, x) {
                return Ok(total);
            }
            return Err(format!("GMRES did not converge in {max_it} iterations"));
        }
    }
}

krylov_spec!(
    Gmres,
    "gmres",
    "restarted GMRES(m) augmented by the last k cycles' updates (LGMRES), right-preconditioned",
    |s| format!(
        "gmres({},{})+{}",
        s.restart,
        s.augment,
        s.preconditioner.label()
    ),
    super::Method::Gmres(s.restart, s.augment),
    // The Arnoldi basis and its preconditioned directions, the augmentation vectors and their
    // images, r and w.
    2 * (s.restart + s.augment) + 2
);
