//! Explicit second-order TVD transport of the particle volume w C (docs/model.md "Transport").
//!
//! MUSCL reconstruction of C with a symmetric slope limiter (phi(r) <= min(phi_max, 2r),
//! phi_max <= 2), upwinded by the sign of the face flux, SSPRK(s,2) in time (`numerics.stages`,
//! default s = 2: Heun) with the face fluxes frozen over the step (IMPES). Settling uses the
//! Godunov flux of the hindered flux C f(C), which is not monotone in C.
//!
//! Time-step bound. With such a limiter every reconstructed face value of cell k lies in
//! [0, a C_k] with a = 1 + phi_max / 2 ([`Limiter::face_factor`]: 2 for MC, superbee and van
//! Leer, 1.5 for minmod, 1 for upwind), and every Godunov settling flux out of k is at most
//! |v_St| w_f dx a C_k (C f(C) <= C). So an Euler stage keeps w C >= 0 if
//! dt <= A w_k / (a sum_f (B_f |q_f| + B_f |v_St| w_f dx)) over the faces through which k loses
//! particles (inflow faces carry face values >= 0 and only add); in 1D with constant
//! coefficients the same bound is the classical TVD condition of Harten's lemma (Courant number
//! 1 / a: 1/2 for phi <= 2, 2/3 for minmod, 1 for upwind). SSPRK(s,2) is a convex combination
//! of the start and of Euler stages of dt / (s - 1) (`Simulation::advance`), so its step may be
//! s - 1 times this bound. A cell with C = 0 has face values 0 and loses nothing, so the bound
//! is taken only over the cells that can hold particles at the start of one of the step's
//! stages ([`bound_reach`]): clear fluid, however fast, does not shorten the step. The upper
//! bound C <= C_max is enforced by the packing limiter, which scales the fluxes into a full cell
//! conservatively (the same face flux leaves the donor).

mod bound;
#[cfg(test)]
mod tests;

pub(crate) use bound::{bound_reach, step_bound};
use bound::{nonzero_range, rows_hull};

use super::boundary::Boundary;
use crate::grid::Grid;
use crate::scene::Limiter;

/// Settling data (absent when settling is off).
pub(crate) struct Settling<'a> {
    /// v_St w_f dx per y-face (signed: > 0 downward).
    pub coef: &'a [f64],
    /// argmax of C f(C) on [0, C_max].
    pub cstar: f64,
    pub law: &'a dyn crate::closures::settling::SettlingLaw,
}

/// Everything one transport stage reads besides the concentration.
pub(crate) struct StageInputs<'a> {
    pub grid: &'a Grid,
    pub limiter: Limiter,
    pub qx: &'a [f64],
    pub qy: &'a [f64],
    /// Particle mobility of x- and y-faces; None when no criterion arrests anything (B = 1).
    pub bx: Option<&'a [f64]>,
    pub by: Option<&'a [f64]>,
    /// Concentration entering at the inlet.
    pub c_in: f64,
    pub settling: Option<Settling<'a>>,
    pub cmax: f64,
    /// Inlet and outlet segments (None: the paper's boundaries, handled in the sweep).
    pub boundary: Option<&'a Boundary>,
}

/// Workspace of the transport (allocated once per run).
pub(crate) struct Transport {
    /// Row buffers of the x slopes and of two rows' y slopes.
    sx: Vec<f64>,
    sy: Vec<f64>,
    sy2: Vec<f64>,
    pub fx: Vec<f64>,
    pub fy: Vec<f64>,
    ylo: Vec<f64>,
    yhi: Vec<f64>,
    flo: Vec<f64>,
    fhi: Vec<f64>,
    /// Cells (k, row j) the packing limiter checks next; the row comes along so that no cell's
    /// faces need an integer division.
    stack: Vec<(usize, usize)>,
    /// Cells whose inflow the packing limiter scaled (their neighbours are updated again too).
    touched: Vec<(usize, usize)>,
    /// Starts of the blocks of a row that hold an overfull cell (`stage`).
    blocks: Vec<usize>,
    queued: Vec<bool>,
    /// Scalings of each cell in this stage (0 outside `touched`).
    visits: Vec<u8>,
    /// Number of flux scalings by the packing limiter in the last step.
    pub limited: usize,
    /// Per row, the half-open range of cells with C != 0 in the last `fluxes` call (empty: 0..0).
    extent: Vec<(usize, usize)>,
    /// false: every row's range is the whole row (the reference the unit tests compare with).
    skip_clear: bool,
    /// Per row j, the first interior x-face (>= 1) from which `fx` is known to be 0 up to the
    /// outlet face (exclusive), and the first column from which the y-faces below row j are 0:
    /// clear rows' tails are then zeroed once, not on every call (a memset per call is a
    /// noticeable part of a sand run).
    fx_zero: Vec<usize>,
    fy_zero: Vec<usize>,
}

