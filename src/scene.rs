//! Scene files: TOML in SI units (docs/guide.md "Scene files"). Every section and closure
//! declares its keys once (`#[proppant::params]`); the table is checked against those
//! declarations before anything is deserialised, so every error names its full key path, and
//! everything is validated before anything runs.

use std::path::{Path, PathBuf};

use crate::closures::bridging::{BridgingCriterion, Kinematic};
use crate::closures::deposition::{Bed, Deposition};
use crate::closures::erosion::{Erosion, NoErosion};
use crate::closures::leakoff::{LeakOff, NoLeakOff};
use crate::closures::packing::{KozenyCarman, PackedBed};
use crate::closures::rheology::{Krieger, Rheology};
use crate::closures::settling::{NoSettling, SettlingLaw};
use crate::closures::width::WidthField;
use crate::error::{Error, ParamError, Result};
use crate::linsolve::{Cg, LinearSolverSpec};
use crate::params::number;
use crate::params::{self, Params};

/// The channel (paper Section 3): L x H, aperture w0 w(x, y).
#[crate::params]
#[derive(Debug)]
pub struct Channel {
    /// L: length along the flow; paper: 100.
    #[param(default = 100.0, unit = "m", above = 0.0)]
    pub length: f64,
    /// H: height; paper: 20.
    #[param(default = 20.0, unit = "m", above = 0.0)]
    pub height: f64,
    /// w0: width scale, the aperture that the width field's values multiply; paper: 5e-3.
    #[param(default = 5e-3, unit = "m", above = 0.0)]
    pub width_scale: f64,
    /// The aperture field w / w0 (`type` = uniform, linear, elliptic, table, or a plugin's).
    #[param(required)]
    pub width: Box<dyn WidthField>,
}

/// The carrier fluid.
#[crate::params]
#[derive(Debug, Clone)]
pub struct Fluid {
    /// mu: viscosity; paper: 3e-3.
    #[param(default = 3e-3, unit = "Pa s", above = 0.0)]
    pub viscosity: f64,
    /// rho: density; paper: 1000.
    #[param(default = 1000.0, unit = "kg/m^3", above = 0.0)]
    pub density: f64,
}

/// The particles.
#[crate::params]
#[derive(Debug, Clone)]
pub struct Particles {
    /// d = 2a: diameter; paper: 1e-3.
    #[param(default = 1e-3, unit = "m", above = 0.0)]
    pub diameter: f64,
    /// rho_p: density; paper: 1000 (neutrally buoyant) or 2600 (sand).
    #[param(required, unit = "kg/m^3", above = 0.0)]
    pub density: f64,
    /// C_max: packing concentration (volume fraction); paper: 0.65.
    #[param(default = 0.65, unit = "-", above = 0.0, below = 1.0)]
    pub max_concentration: f64,
}

crate::choice! {
    /// An edge of the channel (docs/guide.md "Inlets and outlets").
    pub enum Edge {
        /// x = 0; positions along it are heights y \[m\].
        Left = "left",
        /// x = L; positions along it are heights y \[m\].
        Right = "right",
        /// y = 0 (the floor); positions along it are distances x from the left edge \[m\].
        Bottom = "bottom",
        /// y = H; positions along it are distances x from the left edge \[m\].
        Top = "top",
    }
}

impl Edge {
    /// The edge's length \[m\] in a channel of length `l` and height `h`.
    pub fn length(self, l: f64, h: f64) -> f64 {
        match self {
            Edge::Left | Edge::Right => h,
            Edge::Bottom | Edge::Top => l,
        }
    }

    /// The keys of the edge's length and of its cells' count, for messages:
    /// (`channel.height`, `grid.ny`) for the left and right edges.
    pub fn keys(self) -> (&'static str, &'static str) {
        match self {
            Edge::Left | Edge::Right => ("channel.height", "grid.ny"),
            Edge::Bottom | Edge::Top => ("channel.length", "grid.nx"),
        }
    }
}

/// An inlet segment (a perforation, a cluster): a range of one edge through which a given
/// volumetric rate enters with a given concentration, at a uniform velocity over its faces.
#[crate::params]
#[derive(Debug, Clone)]
pub struct Inlet {
    /// The edge it lies on: `left`, `right`, `bottom` or `top`.
    #[param(required)]
    pub edge: Edge,
    /// Start of the range along the edge (height for left and right, distance from the left
    /// edge for bottom and top).
    #[param(required, unit = "m", min = 0.0)]
    pub from: f64,
    /// End of the range along the edge; a face belongs to the segment when its centre lies in
    /// [from, to].
    #[param(required, unit = "m", min = 0.0)]
    pub to: f64,
    /// Volumetric rate of the slurry through the segment (give this or `schedule`).
    #[param(unit = "m^3/s", above = 0.0)]
    pub rate: Option<f64>,
    /// Particle volume fraction of the slurry while the injection lasts; default
    /// `injection.concentration`.
    #[param(unit = "-", min = 0.0, below = 1.0)]
    pub concentration: Option<f64>,
    /// Pump stages instead of `rate`: rows [t, rate, C] (s, m^3/s, volume fraction), the rate
    /// and concentration holding from each row's time to the next's; the first row at t = 0.
    #[param(default = Vec::new(), min = 0.0)]
    #[serde(skip_serializing_if = "Vec::is_empty")]
    pub schedule: Vec<Vec<f64>>,
}

