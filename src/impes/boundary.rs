//! Inlet and outlet segments (docs/guide.md "Inlets and outlets", docs/model.md "Boundary and
//! initial conditions"): the boundary faces they cover, the flux each inlet face carries at the
//! current time, and the pressure each outlet face holds. Every other boundary face is a wall.
//! Without segments the integrator keeps the paper's boundaries (the whole left edge an inlet,
//! the whole right edge an outlet) on its own code path.

use serde::Serialize;

use crate::grid::Grid;
use crate::scene::{Edge, Scene};

/// The faces of `n` along an edge of length `len` whose centres lie in [from, to]: a half-open
/// index range (empty when none does).
pub fn segment_faces(from: f64, to: f64, len: f64, n: usize) -> (usize, usize) {
    let d = len / n as f64;
    // Centre k: (k + 1/2) d. A relative slack keeps a bound on a centre inside.
    let a = (from / d - 0.5 - 1e-9).ceil().max(0.0) as usize;
    let b = ((to / d - 0.5 + 1e-9).floor() + 1.0).max(0.0) as usize;
    (a.min(n), b.min(n))
}

/// One boundary face of a segment.
#[derive(Debug, Clone)]
pub struct BoundaryFace {
    /// Its index in `qx` (left and right edges) or `qy` (bottom and top).
    pub face: usize,
    /// Whether it is a y-face.
    pub y_face: bool,
    /// The cell inside.
    pub cell: usize,
    /// The half-cell transmissibility over the cell's mobility: 2 dy / dx for an x-face,
    /// 2 dx / dy for a y-face.
    pub half: f64,
    /// +1 where a positive face flux (along +x or +y) enters the channel (left, bottom), -1
    /// where it leaves (right, top).
    pub sign: f64,
    /// Its aperture over w0.
    pub aperture: f64,
    /// Its length (nondimensional, over L).
    pub length: f64,
    /// Inlet faces: the fraction of their segment's rate through this face (by aperture).
    pub share: f64,
    /// The segment: an index into `Boundary::inlets` (inlet faces) or `Boundary::outlets`.
    pub segment: usize,
    /// Whether it belongs to an inlet.
    pub inlet: bool,
}

/// An inlet's rate and concentration in time.
#[derive(Debug, Clone)]
struct Stages {
    /// (start \[s\], rate [m^3/s], concentration), by start time.
    rows: Vec<(f64, f64, f64)>,
    /// Whether the concentration stops at the end of injection (a constant `rate`) or follows
    /// the schedule.
    until_end_of_injection: bool,
    /// The whole-edge inlet of a scene with outlet segments only: its faces carry the scene's
    /// inlet velocity (the rows' rate is unused).
    follows_inlet_velocity: bool,
}

/// What the summary reports of a segment: the faces it snapped to.
#[derive(Debug, Clone, Serialize)]
pub struct SegmentReport {
    /// `inlet` or `outlet`.
    pub kind: &'static str,
    /// Its edge.
    pub edge: &'static str,
    /// The range along the edge its faces cover \[m\].
    pub from_m: f64,
    pub to_m: f64,
    /// Its faces.
    pub faces: usize,
    /// Inlets: the largest rate of the segment [m^3/s]; outlets: the pressure \[Pa\].
    pub value: f64,
}

/// The segments of a scene on its grid.
#[derive(Debug, Clone)]
pub struct Boundary {
    /// Every face of a segment.
    pub faces: Vec<BoundaryFace>,
    /// Per face, its current inflow (nondimensional volume flux into the channel; 0 on outlets).
    pub q_in: Vec<f64>,
    /// Per face, the concentration its inflow carries now (0 on outlets).
    pub c_in: Vec<f64>,
    /// Per face, the Dirichlet value of the pressure deviation p' on outlets (0 on inlets).
    pub p_out: Vec<f64>,
    /// Times at which some inlet's rate or concentration changes \[s\], > 0.
    pub breakpoints: Vec<f64>,
    /// Per row, the concentration beyond the left edge that the reconstruction of the first
    /// column reads: the inlet's where a left inlet face carries particles, else 0.
    pub ghost_left: Vec<f64>,
    inlets: Vec<Stages>,
    /// The segments as snapped to faces.
    pub report: Vec<SegmentReport>,
    /// Total rate [m^3/s] over the inlets, each at its largest, and the inlets' summed
    /// aperture-weighted length [m^2] (for the velocity scale).
    pub rate_si: f64,
    pub inlet_area_si: f64,
    /// Cells per row.
    nx: usize,
}

