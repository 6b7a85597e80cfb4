//! The shared IMPES integrator (docs/model.md "Equations" and "Numerics"), ignorant of which
//! closures it runs.
//!
//! Each step: cell mobility from the packing/rheology closures, assembly of the pressure system on
//! a pattern fixed for the run, a solve through the [`LinearSolver`](crate::linsolve::LinearSolver) trait, face fluxes, bridging
//! mobility per face, then SSP-RK2 TVD transport of w C with the packing limiter and the CFL step
//! of the transport module. Terms a scene does not turn on (settling, buoyancy with equal densities,
//! dw/dt of static walls, leak-off, bridging `none`) are not evaluated at all.

use std::time::Instant;

use crate::closures::bridging::Dependence;
use crate::error::{Error, Result};
use crate::grid::Grid;
use crate::linsolve::SolveStats;
use crate::scene::Scene;

mod bed;
mod boundary;
mod chatter;
mod guess;
pub mod immobile;
pub mod pressure;
pub(crate) mod transport;

mod bridging;
mod flow;
mod lag;
mod setup;
mod sliding;
mod state;
mod width;

pub use boundary::{Boundary, BoundaryFace, SegmentReport, segment_faces};
pub use chatter::{CHATTER_REVERSALS, ChangeReport};
pub use guess::MAX_GUESS_ORDER;
pub use immobile::{Immobile, Side};
pub use sliding::SlidingReport;
pub use state::{ChannelFields, MassBalance, PhaseTimes, Scales, State, Stats};
use state::{Physics, PressureSystem, Workspace};

use transport::{Settling, StageInputs};

/// What happened in one step, for observers.
#[derive(Debug, Clone, Copy)]
pub struct StepInfo {
    /// Step number (1-based).
    pub step: usize,
    /// Nondimensional time after the step.
    pub time: f64,
    /// The step.
    pub dt: f64,
    /// Centre-line pressure drop (nondimensional) of this step's pressure (of the last solve
    /// when the adaptive update reused it).
    pub pressure_drop: f64,
    /// The linear solve (`None`: the adaptive pressure update reused the last solution).
    pub solve: Option<SolveStats>,
    /// Changes of the bridging mobility B on any face in this step (see [`ChangeReport`]).
    pub bridging_changes: u64,
}

/// The settled bank and the suspension (docs/guide.md "Bank metrics"): of the deposited bed
/// where the scene deposits one, else of the cells above `output.bank_threshold`.
#[derive(Debug, Clone, Copy, Default, PartialEq, serde::Serialize)]
pub struct Bank {
    /// The bed's area (or that of the cells with C >= `output.bank_threshold` C_max) over the
    /// channel's.
    pub area_fraction: f64,
    /// The bed's farthest extent thicker than `output.bank_thickness` H from the inlet edge
    /// (or the largest distance of a bank cell's far side from it), over the channel's extent
    /// across that edge; the inlet edge is the first inlet segment's, else the left edge.
    pub length_fraction: f64,
    /// The bed's highest column (or the highest column of bank cells standing on the floor)
    /// \[m\].
    pub height_max_m: f64,
    /// Area holding suspension (`output.suspended_threshold` <= C, outside the bank) over the
    /// channel's.
    pub suspended_area_fraction: f64,
}

/// Largest number of stages of the transport's SSPRK(s,2) (`numerics.stages`).
pub const MAX_STAGES: usize = 16;

/// Observers are told about every step; all methods have no-op defaults.
/// An observer that records Delta p and stops the run after 10 steps:
///
/// ```
/// use proppant::impes::{Observer, RunEnd, Simulation, StepInfo};
/// use proppant::scene::Scene;
///
/// struct FirstSteps(Vec<f64>);
///
/// impl Observer for FirstSteps {
///     fn on_step(&mut self, _sim: &Simulation<'_>, info: &StepInfo) -> proppant::error::Result<()> {
///         self.0.push(info.pressure_drop);
///         Ok(())
///     }
///     fn stop(&mut self, sim: &Simulation<'_>) -> bool {
///         sim.state.step >= 10
///     }
/// }
///
/// let scene = Scene::from_str_with(
///     r#"
///     [channel.width]
///     type = "linear"
///     [particles]
///     density = 1000.0
///     [injection]
///     duration = 1800.0
///     concentration = 0.05
///     velocity = 0.025
///     [grid]
///     nx = 30
///     ny = 10
///     "#,
///     &[],
///     std::path::Path::new("."),
/// )?;
/// let mut sim = Simulation::new(&scene)?;
/// let mut obs = FirstSteps(Vec::new());
/// assert!(matches!(sim.run(&mut obs)?, RunEnd::Stopped));
/// assert_eq!(obs.0.len(), 10);
/// // Clean fluid in the linear channel: 12 int_0^1 w^-3 dx = 86.67 on a fine mesh.
/// assert!((obs.0[0] - 86.67).abs() < 1.0);
/// # Ok::<(), proppant::Error>(())
/// ```
pub trait Observer {
    /// After each step.
    fn on_step(&mut self, _sim: &Simulation<'_>, _info: &StepInfo) -> Result<()> {
        Ok(())
    }
    /// Asked after each step: whether the run should stop there (an interrupt, `--until`).
    fn stop(&mut self, _sim: &Simulation<'_>) -> bool {
        false
    }
}

