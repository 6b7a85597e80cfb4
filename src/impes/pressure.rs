//! Assembly of the pressure equation div(M (grad p + Bu rho_m e_y)) = dw/dt + 2 v_l (SPEC 1, 4).
//!
//! Two-point fluxes with harmonic-mean face mobility; rho_m at faces by arithmetic mean. The
//! outlet Dirichlet values are the discrete hydrostatic profile built from the same face densities
//! the y-fluxes use, so a stratified fluid at rest has zero face fluxes to round-off.
//! The matrix is assembled with the sign that makes it SPD: sum over faces of T (p_k - p_nb).

use crate::grid::Grid;
use crate::linsolve::CsrMatrix;

/// Harmonic mean 2ab / (a + b) (0 if both are 0).
#[inline]
pub fn harmonic(a: f64, b: f64) -> f64 {
    if a + b > 0.0 { 2.0 * a * b / (a + b) } else { 0.0 }
}

/// Inputs of one assembly (public so that solver studies can assemble matrices themselves).
pub struct PressureInputs<'a> {
    /// The mesh.
    pub grid: &'a Grid,
    /// Cell mobility M = w^3 / (12 mu_m).
    pub mob: &'a [f64],
    /// Cell relative density rho_m, or None when gravity is off (equal densities or g = 0).
    pub rho: Option<&'a [f64]>,
    /// Buoyancy number Bu.
    pub bu: f64,
    /// Inlet flux of every row (nondimensional, already times dy).
    pub inlet: &'a [f64],
    /// Volume source per cell, -(dw/dt + 2 v_l) * area, or None when zero.
    pub source: Option<&'a [f64]>,
}

/// Fills the values of `a` (fixed five-point pattern), the right-hand side and the outlet
/// Dirichlet profile `p_out` (one per row).
pub fn assemble(inp: &PressureInputs<'_>, a: &mut CsrMatrix, rhs: &mut [f64], p_out: &mut [f64]) {
    let g = inp.grid;
    let (nx, ny) = (g.nx, g.ny);
    let (rx, ry) = (g.dy / g.dx, g.dx / g.dy);
    a.vals.fill(0.0);
    match inp.source {
        Some(s) => rhs.copy_from_slice(s),
        None => rhs.fill(0.0),
    }
    // Outlet hydrostatic profile from the last column's face densities.
    match inp.rho {
        Some(rho) => {
            let mut p = -inp.bu * rho[g.cell(nx - 1, 0)] * 0.5 * g.dy;
            p_out[0] = p;
            for j in 1..ny {
                let rf = 0.5 * (rho[g.cell(nx - 1, j - 1)] + rho[g.cell(nx - 1, j)]);
                p -= inp.bu * rf * g.dy;
                p_out[j] = p;
            }
        }
        None => p_out.fill(0.0),
    }
    for j in 0..ny {
        for i in 0..nx {
            let k = g.cell(i, j);
            let row = a.row_ptr[k];
            // Row layout: [k - nx], [k - 1], k, [k + 1], [k + nx].
            let mut pos = row;
            let mk = inp.mob[k];
            let mut diag = 0.0;
            if j > 0 {
                let t = harmonic(mk, inp.mob[k - nx]) * ry;
                a.vals[pos] = -t;
                pos += 1;
                diag += t;
                if let Some(rho) = inp.rho {
                    // Flux up through the bottom face: T (p_D - p_k) - T Bu rho_f dy; its gravity
                    // part moves to the right-hand side of cell k with a minus sign.
                    let gf = t * inp.bu * 0.5 * (rho[k] + rho[k - nx]) * g.dy;
                    rhs[k] -= gf;
                }
            }
            if i > 0 {
                let t = harmonic(mk, inp.mob[k - 1]) * rx;
                a.vals[pos] = -t;
                pos += 1;
                diag += t;
            } else {
                rhs[k] += inp.inlet[j];
            }
            let dpos = pos;
            pos += 1;
            if i + 1 < nx {
                let t = harmonic(mk, inp.mob[k + 1]) * rx;
                a.vals[pos] = -t;
                pos += 1;
                diag += t;
            } else {
                let t = mk * 2.0 * rx;
                diag += t;
                rhs[k] += t * p_out[j];
            }
            if j + 1 < ny {
                let t = harmonic(mk, inp.mob[k + nx]) * ry;
                a.vals[pos] = -t;
                diag += t;
                if let Some(rho) = inp.rho {
                    let gf = t * inp.bu * 0.5 * (rho[k] + rho[k + nx]) * g.dy;
                    rhs[k] += gf;
                }
            }
            a.vals[dpos] = diag;
        }
    }
}

/// Face fluxes from the pressure: `qx` (x-faces, positive along +x) and `qy` (y-faces, positive
/// up), both total volume fluxes through the face (nondimensional, per face). Also returns the
/// inlet boundary pressure of every row in `p_in`.
pub fn face_fluxes(inp: &PressureInputs<'_>, p: &[f64], p_out: &[f64], qx: &mut [f64], qy: &mut [f64], p_in: &mut [f64]) {
    let g = inp.grid;
    let (nx, ny) = (g.nx, g.ny);
    let (rx, ry) = (g.dy / g.dx, g.dx / g.dy);
    for j in 0..ny {
        let k0 = g.cell(0, j);
        qx[g.xface(0, j)] = inp.inlet[j];
        p_in[j] = p[k0] + inp.inlet[j] / (inp.mob[k0] * 2.0 * rx);
        for i in 1..nx {
            let k = g.cell(i, j);
            qx[g.xface(i, j)] = harmonic(inp.mob[k - 1], inp.mob[k]) * rx * (p[k - 1] - p[k]);
        }
        let kl = g.cell(nx - 1, j);
        qx[g.xface(nx, j)] = inp.mob[kl] * 2.0 * rx * (p[kl] - p_out[j]);
    }
    for i in 0..nx {
        qy[g.yface(i, 0)] = 0.0;
        qy[g.yface(i, ny)] = 0.0;
    }
    for j in 1..ny {
        for i in 0..nx {
            let (kd, ku) = (g.cell(i, j - 1), g.cell(i, j));
            let t = harmonic(inp.mob[kd], inp.mob[ku]) * ry;
            let mut q = t * (p[kd] - p[ku]);
            if let Some(rho) = inp.rho {
                q -= t * inp.bu * 0.5 * (rho[kd] + rho[ku]) * g.dy;
            }
            qy[g.yface(i, j)] = q;
        }
    }
}
