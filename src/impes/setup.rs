//! Setting up a run: each part of a [`Simulation`](super::Simulation) built from the scene, with
//! only what the scene's physics needs allocated.

use super::boundary::Boundary;
use super::chatter::BridgingChanges;
use super::guess::Guess;
use super::lag::PressureLag;
use super::pressure::Transmissibility;
use super::state::{ChannelFields, MassBalance, Physics, PressureSystem, Scales, State, Workspace};
use super::transport::Transport;
use crate::closures::bridging::Dependence;
use crate::closures::settling::SettlingContext;
use crate::closures::width::WidthContext;
use crate::error::{Error, Result};
use crate::grid::Grid;
use crate::linsolve::{CsrMatrix, SystemMatrix};
use crate::scene::Scene;

/// The aperture at the cell, x-face and y-face centres (nondimensional), checked finite and > 0.
/// The range of w / w0 a run accepts: its cube and ratios stay well inside f64.
const APERTURE_WINDOW: (f64, f64) = (1e-30, 1e30);

/// The range of the dimensionless groups and scale ratios a run accepts (0 is allowed where
/// the physics is off): products of a few of them stay inside f64.
const SCALE_WINDOW: (f64, f64) = (1e-60, 1e60);

pub(super) fn apertures(
    sc: &Scene,
    grid: &Grid,
    wctx: &WidthContext,
) -> Result<(Vec<f64>, Vec<f64>, Vec<f64>)> {
    let eval_w = |(x, y): (Vec<f64>, Vec<f64>)| {
        let mut w = vec![0.0; x.len()];
        sc.channel.width.evaluate(wctx, &x, &y, 0.0, &mut w);
        w
    };
    let w = eval_w(grid.cell_centres());
    let wx = eval_w(grid.xface_centres());
    let wy = eval_w(grid.yface_centres());
    if let Some(bad) = w
        .iter()
        .chain(&wx)
        .chain(&wy)
        .find(|v| !(v.is_finite() && **v > 0.0))
    {
        return Err(Error::Scene(format!(
            "channel.width: the aperture must be finite and > 0 everywhere, got {}",
            crate::params::short(*bad)
        )));
    }
    // The mobility goes as w^3 and the matrix as its ratios: a range the solver can represent.
    let (lo, hi) = w
        .iter()
        .chain(&wx)
        .chain(&wy)
        .fold((f64::INFINITY, 0.0f64), |(l, h), &v| (l.min(v), h.max(v)));
    if !(lo >= APERTURE_WINDOW.0 && hi <= APERTURE_WINDOW.1) {
        return Err(Error::Scene(format!(
            "channel.width: w / w0 ranges over [{}, {}], outside [{}, {}] (its cube, the mobility, would leave floating point's range): check the width field's parameters",
            crate::params::short(lo),
            crate::params::short(hi),
            crate::params::number(APERTURE_WINDOW.0),
            crate::params::number(APERTURE_WINDOW.1),
        )));
    }
    Ok((w, wx, wy))
}

/// argmax of C f(C) on [0, C_max] by sampling then golden section; errors if not unimodal.
pub(super) fn settling_peak(
    law: &dyn crate::closures::settling::SettlingLaw,
    cmax: f64,
) -> Result<f64> {
    let n = 2001;
    let cs: Vec<f64> = (0..n).map(|i| cmax * i as f64 / (n - 1) as f64).collect();
    let mut f = vec![0.0; n];
    law.hindrance(&cs, cmax, &mut f);
    let g: Vec<f64> = cs.iter().zip(&f).map(|(c, f)| c * f).collect();
    let imax = (0..n).max_by(|&a, &b| g[a].total_cmp(&g[b])).unwrap_or(0);
    let tol = 1e-12 * g[imax].max(1e-300);
    let unimodal =
        (1..=imax).all(|i| g[i] >= g[i - 1] - tol) && (imax + 1..n).all(|i| g[i] <= g[i - 1] + tol);
    if !unimodal {
        return Err(Error::Scene("settling: the hindered flux C f(C) must rise then fall on [0, C_max] (the Godunov flux assumes it)".into()));
    }
    let (mut a, mut b) = (cs[imax.saturating_sub(1)], cs[(imax + 1).min(n - 1)]);
    let gr = 0.5 * (5f64.sqrt() - 1.0);
    let eval = |c: f64| {
        let mut o = [0.0];
        law.hindrance(&[c], cmax, &mut o);
        c * o[0]
    };
    for _ in 0..60 {
        let (x1, x2) = (b - gr * (b - a), a + gr * (b - a));
        if eval(x1) < eval(x2) { a = x1 } else { b = x2 }
    }
    Ok(0.5 * (a + b))
}