/// How [`Simulation::run`] ended.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum RunEnd {
    /// At the scene's end time, with the final state's pressure solved.
    Completed,
    /// At a step boundary before the end, because the observer asked (the state can be
    /// checkpointed and the run continued bit for bit).
    Stopped,
}

/// A no-op observer.
pub struct Quiet;
impl Observer for Quiet {}

/// One run of a scene: its mesh and scales, the [`State`] the time loop advances, the
/// [`Stats`] it accumulates, the [`ChannelFields`], and the pressure system, scratch and
/// switches it keeps to itself.
pub struct Simulation<'s> {
    /// The scene.
    pub scene: &'s Scene,
    /// The mesh.
    pub grid: Grid,
    /// Scales.
    pub scales: Scales,
    /// What the time loop carries from step to step (all a checkpoint holds).
    pub state: State,
    /// Counters and times.
    pub stats: Stats,
    /// The aperture and what follows from it.
    pub channel: ChannelFields,
    /// Inlet and outlet segments (None: the paper's whole-edge inlet and outlet).
    pub boundary: Option<Boundary>,
    /// The solve of the final state, once [`Simulation::run`] has completed.
    pub final_solve: Option<SolveStats>,
    system: PressureSystem,
    work: Workspace,
    physics: Physics,
}

/// A run error at simulated time `t_s` \[s\].
fn run_err(t_s: f64, step: usize, msg: impl Into<String>) -> Error {
    Error::Run {
        time: t_s,
        step,
        msg: msg.into(),
    }
}

impl<'s> Simulation<'s> {
    /// Sets up a run of `scene`: the mesh, the scales, the channel's fields, the pressure
    /// system (the solver's symbolic analysis once), the initial state (clean fluid) and the
    /// scratch, allocating only what the scene's physics needs.
    pub fn new(scene: &'s Scene) -> Result<Self> {
        let sc = scene;
        let grid = Grid::new(
            sc.grid.nx,
            sc.grid.ny,
            sc.channel.height / sc.channel.length,
        );
        let physics = Physics::of(sc);
        let (w, wx, wy) = setup::apertures(sc, &grid, &physics.wctx)?;
        let mut boundary = Boundary::of(sc, &grid, &wx, &wy);
        let scales = Scales::of(sc, &grid, &wx, boundary.as_ref())?;
        if let Some(b) = &mut boundary {
            b.set_outlets(sc, scales.pressure);
        }
        let mut channel = ChannelFields::new(sc, &grid, &scales, physics.bridging_dep, (w, wx, wy));
        if boundary.is_some() {
            // The segments carry every boundary flux.
            channel.inlet.fill(0.0);
        }
        let physics = Physics {
            cstar: if scales.settling_velocity != 0.0 {
                setup::settling_peak(sc.settling.as_ref(), sc.particles.max_concentration)?
            } else {
                0.0
            },
            gravity_on: scales.density_ratio != 1.0 && sc.numerics.gravity > 0.0,
            deposits: setup::deposits(sc, &scales),
            ..physics
        };
        let mut sim = Simulation {
            scene: sc,
            state: State::new(sc, &grid, &scales),
            stats: Stats::default(),
            system: PressureSystem::new(sc, &grid, physics.gravity_on)?,
            work: Workspace::new(sc, &grid, &physics),
            channel,
            boundary,
            final_solve: None,
            grid,
            scales,
            physics,
        };
        if sim.physics.bridging_dep == Dependence::Width {
            sim.update_bridging();
        }
        if sim.boundary.is_some() {
            // Particles can enter anywhere on the boundary: no row is skipped as clear.
            sim.work.transport.full_rows();
        }
        sim.update_boundary();
        Ok(sim)
    }

    /// The segments' inflows and concentrations at the current time.
    fn update_boundary(&mut self) {
        let s = &self.scales;
        let t_si = self.state.time * s.time;
        let injecting = t_si < self.scene.injection.duration;
        if let Some(b) = &mut self.boundary {
            let flux_scale = s.velocity * s.width_scale * s.length;
            b.update(t_si, injecting, flux_scale, s.inlet_velocity);
        }
    }

    /// Sets an initial concentration field (C per cell), e.g. for tests.
    pub fn set_concentration(&mut self, c: &[f64]) -> Result<()> {
        let cmax = self.scene.particles.max_concentration;
        if c.len() != self.state.c.len()
            || c.iter()
                .any(|v| !(v.is_finite() && *v >= 0.0 && *v <= cmax))
        {
            return Err(Error::Scene(format!(
                "initial concentration: expected {} values in [0, C_max]",
                self.state.c.len()
            )));
        }
        self.state.c.copy_from_slice(c);
        for k in 0..c.len() {
            self.state.m[k] = self.channel.w[k] * c[k];
        }
        self.state.mass.initial = self.stored();
        self.state.mass.stored = self.state.mass.initial;
        Ok(())
    }

    /// Overrides the inlet velocity (nondimensional), e.g. 0 for a fluid at rest.
    pub fn set_inlet_velocity(&mut self, u_in: f64) {
        if self.boundary.is_none() {
            for j in 0..self.grid.ny {
                self.channel.inlet[j] =
                    u_in * self.channel.wx[self.grid.xface(0, j)] * self.grid.dy;
            }
        }
        self.scales.inlet_velocity = u_in;
        self.scales.inlet_velocity_si = u_in * self.scales.velocity;
        self.update_boundary();
    }