impl Transport {
    pub fn new(g: &Grid) -> Self {
        let n = g.cells();
        Self {
            sx: vec![0.0; g.nx],
            sy: vec![0.0; g.nx],
            sy2: vec![0.0; g.nx],
            fx: vec![0.0; g.xfaces()],
            fy: vec![0.0; g.yfaces()],
            ylo: vec![0.0; g.yfaces()],
            yhi: vec![0.0; g.yfaces()],
            flo: vec![0.0; g.yfaces()],
            fhi: vec![0.0; g.yfaces()],
            stack: Vec::with_capacity(n),
            touched: Vec::new(),
            blocks: Vec::new(),
            queued: vec![false; n],
            visits: vec![0; n],
            limited: 0,
            extent: vec![(0, 0); g.ny],
            skip_clear: true,
            fx_zero: vec![1; g.ny],
            fy_zero: vec![0; g.ny + 1],
        }
    }

    /// Every row's range is the whole row: nothing is skipped as clear (segments can feed any
    /// boundary cell).
    pub fn full_rows(&mut self) {
        self.skip_clear = false;
    }

    /// Particle face fluxes (per face, nondimensional) of concentration field `c`.
    pub fn fluxes(&mut self, s: &StageInputs<'_>, c: &[f64]) {
        let nx = s.grid.nx;
        for (e, row) in self.extent.iter_mut().zip(c.chunks_exact(nx)) {
            *e = if self.skip_clear {
                nonzero_range(row)
            } else {
                (0, nx)
            };
        }
        self.fluxes_known(s, c);
    }

    /// [`Transport::fluxes`] of a `c` whose rows' ranges with C != 0 ([`nonzero_range`]) are
    /// `extent`: the step's first stage reuses those the step bound found ([`bound_reach`]), so
    /// each step scans its start's rows once.
    pub fn fluxes_given(&mut self, s: &StageInputs<'_>, c: &[f64], extent: &[(usize, usize)]) {
        if self.skip_clear {
            self.extent.copy_from_slice(extent);
        } else {
            self.extent.fill((0, s.grid.nx));
        }
        self.fluxes_known(s, c);
    }

    fn fluxes_known(&mut self, s: &StageInputs<'_>, c: &[f64]) {
        // One monomorphised loop per limiter: the match is outside the cell loop.
        match s.limiter {
            Limiter::Upwind => self.fluxes_with(s, c, |_, _| 0.0),
            Limiter::Minmod => self.fluxes_with(s, c, |a, b| Limiter::Minmod.slope(a, b)),
            Limiter::VanLeer => self.fluxes_with(s, c, |a, b| Limiter::VanLeer.slope(a, b)),
            Limiter::Superbee => self.fluxes_with(s, c, |a, b| Limiter::Superbee.slope(a, b)),
            Limiter::Mc => self.fluxes_with(s, c, |a, b| Limiter::Mc.slope(a, b)),
        }
        if let Some(b) = s.boundary {
            self.segment_fluxes(s, c, b);
        }
    }

    /// The particle fluxes of the segments' faces: an inlet's carries its concentration, an
    /// outlet's the cell's (zero gradient, in either direction); the sweep left the other
    /// boundary faces (walls) at zero.
    fn segment_fluxes(&mut self, s: &StageInputs<'_>, c: &[f64], b: &Boundary) {
        for (k, f) in b.faces.iter().enumerate() {
            let (q, out, mobility) = if f.y_face {
                (s.qy[f.face], &mut self.fy[f.face], s.by.map(|v| v[f.face]))
            } else {
                (s.qx[f.face], &mut self.fx[f.face], s.bx.map(|v| v[f.face]))
            };
            let conc = if f.inlet { b.c_in[k] } else { c[f.cell] };
            *out = q * conc * mobility.unwrap_or(1.0);
        }
    }