/// An outlet segment: a range of one edge held at a given pressure.
#[crate::params]
#[derive(Debug, Clone)]
pub struct Outlet {
    /// The edge it lies on: `left`, `right`, `bottom` or `top`.
    #[param(required)]
    pub edge: Edge,
    /// Start of the range along the edge.
    #[param(required, unit = "m", min = 0.0)]
    pub from: f64,
    /// End of the range along the edge.
    #[param(required, unit = "m", min = 0.0)]
    pub to: f64,
    /// Pressure at the segment above the hydrostatic pressure of the slurry column below it
    /// (datum: p = 0 at the floor y = 0 of a column at rest).
    #[param(default = 0.0, unit = "Pa")]
    pub pressure: f64,
}

/// Injection: by default through the whole inlet edge x = 0 at a uniform velocity (or a total
/// flux), carrying C = C_in while injection lasts, then clean fluid at the same rate; or through
/// the segments `[[injection.inlets]]`.
#[crate::params]
#[derive(Debug, Clone)]
pub struct Injection {
    /// Injection time.
    #[param(required, unit = "s", above = 0.0)]
    pub duration: f64,
    /// C_in: injected particle volume fraction (below `particles.max_concentration`). Required,
    /// unless every inlet segment gives its own (`concentration` or `schedule`).
    #[param(required, unit = "-", min = 0.0, below = 1.0)]
    pub concentration: f64,
    /// Inlet velocity (give this or `flux`).
    #[param(unit = "m/s", above = 0.0)]
    pub velocity: Option<f64>,
    /// Total injected flux (give this or `velocity`).
    #[param(unit = "m^3/s", above = 0.0)]
    pub flux: Option<f64>,
    /// Inlet segments instead of the whole left edge (then neither `velocity` nor `flux`).
    #[param(default = Vec::new())]
    #[serde(skip_serializing_if = "Vec::is_empty")]
    pub inlets: Vec<Inlet>,
}

/// The mesh.
#[crate::params]
#[derive(Debug, Clone, Copy)]
pub struct GridSpec {
    /// Cells along the flow.
    #[param(required, min = 2)]
    pub nx: usize,
    /// Cells across the height.
    #[param(required, min = 2)]
    pub ny: usize,
}

crate::choice! {
    /// Initial guess of the pressure solves (`numerics.guess`; `impes::guess` has the details).
    #[derive(Default)]
    pub enum GuessKind {
        /// The polynomial of degree `numerics.guess_order` through the last solutions, at the
        /// new time.
        #[default]
        Polynomial = "polynomial",
        /// The combination of the last solution and up to three older ones (`guess_order` of
        /// them) with the least energy-norm error for the current matrix (a Galerkin projection
        /// onto their span, which contains the polynomial), after a solve of more than three
        /// iterations; the polynomial after cheaper ones.
        Projection = "projection",
    }
}

crate::choice! {
    /// How a criterion that reads the flow is evaluated (`numerics.bridging_evaluation`,
    /// docs/model.md "Sliding-mode evaluation").
    #[derive(Default)]
    pub enum BridgingEvaluation {
        /// With the face speeds of the step's pressure solve, before the transport, as the paper
        /// did: B is 0 or 1, and a criterion that switches on the speed can chatter at the step.
        #[default]
        Explicit = "explicit",
        /// A face whose criterion would switch within the step carries an arrested fraction in
        /// [0, 1] chosen so that its speed reaches the switching speed at the end of the step:
        /// the discrete sliding mode, which the explicit evaluation tends to as the step goes
        /// to zero. Needs a criterion with a switching speed (`velocity_window`).
        Sliding = "sliding",
    }
}

crate::choice! {
    /// How particles that no longer move are carried (`numerics.packs`, docs/model.md
    /// "Immobile particles").
    #[derive(Default)]
    pub enum Packs {
        /// In the suspension: a cell behind a bridge fills to C_max as a suspension whose
        /// mobility is the packing closure's at its mean C (the paper's scenes).
        #[default]
        Suspension = "suspension",
        /// As a field of their own: the particle flux that a bridged face (or a full pack)
        /// stops deposits into a pack against that face, whose resistance follows its volume.
        Immobile = "immobile",
    }
}

crate::choice! {
    /// Slope limiter of the MUSCL reconstruction; all satisfy phi(r) <= min(phi_max, 2r) with
    /// phi_max <= 2, which the CFL bound of the transport relies on ([`Limiter::face_factor`]).
    #[derive(Default)]
    pub enum Limiter {
        /// phi = max(0, min(1, r)).
        Minmod = "minmod",
        /// phi = (r + |r|) / (1 + |r|).
        VanLeer = "van_leer",
        /// phi = max(0, min(2r, 1), min(r, 2)).
        Superbee = "superbee",
        /// Monotonised central: phi = max(0, min(2r, (1 + r)/2, 2)).
        #[default]
        Mc = "mc",
        /// phi = 0: first-order upwind.
        Upwind = "upwind",
    }
}

