//! Assembly of the pressure equation div(M (grad p + Bu rho_m e_y)) = dw/dt + 2 v_l (docs/model.md
//! "Equations").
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
use crate::linsolve::{FivePoint, FivePointMatrix};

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
    /// Inlet and outlet segments (None: the whole left edge takes `inlet`, the whole right
    /// edge is the outlet).
    pub boundary: Option<&'a super::Boundary>,
    /// Immobile particles and the mobility of their pack per cell (None: none; `mob` is then
    /// the whole cell's and the face mobility the harmonic mean).
    pub immobile: Option<ImmobileInputs<'a>>,
}

/// The immobile field of an assembly (docs/model.md "Immobile particles").
#[derive(Clone, Copy)]
pub struct ImmobileInputs<'a> {
    /// The packs.
    pub field: &'a super::Immobile,
    /// The mobility of a packed cell, M(w, C_max) from the packing closure.
    pub mob_pack: &'a [f64],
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

/// Face transmissibilities of one assembly, laid out like the face fluxes: `tx` on the x-faces
/// (the harmonic-mean mobility times dy / dx inside, 2 M dy / dx of the last cell on the outlet's
/// half-cell Dirichlet face, 0 on the inlet face, which carries a given flux) and `ty` on the
/// y-faces (harmonic mean times dx / dy inside, 0 on the walls). Computed once per assembly and
/// reused by [`face_fluxes`].
#[derive(Debug, Clone, Default)]
pub struct Transmissibility {
    /// x-faces, `Grid::xface` order.
    pub tx: Vec<f64>,
    /// y-faces, `Grid::yface` order.
    pub ty: Vec<f64>,
    /// A row of face terms (assembly workspace).
    row: Vec<f64>,
    /// With immobile particles: every cell's half-cell resistances \[west, east, south, north\]
    /// (empty otherwise).
    pub half: Vec<super::immobile::HalfResistances>,
}

impl Transmissibility {
    /// Zeros for the grid.
    pub fn new(g: &Grid) -> Self {
        Self {
            tx: vec![0.0; g.xfaces()],
            ty: vec![0.0; g.yfaces()],
            row: vec![0.0; g.nx + 1],
            half: Vec::new(),
        }
    }

    /// The matrix: the diagonal sums the four faces (absent faces hold 0: the inlet face
    /// carries a given flux, walls none; the outlet face holds the Dirichlet half-cell term).
    pub fn five_point(&self, g: &Grid) -> FivePoint<'_> {
        FivePoint {
            nx: g.nx,
            ny: g.ny,
            tx: &self.tx,
            ty: &self.ty,
        }
    }

    /// Fills both from the half-cell resistances of cells with immobile particles: a face's
    /// transmissibility is its length over the sum of its two half-cells' resistances (the
    /// outlet's over the last cell's east half-cell).
    fn compute_immobile(&mut self, g: &Grid, mob: &[f64], im: ImmobileInputs<'_>) {
        let (nx, ny) = (g.nx, g.ny);
        self.half.clear();
        let f = im.field;
        self.half.extend((0..nx * ny).map(|k| {
            super::immobile::half_resistances(
                f.fraction[k],
                f.side[k],
                mob[k],
                im.mob_pack[k],
                (g.dx, g.dy),
            )
        }));
        let h = &self.half;
        for j in 0..ny {
            let t = &mut self.tx[j * (nx + 1)..(j + 1) * (nx + 1)];
            let o = j * nx;
            t[0] = 0.0;
            for i in 1..nx {
                t[i] = g.dy / (h[o + i - 1][1] + h[o + i][0]);
            }
            t[nx] = g.dy / h[o + nx - 1][1];
        }
        self.ty[..nx].fill(0.0);
        self.ty[ny * nx..].fill(0.0);
        for j in 1..ny {
            for i in 0..nx {
                let (d, u) = ((j - 1) * nx + i, j * nx + i);
                self.ty[j * nx + i] = g.dx / (h[d][3] + h[u][2]);
            }
        }
    }

    /// The half-cell transmissibility of boundary face `f` (the face's length over its cell's
    /// half-cell resistance towards it).
    pub(crate) fn boundary_half(&self, f: &super::BoundaryFace, mob: &[f64], g: &Grid) -> f64 {
        if self.half.is_empty() {
            return mob[f.cell] * f.half;
        }
        let r = &self.half[f.cell];
        match (f.y_face, f.sign > 0.0) {
            (false, true) => g.dy / r[0],
            (false, false) => g.dy / r[1],
            (true, true) => g.dx / r[2],
            (true, false) => g.dx / r[3],
        }
    }

    /// Fills both from the cell mobilities, row by row (unit stride, vectorised).
    fn compute(&mut self, g: &Grid, mob: &[f64]) {
        let (nx, ny) = (g.nx, g.ny);
        let (rx, ry) = (g.dy / g.dx, g.dx / g.dy);
        for j in 0..ny {
            let m = &mob[j * nx..(j + 1) * nx];
            let t = &mut self.tx[j * (nx + 1)..(j + 1) * (nx + 1)];
            t[0] = 0.0;
            for (ti, (a, b)) in t[1..nx].iter_mut().zip(m.iter().zip(&m[1..])) {
                *ti = harmonic(*a, *b) * rx;
            }
            t[nx] = m[nx - 1] * 2.0 * rx;
        }
        self.ty[..nx].fill(0.0);
        self.ty[ny * nx..].fill(0.0);
        for j in 1..ny {
            let (md, mu) = (&mob[(j - 1) * nx..j * nx], &mob[j * nx..(j + 1) * nx]);
            for ((t, a), b) in self.ty[j * nx..(j + 1) * nx].iter_mut().zip(md).zip(mu) {
                *t = harmonic(*a, *b) * ry;
            }
        }
    }
}