impl Scales {
    /// The scales of `sc` (docs/model.md "Scales"); the inlet velocity of a flux follows from the
    /// inlet faces' apertures `wx`.
    pub(super) fn of(
        sc: &Scene,
        grid: &Grid,
        wx: &[f64],
        boundary: Option<&Boundary>,
    ) -> Result<Scales> {
        let (mu, rho) = (sc.fluid.viscosity, sc.fluid.density);
        let (l, h_si, w0) = (sc.channel.length, sc.channel.height, sc.channel.width_scale);
        let inlet_sum: f64 = (0..grid.ny).map(|j| wx[grid.xface(0, j)] * grid.dy).sum();
        let u_in_si = match (sc.injection.velocity, sc.injection.flux, boundary) {
            (Some(v), _, _) => v,
            (None, Some(q), _) => q / (w0 * l * inlet_sum),
            // Inlet segments: the mean velocity through them, each at its largest rate.
            (None, None, Some(b)) => b.rate_si / b.inlet_area_si,
            (None, None, None) => {
                unreachable!("the scene's validation requires velocity, flux or inlets")
            }
        };
        if !(u_in_si > 0.0) && sc.numerics.velocity_scale.is_none() {
            return Err(Error::Scene(
                "numerics.velocity_scale: needed when no inlet injects anything (every rate of the schedules is 0)".into(),
            ));
        }
        let u = sc.numerics.velocity_scale.unwrap_or(
            match (sc.injection.velocity, sc.injection.flux) {
                (Some(v), _) => v,
                (None, Some(q)) => q / (h_si * w0),
                _ => u_in_si,
            },
        );
        let g = sc.numerics.gravity;
        let sctx = SettlingContext::of(sc);
        let vst = if sc.settling.is_none() {
            0.0
        } else {
            sc.settling.terminal_velocity(&sctx) / u
        };
        let scales = Scales {
            length: l,
            height: h_si,
            width_scale: w0,
            velocity: u,
            time: l / u,
            pressure: mu * u * l / (w0 * w0),
            buoyancy_number: rho * g * w0 * w0 / (mu * u),
            density_ratio: sc.particles.density / rho,
            settling_velocity: vst,
            inlet_velocity: u_in_si / u,
            inlet_velocity_si: u_in_si,
        };
        let u_keys = format!(
            "U (numerics.velocity_scale, or the inlet's rate: {})",
            sc.rate_keys()
        );
        let groups = [
            (
                "the time scale L / U",
                scales.time,
                format!("channel.length, {u_keys}"),
            ),
            (
                "the pressure scale mu U L / w0^2",
                scales.pressure,
                format!("fluid.viscosity, {u_keys}, channel.length, channel.width_scale"),
            ),
            (
                "the buoyancy number rho g w0^2 / (mu U)",
                scales.buoyancy_number,
                format!(
                    "fluid.density, numerics.gravity, channel.width_scale, fluid.viscosity, {u_keys}"
                ),
            ),
            (
                "the settling velocity over U",
                scales.settling_velocity,
                format!(
                    "settling, particles.diameter, particles.density, fluid.density, fluid.viscosity, {u_keys}"
                ),
            ),
            (
                "the density ratio rho_p / rho",
                scales.density_ratio,
                "particles.density, fluid.density".into(),
            ),
            (
                "the aspect ratio H / L",
                h_si / l,
                "channel.height, channel.length".into(),
            ),
            (
                "the aperture scale over the length w0 / L",
                w0 / l,
                "channel.width_scale, channel.length".into(),
            ),
        ];
        let (lo, hi) = SCALE_WINDOW;
        for (what, v, keys) in groups {
            let a = v.abs();
            if !(v.is_finite() && (a == 0.0 || (lo..=hi).contains(&a))) {
                return Err(Error::Scene(format!(
                    "{what} is {}, outside [{}, {}]: {keys} give scales the run cannot represent (U = {} m/s)",
                    crate::params::short(v),
                    crate::params::number(lo),
                    crate::params::number(hi),
                    crate::params::short(u)
                )));
            }
        }
        for (k, o) in sc.outlets.iter().enumerate() {
            let p = o.pressure / scales.pressure;
            if !(p.is_finite() && p.abs() <= hi) {
                return Err(Error::Scene(format!(
                    "outlets[{k}].pressure: {} Pa is {} pressure scales (mu U L / w0^2 = {} Pa), more than {}",
                    crate::params::short(o.pressure),
                    crate::params::short(p),
                    crate::params::short(scales.pressure),
                    crate::params::number(hi)
                )));
            }
        }
        Ok(scales)
    }
}

