//! The sliding-mode evaluation of a criterion that switches on the face speed
//! (`numerics.bridging_evaluation = "sliding"`, docs/model.md "Sliding-mode evaluation").
//!
//! A face in the criterion's speed window moves while its speed v exceeds the switching speed
//! v_crit. Arresting particles there changes the concentrations of the two cells it joins, and so
//! their mobilities and the face's speed. Where that feedback is negative (a face that lets
//! particles through slows down, one that stops them speeds up), the explicit evaluation reverses
//! B on the face from step to step, and the run's result depends on the step. As the step goes to
//! zero the reversals become a sliding motion (Filippov) in which the speed stays at v_crit and
//! the face lets a fraction of the particles through. This module computes that fraction at the
//! step: the discrete equivalent control of Utkin (V. I. Utkin, J. Guldner, J. Shi, *Sliding Mode
//! Control in Electro-Mechanical Systems*, 2nd ed., CRC Press 2009, ch. 9: the control that puts
//! the switching function at zero at the end of the step).
//!
//! For each interior face whose switching speed is finite and non-negative, with the switching
//! function s = v - v_crit, the rate of change of s over the step is modelled locally: the face's
//! transmissibility is the harmonic mean of its cells' mobilities M, so with the pressure
//! difference across the face held,
//!
//!     d ln v / dt = a_u dC_u/dt + a_d dC_d/dt,   a_c = (M_other / (M_u + M_d)) d ln M_c / dC,
//!
//! for the upwind cell u and the downwind cell d, and each dC/dt is the cell's particle inflow over
//! its volume, from the transport's MUSCL face values, of which the face's own part, -B F (u) or
//! +B F (d) with F = |q| C_face, is the only one that depends on the face's mobility B. So
//! ds/dt = alpha + beta B, where alpha depends on the mobilities of the cells' other faces: the
//! fractions are found by two Jacobi passes (the first with the explicit mobilities of the other
//! faces, the second with the first's fractions).
//! Where beta < 0 (the negative feedback that chatters) the face takes
//!
//!     B = clamp(-(s / dt + alpha) / beta, 0, 1),
//!
//! which is 0 or 1, as the explicit evaluation gives, unless the switching surface is reached
//! within the step. The model's errors (the pressure redistributes over the mesh, the transport is
//! second order) are corrected at the next step, whose solve measures s again; as dt goes to 0 the
//! fraction leaves s within O(dt) of zero, the sliding motion, whatever the model's error
//! (provided beta's sign is right). Faces where beta >= 0, or whose downwind cell is full, or that
//! carry no particles keep the explicit B. The step bound is taken with B = 1 on the faces whose
//! fraction is chosen after it, which holds for any fraction.

use super::Simulation;
use crate::closures::bridging::FaceState;
use crate::closures::packing::PackingContext;

/// A face whose fraction is chosen once the step is known.
#[derive(Debug, Clone, Copy)]
struct Candidate {
    /// Index into the face mobilities (x-faces, then y-faces).
    face: usize,
    /// Upwind and downwind cells.
    u: usize,
    d: usize,
    /// Explicit B (kept where the sliding does not apply).
    explicit: f64,
    /// s = v - v_crit \[m/s\] and v.
    s: f64,
    v: f64,
    /// The particle flux through the face at B = 1, F = |q| C_face.
    flux: f64,
    /// a_u / (w_u A) and a_d / (w_d A).
    gu: f64,
    gd: f64,
}

impl Candidate {
    /// beta of ds/dt = alpha + beta B.
    fn beta(&self) -> f64 {
        self.v * self.flux * (self.gd - self.gu)
    }
}

/// What the sliding evaluation carries from step to step (in the checkpoint): the gain that
/// corrects the local model for the pressure's redistribution, and the last step's predictions.
#[derive(Debug, Clone, serde::Serialize, serde::Deserialize)]
pub(crate) struct SlideMemory {
    /// kappa: the local model's predicted change of s over the realised one.
    pub gain: f64,
    /// (face, s at the step's start, the predicted change of s over the step).
    pub pred: Vec<(usize, f64, f64)>,
}