    /// Integral of w C over the channel.
    pub fn stored(&self) -> f64 {
        self.state.m.iter().sum::<f64>() * self.grid.area()
    }

    /// Nondimensional end time.
    pub fn end_time(&self) -> f64 {
        self.scene.end_time() / self.scales.time
    }

    /// Centre-line pressure drop p(0, h/2) - p(1, h/2) from boundary-face values (the two middle
    /// rows averaged when ny is even).
    pub fn pressure_drop(&self) -> f64 {
        if let Some(b) = &self.boundary {
            return self.segment_pressure_drop(b);
        }
        let ny = self.grid.ny;
        let rows: Vec<usize> = if ny.is_multiple_of(2) {
            vec![ny / 2 - 1, ny / 2]
        } else {
            vec![ny / 2]
        };
        rows.iter()
            .map(|&j| self.state.p_in[j] - self.state.p_out[j])
            .sum::<f64>()
            / rows.len() as f64
    }

    /// With segments: the mean over the inlet faces minus the mean over the outlet faces of the
    /// pressure above the clear fluid's hydrostatic, p + Bu y (nondimensional; docs/guide.md
    /// "Inlets and outlets"): the pressure that drives the flow where the fluid is clear, plus
    /// the slurry's extra weight where it is not. A face's value is its cell's deviation p'
    /// from its column's hydrostatic p_h (an inlet face's from its cell's and its inflow over
    /// the half-cell transmissibility; an outlet face's is the prescribed one) plus that cell's
    /// p_h + Bu y_c, which is 0 in clear fluid.
    fn segment_pressure_drop(&self, b: &Boundary) -> f64 {
        let g = &self.grid;
        let bu = self.scales.buoyancy_number;
        let p_h = &self.system.p_h;
        // The slurry's weight above the fluid's hydrostatic at a cell's centre.
        let excess = |k: usize| {
            if p_h.is_empty() {
                0.0
            } else {
                p_h[k] + bu * ((k / g.nx) as f64 + 0.5) * g.dy
            }
        };
        let (mut p_in, mut n_in, mut p_out, mut n_out) = (0.0, 0usize, 0.0, 0usize);
        for (k, f) in b.faces.iter().enumerate() {
            if f.inlet {
                let t = self.system.trans.boundary_half(f, &self.work.mob, g);
                let over = if t > 0.0 { b.q_in[k] / t } else { 0.0 };
                p_in += self.state.p_dev[f.cell] + over + excess(f.cell);
                n_in += 1;
            } else {
                p_out += b.p_out[k] + excess(f.cell);
                n_out += 1;
            }
        }
        p_in / n_in.max(1) as f64 - p_out / n_out.max(1) as f64
    }

    /// Largest |face flux| over all faces.
    pub fn max_face_flux(&self) -> f64 {
        self.state
            .qx
            .iter()
            .chain(&self.state.qy)
            .fold(0.0, |a, q| a.max(q.abs()))
    }

    /// The transport time step allowed by the bound of docs/model.md "Time step", times the Courant number,
    /// for a step of `numerics.stages` stages that injects `c_in` (the bound is needed only
    /// where a stage can find particles).
    pub fn stable_dt(&mut self, c_in: f64) -> f64 {
        self.fill_reach(c_in);
        self.bound_of(&self.state.qx, &self.state.qy, self.settle_coef())
    }

    /// The rows' ranges of cells that a step injecting `c_in` can find particles in
    /// (`work.reach`, what the step bound is taken over).
    fn fill_reach(&mut self, c_in: f64) {
        let g = &self.grid;
        transport::bound_reach(
            &self.state.c,
            g,
            self.scene.numerics.stages - 1,
            c_in > 0.0,
            &mut self.work.extent,
            &mut self.work.reach,
        );
        if let Some(b) = &self.boundary {
            // The cells within d faces of a segment face that brings particles can hold them
            // during the step, as those near the whole-edge inlet do.
            let d = self.scene.numerics.stages - 1;
            let (nx, ny) = (g.nx, g.ny);
            let reach = &mut self.work.reach;
            let mut widen = |j: usize, lo: usize, hi: usize| {
                let r = &mut reach[j];
                *r = if r.0 < r.1 {
                    (r.0.min(lo), r.1.max(hi))
                } else {
                    (lo, hi)
                };
            };
            for (k, f) in b.faces.iter().enumerate() {
                if !(f.inlet && b.c_in[k] > 0.0) {
                    continue;
                }
                let (i, j) = (f.cell % nx, f.cell / nx);
                if f.y_face {
                    let rows = if f.sign > 0.0 {
                        0..d.min(ny)
                    } else {
                        ny - d.min(ny)..ny
                    };
                    for jj in rows {
                        widen(jj, i.saturating_sub(d), (i + d + 1).min(nx));
                    }
                } else {
                    let (lo, hi) = if f.sign > 0.0 {
                        (0, d.min(nx))
                    } else {
                        (nx - d.min(nx), nx)
                    };
                    for jj in j.saturating_sub(d)..(j + d + 1).min(ny) {
                        widen(jj, lo, hi);
                    }
                }
            }
        }
    }

    /// The settling flux coefficient per y-face, if the particles settle.
    fn settle_coef(&self) -> Option<&[f64]> {
        (!self.channel.settle_coef.is_empty()).then_some(&self.channel.settle_coef[..])
    }