    /// MUSCL face values and upwind fluxes in one sweep over the rows: the limited slopes live
    /// in row buffers (x slopes of row j, y slopes of rows j - 1 and j) that stay in L1, so each
    /// field crosses memory once (first order next to walls and the outlet).
    ///
    /// Clear fluid costs nothing: C >= 0, so a cell with C = 0 is a local minimum, its limited
    /// slope is 0 (the limiters vanish for r <= 0) and so are its face values. A face flux is
    /// then nonzero only next to a cell with C != 0, and each row computes only the faces
    /// around its cells with C != 0 and the rows next to it (most cells of the paper scenes are
    /// clear for most of a run); the other fluxes are 0.
    fn fluxes_with(&mut self, s: &StageInputs<'_>, c: &[f64], slope: impl Fn(f64, f64) -> f64) {
        let g = s.grid;
        let (nx, ny) = (g.nx, g.ny);
        let settle = s.settling.is_some();
        let extent = &self.extent;
        let hull = |j0: usize, j1: usize| rows_hull(extent, j0, j1, nx);
        let (sx, mut sy_dn, mut sy_up) = (&mut self.sx, &mut self.sy, &mut self.sy2);
        // Row j's y slopes on the columns where the faces below and above it can be nonzero.
        let y_slopes = |j: usize, out: &mut [f64]| {
            if j == 0 || j + 1 == ny {
                out.fill(0.0);
            } else {
                let (lo, hi) = hull(j - 1, j + 1);
                let r = j * nx;
                let (cd, cm, cu) = (&c[r - nx..r], &c[r..r + nx], &c[r + nx..r + 2 * nx]);
                for i in lo..hi {
                    out[i] = slope(cm[i] - cd[i], cu[i] - cm[i]);
                }
            }
        };
        y_slopes(0, sy_dn);
        for j in 0..ny {
            let r = j * nx;
            let fr = j * (nx + 1);
            let cr = &c[r..r + nx];
            let (qx, fx) = (&s.qx[fr..fr + nx + 1], &mut self.fx[fr..fr + nx + 1]);
            // Inlet: the prescribed flux carries C_in (it is never negative).
            fx[0] = qx[0] * s.c_in;
            // Interior faces fa..fi of the cells a..b with C != 0 (face i lies between cells
            // i - 1 and i) can carry particles; they read the slopes of cells fa - 1 .. fi.
            let (a, b) = extent[j];
            let (fa, fi) = if a < b {
                (a.max(1), (b + 1).min(nx))
            } else {
                (1, 1)
            };
            fx[1..fa].fill(0.0);
            // Faces fi.. up to the outlet: zero, and known so from the last call on from fx_zero.
            let z = &mut self.fx_zero[j];
            if fi < *z {
                fx[fi..*z].fill(0.0);
            }
            *z = fi;
            fx[nx] = 0.0;
            if a < b {
                // Ghost at the inlet: the injected concentration; zero gradient at the outlet.
                // The interior loop apart, so that it vectorises.
                let (sa, sb) = (fa - 1, fi);
                if sa == 0 {
                    let ghost = s.boundary.map_or(s.c_in, |b| b.ghost_left[j]);
                    sx[0] = if nx > 1 {
                        slope(cr[0] - ghost, cr[1] - cr[0])
                    } else {
                        0.0
                    };
                }
                for i in sa.max(1)..sb.min(nx - 1) {
                    sx[i] = slope(cr[i] - cr[i - 1], cr[i + 1] - cr[i]);
                }
                if sb == nx && nx > 1 {
                    sx[nx - 1] = 0.0;
                }
                for i in fa..fi {
                    let q = qx[i];
                    let cf = if q >= 0.0 {
                        cr[i - 1] + 0.5 * sx[i - 1]
                    } else {
                        cr[i] - 0.5 * sx[i]
                    };
                    fx[i] = q * cf;
                }
                // Outlet: zero-gradient, so the boundary value is the last cell's.
                fx[nx] = qx[nx] * cr[nx - 1];
            }
            if let Some(bx) = s.bx {
                let bx = &bx[fr..fr + nx + 1];
                fx[0] *= bx[0];
                for (f, b) in fx[fa..fi].iter_mut().zip(&bx[fa..fi]) {
                    *f *= b;
                }
                if a < b {
                    fx[nx] *= bx[nx];
                }
            }
            if j == 0 {
                continue;
            }
            // y faces between rows j - 1 and j: nonzero only on columns where either row has
            // C != 0.
            y_slopes(j, sy_up);
            let (lo, hi) = match hull(j - 1, j) {
                (lo, hi) if lo < hi => (lo, hi),
                _ => (0, 0),
            };
            let (cd, f0) = (&c[r - nx..r], r);
            let (qy, fy) = (&s.qy[f0..f0 + nx], &mut self.fy[f0..f0 + nx]);
            fy[..lo].fill(0.0);
            // Columns hi..: zero, and known so from the last call on from fy_zero.
            let z = &mut self.fy_zero[j];
            if hi < *z {
                fy[hi..*z].fill(0.0);
            }
            *z = hi;
            for i in lo..hi {
                let lo = cd[i] + 0.5 * sy_dn[i];
                let hi = cr[i] - 0.5 * sy_up[i];
                let q = qy[i];
                fy[i] = q * if q >= 0.0 { lo } else { hi };
            }
            if settle {
                self.ylo[f0 + lo..f0 + hi.max(lo)]
                    .iter_mut()
                    .zip(cd[lo..].iter().zip(sy_dn[lo..].iter()))
                    .for_each(|(o, (c, d))| *o = c + 0.5 * d);
                self.yhi[f0 + lo..f0 + hi.max(lo)]
                    .iter_mut()
                    .zip(cr[lo..].iter().zip(sy_up[lo..].iter()))
                    .for_each(|(o, (c, d))| *o = c - 0.5 * d);
            } else if let Some(by) = s.by {
                for (f, b) in fy[lo..hi.max(lo)].iter_mut().zip(&by[f0 + lo..]) {
                    *f *= b;
                }
            }
            std::mem::swap(&mut sy_dn, &mut sy_up);
        }
        self.fy[..nx].fill(0.0);
        self.fy[ny * nx..].fill(0.0);
        if let Some(st) = &s.settling {
            // Godunov flux of F(C) = -v_St w dx C f(C) (positive up) between the states below (lo)
            // and above (hi) each interior face; C f(C) is unimodal with its maximum at cstar.
            // Only the faces next to a row's cells with C != 0 (both states 0 give 0).
            let mut gstar = [0.0];
            st.law.hindrance(&[st.cstar], s.cmax, &mut gstar);
            let gstar = st.cstar * gstar[0];
            for j in 1..ny {
                let (lo, hi) = hull(j - 1, j);
                if lo >= hi {
                    continue;
                }
                let range = j * nx + lo..j * nx + hi;
                st.law.hindrance(
                    &self.ylo[range.clone()],
                    s.cmax,
                    &mut self.flo[range.clone()],
                );
                st.law.hindrance(
                    &self.yhi[range.clone()],
                    s.cmax,
                    &mut self.fhi[range.clone()],
                );
                for f in range {
                    let (a, b) = (self.ylo[f], self.yhi[f]);
                    let (ga, gb) = (a * self.flo[f], b * self.fhi[f]);
                    let coef = st.coef[f];
                    let (gmin, gmax) = {
                        let (lo, hi) = if a <= b { (a, b) } else { (b, a) };
                        let gmax = if lo <= st.cstar && st.cstar <= hi {
                            gstar
                        } else {
                            ga.max(gb)
                        };
                        (ga.min(gb), gmax)
                    };
                    // Downward settling (coef > 0): min of F is -coef max G over [a, b] when
                    // a <= b.
                    let g = if (a <= b) == (coef >= 0.0) {
                        gmax
                    } else {
                        gmin
                    };
                    self.fy[f] -= coef * g;
                }
                if let Some(by) = s.by {
                    for (f, b) in self.fy[j * nx + lo..j * nx + hi]
                        .iter_mut()
                        .zip(&by[j * nx + lo..])
                    {
                        *f *= b;
                    }
                }
            }
        }
    }