impl ChannelFields {
    /// The channel's fields from the apertures `(w, wx, wy)`.
    pub(super) fn new(
        sc: &Scene,
        grid: &Grid,
        scales: &Scales,
        bridging: Dependence,
        (w, wx, wy): (Vec<f64>, Vec<f64>, Vec<f64>),
    ) -> ChannelFields {
        let n = grid.cells();
        let moving = !sc.channel.width.is_static();
        let per_cell = |on: bool| if on { vec![0.0; n] } else { Vec::new() };
        let vst = scales.settling_velocity;
        let cmax = sc.particles.max_concentration;
        ChannelFields {
            cap: w.iter().map(|w| w * cmax).collect(),
            face_w: if bridging >= Dependence::Width {
                let w0 = sc.channel.width_scale;
                wx.iter().chain(&wy).map(|w| w * w0).collect()
            } else {
                Vec::new()
            },
            inlet: (0..grid.ny)
                .map(|j| scales.inlet_velocity * wx[grid.xface(0, j)] * grid.dy)
                .collect(),
            settle_coef: if vst != 0.0 {
                wy.iter().map(|w| vst * w * grid.dx).collect()
            } else {
                Vec::new()
            },
            dwdt: per_cell(moving),
            centres: moving.then(|| {
                [
                    grid.cell_centres(),
                    grid.xface_centres(),
                    grid.yface_centres(),
                ]
            }),
            w_ahead: per_cell(moving),
            w_behind: per_cell(moving),
            w,
            wx,
            wy,
        }
    }
}

impl State {
    /// Clean fluid at t = 0.
    pub(super) fn new(sc: &Scene, grid: &Grid, scales: &Scales) -> State {
        let n = grid.cells();
        State {
            time: 0.0,
            step: 0,
            c: vec![0.0; n],
            m: vec![0.0; n],
            p: vec![0.0; n],
            p_dev: vec![0.0; n],
            qx: vec![0.0; grid.xfaces()],
            qy: vec![0.0; grid.yfaces()],
            p_out: vec![0.0; grid.ny],
            p_in: vec![0.0; grid.ny],
            // B = 1 stays when no criterion arrests anything (the step bound reads it).
            face_b: vec![1.0; grid.xfaces() + grid.yfaces()],
            b_changes: BridgingChanges::default(),
            guess: Guess::new(sc.numerics.guess_order, n),
            lag: (sc.numerics.pressure_tol > 0.0).then(PressureLag::default),
            immobile: (sc.numerics.packs == crate::scene::Packs::Immobile || deposits(sc, scales))
                .then(|| super::Immobile::new(grid.cells())),
            slide: (sc.numerics.bridging_evaluation == crate::scene::BridgingEvaluation::Sliding
                && matches!(sc.bridging.dependence(), Dependence::Flow(_)))
            .then(super::sliding::SlideMemory::default),
            last_iterations: usize::MAX,
            dt_last: 1e-4 * sc.end_time() / scales.time,
            exposure: if sc.leakoff.is_none() {
                Vec::new()
            } else {
                vec![0.0; n]
            },
            mass: MassBalance::default(),
        }
    }
}