    /// The step bound over `work.reach` with the face fluxes `qx`, `qy` and the settling
    /// coefficients `settle`, times the Courant number.
    fn bound_of(&self, qx: &[f64], qy: &[f64], settle: Option<&[f64]>) -> f64 {
        let g = &self.grid;
        let (bx, by) = self.state.face_b.split_at(g.xfaces());
        let bound = transport::step_bound(
            g,
            qx,
            qy,
            bx,
            by,
            settle,
            &self.channel.w,
            &self.work.reach,
            self.scene.numerics.limiter,
            !self.work.source.is_empty(),
        );
        bound * self.scene.numerics.cfl
    }

    /// The step bound of [`Simulation::stable_dt`] from the x-faces alone and from the y-faces
    /// (settling included) alone: refined by fx in x and fy in y, the grid's bound is at most
    /// 1 / max(fx / dt_x, fy / dt_y) (its rates scale with the refinement in each direction),
    /// which is how the work estimate bounds a fine grid from a coarse probe.
    pub(crate) fn directional_dt(&mut self, c_in: f64) -> (f64, f64) {
        self.fill_reach(c_in);
        let (zx, zy) = (
            vec![0.0; self.state.qx.len()],
            vec![0.0; self.state.qy.len()],
        );
        (
            self.bound_of(&self.state.qx, &zy, None),
            self.bound_of(&zx, &self.state.qy, self.settle_coef()),
        )
    }

    /// One IMPES step, at most `dt_max` long (docs/model.md "Time stepping"): move the aperture
    /// to the current time, take the face fluxes (a pressure solve, or the adaptive update's
    /// prediction), evaluate the bridging criterion where it reads the flow, choose the step
    /// from the transport's bound, and advance w C.
    pub fn step(&mut self, dt_max: f64) -> Result<StepInfo> {
        let changes0 = self.state.b_changes.changes;
        // With leak-off the step is at most twice the last one, and the leak is Carter's exact
        // mean over that interval: the rate, infinite at exposure, is resolved geometrically
        // from the first step (1e-4 of the run), and the leaked volume is exact for every step
        // the transport bound does not shorten further.
        let dt_max = if self.work.leak.is_empty() {
            dt_max
        } else {
            let h = dt_max.min(2.0 * self.state.dt_last);
            self.work.leak_interval = h;
            h
        };
        self.update_width();
        if self.boundary.is_some() {
            self.update_boundary();
        }
        let solve = self.face_fluxes()?;
        let dp = self.pressure_drop();
        let t0 = Instant::now();
        if matches!(self.physics.bridging_dep, Dependence::Flow(_)) {
            self.update_bridging();
        }
        let c_in = self.inlet_concentration();
        self.sliding_prepare();
        let dt = self.time_step(c_in, dt_max)?;
        self.sliding_apply(dt);
        self.bed_deposition();
        self.advance(dt, c_in)?;
        self.deposit(dt);
        self.settle_onto_bed(dt);
        if self.physics.deposits {
            self.erode_bed(dt);
        } else {
            self.erode(dt);
        }
        if let Some(im) = &self.state.immobile {
            // Mobile and immobile particles.
            let (w, area) = (&self.channel.w, self.grid.area());
            let cmax = self.scene.particles.max_concentration;
            self.state.mass.stored =
                crate::kernels::sum(&self.state.m) * area + im.particle_volume(w, area, cmax);
        }
        self.stats.times.transport += t0.elapsed().as_secs_f64();
        self.state.time += dt;
        self.state.step += 1;
        self.state.dt_last = dt;
        Ok(StepInfo {
            step: self.state.step,
            time: self.state.time,
            dt,
            pressure_drop: dp,
            solve,
            bridging_changes: self.state.b_changes.changes - changes0,
        })
    }

    /// This step's face fluxes: a pressure solve, or, between the adaptive update's solves,
    /// the fluxes it predicts (`None` then).
    fn face_fluxes(&mut self) -> Result<Option<SolveStats>> {
        let due = self
            .state
            .lag
            .as_ref()
            .is_none_or(|l| self.state.time >= l.next);
        if due {
            let st = self.solve_pressure()?;
            self.schedule_pressure();
            Ok(Some(st))
        } else {
            let t0 = Instant::now();
            self.predict_fluxes();
            self.stats.times.solve += t0.elapsed().as_secs_f64();
            self.stats.reused_pressure += 1;
            Ok(None)
        }
    }

    /// C_in while injection lasts, then 0.
    fn inlet_concentration(&self) -> f64 {
        if self.boundary.is_some() {
            // Each segment face carries its own (`Boundary::c_in`).
            0.0
        } else if self.state.time * self.scales.time < self.scene.injection.duration {
            self.scene.injection.concentration
        } else {
            0.0
        }
    }

    /// The step: the transport's bound for `numerics.stages` stages, at most `dt_max`.
    fn time_step(&mut self, c_in: f64, dt_max: f64) -> Result<f64> {
        // SSPRK(s,2) takes s - 1 Euler steps of the bound per step (see `advance`).
        let dt = (self.stable_dt(c_in) * (self.scene.numerics.stages - 1) as f64).min(dt_max);
        if !(dt.is_finite() && dt > 0.0) || self.state.time + dt == self.state.time {
            return Err(run_err(
                self.state.time * self.scales.time,
                self.state.step,
                format!(
                    "the time step {dt} cannot advance the time {} (check numerics.velocity_scale and numerics.cfl)",
                    self.state.time
                ),
            ));
        }
        Ok(dt)
    }