impl Limiter {
    /// phi(r).
    #[inline]
    pub fn phi(self, r: f64) -> f64 {
        match self {
            Limiter::Minmod => r.clamp(0.0, 1.0),
            Limiter::VanLeer => (r + r.abs()) / (1.0 + r.abs()),
            Limiter::Superbee => 0f64.max((2.0 * r).min(1.0)).max(r.min(2.0)),
            Limiter::Mc => 0f64.max((2.0 * r).min(0.5 * (1.0 + r)).min(2.0)),
            Limiter::Upwind => 0.0,
        }
    }

    /// The limited slope phi(dr / dl) dl of a cell with left and right differences dl, dr
    /// (zero at extrema), in division-free forms where the limiter has one.
    #[inline]
    pub fn slope(self, dl: f64, dr: f64) -> f64 {
        if dl * dr <= 0.0 {
            return 0.0;
        }
        let (a, b) = (dl.abs(), dr.abs());
        let m = match self {
            Limiter::Minmod => a.min(b),
            Limiter::VanLeer => return 2.0 * dl * dr / (dl + dr),
            Limiter::Superbee => (2.0 * b).min(a).max(b.min(2.0 * a)),
            Limiter::Mc => (2.0 * b).min(0.5 * (a + b)).min(2.0 * a),
            Limiter::Upwind => 0.0,
        };
        m.copysign(dl)
    }

    /// Largest reconstructed face value over the cell value, 1 + phi_max / 2: the limited slope
    /// of a cell with C_k >= 0 and neighbours >= 0 is at most phi_max C_k in magnitude (it has
    /// the sign of both differences and is at most phi_max times the one towards the smaller
    /// neighbour, which is <= C_k), and a face value is C_k plus or minus half of it. The
    /// transport's time-step bound divides by this; it is attained (minmod: C = 0, 1, >= 2 along
    /// the flow; MC and superbee: 0, 1, >= 4 and >= 3) except by van Leer's phi, which only
    /// tends to 2.
    pub fn face_factor(self) -> f64 {
        match self {
            Limiter::Minmod => 1.5,
            Limiter::VanLeer | Limiter::Superbee | Limiter::Mc => 2.0,
            Limiter::Upwind => 1.0,
        }
    }
}

/// Numerical settings.
#[crate::params]
#[derive(Debug, Clone)]
pub struct Numerics {
    /// Courant number of the transport's step bound (docs/model.md "Time step").
    #[param(default = 0.9, unit = "-", above = 0.0, max = 1.0)]
    pub cfl: f64,
    /// Slope limiter of the MUSCL reconstruction.
    #[param]
    pub limiter: Limiter,
    /// End of the run; default: the end of injection.
    #[param(unit = "s", above = 0.0)]
    pub end_time: Option<f64>,
    /// g: gravitational acceleration.
    #[param(default = 9.81, unit = "m/s^2", min = 0.0, max = 1e3)]
    pub gravity: f64,
    /// U: velocity scale; default: the inlet velocity (or flux / (H w0)).
    #[param(unit = "m/s", above = 0.0)]
    pub velocity_scale: Option<f64>,
    /// Stop with an error (status `failed`) after this many steps.
    #[param(default = 10_000_000, unit = "steps", min = 1)]
    pub max_steps: usize,
    /// Refuse, before it starts, a run whose estimated work (steps times cells, the steps from
    /// the first step's bound) exceeds this: 1e12 is about 6 hours at the 5e7 cell-steps per
    /// second of the linear sand scene on 2 cores (docs/performance.md "Whole runs").
    #[param(default = 1e12, unit = "cell-steps", above = 0.0)]
    pub max_cell_steps: f64,
    /// Adaptive pressure update (0 = solve every step): between solves transport uses the
    /// face fluxes extrapolated linearly in time from the last two solves; each solve measures
    /// the prediction's error e = max |q - q_predicted| / max |q|, and the next one comes after
    /// the last interval times sqrt(pressure_tol / e), at most doubling (docs/model.md
    /// "Adaptive pressure update"). Keep it well above the Krylov rtol.
    #[param(default = 0.0, unit = "-", min = 0.0, max = 1.0)]
    pub pressure_tol: f64,
    /// Initial guess of each pressure solve: the polynomial of this degree through the last
    /// solutions, evaluated at the new time (0 = the last solution); with `guess =
    /// "projection"` also the number of earlier solutions the projection combines (at most
    /// three). Changes only the iterations of an iterative solver.
    #[param(default = 2, min = 0, max = crate::impes::MAX_GUESS_ORDER)]
    pub guess_order: usize,
    /// How the initial guess is formed: `polynomial` or `projection`.
    #[param]
    pub guess: GuessKind,
    /// Stages s of the SSP Runge-Kutta method SSPRK(s,2) (2 = Heun, SSP-RK2). Second order for
    /// every s; its SSP coefficient s - 1 lets the step be s - 1 times the Euler bound at s
    /// flux evaluations.
    #[param(default = 2, min = 2, max = crate::impes::MAX_STAGES)]
    pub stages: usize,
    /// How a bridging criterion that reads the flow is evaluated: `explicit` (the paper's) or
    /// `sliding` (docs/model.md "Sliding-mode evaluation").
    #[param]
    pub bridging_evaluation: BridgingEvaluation,
    /// How particles arrested behind a bridge are carried: `suspension` (a cell fills to
    /// C_max as a suspension) or `immobile` (a pack of their own against the arresting face,
    /// docs/model.md "Immobile particles").
    #[param]
    pub packs: Packs,
}