impl Boundary {
    /// The segments of `sc` on `grid`, with face apertures `wx`, `wy` (over w0); None when the
    /// scene lists none (the paper's boundaries).
    pub fn of(sc: &Scene, grid: &Grid, wx: &[f64], wy: &[f64]) -> Option<Boundary> {
        let inj = &sc.injection;
        if inj.inlets.is_empty() && sc.outlets.is_empty() {
            return None;
        }
        let (l, h) = (sc.channel.length, sc.channel.height);
        let (nx, ny) = (grid.nx, grid.ny);
        let (rx, ry) = (grid.dy / grid.dx, grid.dx / grid.dy);
        // The faces of one segment (with `segment`, `inlet` and `share` to fill in), and the
        // range they cover [m] and the faces' length [m].
        let faces_of = |edge: Edge, from: f64, to: f64| {
            let n = match edge {
                Edge::Left | Edge::Right => ny,
                Edge::Bottom | Edge::Top => nx,
            };
            let (a, b) = segment_faces(from, to, edge.length(l, h), n);
            let d = edge.length(l, h) / n as f64;
            let face = |face: usize, y_face: bool, cell: usize, sign: f64| BoundaryFace {
                face,
                y_face,
                cell,
                half: 2.0 * if y_face { ry } else { rx },
                sign,
                aperture: if y_face { wy[face] } else { wx[face] },
                length: if y_face { grid.dx } else { grid.dy },
                share: 0.0,
                segment: 0,
                inlet: false,
            };
            let list: Vec<BoundaryFace> = (a..b)
                .map(|k| match edge {
                    Edge::Left => face(grid.xface(0, k), false, grid.cell(0, k), 1.0),
                    Edge::Right => face(grid.xface(nx, k), false, grid.cell(nx - 1, k), -1.0),
                    Edge::Bottom => face(grid.yface(k, 0), true, grid.cell(k, 0), 1.0),
                    Edge::Top => face(grid.yface(k, ny), true, grid.cell(k, ny - 1), -1.0),
                })
                .collect();
            (list, a as f64 * d, b as f64 * d, d)
        };
        let mut b = Boundary {
            faces: Vec::new(),
            q_in: Vec::new(),
            c_in: Vec::new(),
            p_out: Vec::new(),
            breakpoints: Vec::new(),
            ghost_left: vec![0.0; ny],
            inlets: Vec::new(),
            report: Vec::new(),
            rate_si: 0.0,
            inlet_area_si: 0.0,
            nx,
        };
        // The faces of a segment join the list as its segment-th inlet or outlet.
        let add = |b: &mut Boundary, list: Vec<BoundaryFace>, segment: usize, inlet: bool| {
            let wsum: f64 = list.iter().map(|f| f.aperture).sum();
            b.faces.extend(list.into_iter().map(|f| BoundaryFace {
                share: if inlet { f.aperture / wsum } else { 0.0 },
                segment,
                inlet,
                ..f
            }));
            wsum
        };
        let w0 = sc.channel.width_scale;
        for (s, seg) in inj.inlets.iter().enumerate() {
            let (list, a, z, d) = faces_of(seg.edge, seg.from, seg.to);
            let faces = list.len();
            let c = seg.concentration.unwrap_or(inj.concentration);
            let rows = match seg.rate {
                Some(q) => vec![(0.0, q, c)],
                None => seg.schedule.iter().map(|r| (r[0], r[1], r[2])).collect(),
            };
            let stages = Stages {
                rows,
                until_end_of_injection: seg.rate.is_some(),
                follows_inlet_velocity: false,
            };
            let peak = stages.rows.iter().fold(0.0f64, |m, r| m.max(r.1));
            let wsum = add(&mut b, list, s, true);
            b.rate_si += peak;
            b.inlet_area_si += wsum * w0 * d;
            b.breakpoints
                .extend(stages.rows.iter().map(|r| r.0).filter(|t| *t > 0.0));
            b.report.push(SegmentReport {
                kind: "inlet",
                edge: seg.edge.name(),
                from_m: a,
                to_m: z,
                faces,
                value: peak,
            });
            b.inlets.push(stages);
        }
        for (s, seg) in sc.outlets.iter().enumerate() {
            let (list, a, z, _) = faces_of(seg.edge, seg.from, seg.to);
            b.report.push(SegmentReport {
                kind: "outlet",
                edge: seg.edge.name(),
                from_m: a,
                to_m: z,
                faces: list.len(),
                value: seg.pressure,
            });
            add(&mut b, list, s, false);
        }
        // Without inlet segments the whole left edge is the inlet, as in the paper, at the
        // scene's inlet velocity.
        if inj.inlets.is_empty() {
            let (list, _, _, _) = faces_of(Edge::Left, 0.0, h);
            add(&mut b, list, 0, true);
            b.inlets.push(Stages {
                rows: vec![(0.0, 0.0, inj.concentration)],
                until_end_of_injection: true,
                follows_inlet_velocity: true,
            });
        }
        b.breakpoints.sort_by(f64::total_cmp);
        b.breakpoints.dedup();
        let n = b.faces.len();
        (b.q_in, b.c_in, b.p_out) = (vec![0.0; n], vec![0.0; n], vec![0.0; n]);
        Some(b)
    }

    /// Sets the outlets' Dirichlet values p' from their pressures, `pressure_scale` \[Pa\] being
    /// the pressure scale (once, when the scales are known).
    pub fn set_outlets(&mut self, sc: &Scene, pressure_scale: f64) {
        for (k, f) in self.faces.iter().enumerate() {
            if !f.inlet {
                self.p_out[k] = sc.outlets[f.segment].pressure / pressure_scale;
            }
        }
    }

    /// Sets the inflows and concentrations for time `t_si` \[s\]: `flux_scale` = U w0 L
    /// [m^3/s] turns a rate into a nondimensional flux; `inlet_velocity` (over U) is that of the
    /// whole-edge inlet when no segment replaces it; `injecting` whether the injection lasts.
    pub fn update(&mut self, t_si: f64, injecting: bool, flux_scale: f64, inlet_velocity: f64) {
        // A stage starts at its time: the run lands there, up to the round-off of the
        // nondimensional time.
        let now = t_si + 1e-9 * t_si.abs().max(1e-3);
        for (k, f) in self.faces.iter().enumerate() {
            if !f.inlet {
                continue;
            }
            let st = &self.inlets[f.segment];
            let row = st
                .rows
                .iter()
                .rev()
                .find(|r| r.0 <= now)
                .unwrap_or(&st.rows[0]);
            self.q_in[k] = if st.follows_inlet_velocity {
                inlet_velocity * f.aperture * f.length
            } else {
                row.1 * f.share / flux_scale
            };
            self.c_in[k] = if !st.until_end_of_injection || injecting {
                row.2
            } else {
                0.0
            };
            if !f.y_face && f.sign > 0.0 {
                self.ghost_left[f.cell / self.nx] = self.c_in[k];
            }
        }
    }
}