    /// The step's transport; `self.work.extent` must hold the row ranges of the current C
    /// (`stable_dt`, just before it in `step`, finds them).
    fn advance(&mut self, dt: f64, c_in: f64) -> Result<()> {
        let open = self.open_capacity();
        let sc = self.scene;
        let bridged = self.physics.bridging_dep != Dependence::Never;
        let (bx, by) = self.state.face_b.split_at(self.grid.xfaces());
        let settling = (!self.channel.settle_coef.is_empty()).then(|| Settling {
            coef: &self.channel.settle_coef,
            cstar: self.physics.cstar,
            law: sc.settling.as_ref(),
        });
        let inp = StageInputs {
            grid: &self.grid,
            limiter: sc.numerics.limiter,
            qx: &self.state.qx,
            qy: &self.state.qy,
            bx: bridged.then_some(bx),
            by: bridged.then_some(by),
            c_in,
            settling,
            cmax: sc.particles.max_concentration,
            boundary: self.boundary.as_ref(),
        };
        let cap = if open {
            &self.work.cap_open
        } else {
            &self.channel.cap
        };
        let tr = &mut self.work.transport;
        tr.limited = 0;
        // SSPRK(s,2) (Ketcheson, SIAM J. Sci. Comput. 30, 2008): y_0 = m,
        // y_i = y_(i-1) + h L(y_(i-1)) with h = dt / (s - 1), and
        // m_new = (m + (s - 1) (y_(s-1) + h L(y_(s-1)))) / s. Every stage is an Euler step of
        // h, within the bound, and m_new a convex combination of m and Euler steps: the bound
        // carries over with dt = (s - 1) h. s = 2 is Heun.
        let stages = sc.numerics.stages;
        let h = dt / (stages - 1) as f64;
        let (mut inl, mut out) = (0.0, 0.0);
        for i in 0..stages {
            let (inp_m, out_m, out_zero) = if i == 0 {
                // `stable_dt` found c's row ranges for this step.
                tr.fluxes_given(&inp, &self.state.c, &self.work.extent);
                (&self.state.m, &mut self.work.m1, &mut self.work.m1_zero)
            } else {
                tr.fluxes(&inp, &self.work.c1);
                (&self.work.m1, &mut self.work.m2, &mut self.work.m2_zero)
            };
            let (a, b) = tr
                .stage(
                    &self.grid,
                    inp_m,
                    cap,
                    h,
                    out_m,
                    out_zero,
                    self.boundary.as_ref(),
                )
                .map_err(|msg| run_err(self.state.time * self.scales.time, self.state.step, msg))?;
            (inl, out) = (inl + a, out + b);
            if i > 0 {
                std::mem::swap(&mut self.work.m1, &mut self.work.m2);
                std::mem::swap(&mut self.work.m1_zero, &mut self.work.m2_zero);
            }
            if i + 1 < stages {
                // C = m / w where m1 can be nonzero; the rest of each row is 0 (zeroed where
                // c1 does not already know it).
                let nx = self.grid.nx;
                let rows = self
                    .work
                    .c1
                    .chunks_exact_mut(nx)
                    .zip(self.work.m1.chunks_exact(nx))
                    .zip(self.channel.w.chunks_exact(nx))
                    .zip(self.work.m1_zero.iter().zip(self.work.c1_zero.iter_mut()));
                for (((c, m), w), (&e, z)) in rows {
                    for ((c, m), w) in c[..e].iter_mut().zip(&m[..e]).zip(&w[..e]) {
                        *c = m / w;
                    }
                    if e < *z {
                        c[e..*z].fill(0.0);
                    }
                    *z = e;
                }
            }
        }
        self.stats.limited_fluxes += tr.limited;
        let cmax = sc.particles.max_concentration;
        let (k, inv) = ((stages - 1) as f64, 1.0 / stages as f64);
        let cells = self
            .state
            .m
            .iter_mut()
            .zip(&self.work.m1)
            .zip(&mut self.state.c)
            .zip(&self.channel.w);
        for (((m, y), c), w) in cells {
            *m = inv * (*m + k * y);
            *c = (*m / w).min(cmax);
        }
        // In four lanes: a single running sum would serialise this loop (and did the one above).
        let total = crate::kernels::sum(&self.state.m);
        // m_new - m = dt / s times the sum of the stages' L, and so for the boundary fluxes.
        let wgt = dt / stages as f64;
        self.state.mass.injected += wgt * inl;
        self.state.mass.outflow += wgt * out;
        self.state.mass.stored = total * self.grid.area();
        // A NaN in m makes the sum NaN (min() would hide it in C).
        if !total.is_finite() {
            let k = self
                .state
                .m
                .iter()
                .position(|m| !m.is_finite())
                .unwrap_or(0);
            return Err(run_err(
                self.state.time * self.scales.time,
                self.state.step,
                format!("non-finite concentration in cell {k}"),
            ));
        }
        Ok(())
    }