    /// In- and out-flow of cell k = j nx + i with the current fluxes. Its faces: x-faces
    /// k + j and k + j + 1 (`Grid::xface`), y-faces k and k + nx (`Grid::yface`).
    #[inline]
    fn in_out(&self, nx: usize, k: usize, j: usize) -> (f64, f64) {
        let (l, r) = (self.fx[k + j], self.fx[k + j + 1]);
        let (b, t) = (self.fy[k], self.fy[k + nx]);
        let inflow = l.max(0.0) + (-r).max(0.0) + b.max(0.0) + (-t).max(0.0);
        let outflow = (-l).max(0.0) + r.max(0.0) + (-b).max(0.0) + t.max(0.0);
        (inflow, outflow)
    }

    /// One Euler stage: m_out = m + dt * (divergence of the fluxes) / area, with the fluxes into
    /// cells that would exceed w C_max scaled conservatively first; the donors of the scaled
    /// fluxes are checked again, so the packed front grows upstream. A cell revisited more than
    /// `MAX_VISITS` times (a circulation loop converging geometrically) has its inflow closed
    /// entirely, which ends the loop: with no inflow it can only lose particles. Values are
    /// clipped to [0, cap] only at round-off level (any clipped mass shows in the mass balance).
    /// Returns the (inlet, outlet) particle fluxes of the stage. `m` must be the particle
    /// volume of the concentration last passed to [`Transport::fluxes`] (the rows' clear ranges
    /// come from it). `out_zero[j]`: the column from which row j of `m_out` is known to be 0 (nx
    /// if unknown); updated here.
    #[allow(clippy::too_many_arguments)]
    pub fn stage(
        &mut self,
        g: &Grid,
        m: &[f64],
        cap: &[f64],
        dt: f64,
        m_out: &mut [f64],
        out_zero: &mut [usize],
        boundary: Option<&Boundary>,
    ) -> Result<(f64, f64), String> {
        let n = g.cells();
        let a_dt = g.area() / dt;
        let s = dt / g.area();
        self.stack.clear();
        self.touched.clear();
        // The update and the search for overfull cells, row by row. A cell all of
        // whose faces carry no particles keeps m = 0 (C = 0 in it and around it, see
        // `fluxes_with`); that is every cell from the end of its row's and its neighbour rows'
        // ranges with C != 0 (plus one) on, zeroed only where `out_zero` does not already know
        // it. Cell 0 takes the inlet flux.
        let (nx, ny) = (g.nx, g.ny);
        for j in 0..ny {
            let (fx, fb, ft) = (
                &self.fx[j * (nx + 1)..(j + 1) * (nx + 1)],
                &self.fy[j * nx..(j + 1) * nx],
                &self.fy[(j + 1) * nx..(j + 2) * nx],
            );
            let end = (rows_hull(&self.extent, j.saturating_sub(1), j + 1, nx).1 + 1).min(nx);
            let r = j * nx;
            let z = &mut out_zero[j];
            if end < *z {
                m_out[r + end..r + *z].fill(0.0);
            }
            *z = end;
            let (mr, cr, out) = (&m[r..r + end], &cap[r..r + end], &mut m_out[r..r + end]);
            let (fl, fr, fb, ft) = (&fx[..end], &fx[1..end + 1], &fb[..end], &ft[..end]);
            // Branch-free, so that it vectorises (an or-reduction per block of BLOCK cells);
            // overfull cells are rare (a pack's front), and a block that has one is scanned
            // again for them in order (whole rows were: 2900 of 7500 cells per stage of
            // elliptic-sand-standard at 150 x 50, for 70 overfull ones).
            const BLOCK: usize = 32;
            self.blocks.clear();
            for b0 in (0..end).step_by(BLOCK) {
                let b1 = (b0 + BLOCK).min(end);
                let mut over = false;
                for i in b0..b1 {
                    let net = fl[i] - fr[i] + fb[i] - ft[i];
                    // f64::clamp's semantics (NaN passes) without its assertion, whose panic
                    // branch kept the loop scalar.
                    let v = mr[i] + s * net;
                    let v = if v < 0.0 { 0.0 } else { v };
                    out[i] = if v > cr[i] { cr[i] } else { v };
                    over |= mr[i] + net / a_dt > cr[i];
                }
                if over {
                    self.blocks.push(b0);
                }
            }
            for &b0 in &self.blocks {
                for i in b0..(b0 + BLOCK).min(end) {
                    let net = fl[i] - fr[i] + fb[i] - ft[i];
                    if mr[i] + net / a_dt > cr[i] {
                        self.stack.push((r + i, j));
                        self.queued[r + i] = true;
                    }
                }
            }
        }
        const MAX_VISITS: u8 = 8;
        let mut work = 0usize;
        let push = |d: usize, jd: usize, stack: &mut Vec<(usize, usize)>, queued: &mut [bool]| {
            if !queued[d] {
                queued[d] = true;
                stack.push((d, jd));
            }
        };
        while let Some((k, j)) = self.stack.pop() {
            self.queued[k] = false;
            work += 1;
            if work > 4 * (MAX_VISITS as usize + 1) * n {
                for &(k, _) in &self.touched {
                    self.visits[k] = 0;
                }
                return Err("the packing limiter did not settle".into());
            }
            let (inflow, outflow) = self.in_out(nx, k, j);
            if m[k] + (inflow - outflow) / a_dt <= cap[k] * (1.0 + 4.0 * f64::EPSILON)
                || inflow <= 0.0
            {
                continue;
            }
            self.visits[k] = self.visits[k].saturating_add(1);
            let theta = if self.visits[k] > MAX_VISITS {
                0.0
            } else {
                (((cap[k] - m[k]) * a_dt + outflow) / inflow).clamp(0.0, 1.0)
            };
            self.limited += 1;
            self.touched.push((k, j));
            let i = k - j * nx;
            let fl = k + j;
            if self.fx[fl] > 0.0 {
                self.fx[fl] *= theta;
                if i > 0 {
                    push(k - 1, j, &mut self.stack, &mut self.queued);
                }
            }
            if self.fx[fl + 1] < 0.0 {
                self.fx[fl + 1] *= theta;
                if i + 1 < nx {
                    push(k + 1, j, &mut self.stack, &mut self.queued);
                }
            }
            if self.fy[k] > 0.0 {
                self.fy[k] *= theta;
                if j > 0 {
                    push(k - nx, j - 1, &mut self.stack, &mut self.queued);
                }
            }
            if self.fy[k + nx] < 0.0 {
                self.fy[k + nx] *= theta;
                if j + 1 < ny {
                    push(k + nx, j + 1, &mut self.stack, &mut self.queued);
                }
            }
        }
        // A scaled face changes the cell it feeds and its donor: update both again (the four
        // neighbours cover every donor), each cell once (`queued` is all false here again; the
        // value depends only on the final fluxes). The stack is empty and holds the list.
        for t in 0..self.touched.len() {
            let (k, j) = self.touched[t];
            self.visits[k] = 0;
            let i = k - j * nx;
            push(k, j, &mut self.stack, &mut self.queued);
            if i > 0 {
                push(k - 1, j, &mut self.stack, &mut self.queued);
            }
            if i + 1 < nx {
                push(k + 1, j, &mut self.stack, &mut self.queued);
            }
            if j > 0 {
                push(k - nx, j - 1, &mut self.stack, &mut self.queued);
            }
            if j + 1 < ny {
                push(k + nx, j + 1, &mut self.stack, &mut self.queued);
            }
        }
        for &(d, jd) in &self.stack {
            self.queued[d] = false;
            let div = self.fx[d + jd] - self.fx[d + jd + 1] + self.fy[d] - self.fy[d + nx];
            m_out[d] = (m[d] + s * div).clamp(0.0, cap[d]);
        }
        let (mut inl, mut out) = (0.0, 0.0);
        if let Some(b) = boundary {
            // Into the channel through inlets, out of it through outlets.
            for f in &b.faces {
                let v = f.sign
                    * if f.y_face {
                        self.fy[f.face]
                    } else {
                        self.fx[f.face]
                    };
                if f.inlet {
                    inl += v;
                } else {
                    out -= v;
                }
            }
            return Ok((inl, out));
        }
        for j in 0..ny {
            inl += self.fx[g.xface(0, j)];
            out += self.fx[g.xface(nx, j)];
        }
        Ok((inl, out))
    }
}