/// Fills the transmissibilities `t` (the matrix: [`Transmissibility::five_point`]), the
/// right-hand side for the deviation p' from `p_h` (see the module docs; `p_h` is computed here
/// when gravity is on and left untouched otherwise) and the outlet Dirichlet profile `p_out` (one
/// per row).
pub fn assemble(
    inp: &PressureInputs<'_>,
    t: &mut Transmissibility,
    rhs: &mut [f64],
    p_out: &mut [f64],
    p_h: &mut [f64],
) {
    let g = inp.grid;
    let (nx, ny) = (g.nx, g.ny);
    match inp.immobile {
        None => {
            t.half.clear();
            t.compute(g, inp.mob);
        }
        Some(im) => t.compute_immobile(g, inp.mob, im),
    }
    match inp.source {
        Some(s) => rhs.copy_from_slice(s),
        None => rhs.fill(0.0),
    }
    for j in 0..ny {
        rhs[g.cell(0, j)] += inp.inlet[j];
    }
    if let Some(b) = inp.boundary {
        // Walls everywhere but on the segments: an inlet face adds its inflow, an outlet face
        // its half-cell term T (p_k - p_D) with p_D the deviation it holds (the hydrostatic
        // part of the face's pressure is its column's p_h, as for the whole-edge outlet).
        for j in 0..ny {
            t.tx[g.xface(nx, j)] = 0.0;
        }
        for (k, f) in b.faces.iter().enumerate() {
            if f.inlet {
                rhs[f.cell] += b.q_in[k];
            } else {
                let tf = t.boundary_half(f, inp.mob, g);
                if f.y_face {
                    t.ty[f.face] = tf;
                } else {
                    t.tx[f.face] = tf;
                }
                rhs[f.cell] += tf * b.p_out[k];
            }
        }
    }
    // Outlet hydrostatic profile: the last column's p_h.
    match inp.rho {
        Some(rho) => {
            hydrostatic(g, rho, inp.bu, p_h);
            for j in 0..ny {
                p_out[j] = p_h[g.cell(nx - 1, j)];
            }
            // The interior x-faces' T (p_h,L - p_h,R) moves to the right-hand side (outflow
            // T (p_k - p_L) = T (p'_k - p'_L) + T (p_h,k - p_h,L)); the outlet face's is zero
            // since p_out is the last column's p_h, and the y-faces' by construction of p_h.
            // Cell k gains the flux of its west face and loses that of its east one, in this
            // order (as face-by-face accumulation would); the faces' terms go to a row buffer
            // first so both passes vectorise. The inlet and outlet faces' terms are zero.
            let gf = &mut t.row;
            for j in 0..ny {
                let (o, f) = (j * nx, j * (nx + 1));
                let (tr, ph) = (&t.tx[f + 1..f + nx], &p_h[o..o + nx]);
                for ((g, t), (l, r)) in gf[1..nx].iter_mut().zip(tr).zip(ph.iter().zip(&ph[1..])) {
                    *g = t * (l - r);
                }
                let r = &mut rhs[o..o + nx];
                for (r, (w, e)) in r.iter_mut().zip(gf.iter().zip(&gf[1..])) {
                    *r = (*r + w) - e;
                }
            }
        }
        None => p_out.fill(0.0),
    }
}

/// The pressure system of a mobility field without gravity, for solver studies and tests:
/// returns the matrix and the right-hand side.
pub fn system_without_gravity(
    grid: &Grid,
    mob: &[f64],
    inlet: &[f64],
    source: Option<&[f64]>,
) -> (FivePointMatrix, Vec<f64>) {
    let (t, b) = faces_without_gravity(grid, mob, inlet, source);
    (FivePointMatrix::new(grid.nx, grid.ny, t.tx, t.ty), b)
}