    /// Runs to the scene's end time, telling `obs` after every step.
    pub fn run(&mut self, obs: &mut dyn Observer) -> Result<RunEnd> {
        let t_end = self.end_time();
        let t_inj = self.scene.injection.duration / self.scales.time;
        // Each step makes a row of the time series: at most output.timeseries_every long.
        let row_every = self
            .scene
            .output
            .timeseries_every
            .map_or(t_end / 20.0, |s| s / self.scales.time);
        while self.state.time < t_end * (1.0 - 1e-12) {
            if self.state.step >= self.scene.numerics.max_steps {
                return Err(run_err(
                    self.state.time * self.scales.time,
                    self.state.step,
                    format!(
                        "numerics.max_steps = {} reached",
                        self.scene.numerics.max_steps
                    ),
                ));
            }
            // Land exactly on the end of injection, on every change of a segment's schedule
            // and on the end of the run.
            let mut target = if self.state.time < t_inj * (1.0 - 1e-12) {
                t_inj.min(t_end)
            } else {
                t_end
            };
            if let Some(b) = &self.boundary {
                let next = b
                    .breakpoints
                    .iter()
                    .map(|t| t / self.scales.time)
                    .find(|&t| t > self.state.time * (1.0 + 1e-12));
                if let Some(t) = next {
                    target = target.min(t);
                }
            }
            let info = self.step((target - self.state.time).min(row_every))?;
            obs.on_step(self, &info)?;
            if obs.stop(self) {
                return Ok(RunEnd::Stopped);
            }
        }
        // The reported pressure is that of the final state.
        self.update_width();
        if self.boundary.is_some() {
            self.update_boundary();
        }
        self.final_solve = Some(self.solve_pressure()?);
        if matches!(self.physics.bridging_dep, Dependence::Flow(_)) {
            self.update_bridging();
        }
        Ok(RunEnd::Completed)
    }

    /// Continues from a checkpointed state: the run then goes on exactly as the uninterrupted
    /// one would. Errors if the state does not fit this scene's mesh.
    pub fn restore(&mut self, state: State, stats: Stats) -> Result<()> {
        let fits = state.c.len() == self.state.c.len()
            && state.qx.len() == self.state.qx.len()
            && state.qy.len() == self.state.qy.len()
            && state.face_b.len() == self.state.face_b.len();
        if !fits {
            return Err(Error::Scene(
                "the checkpoint's fields do not fit the scene's grid".into(),
            ));
        }
        self.state = state;
        self.stats = stats;
        Ok(())
    }

    /// What the linear solver's lagged part (a lagged preconditioner) carries from solve to
    /// solve, for a checkpoint (None: nothing lagged).
    pub fn lag_memory(&self) -> Option<crate::linsolve::LagMemory> {
        self.system.solver.lag_memory()
    }

    /// Rebuilds the linear solver's lagged part from a checkpoint's memory, after
    /// [`Simulation::restore`]: the resumed run then solves exactly as the uninterrupted one.
    pub fn restore_lag(&mut self, m: &crate::linsolve::LagMemory) -> Result<()> {
        let g = &self.grid;
        if m.tx.len() != g.xfaces() || m.ty.len() != g.yfaces() {
            return Err(Error::Scene(
                "the checkpoint's preconditioner memory does not fit the scene's grid".into(),
            ));
        }
        let fp = crate::linsolve::FivePoint {
            nx: g.nx,
            ny: g.ny,
            tx: &m.tx,
            ty: &m.ty,
        };
        let mut stale = true;
        let mut a = crate::linsolve::SystemMatrix::new(fp, &mut self.system.matrix, &mut stale);
        let r = self.system.solver.restore_lag(&mut a, m);
        // The compressed rows hold the old matrix now: the next solve fills them again.
        self.system.matrix_stale = true;
        r.map_err(|msg| Error::Solver {
            solver: self.scene.linear_solver.label(),
            msg,
        })
    }

    /// x-face particle mobility B (1 moves, 0 arrested).
    pub fn bx(&self) -> &[f64] {
        &self.state.face_b[..self.grid.xfaces()]
    }

    /// y-face particle mobility B.
    pub fn by(&self) -> &[f64] {
        &self.state.face_b[self.grid.xfaces()..]
    }

    /// How often the bridging mobility changed and reversed on the faces so far.
    pub fn bridging_changes(&self) -> ChangeReport {
        self.state.b_changes.report()
    }

    /// Fraction of the channel area whose cells have any arrested face (B = 0).
    pub fn bridged_area_fraction(&self) -> f64 {
        let g = &self.grid;
        let (bx, by) = (self.bx(), self.by());
        let mut n = 0usize;
        for j in 0..g.ny {
            for i in 0..g.nx {
                let b = bx[g.xface(i, j)]
                    .min(bx[g.xface(i + 1, j)])
                    .min(by[g.yface(i, j)])
                    .min(by[g.yface(i, j + 1)]);
                if b < 0.5 {
                    n += 1;
                }
            }
        }
        n as f64 / g.cells() as f64
    }

    /// The fluid velocity of cell (i, j) over U: the average of its face velocities (flux over
    /// aperture and face length), along x and y.
    pub fn cell_velocity(&self, i: usize, j: usize) -> (f64, f64) {
        let g = &self.grid;
        let (qx, qy, wx, wy) = (
            &self.state.qx,
            &self.state.qy,
            &self.channel.wx,
            &self.channel.wy,
        );
        let (w, e) = (g.xface(i, j), g.xface(i + 1, j));
        let (s, n) = (g.yface(i, j), g.yface(i, j + 1));
        (
            0.5 * (qx[w] / wx[w] + qx[e] / wx[e]) / g.dy,
            0.5 * (qy[s] / wy[s] + qy[n] / wy[n]) / g.dx,
        )
    }