/// Output settings.
#[crate::params]
#[derive(Debug, Clone)]
pub struct OutputSpec {
    /// Write ParaView fields every this many steps (0: only at the end).
    #[param(default = 0, unit = "steps")]
    pub vtk_every: usize,
    /// The longest step, so that timeseries.csv (one row per step) and bank.png have a row at
    /// least this often; it binds only where the transport's bound allows longer steps (clear
    /// fluid, a pad). Default: a twentieth of the run's end time.
    #[param(unit = "s", above = 0.0)]
    pub timeseries_every: Option<f64>,
    /// Write the PNG concentration map (and bank.png, the bank metrics against time).
    #[param(default = true)]
    pub png: bool,
    /// A time-lapse: the concentration map every this many seconds of simulated time, as
    /// `map_tNNNNNNNs.png` named by the multiple (drawn at the first step ending at or after
    /// it, whose time its title gives; with `png`).
    #[param(unit = "s", above = 0.0)]
    pub map_every: Option<f64>,
    /// Without a deposited bed (`deposition.type = "none"`, or no settling): a cell belongs to
    /// the settled bank when C >= this times `particles.max_concentration` (to round-off, so
    /// 1.0 counts the packed cells).
    #[param(default = 0.9, unit = "-", above = 0.0, max = 1.0)]
    pub bank_threshold: f64,
    /// With a deposited bed: the bank's length is the farthest extent of the bed thicker than
    /// this times the channel's height H (docs/guide.md "Bank metrics").
    #[param(default = 0.02, unit = "-", above = 0.0, below = 1.0)]
    pub bank_thickness: f64,
    /// A cell holds suspension when this <= C < the bank threshold. The default, 0.005, is a
    /// tenth of the smallest injected concentration of the bundled scenes (0.05): dilute slurry
    /// counts, the transport front's numerical tail below a tenth of the slurry does not.
    #[param(default = 0.005, unit = "-", above = 0.0, below = 1.0)]
    pub suspended_threshold: f64,
}

/// A complete scene: the top-level sections of a scene file.
#[crate::params]
#[derive(Debug)]
pub struct Scene {
    /// Free-form name, used in reports and (sanitised) in file names.
    #[param(default = String::new())]
    pub name: String,
    /// The slot: length L along the flow, height H, and the aperture w0 w(x, y, t).
    #[param(required)]
    pub channel: Channel,
    /// The carrier fluid (the paper's: water-like, 3 mPa s).
    #[param]
    pub fluid: Fluid,
    /// The particles: monodisperse spheres.
    #[param(required)]
    pub particles: Particles,
    /// Injection through the whole inlet edge x = 0: a uniform velocity (or a total flux)
    /// carrying C = C_in for `duration`, then clean fluid at the same rate.
    #[param(required)]
    pub injection: Injection,
    /// The mesh: nx x ny uniform cells over L x H.
    #[param(required)]
    pub grid: GridSpec,
    /// Bridging criterion.
    #[param(default = Box::new(Kinematic::default()))]
    pub bridging: Box<dyn BridgingCriterion>,
    /// Settling law (none in the paper).
    #[param(default = Box::new(NoSettling::default()))]
    pub settling: Box<dyn SettlingLaw>,
    /// Rheology of the suspension.
    #[param(default = Box::new(Krieger::default()))]
    pub rheology: Box<dyn Rheology>,
    /// Hydraulic mobility of packed and near-packed cells.
    #[param(default = Box::new(KozenyCarman::default()))]
    pub packing: Box<dyn PackedBed>,
    /// Leak-off through the walls.
    #[param(default = Box::new(NoLeakOff::default()))]
    pub leakoff: Box<dyn LeakOff>,
    /// Deposition of settling particles into an immobile bed on the floor (acts only where
    /// particles settle: none of the paper's scenes).
    #[param(default = Box::new(Bed::default()))]
    pub deposition: Box<dyn Deposition>,
    /// Erosion of the settled bank by the flow over it (none in the paper).
    #[param(default = Box::new(NoErosion::default()))]
    pub erosion: Box<dyn Erosion>,
    /// Outlet segments instead of the whole right edge (`[[outlets]]`); every boundary face
    /// that is neither an inlet nor an outlet is a wall.
    #[param(default = Vec::new())]
    #[serde(skip_serializing_if = "Vec::is_empty")]
    pub outlets: Vec<Outlet>,
    /// Solver of the pressure equation.
    #[param(default = Box::new(Cg::default()))]
    pub linear_solver: Box<dyn LinearSolverSpec>,
    /// Time stepping, transport scheme, scales and the adaptive pressure update.
    #[param]
    pub numerics: Numerics,
    /// What a run writes beside summary.json, timeseries.csv and scene.resolved.toml.
    #[param]
    pub output: OutputSpec,
    /// Directory that relative paths in the scene refer to.
    #[state]
    pub base_dir: PathBuf,
    /// Deprecation warnings of the scene (a renamed tag used), for the command line to print.
    #[state]
    pub warnings: Vec<String>,
}

fn scene_err(msg: impl Into<String>) -> Error {
    Error::Scene(msg.into())
}

fn strip_toml_error(e: toml::de::Error) -> String {
    e.message().trim().to_string()
}