impl Default for SlideMemory {
    fn default() -> Self {
        SlideMemory {
            gain: 1.0,
            pred: Vec::new(),
        }
    }
}

/// Scratch and counters of the sliding evaluation.
#[derive(Debug, Default)]
pub(crate) struct Sliding {
    /// Switching speed per face \[m/s\].
    vcrit: Vec<f64>,
    cand: Vec<Candidate>,
    /// Per candidate: the upwind and downwind cells' (C, C - delta) and apertures, and the
    /// mobilities the packing closure gives them.
    c4: Vec<f64>,
    w4: Vec<f64>,
    m4: Vec<f64>,
    /// The fractions of the last Jacobi pass.
    next: Vec<f64>,
}

/// What the sliding evaluation did over a run (`summary.json` `bridging.sliding`).
#[derive(Debug, Clone, Copy, Default, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct SlidingReport {
    /// Steps in which some face took a fraction strictly between 0 and 1.
    pub steps_sliding: u64,
    /// Face-steps with such a fraction.
    pub sliding_face_steps: u64,
    /// The most faces with a fraction in one step.
    pub max_sliding_faces: u64,
    /// The mean arrested fraction 1 - B over the face-steps with a fraction.
    pub mean_arrested_fraction: f64,
    /// The gain kappa of the last step: the local model's change of the switching function over
    /// the realised one (1: the model is right; more: the pressure's redistribution weakens the
    /// response).
    pub gain: f64,
}

/// Concentration step of the mobility's derivative.
const DELTA: f64 = 1e-4;

/// The largest gain.
const MAX_GAIN: f64 = 20.0;

/// Jacobi passes over the candidates' fractions.
const PASSES: usize = 2;

impl Sliding {
    pub fn new(faces: usize) -> Self {
        Sliding {
            vcrit: vec![0.0; faces],
            ..Sliding::default()
        }
    }
}