    /// Erosion of the bank's surface over the step `dt` (docs/model.md "Erosion"), split from
    /// the transport: on every y-face with a bank cell below and a cell outside the bank above,
    /// the bed shear stress of the gap flow above, tau = 6 mu |u| / w, gives the erosion law's
    /// pick-up rate E, and the particle volume E (bed area dx w) dt moves from the cell below to
    /// the one above, at most what the one below holds and what the one above can take. Moves
    /// particles between cells only, so the mass balance is untouched.
    fn erode(&mut self, dt: f64) {
        let sc = self.scene;
        if sc.erosion.is_none() {
            return;
        }
        let (nx, ny) = (self.grid.nx, self.grid.ny);
        let cmax = sc.particles.max_concentration;
        let bank_c = sc.output.bank_threshold * cmax;
        let (u, w0, mu) = (
            self.scales.velocity,
            self.scales.width_scale,
            sc.fluid.viscosity,
        );
        // The bed faces as (cell below, cell above) and their shear stresses [Pa], in buffers
        // kept from step to step.
        let mut beds = std::mem::take(&mut self.work.beds);
        let (mut tau, mut pickup) = (
            std::mem::take(&mut self.work.bed_tau),
            std::mem::take(&mut self.work.bed_pickup),
        );
        beds.clear();
        tau.clear();
        for j in 1..ny {
            for i in 0..nx {
                let (lo, hi) = ((j - 1) * nx + i, j * nx + i);
                if self.state.c[lo] >= bank_c && self.state.c[hi] < bank_c {
                    let (ux, uy) = self.cell_velocity(i, j);
                    let gap = self.channel.w[hi] * w0;
                    beds.push((lo, hi));
                    tau.push(6.0 * mu * ux.hypot(uy) * u / gap);
                }
            }
        }
        self.pickup(&tau, &mut pickup);
        let (a, dx) = (self.grid.area(), self.grid.dx);
        for (&(lo, hi), &rate) in beds.iter().zip(&pickup) {
            // Particle volume in units of L^2 w0: E [m/s] dx w_f dt (L / U) / L.
            let wf = self.channel.wy[self.grid.yface(hi % nx, hi / nx)];
            let want = rate * dx * wf * dt / u;
            let m = &mut self.state.m;
            let room = (self.channel.cap[hi] - m[hi]).max(0.0) * a;
            let moved = want.min(m[lo] * a).min(room).max(0.0);
            m[lo] -= moved / a;
            m[hi] += moved / a;
            for k in [lo, hi] {
                self.state.c[k] = (m[k] / self.channel.w[k]).min(cmax);
            }
        }
        (self.work.beds, self.work.bed_tau, self.work.bed_pickup) = (beds, tau, pickup);
    }

    /// The settled bank and the suspension now (docs/guide.md "Bank metrics").
    pub fn bank(&self) -> Bank {
        if let Some(h) = self.bed_heights() {
            return self.bed_bank(&h);
        }
        let g = &self.grid;
        let sc = self.scene;
        let (nx, ny) = (g.nx, g.ny);
        // To round-off, so that a threshold of 1 counts the cells packed at C_max.
        let bank_c = sc.output.bank_threshold * sc.particles.max_concentration * (1.0 - 1e-9);
        let susp_c = sc.output.suspended_threshold;
        let c = &*self.total_concentration();
        let (mut bank, mut susp) = (0usize, 0usize);
        for &v in c {
            if v >= bank_c {
                bank += 1;
            } else if v >= susp_c {
                susp += 1;
            }
        }
        let edge = self.inlet_edge();
        let mut far = 0usize;
        for j in 0..ny {
            for i in 0..nx {
                if c[j * nx + i] >= bank_c {
                    let d = match edge {
                        crate::scene::Edge::Left => i + 1,
                        crate::scene::Edge::Right => nx - i,
                        crate::scene::Edge::Bottom => j + 1,
                        crate::scene::Edge::Top => ny - j,
                    };
                    far = far.max(d);
                }
            }
        }
        let across = match edge {
            crate::scene::Edge::Left | crate::scene::Edge::Right => nx,
            _ => ny,
        };
        // Per column, the bank cells contiguous from the floor.
        let mut tallest = 0usize;
        for i in 0..nx {
            let n = (0..ny).take_while(|&j| c[j * nx + i] >= bank_c).count();
            tallest = tallest.max(n);
        }
        let cells = g.cells() as f64;
        Bank {
            area_fraction: bank as f64 / cells,
            length_fraction: far as f64 / across as f64,
            height_max_m: tallest as f64 * g.dy * self.scales.length,
            suspended_area_fraction: susp as f64 / cells,
        }
    }

    /// The edge the slurry enters from, which bank lengths are measured from: the first inlet
    /// segment's, else the left edge.
    fn inlet_edge(&self) -> crate::scene::Edge {
        self.scene
            .injection
            .inlets
            .first()
            .map_or(crate::scene::Edge::Left, |s| s.edge)
    }