impl Scene {
    /// Reads, overrides (`--set` pairs) and validates a scene file.
    pub fn load(path: &Path, sets: &[String]) -> Result<Scene> {
        let text = crate::error::read_text(path, 16_000_000, "a scene file")?;
        let base = path.parent().map(Path::to_path_buf).unwrap_or_default();
        Self::from_str_with(&text, sets, &base).map_err(|e| match e {
            Error::Scene(m) => Error::Scene(format!("{}: {m}", path.display())),
            e => e,
        })
    }

    /// Parses scene text, applies `--set` overrides and validates. Overrides of a closure's
    /// `type` are applied first, so the order on the command line does not matter: `--set
    /// bridging.factor=2.6 --set bridging.type=concentration` sets the factor of the
    /// concentration criterion (and one the new type does not have is an unknown key).
    pub fn from_str_with(text: &str, sets: &[String], base_dir: &Path) -> Result<Scene> {
        let mut table: toml::Table = text
            .parse()
            .map_err(|e: toml::de::Error| scene_err(e.to_string()))?;
        let is_type = |s: &&String| {
            s.split_once('=')
                .is_some_and(|(k, _)| k.trim() == "type" || k.trim().ends_with(".type"))
        };
        for s in sets
            .iter()
            .filter(is_type)
            .chain(sets.iter().filter(|s| !is_type(s)))
        {
            apply_set(&mut table, s)?;
        }
        Self::from_table(table, base_dir)
    }

    /// Builds and validates a scene from a TOML table: the keys, types and ranges against the
    /// declarations (naming each key by its path), then what relates several keys, then each
    /// closure's own `prepare` (which may load data files).
    pub fn from_table(mut table: toml::Table, base_dir: &Path) -> Result<Scene> {
        // Inlet segments that each give their slurry's concentration (`concentration` or a
        // `schedule`) do not use `injection.concentration`: it may be left out (0 then).
        if let Some(inj) = table.get_mut("injection").and_then(|v| v.as_table_mut())
            && !inj.contains_key("concentration")
            && let Some(inlets) = inj.get("inlets").and_then(|v| v.as_array())
            && !inlets.is_empty()
            && inlets
                .iter()
                .all(|i| i.get("concentration").is_some() || i.get("schedule").is_some())
        {
            inj.insert("concentration".into(), toml::Value::Float(0.0));
        }
        let mut warnings = Vec::new();
        params::check_table("", &mut table, Scene::PARAMS, &mut warnings).map_err(scene_err)?;
        let mut scene: Scene = toml::Value::Table(table)
            .try_into()
            .map_err(|e| scene_err(strip_toml_error(e)))?;
        scene.base_dir = base_dir.to_path_buf();
        scene.warnings = warnings;
        scene.validate()?;
        Ok(scene)
    }

    /// What relates several keys, and each closure's `prepare`.
    pub fn validate(&mut self) -> Result<()> {
        let cmax = self.particles.max_concentration;
        let inj = &self.injection;
        if inj.concentration >= cmax {
            return Err(ParamError::new(
                "injection.concentration",
                format!(
                    "expected 0 <= C_in < C_max = {} (particles.max_concentration), got {}",
                    number(cmax),
                    number(inj.concentration)
                ),
            )
            .into());
        }
        if !inj.inlets.is_empty() || !self.outlets.is_empty() {
            self.check_segments()?;
        }
        // Values that validate but describe no fracture.
        let (d, w0) = (self.particles.diameter, self.channel.width_scale);
        if d >= w0 {
            self.warnings.push(format!(
                "particles.diameter = {} m is not smaller than the aperture scale channel.width_scale = {} m: particles this size do not enter such a fracture (is the diameter in m?)",
                number(d),
                number(w0)
            ));
        }
        if w0 >= self.channel.height.min(self.channel.length) {
            self.warnings.push(format!(
                "channel.width_scale = {} m is not smaller than the fracture's height ({} m) and length ({} m): the model is a narrow slot (is the aperture in m?)",
                number(w0),
                number(self.channel.height),
                number(self.channel.length)
            ));
        }
        // Pump stages the run never reaches: say so.
        let end = self.end_time();
        for (k, inlet) in self.injection.inlets.iter().enumerate() {
            if let Some(row) = inlet
                .schedule
                .iter()
                .find(|r| r.first().is_some_and(|&t| t >= end))
            {
                self.warnings.push(format!(
                    "injection.inlets[{k}].schedule: the stage from t = {} s starts at or after the run's end, {} s (numerics.end_time, by default injection.duration), and is never pumped; set injection.duration or numerics.end_time to the schedule's end",
                    number(row[0]),
                    number(end)
                ));
            }
        }
        let inj = &self.injection;
        match (inj.velocity, inj.flux) {
            _ if !inj.inlets.is_empty() => {}
            (Some(_), None) | (None, Some(_)) => {}
            (Some(_), Some(_)) => {
                return Err(scene_err(
                    "injection: give either `velocity` [m/s] or `flux` [m^3/s], not both",
                ));
            }
            (None, None) => {
                return Err(scene_err(
                    "injection: missing `velocity` [m/s] or `flux` [m^3/s]",
                ));
            }
        }
        let g = self.grid;
        if g.nx.saturating_mul(g.ny) > 20_000_000 {
            return Err(ParamError::new(
                "grid",
                format!("nx * ny = {} exceeds 2e7 cells", g.nx.saturating_mul(g.ny)),
            )
            .into());
        }
        let base = self.base_dir.clone();
        self.channel
            .width
            .prepare(&base)
            .map_err(|e| e.within("channel.width"))?;
        self.check_width_table()?;
        self.check_velocity_scale()?;
        self.bridging.prepare().map_err(|e| e.within("bridging"))?;
        self.bridging
            .needs_diameter(self.particles.diameter)
            .map_err(|e| e.within("bridging"))?;
        if self.numerics.bridging_evaluation == BridgingEvaluation::Sliding {
            let probe = crate::closures::bridging::FaceState {
                width: &[self.particles.diameter],
                concentration: &[0.0],
                speed: &[0.0],
                diameter: self.particles.diameter,
                max_concentration: self.particles.max_concentration,
            };
            if !self.bridging.switching_speed(&probe, &mut [0.0]) {
                return Err(ParamError::new(
                    "numerics.bridging_evaluation",
                    format!(
                        "\"sliding\" needs a bridging criterion that switches on the face speed (velocity_window); bridging.type = \"{}\" has no switching speed: use \"explicit\"",
                        self.bridging.typetag_name()
                    ),
                )
                .into());
            }
        }
        self.settling.prepare().map_err(|e| e.within("settling"))?;
        self.rheology.prepare().map_err(|e| e.within("rheology"))?;
        self.packing.prepare().map_err(|e| e.within("packing"))?;
        self.leakoff.prepare().map_err(|e| e.within("leakoff"))?;
        self.deposition
            .prepare()
            .map_err(|e| e.within("deposition"))?;
        self.erosion.prepare().map_err(|e| e.within("erosion"))?;
        self.linear_solver
            .prepare()
            .map_err(|e| e.within("linear_solver"))?;
        Ok(())
    }

