//! Assembly of the pressure equation div(M (grad p + Bu rho_m e_y)) = dw/dt + 2 v_l (SPEC 1, 4).
//!
//! Two-point fluxes with harmonic-mean face mobility; rho_m at faces by arithmetic mean. The
//! outlet Dirichlet values are the discrete hydrostatic profile built from the same face densities
//! the y-fluxes use, so a stratified fluid at rest has zero face fluxes to round-off.
//! The matrix is assembled with the sign that makes it SPD: sum over faces of T (p_k - p_nb).
//!
//! With gravity the unknown is the deviation p' = p - p_h from the discrete hydrostatic pressure
//! p_h of each column (built from that column's face densities, and equal to the outlet Dirichlet
//! profile in the last column). This is the same linear system after a change of variables, but
//! the large hydrostatic part never passes through the solver, so a laterally uniform
//! stratification gives p' = 0 and zero fluxes exactly, not just to the solver's round-off.

use crate::grid::Grid;
use crate::linsolve::CsrMatrix;

/// Harmonic mean 2ab / (a + b) (0 if both are 0).
#[inline]
pub fn harmonic(a: f64, b: f64) -> f64 {
    if a + b > 0.0 {
        2.0 * a * b / (a + b)
    } else {
        0.0
    }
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

/// Discrete hydrostatic pressure of every column, p_h(i, 0) = -Bu rho dy / 2 and
/// p_h(i, j) = p_h(i, j - 1) - Bu rho_f dy with rho_f the arithmetic face density.
pub fn hydrostatic(g: &Grid, rho: &[f64], bu: f64, p_h: &mut [f64]) {
    let nx = g.nx;
    for i in 0..nx {
        p_h[i] = -bu * rho[i] * 0.5 * g.dy;
    }
    for j in 1..g.ny {
        for i in 0..nx {
            let k = j * nx + i;
            p_h[k] = p_h[k - nx] - bu * 0.5 * (rho[k - nx] + rho[k]) * g.dy;
        }
    }
}

/// Fills the values of `a` (fixed five-point pattern), the right-hand side for the deviation p'
/// from `p_h` (see the module docs; `p_h` is computed here when gravity is on and left untouched
/// otherwise) and the outlet Dirichlet profile `p_out` (one per row).
pub fn assemble(
    inp: &PressureInputs<'_>,
    a: &mut CsrMatrix,
    rhs: &mut [f64],
    p_out: &mut [f64],
    p_h: &mut [f64],
) {
    let g = inp.grid;
    let (nx, ny) = (g.nx, g.ny);
    let (rx, ry) = (g.dy / g.dx, g.dx / g.dy);
    a.vals.fill(0.0);
    match inp.source {
        Some(s) => rhs.copy_from_slice(s),
        None => rhs.fill(0.0),
    }
    // Outlet hydrostatic profile: the last column's p_h.
    match inp.rho {
        Some(rho) => {
            hydrostatic(g, rho, inp.bu, p_h);
            for j in 0..ny {
                p_out[j] = p_h[g.cell(nx - 1, j)];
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
                // The y-face gravity term T (p_h,D - p_h,k - Bu rho_f dy) is zero by construction.
            }
            if i > 0 {
                let t = harmonic(mk, inp.mob[k - 1]) * rx;
                a.vals[pos] = -t;
                pos += 1;
                diag += t;
                if inp.rho.is_some() {
                    // Outflow T (p_k - p_L) = T (p'_k - p'_L) + T (p_h,k - p_h,L).
                    rhs[k] -= t * (p_h[k] - p_h[k - 1]);
                }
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
                if inp.rho.is_some() {
                    rhs[k] -= t * (p_h[k] - p_h[k + 1]);
                }
            } else {
                // Outlet: T (p_k - p_out) = T p'_k since p_out is this column's p_h (0 without gravity).
                diag += mk * 2.0 * rx;
            }
            if j + 1 < ny {
                let t = harmonic(mk, inp.mob[k + nx]) * ry;
                a.vals[pos] = -t;
                diag += t;
            }
            a.vals[dpos] = diag;
        }
    }
}

/// The pressure system of a mobility field without gravity, for solver studies and tests:
/// returns the matrix on the five-point pattern and the right-hand side.
pub fn system_without_gravity(
    grid: &Grid,
    mob: &[f64],
    inlet: &[f64],
    source: Option<&[f64]>,
) -> (CsrMatrix, Vec<f64>) {
    let inp = PressureInputs {
        grid,
        mob,
        rho: None,
        bu: 0.0,
        inlet,
        source,
    };
    let mut a = CsrMatrix::from_rows(&grid.five_point_rows());
    let (mut b, mut p_out) = (vec![0.0; grid.cells()], vec![0.0; grid.ny]);
    assemble(&inp, &mut a, &mut b, &mut p_out, &mut []);
    (a, b)
}

/// Face fluxes from the deviation `pd` = p' and `p_h` (ignored without gravity): `qx` (x-faces,
/// positive along +x) and `qy` (y-faces, positive up), both total volume fluxes through the face
/// (nondimensional). Writes the full pressure into `p` and the inlet boundary pressure of every
/// row into `p_in`.
pub fn face_fluxes(
    inp: &PressureInputs<'_>,
    pd: &[f64],
    p_h: &[f64],
    p: &mut [f64],
    qx: &mut [f64],
    qy: &mut [f64],
    p_in: &mut [f64],
) {
    let g = inp.grid;
    let (nx, ny) = (g.nx, g.ny);
    let (rx, ry) = (g.dy / g.dx, g.dx / g.dy);
    let grav = inp.rho.is_some();
    for k in 0..g.cells() {
        p[k] = if grav { pd[k] + p_h[k] } else { pd[k] };
    }
    for j in 0..ny {
        let k0 = g.cell(0, j);
        qx[g.xface(0, j)] = inp.inlet[j];
        p_in[j] = p[k0] + inp.inlet[j] / (inp.mob[k0] * 2.0 * rx);
        for i in 1..nx {
            let k = g.cell(i, j);
            let mut dp = pd[k - 1] - pd[k];
            if grav {
                dp += p_h[k - 1] - p_h[k];
            }
            qx[g.xface(i, j)] = harmonic(inp.mob[k - 1], inp.mob[k]) * rx * dp;
        }
        let kl = g.cell(nx - 1, j);
        qx[g.xface(nx, j)] = inp.mob[kl] * 2.0 * rx * pd[kl];
    }
    for i in 0..nx {
        qy[g.yface(i, 0)] = 0.0;
        qy[g.yface(i, ny)] = 0.0;
    }
    for j in 1..ny {
        for i in 0..nx {
            let (kd, ku) = (g.cell(i, j - 1), g.cell(i, j));
            qy[g.yface(i, j)] = harmonic(inp.mob[kd], inp.mob[ku]) * ry * (pd[kd] - pd[ku]);
        }
    }
}