    /// Every cell's particle volume over its volume, mobile and immobile: C, plus C_max phi
    /// where immobile particles are a field of their own (docs/model.md "Immobile particles").
    pub fn total_concentration(&self) -> std::borrow::Cow<'_, [f64]> {
        match &self.state.immobile {
            None => std::borrow::Cow::Borrowed(&self.state.c),
            Some(im) => {
                let cmax = self.scene.particles.max_concentration;
                std::borrow::Cow::Owned(
                    self.state
                        .c
                        .iter()
                        .zip(&im.fraction)
                        .map(|(c, p)| c + cmax * p)
                        .collect(),
                )
            }
        }
    }

    /// Fraction of cells at C_max (within 1e-9 relative), packs included.
    pub fn packed_area_fraction(&self) -> f64 {
        let cmax = self.scene.particles.max_concentration;
        self.total_concentration()
            .iter()
            .filter(|&&c| c >= cmax * (1.0 - 1e-9))
            .count() as f64
            / self.state.c.len() as f64
    }
}

#[cfg(test)]
mod tests {
    use super::Simulation;

    /// The step bound covers every cell that can hold particles at some stage of the step, and
    /// its segmented, four-lane minimum over those rows' ranges equals the per-cell formula
    /// (transport module docs) exactly (a minimum has no round-off and every cell's expression
    /// is the same). The cells that can hold particles are found here by dilating the cells with
    /// C != 0 by one face neighbour per stage (and adding column 0 while injecting). With and
    /// without settling, 2 and 4 stages, one segment with a tail (37 cells) and two (301); in
    /// the neutral scene the front has not crossed the channel, and the clear fluid ahead of it
    /// would have given a shorter step.
    #[test]
    fn stable_dt_is_the_per_cell_bound_where_particles_can_be() {
        for scene in ["elliptic-sand-standard", "linear-neutral-standard"] {
            for (nx, ny) in [(37, 13), (301, 5)] {
                for (settling, stages) in [("none", 2), ("stokes", 2), ("none", 4)] {
                    let sets = vec![
                        format!("grid.nx={nx}"),
                        format!("grid.ny={ny}"),
                        format!("settling.type={settling}"),
                        format!("numerics.stages={stages}"),
                        "injection.concentration=0.3".to_string(),
                    ];
                    let case = format!("{scene} {nx} x {ny} {settling} {stages} stages");
                    let path = std::path::Path::new(env!("CARGO_MANIFEST_DIR"))
                        .join(format!("examples/scenes/{scene}.toml"));
                    let sc = crate::scene::Scene::load(&path, &sets).unwrap();
                    let mut sim = Simulation::new(&sc).unwrap();
                    // Ten steps: the neutral front has not crossed the channel (checked below).
                    for _ in 0..if scene.contains("neutral") { 10 } else { 30 } {
                        sim.step(f64::INFINITY).unwrap();
                    }
                    // Neutral particles do not settle.
                    let settles = settling != "none" && scene.contains("sand");
                    assert_eq!(sim.channel.settle_coef.is_empty(), !settles, "{case}");
                    let got = sim.stable_dt(0.3);
                    let g = &sim.grid;
                    let mut can = sim.state.c.iter().map(|c| *c != 0.0).collect::<Vec<_>>();
                    for _ in 1..stages {
                        let prev = can.clone();
                        for j in 0..ny {
                            for i in 0..nx {
                                let k = g.cell(i, j);
                                can[k] |= i == 0
                                    || (i > 0 && prev[k - 1])
                                    || (i + 1 < nx && prev[k + 1])
                                    || (j > 0 && prev[k - nx])
                                    || (j + 1 < ny && prev[k + nx]);
                            }
                        }
                    }
                    let (mut all, mut want) = (f64::INFINITY, f64::INFINITY);
                    for j in 0..ny {
                        let (lo, hi) = sim.work.reach[j];
                        for i in 0..nx {
                            let k = g.cell(i, j);
                            let inside = lo <= i && i < hi;
                            assert!(!can[k] || inside, "{case}: cell ({i}, {j}) left out");
                            let (w, e) = (g.xface(i, j), g.xface(i + 1, j));
                            let (s, n) = (g.yface(i, j), g.yface(i, j + 1));
                            let (bx, by) = (sim.bx(), sim.by());
                            let mut out = bx[w] * (-sim.state.qx[w]).max(0.0)
                                + bx[e] * sim.state.qx[e].max(0.0);
                            out += by[s] * (-sim.state.qy[s]).max(0.0)
                                + by[n] * sim.state.qy[n].max(0.0);
                            if !sim.channel.settle_coef.is_empty() {
                                if j > 0 {
                                    out += by[s] * sim.channel.settle_coef[s].max(0.0);
                                }
                                if j + 1 < ny {
                                    out += by[n] * (-sim.channel.settle_coef[n]).max(0.0);
                                }
                            }
                            let v = g.area() * sim.channel.w[k]
                                / (sc.numerics.limiter.face_factor() * out);
                            all = all.min(v);
                            if inside {
                                want = want.min(v);
                            }
                        }
                    }
                    assert!(want.is_finite() && want > 0.0, "{case}: {want}");
                    assert_eq!(got, want * sc.numerics.cfl, "{case}");
                    if scene == "linear-neutral-standard" {
                        assert!(want > all, "{case}: {want} against {all}");
                    }
                }
            }
        }
    }
}