    /// Inlet and outlet segments: inside their edge, non-empty at this mesh, not overlapping,
    /// with a rate or a schedule; inlets exclude `injection.velocity` and `flux`.
    fn check_segments(&self) -> Result<()> {
        let inj = &self.injection;
        let (l, h) = (self.channel.length, self.channel.height);
        let (nx, ny) = (self.grid.nx, self.grid.ny);
        let err = |key: String, msg: String| -> Error { ParamError::new(key, msg).into() };
        if !inj.inlets.is_empty() && (inj.velocity.is_some() || inj.flux.is_some()) {
            return Err(err(
                "injection".into(),
                "give either [[injection.inlets]] segments or `velocity` / `flux`, not both".into(),
            ));
        }
        if !inj.inlets.is_empty() && self.outlets.is_empty() {
            return Err(err(
                "outlets".into(),
                "[[injection.inlets]] need at least one [[outlets]] segment (every other boundary face is a wall)".into(),
            ));
        }
        // (edge, first face, last face + 1, key) of every segment, for the overlap check.
        let mut taken: Vec<(Edge, usize, usize, String)> = Vec::new();
        if inj.inlets.is_empty() && !self.outlets.is_empty() {
            // Outlets alone: the paper's inlet, the whole left edge, feeds them.
            taken.push((
                Edge::Left,
                0,
                ny,
                "the inlet (the whole left edge without [[injection.inlets]]; give inlet segments to use part of it as an outlet)".into(),
            ));
        }
        let segs = inj
            .inlets
            .iter()
            .enumerate()
            .map(|(i, s)| (format!("injection.inlets[{i}]"), s.edge, s.from, s.to))
            .chain(
                self.outlets
                    .iter()
                    .enumerate()
                    .map(|(i, s)| (format!("outlets[{i}]"), s.edge, s.from, s.to)),
            );
        for (key, edge, from, to) in segs {
            let len = edge.length(l, h);
            if to > len * (1.0 + 1e-12) {
                return Err(err(
                    format!("{key}.to"),
                    format!(
                        "expected at most the {} edge's length {} m ({}), got {}",
                        edge.name(),
                        crate::params::number(len),
                        edge.keys().0,
                        crate::params::number(to)
                    ),
                ));
            }
            if from >= to {
                return Err(err(
                    format!("{key}.from"),
                    format!(
                        "expected from < to, got from = {} and to = {}",
                        crate::params::number(from),
                        crate::params::number(to)
                    ),
                ));
            }
            let n = match edge {
                Edge::Left | Edge::Right => ny,
                Edge::Bottom | Edge::Top => nx,
            };
            let (a, b) = crate::impes::segment_faces(from, to, len, n);
            if a >= b {
                return Err(err(
                    key.clone(),
                    format!(
                        "[{}, {}] m covers no face centre of the {} edge at this mesh (faces {} m apart: {} / {}); widen it or refine the grid",
                        crate::params::number(from),
                        crate::params::number(to),
                        edge.name(),
                        crate::params::short(len / n as f64),
                        edge.keys().0,
                        edge.keys().1
                    ),
                ));
            }
            if let Some(o) = taken.iter().find(|t| t.0 == edge && t.1 < b && a < t.2) {
                return Err(err(
                    key.clone(),
                    format!("overlaps {} on the {} edge", o.3, edge.name()),
                ));
            }
            taken.push((edge, a, b, key));
        }
        for (i, s) in inj.inlets.iter().enumerate() {
            let key = format!("injection.inlets[{i}]");
            match (s.rate, s.schedule.is_empty()) {
                (Some(_), true) => {}
                (None, false) => {
                    for (r, row) in s.schedule.iter().enumerate() {
                        if row.len() != 3 {
                            return Err(err(
                                format!("{key}.schedule[{r}]"),
                                format!("expected [t, rate, C], got {} values", row.len()),
                            ));
                        }
                        if row[2] >= self.particles.max_concentration {
                            return Err(err(
                                format!("{key}.schedule[{r}]"),
                                format!(
                                    "expected C below particles.max_concentration = {}, got {}",
                                    self.particles.max_concentration, row[2]
                                ),
                            ));
                        }
                        let t0 = if r == 0 { 0.0 } else { s.schedule[r - 1][0] };
                        if (r == 0 && row[0] != 0.0) || (r > 0 && row[0] <= t0) {
                            return Err(err(
                                format!("{key}.schedule[{r}]"),
                                "expected the first row at t = 0 and increasing times".into(),
                            ));
                        }
                    }
                    if self.numerics.pressure_tol > 0.0 {
                        return Err(err(
                            "numerics.pressure_tol".into(),
                            format!(
                                "the adaptive pressure update extrapolates fluxes in time and cannot follow the rate steps of {key}.schedule; set it to 0"
                            ),
                        ));
                    }
                }
                (Some(_), false) => {
                    return Err(err(
                        format!("{key}.schedule"),
                        "give either `rate` or `schedule`, not both".into(),
                    ));
                }
                (None, true) => {
                    return Err(err(
                        format!("{key}.rate"),
                        "missing; give `rate` [m^3/s] or `schedule`".into(),
                    ));
                }
            }
            if let Some(c) = s.concentration
                && c >= self.particles.max_concentration
            {
                return Err(err(
                    format!("{key}.concentration"),
                    format!(
                        "expected C below particles.max_concentration = {}, got {c}",
                        self.particles.max_concentration
                    ),
                ));
            }
        }
        Ok(())
    }