impl Simulation<'_> {
    /// Before the step bound: finds the faces whose B the sliding evaluation sets, their
    /// switching functions and local sensitivities, and sets B = 1 on them for the bound.
    pub(super) fn sliding_prepare(&mut self) {
        if let Some(mut sl) = self.work.sliding.take() {
            self.find_candidates(&mut sl);
            self.work.sliding = Some(sl);
        }
    }

    /// After the step bound: the fractions of the candidate faces for the step `dt`.
    pub(super) fn sliding_apply(&mut self, dt: f64) {
        let Some(mut sl) = self.work.sliding.take() else {
            return;
        };
        // The gain: the model's predicted changes of s against the realised ones over the
        // faces that had a fraction in the last step (least squares), averaged geometrically
        // with the last gain.
        if let Some(mem) = self.state.slide.as_mut() {
            let (mut pp, mut pr) = (0.0, 0.0);
            let mut k = 0;
            for &(f, s0, ds) in &mem.pred {
                while k < sl.cand.len() && sl.cand[k].face < f {
                    k += 1;
                }
                if let Some(c) = sl.cand.get(k).filter(|c| c.face == f) {
                    pp += ds * ds;
                    pr += ds * (c.s - s0);
                }
            }
            if pp > 0.0 && pr > 0.0 {
                let kappa = (pp / pr).clamp(1.0, MAX_GAIN);
                mem.gain = (mem.gain * kappa).sqrt();
            }
        }
        let gain = self.state.slide.as_ref().map_or(1.0, |m| m.gain);
        self.stats.sliding.gain = gain;
        for c in &sl.cand {
            self.state.face_b[c.face] = c.explicit;
        }
        sl.next.resize(sl.cand.len(), 0.0);
        for _ in 0..PASSES {
            for (c, next) in sl.cand.iter().zip(sl.next.iter_mut()) {
                let b = self.state.face_b[c.face];
                let (ru, rd) = (
                    self.cell_inflow(c.u) + b * c.flux,
                    self.cell_inflow(c.d) - b * c.flux,
                );
                let alpha = c.v * (c.gu * ru + c.gd * rd);
                *next = (-(gain * c.s / dt + alpha) / c.beta()).clamp(0.0, 1.0);
            }
            for (c, &next) in sl.cand.iter().zip(&sl.next) {
                self.state.face_b[c.face] = next;
            }
        }
        let (mut n, mut arrested) = (0u64, 0.0);
        let mut mem = self.state.slide.take();
        if let Some(m) = mem.as_mut() {
            m.pred.clear();
        }
        for (c, &v) in sl.cand.iter().zip(&sl.next) {
            if v > 0.0 && v < 1.0 {
                n += 1;
                arrested += 1.0 - v;
                if let Some(m) = mem.as_mut() {
                    // The local model's change of s over the step with the fraction taken.
                    let (ru, rd) = (
                        self.cell_inflow(c.u) + v * c.flux,
                        self.cell_inflow(c.d) - v * c.flux,
                    );
                    let alpha = c.v * (c.gu * ru + c.gd * rd);
                    m.pred.push((c.face, c.s, dt * (alpha + c.beta() * v)));
                }
            }
        }
        self.state.slide = mem;
        self.state.b_changes.record(&self.state.face_b);
        let r = &mut self.stats.sliding;
        if n > 0 {
            let total = r.mean_arrested_fraction * r.sliding_face_steps as f64 + arrested;
            r.steps_sliding += 1;
            r.sliding_face_steps += n;
            r.max_sliding_faces = r.max_sliding_faces.max(n);
            r.mean_arrested_fraction = total / r.sliding_face_steps as f64;
        }
        self.work.sliding = Some(sl);
    }

    fn find_candidates(&mut self, sl: &mut Sliding) {
        let sc = self.scene;
        let fs = FaceState {
            width: &self.channel.face_w,
            concentration: &self.work.face_c,
            speed: &self.work.face_v,
            diameter: sc.particles.diameter,
        };
        sc.bridging.switching_speed(&fs, &mut sl.vcrit);
        let cmax = sc.particles.max_concentration;
        let c = &self.state.c;
        sl.cand.clear();
        sl.c4.clear();
        sl.w4.clear();
        // Interior faces in the window that carry particles into a cell that can take them.
        for (f, &vc) in sl.vcrit.iter().enumerate() {
            if !(vc >= 0.0 && vc.is_finite()) {
                continue;
            }
            let Some((q, cf, u, d)) = self.upwind_value(f) else {
                continue;
            };
            if q == 0.0 || cf <= 0.0 || c[d] >= cmax * (1.0 - 1e-9) {
                continue;
            }
            let v = self.work.face_v[f];
            sl.cand.push(Candidate {
                face: f,
                u,
                d,
                explicit: self.state.face_b[f],
                s: v - vc,
                v,
                flux: q.abs() * cf,
                gu: 0.0,
                gd: 0.0,
            });
            for k in [u, d] {
                let ck = c[k];
                let other = if ck >= DELTA { ck - DELTA } else { ck + DELTA };
                sl.c4.extend([ck, other]);
                sl.w4.extend([self.channel.w[k], self.channel.w[k]]);
            }
        }
        if sl.cand.is_empty() {
            return;
        }
        let pctx = PackingContext {
            max_concentration: cmax,
            diameter: sc.particles.diameter,
            width_scale: sc.channel.width_scale,
        };
        sl.m4.resize(sl.c4.len(), 0.0);
        sc.packing
            .hydraulic_mobility(&pctx, sc.rheology.as_ref(), &sl.w4, &sl.c4, &mut sl.m4);
        let area = self.grid.area();
        for (n, cand) in sl.cand.iter_mut().enumerate() {
            let (m, cc) = (&sl.m4[4 * n..4 * n + 4], &sl.c4[4 * n..4 * n + 4]);
            let dlog = |k: usize| (m[k].ln() - m[k + 1].ln()) / (cc[k] - cc[k + 1]);
            let (mu, md) = (m[0], m[2]);
            cand.gu = md / (mu + md) * dlog(0) / (self.channel.w[cand.u] * area);
            cand.gd = mu / (mu + md) * dlog(2) / (self.channel.w[cand.d] * area);
        }
        // Only the negative feedback slides; the others keep the explicit B.
        sl.cand.retain(|c| c.beta() < 0.0);
        for cand in &sl.cand {
            self.state.face_b[cand.face] = 1.0;
        }
    }

    /// An interior face's flux q (from its lower to its upper cell), the transport's MUSCL value
    /// of C upwind of it, and its upwind and downwind cells (None for a boundary face).
    fn upwind_value(&self, f: usize) -> Option<(f64, f64, usize, usize)> {
        let g = &self.grid;
        let (nx, ny) = (g.nx, g.ny);
        let nxf = g.xfaces();
        let c = &self.state.c;
        let slope =
            |lo: f64, mid: f64, hi: f64| self.scene.numerics.limiter.slope(mid - lo, hi - mid);
        if f < nxf {
            let (i, j) = (f % (nx + 1), f / (nx + 1));
            if i == 0 || i == nx {
                return None;
            }
            let (l, r) = (j * nx + i - 1, j * nx + i);
            let q = self.state.qx[f];
            // x slopes: the inlet ghost left of column 0, none in the last column.
            let sx = |k: usize, i: usize| {
                if i + 1 == nx {
                    0.0
                } else if i == 0 {
                    let ghost = self
                        .boundary
                        .as_ref()
                        .map_or(self.inlet_concentration(), |b| b.ghost_left[j]);
                    slope(ghost, c[k], c[k + 1])
                } else {
                    slope(c[k - 1], c[k], c[k + 1])
                }
            };
            Some(if q >= 0.0 {
                (q, c[l] + 0.5 * sx(l, i - 1), l, r)
            } else {
                (q, c[r] - 0.5 * sx(r, i), r, l)
            })
        } else {
            let k = f - nxf;
            let (i, j) = (k % nx, k / nx);
            if j == 0 || j == ny {
                return None;
            }
            let (b, t) = ((j - 1) * nx + i, j * nx + i);
            let q = self.state.qy[k];
            // y slopes: none in the first and last rows.
            let sy = |k: usize, j: usize| {
                if j == 0 || j + 1 == ny {
                    0.0
                } else {
                    slope(c[k - nx], c[k], c[k + nx])
                }
            };
            Some(if q >= 0.0 {
                (q, c[b] + 0.5 * sy(b, j - 1), b, t)
            } else {
                (q, c[t] - 0.5 * sy(t, j), t, b)
            })
        }
    }

    /// Particle inflow of cell k (nondimensional volume per time) with the current face fluxes
    /// and mobilities, from the MUSCL values of its interior faces; the inlet's concentration
    /// enters through the paper's inlet, the cell's own leaves through the outlet or a segment.
    fn cell_inflow(&self, k: usize) -> f64 {
        let g = &self.grid;
        let (nx, ny) = (g.nx, g.ny);
        let (i, j) = (k % nx, k / nx);
        let c = &self.state.c;
        let b = &self.state.face_b;
        let nxf = g.xfaces();
        // Signed flux into k through face f, whose positive direction points into k or not.
        let through = |f: usize, into: bool, q: f64, edge: f64| {
            let flux = self
                .upwind_value(f)
                .map_or(q * edge, |(q, cf, _, _)| q * cf);
            b[f] * if into { flux } else { -flux }
        };
        let edge_in = if i == 0 && self.boundary.is_none() {
            self.inlet_concentration()
        } else {
            c[k]
        };
        let (w, e) = (g.xface(i, j), g.xface(i + 1, j));
        let (s, n) = (g.yface(i, j), g.yface(i, j + 1));
        let _ = ny;
        through(w, true, self.state.qx[w], edge_in)
            + through(e, false, self.state.qx[e], c[k])
            + through(nxf + s, true, self.state.qy[s], c[k])
            + through(nxf + n, false, self.state.qy[n], c[k])
    }
}