/// The same system as face transmissibilities (its matrix: [`Transmissibility::five_point`])
/// and the right-hand side.
pub fn faces_without_gravity(
    grid: &Grid,
    mob: &[f64],
    inlet: &[f64],
    source: Option<&[f64]>,
) -> (Transmissibility, Vec<f64>) {
    let inp = PressureInputs {
        grid,
        mob,
        rho: None,
        bu: 0.0,
        inlet,
        source,
        boundary: None,
        immobile: None,
    };
    let (mut b, mut p_out) = (vec![0.0; grid.cells()], vec![0.0; grid.ny]);
    let mut t = Transmissibility::new(grid);
    assemble(&inp, &mut t, &mut b, &mut p_out, &mut []);
    (t, b)
}

/// Face fluxes from the deviation `pd` = p', `p_h` (ignored without gravity) and the
/// transmissibilities of the assembly that produced `pd`: `qx` (x-faces, positive along +x) and
/// `qy` (y-faces, positive up), both total volume fluxes through the face (nondimensional).
/// Writes the full pressure into `p` and the inlet boundary pressure of every row into `p_in`.
#[allow(clippy::too_many_arguments)]
pub fn face_fluxes(
    inp: &PressureInputs<'_>,
    t: &Transmissibility,
    pd: &[f64],
    p_h: &[f64],
    p: &mut [f64],
    qx: &mut [f64],
    qy: &mut [f64],
    p_in: &mut [f64],
) {
    let g = inp.grid;
    let (nx, ny) = (g.nx, g.ny);
    let rx = g.dy / g.dx;
    let grav = inp.rho.is_some();
    if grav {
        for ((p, d), h) in p.iter_mut().zip(pd).zip(p_h) {
            *p = d + h;
        }
    } else {
        p.copy_from_slice(pd);
    }
    for j in 0..ny {
        let (o, f) = (j * nx, j * (nx + 1));
        let (q, tx) = (&mut qx[f..f + nx + 1], &t.tx[f..f + nx + 1]);
        q[0] = inp.inlet[j];
        p_in[j] = p[o]
            + if t.half.is_empty() {
                inp.inlet[j] / (inp.mob[o] * 2.0 * rx)
            } else {
                inp.inlet[j] * t.half[o][0] / g.dy
            };
        let pr = &pd[o..o + nx];
        if grav {
            let hr = &p_h[o..o + nx];
            for i in 1..nx {
                q[i] = tx[i] * ((pr[i - 1] - pr[i]) + (hr[i - 1] - hr[i]));
            }
        } else {
            for i in 1..nx {
                q[i] = tx[i] * (pr[i - 1] - pr[i]);
            }
        }
        q[nx] = tx[nx] * pr[nx - 1];
    }
    qy[..nx].fill(0.0);
    qy[ny * nx..].fill(0.0);
    for j in 1..ny {
        let (pdn, pup) = (&pd[(j - 1) * nx..j * nx], &pd[j * nx..(j + 1) * nx]);
        let (q, ty) = (&mut qy[j * nx..(j + 1) * nx], &t.ty[j * nx..(j + 1) * nx]);
        for i in 0..nx {
            q[i] = ty[i] * (pdn[i] - pup[i]);
        }
    }
    if let Some(b) = inp.boundary {
        // Each segment face's flux into the channel, stored along +x / +y.
        for (k, f) in b.faces.iter().enumerate() {
            let into = if f.inlet {
                b.q_in[k]
            } else {
                let tf = if f.y_face { t.ty[f.face] } else { t.tx[f.face] };
                tf * (b.p_out[k] - pd[f.cell])
            };
            if f.y_face {
                qy[f.face] = f.sign * into;
            } else {
                qx[f.face] = f.sign * into;
            }
        }
    }
}

/// The benchmark pressure systems (criterion's `scaling` and `solvers` groups,
/// `examples/multigrid_scan.rs`): the linear channel (w = 1 - 0.7 x on a 1 x 0.2 domain) with clear
/// fluid, mobility w^3 / 12, or `packed`: a band 0.65 <= x < 0.714 across the whole section at
/// the packed-bed mobility w 2.26e-5 / 100 (about 1e6 below its neighbours, as near a bridge).
pub fn model_system(nx: usize, ny: usize, packed: bool) -> (FivePointMatrix, Vec<f64>) {
    let g = proppant::grid::Grid::new(nx, ny, 0.2);
    let mob = model_mobility(&g, packed);
    let inlet = vec![g.dy; ny];
    system_without_gravity(&g, &mob, &inlet, None)
}

/// The cell mobilities of [`model_system`] on the grid `g`.
pub fn model_mobility(g: &Grid, packed: bool) -> Vec<f64> {
    let (xc, _) = g.cell_centres();
    xc.iter()
        .map(|&x| {
            let w = 1.0 - 0.7 * x;
            if packed && (0.65..0.714).contains(&x) {
                w * 2.26e-5 / 1e2
            } else {
                w * w * w / 12.0
            }
        })
        .collect()
}