    /// A width field read from data (`table`) must cover the channel and hold apertures within
    /// a factor of 100 of `channel.width_scale` (a table in millimetres is 1000 times off).
    fn check_width_table(&self) -> Result<()> {
        let Some(((x0, x1), (y0, y1), (w_lo, w_hi))) = self.channel.width.extent() else {
            return Ok(());
        };
        let (l, h, w0) = (
            self.channel.length,
            self.channel.height,
            self.channel.width_scale,
        );
        let slack = 1e-6;
        if x0 > slack * l || x1 < l * (1.0 - slack) || y0 > slack * h || y1 < h * (1.0 - slack) {
            return Err(scene_err(format!(
                "channel.width: the table covers x in [{x0}, {x1}] m and y in [{y0}, {y1}] m, not the channel [0, {l}] x [0, {h}] m (channel.length, channel.height)"
            )));
        }
        let (r_lo, r_hi) = (w_lo / w0, w_hi / w0);
        if !(1e-2..=1e2).contains(&r_lo) || !(1e-2..=1e2).contains(&r_hi) {
            return Err(scene_err(format!(
                "channel.width: the table's apertures {w_lo}-{w_hi} m are {}-{} times channel.width_scale = {w0} m; expected apertures in metres, within a factor of 100 of the width scale",
                params::number(r_lo),
                params::number(r_hi)
            )));
        }
        Ok(())
    }

    /// `numerics.velocity_scale`, when given, within a factor of 1e6 of the inlet velocity (the
    /// scales then keep the nondimensional numbers of order one that the time step and the
    /// solvers' tolerances assume).
    fn check_velocity_scale(&self) -> Result<()> {
        let Some(u) = self.numerics.velocity_scale else {
            return Ok(());
        };
        let inj = &self.injection;
        let (u_in, from) = match (inj.velocity, inj.flux) {
            (Some(v), _) => (v, "injection.velocity"),
            (None, Some(q)) => (
                q / (self.channel.height * self.channel.width_scale),
                "injection.flux",
            ),
            _ => return Ok(()),
        };
        let r = u / u_in;
        if !(1e-6..=1e6).contains(&r) {
            return Err(ParamError::new(
                "numerics.velocity_scale",
                format!(
                    "expected a speed within a factor of 1e6 of the inlet velocity {} m/s ({from}), got {} m/s",
                    params::number(u_in),
                    params::number(u)
                ),
            )
            .into());
        }
        Ok(())
    }

    /// The fully resolved scene (every default filled in) as TOML.
    pub fn resolved_toml(&self) -> Result<String> {
        toml::to_string(self).map_err(|e| scene_err(format!("cannot serialise the scene: {e}")))
    }

    /// The keys that set the inlet rate, for messages: `injection.velocity`,
    /// `injection.flux` or each `injection.inlets[k]`.
    pub fn rate_keys(&self) -> String {
        let inj = &self.injection;
        if inj.inlets.is_empty() {
            return if inj.flux.is_some() {
                "injection.flux"
            } else {
                "injection.velocity"
            }
            .into();
        }
        (0..inj.inlets.len())
            .map(|k| format!("injection.inlets[{k}]"))
            .collect::<Vec<_>>()
            .join(", ")
    }

    /// End time of the run \[s\].
    pub fn end_time(&self) -> f64 {
        self.numerics.end_time.unwrap_or(self.injection.duration)
    }
}