impl PressureSystem {
    /// The five-point pattern of the grid and the scene's solver built on it.
    pub(super) fn new(sc: &Scene, grid: &Grid, gravity_on: bool) -> Result<PressureSystem> {
        let n = grid.cells();
        let mut matrix = CsrMatrix::from_rows(&grid.five_point_rows());
        let trans = Transmissibility::new(grid);
        let mut stale = true;
        let mut a = SystemMatrix::new(trans.five_point(grid), &mut matrix, &mut stale);
        let solver = sc
            .linear_solver
            .build(&mut a)
            .map_err(|msg| Error::Solver {
                solver: sc.linear_solver.label(),
                msg,
            })?;
        Ok(PressureSystem {
            trans,
            rhs: vec![0.0; n],
            matrix,
            matrix_stale: stale,
            solver,
            p_h: if gravity_on { vec![0.0; n] } else { Vec::new() },
        })
    }
}

impl Workspace {
    /// The scratch the scene's physics needs.
    pub(super) fn new(sc: &Scene, grid: &Grid, physics: &Physics) -> Workspace {
        let n = grid.cells();
        let per_cell = |on: bool| if on { vec![0.0; n] } else { Vec::new() };
        let leak_on = !sc.leakoff.is_none();
        let moving = !sc.channel.width.is_static();
        let flow_faces = if matches!(physics.bridging_dep, Dependence::Flow(_)) {
            grid.xfaces() + grid.yfaces()
        } else {
            0
        };
        Workspace {
            mob: vec![0.0; n],
            rho: if physics.gravity_on {
                vec![1.0; n]
            } else {
                Vec::new()
            },
            source: per_cell(moving || leak_on),
            leak: per_cell(leak_on),
            leak_interval: 0.0,
            extent: Vec::with_capacity(grid.ny),
            reach: Vec::with_capacity(grid.ny),
            m1: vec![0.0; n],
            c1: vec![0.0; n],
            m2: vec![0.0; n],
            m1_zero: vec![0; grid.ny],
            m2_zero: vec![0; grid.ny],
            c1_zero: vec![0; grid.ny],
            face_c: vec![0.0; flow_faces],
            face_v: vec![0.0; flow_faces],
            transport: Transport::new(grid),
            beds: Vec::new(),
            bed_tau: Vec::new(),
            bed_pickup: Vec::new(),
            deposit: Default::default(),
            mob_pack: Vec::new(),
            cap_open: Vec::new(),
            c_open: Vec::new(),
            sliding: (flow_faces > 0
                && sc.numerics.bridging_evaluation == crate::scene::BridgingEvaluation::Sliding)
                .then(|| super::sliding::Sliding::new(flow_faces, grid.cells())),
        }
    }
}

/// Whether settling particles deposit into an immobile bed: a deposition law other than `none`
/// and particles that sink.
pub(super) fn deposits(sc: &Scene, scales: &Scales) -> bool {
    !sc.deposition.is_none() && scales.settling_velocity > 0.0
}

impl Physics {
    /// What the scene turns on (gravity and the settling peak are set once the scales are
    /// known).
    pub(super) fn of(sc: &Scene) -> Physics {
        Physics {
            gravity_on: false,
            bridging_dep: sc.bridging.dependence(),
            cstar: 0.0,
            project_guess: sc.numerics.guess == crate::scene::GuessKind::Projection
                && sc.linear_solver.is_iterative(),
            wctx: WidthContext {
                length: sc.channel.length,
                height: sc.channel.height,
                width_scale: sc.channel.width_scale,
            },
            deposits: false,
        }
    }
}