/// Applies one `key.path=value` override. The value is read as TOML (number, boolean, string in
/// quotes, array) and otherwise taken as a bare string. Setting a closure's `type` to another name
/// drops the parameters of the old one, so `--set bridging.type=kinematic --set bridging.factor=2.6`
/// works whatever the file had; likewise `injection.flux` and `injection.velocity` replace each
/// other.
pub fn apply_set(table: &mut toml::Table, set: &str) -> Result<()> {
    let (path, raw) = set
        .split_once('=')
        .ok_or_else(|| scene_err(format!("--set `{set}`: expected key.path=value")))?;
    let path = path.trim();
    // `a.b[2].c`: a key with an index reaches into an array (of tables, or of values for the
    // last key).
    let mut keys: Vec<(&str, Option<usize>)> = Vec::new();
    for k in path.split('.') {
        let (name, index) = match k.split_once('[') {
            Some((name, rest)) => {
                let i = rest
                    .strip_suffix(']')
                    .and_then(|i| i.trim().parse::<usize>().ok())
                    .ok_or_else(|| {
                        scene_err(format!(
                            "--set `{set}`: `{k}`: expected key[index] with a whole number index"
                        ))
                    })?;
                (name, Some(i))
            }
            None => (k, None),
        };
        if name.is_empty() {
            return Err(scene_err(format!("--set `{set}`: empty key in `{path}`")));
        }
        keys.push((name, index));
    }
    let value = match format!("v = {}", raw.trim()).parse::<toml::Table>() {
        Ok(mut t) => t
            .remove("v")
            .unwrap_or(toml::Value::String(raw.trim().into())),
        Err(_) => toml::Value::String(raw.trim().to_string()),
    };
    let shown = |i: usize| {
        keys[..=i]
            .iter()
            .map(|(k, ix)| match ix {
                Some(ix) => format!("{k}[{ix}]"),
                None => k.to_string(),
            })
            .collect::<Vec<_>>()
            .join(".")
    };
    // An indexed key's array element (`name`: the array's path, for the errors).
    fn element<'v>(
        set: &str,
        name: &str,
        v: &'v mut toml::Value,
        i: usize,
    ) -> Result<&'v mut toml::Value> {
        let arr = v
            .as_array_mut()
            .ok_or_else(|| scene_err(format!("--set `{set}`: `{name}` is not an array")))?;
        let n = arr.len();
        arr.get_mut(i).ok_or_else(|| {
            scene_err(format!(
                "--set `{set}`: `{name}` has {n} entries; index {i} is out of range"
            ))
        })
    }
    // The path of key i without its index: the array's.
    let array_name = |i: usize| match i {
        0 => keys[0].0.to_string(),
        _ => format!("{}.{}", shown(i - 1), keys[i].0),
    };
    let mut cur = table;
    // The declarations of the current table, so that a section or closure the scene leaves
    // at its default is filled in with it before a key inside it is set (`--set
    // linear_solver.rtol=1e-8` on a scene without [linear_solver] sets the default CG's).
    let mut decl: Option<&'static [params::ParamInfo]> = Some(Scene::PARAMS);
    for (i, (k, index)) in keys[..keys.len() - 1].iter().enumerate() {
        let info = decl.and_then(|d| d.iter().find(|p| p.name == *k));
        let mut entry = cur.entry(k.to_string()).or_insert_with(|| {
            info.and_then(|p| p.default.and_then(|d| d()))
                .filter(|v| {
                    if index.is_some() {
                        v.is_array()
                    } else {
                        v.is_table()
                    }
                })
                .unwrap_or_else(|| {
                    if index.is_some() {
                        toml::Value::Array(Vec::new())
                    } else {
                        toml::Value::Table(Default::default())
                    }
                })
        });
        let mut ty = info.map(|p| (p.ty)());
        if let Some(ix) = *index {
            entry = element(set, &array_name(i), entry, ix)?;
            ty = match ty {
                Some(params::ParamType::Array(t)) => Some(t()),
                _ => None,
            };
        }
        decl = match ty {
            Some(params::ParamType::Table(d)) => Some(d),
            Some(params::ParamType::Closure(kind)) => entry
                .get("type")
                .and_then(|t| t.as_str())
                .and_then(|t| crate::registry::resolve(kind, t))
                .map(|e| e.params),
            _ => None,
        };
        cur = entry
            .as_table_mut()
            .ok_or_else(|| scene_err(format!("--set `{set}`: `{}` is not a table", shown(i))))?;
    }
    let (last, last_index) = keys[keys.len() - 1];
    if let Some(ix) = last_index {
        let n = keys.len() - 1;
        let arr = cur
            .get_mut(last)
            .ok_or_else(|| scene_err(format!("--set `{set}`: `{}` is not set", shown(n))))?;
        *element(set, &array_name(n), arr, ix)? = value;
        return Ok(());
    }
    if last == "type" && cur.get("type") != Some(&value) {
        cur.clear();
    }
    // The inlet is given by one of two alternative keys: setting one drops the other.
    if keys.len() == 2 && keys[0].0 == "injection" {
        match last {
            "velocity" => cur.remove("flux"),
            "flux" => cur.remove("velocity"),
            _ => None,
        };
    }
    cur.insert(last.to_string(), value);
    Ok(())
}
