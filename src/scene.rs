//! Scene files: TOML in SI units (SPEC section 5). Every section denies unknown keys; closures are
//! chosen by `type` from the registry; everything is validated before anything runs.

use std::path::{Path, PathBuf};

use serde::{Deserialize, Serialize};

use crate::closures::bridging::{BridgingCriterion, Kinematic};
use crate::closures::leakoff::{LeakOff, NoLeakOff};
use crate::closures::packing::{KozenyCarman, PackedBed};
use crate::closures::rheology::{Krieger, Rheology};
use crate::closures::settling::{NoSettling, SettlingLaw};
use crate::closures::width::WidthField;
use crate::error::{Error, ParamError, Result, in_range, int_in_range, positive};
use crate::linsolve::{Cholesky, LinearSolverSpec};
use crate::registry::{self, Kind};

/// The channel (paper Section 3): L x H, aperture w0 w(x, y).
#[derive(Debug, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Channel {
    /// L: length along the flow [m]; paper: 100.
    #[serde(default = "d_length")]
    pub length: f64,
    /// H: height [m]; paper: 20.
    #[serde(default = "d_height")]
    pub height: f64,
    /// w0: width scale [m]; paper: 5e-3.
    #[serde(default = "d_w0")]
    pub width_scale: f64,
    /// The aperture field (`type` = uniform, linear, elliptic, table, or a plugin's).
    pub width: Box<dyn WidthField>,
}

/// The carrier fluid.
#[derive(Debug, Clone, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Fluid {
    /// mu: viscosity [Pa s]; paper: 3e-3.
    #[serde(default = "d_mu")]
    pub viscosity: f64,
    /// rho: density [kg/m^3]; paper: 1000.
    #[serde(default = "d_rho")]
    pub density: f64,
}

/// The particles.
#[derive(Debug, Clone, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Particles {
    /// d = 2a: diameter [m]; paper: 1e-3.
    #[serde(default = "d_diameter")]
    pub diameter: f64,
    /// rho_p: density [kg/m^3]; paper: 1000 (neutral) or 2600 (sand).
    pub density: f64,
    /// C_max: packing concentration [-]; paper: 0.65.
    #[serde(default = "d_cmax")]
    pub max_concentration: f64,
}

/// Injection at x = 0: uniform inlet velocity carrying C = C_in while injection lasts.
#[derive(Debug, Clone, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Injection {
    /// Injection time [s].
    pub duration: f64,
    /// C_in: injected volume fraction [-].
    pub concentration: f64,
    /// Inlet velocity [m/s] (give this or `flux`).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub velocity: Option<f64>,
    /// Total injected flux [m^3/s] (give this or `velocity`).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub flux: Option<f64>,
}

/// The mesh.
#[derive(Debug, Clone, Copy, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct GridSpec {
    /// Cells along the flow (>= 2).
    pub nx: usize,
    /// Cells across the height (>= 2).
    pub ny: usize,
}

/// Initial guess of the pressure solves (`numerics.guess`; `impes::guess` has the details).
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum GuessKind {
    /// The polynomial of degree `numerics.guess_order` through the last solutions, at the new
    /// time.
    #[default]
    Polynomial,
    /// The combination of the last solution and up to three older ones (`guess_order` of
    /// them) with the least energy-norm error for the current matrix (a Galerkin projection
    /// onto their span, which contains the polynomial), after a solve of more than three
    /// iterations; the polynomial after cheaper ones.
    Projection,
}

/// Slope limiter of the MUSCL reconstruction; all satisfy phi(r) <= min(phi_max, 2r) with
/// phi_max <= 2, which the CFL bound of the transport relies on ([`Limiter::face_factor`]).
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum Limiter {
    /// phi = max(0, min(1, r)).
    Minmod,
    /// phi = (r + |r|) / (1 + |r|).
    VanLeer,
    /// phi = max(0, min(2r, 1), min(r, 2)).
    Superbee,
    /// Monotonised central: phi = max(0, min(2r, (1 + r)/2, 2)).
    #[default]
    Mc,
    /// phi = 0: first-order upwind.
    Upwind,
}

impl Limiter {
    /// Every limiter.
    pub const ALL: [Limiter; 5] = [
        Limiter::Minmod,
        Limiter::VanLeer,
        Limiter::Superbee,
        Limiter::Mc,
        Limiter::Upwind,
    ];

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

    /// Its name in scene files.
    pub fn name(self) -> &'static str {
        match self {
            Limiter::Minmod => "minmod",
            Limiter::VanLeer => "van_leer",
            Limiter::Superbee => "superbee",
            Limiter::Mc => "mc",
            Limiter::Upwind => "upwind",
        }
    }
}

/// Numerical and physical settings with defaults.
#[derive(Debug, Clone, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Numerics {
    /// Courant number in (0, 1] of the transport bound (see `impes::transport`).
    #[serde(default = "d_cfl")]
    pub cfl: f64,
    /// Slope limiter.
    #[serde(default)]
    pub limiter: Limiter,
    /// End of the run [s]; default: the end of injection.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub end_time: Option<f64>,
    /// g [m/s^2].
    #[serde(default = "d_g")]
    pub gravity: f64,
    /// U: velocity scale [m/s]; default: the inlet velocity (or flux / (H w0)).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub velocity_scale: Option<f64>,
    /// Stop with an error after this many steps.
    #[serde(default = "d_max_steps")]
    pub max_steps: usize,
    /// Adaptive pressure update (dimensionless, in [0, 1]; 0 = solve every step, the default).
    /// Between solves transport uses the face fluxes extrapolated linearly in time from the last
    /// two solves (divergence-free without sources; with moving walls or leak-off the sources
    /// are extrapolated with them); each solve measures the prediction's error
    /// e = max |q - q_predicted| / max |q| and the next one comes after the last interval times
    /// sqrt(pressure_tol / e), at most doubling. Keep it well above the Krylov rtol, whose noise
    /// the predictor would otherwise chase. See `impes::PressureLag`.
    #[serde(default)]
    pub pressure_tol: f64,
    /// Initial guess of each pressure solve: the polynomial of this degree (0 to
    /// `impes::MAX_GUESS_ORDER` = 5) through the last solutions, evaluated at the new time (0 =
    /// the last solution); with `guess = "projection"` also the number of earlier solutions
    /// the projection combines (at most three of them). Changes only the iterations of an
    /// iterative solver, which converges to its tolerance from any guess.
    #[serde(default = "d_guess_order")]
    pub guess_order: usize,
    /// How the initial guess is formed (see `impes::guess`): `polynomial` (default) or
    /// `projection` (2-24% fewer iterations on the paper scenes, about one iteration's cost
    /// per use; README, "Measured").
    #[serde(default)]
    pub guess: GuessKind,
    /// Stages s of the SSP Runge-Kutta method SSPRK(s,2) (2 to `impes::MAX_STAGES`; 2 = Heun,
    /// SSP-RK2). Second order for every s; its SSP coefficient s - 1 lets the step be s - 1
    /// times the Euler bound at s flux evaluations, so larger s means fewer pressure solves per
    /// simulated second (the fluxes stay frozen over the longer step: see `study --vary stages`).
    #[serde(default = "d_stages")]
    pub stages: usize,
}

fn d_stages() -> usize {
    2
}

fn d_guess_order() -> usize {
    3
}

impl Default for Numerics {
    fn default() -> Self {
        Self {
            cfl: d_cfl(),
            limiter: Limiter::Mc,
            end_time: None,
            gravity: d_g(),
            velocity_scale: None,
            max_steps: d_max_steps(),
            pressure_tol: 0.0,
            guess_order: d_guess_order(),
            guess: GuessKind::default(),
            stages: d_stages(),
        }
    }
}

/// Output settings.
#[derive(Debug, Clone, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct OutputSpec {
    /// Write ParaView fields every this many steps (0: only at the end).
    #[serde(default)]
    pub vtk_every: usize,
    /// Write the PNG concentration map.
    #[serde(default = "d_true")]
    pub png: bool,
}

impl Default for OutputSpec {
    fn default() -> Self {
        Self {
            vtk_every: 0,
            png: true,
        }
    }
}

fn d_length() -> f64 {
    100.0
}
fn d_height() -> f64 {
    20.0
}
fn d_w0() -> f64 {
    5e-3
}
fn d_mu() -> f64 {
    3e-3
}
fn d_rho() -> f64 {
    1000.0
}
fn d_diameter() -> f64 {
    1e-3
}
fn d_cmax() -> f64 {
    0.65
}
fn d_cfl() -> f64 {
    0.9
}
fn d_g() -> f64 {
    9.81
}
fn d_max_steps() -> usize {
    10_000_000
}
fn d_true() -> bool {
    true
}

/// A complete scene.
#[derive(Debug, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Scene {
    /// Free-form name used in reports.
    #[serde(default)]
    pub name: String,
    /// Geometry.
    pub channel: Channel,
    /// Carrier fluid.
    #[serde(default = "default_fluid")]
    pub fluid: Fluid,
    /// Particles.
    pub particles: Particles,
    /// Injection.
    pub injection: Injection,
    /// Mesh.
    pub grid: GridSpec,
    /// Bridging criterion (default `kinematic`).
    #[serde(default = "default_bridging")]
    pub bridging: Box<dyn BridgingCriterion>,
    /// Settling law (default `none`, as in the paper).
    #[serde(default = "default_settling")]
    pub settling: Box<dyn SettlingLaw>,
    /// Rheology (default `krieger`, beta = 1.89).
    #[serde(default = "default_rheology")]
    pub rheology: Box<dyn Rheology>,
    /// Packed-bed mobility (default `kozeny_carman`).
    #[serde(default = "default_packing")]
    pub packing: Box<dyn PackedBed>,
    /// Leak-off (default `none`).
    #[serde(default = "default_leakoff")]
    pub leakoff: Box<dyn LeakOff>,
    /// Pressure solver (default `cholesky`).
    #[serde(default = "default_solver")]
    pub linear_solver: Box<dyn LinearSolverSpec>,
    /// Numerics.
    #[serde(default)]
    pub numerics: Numerics,
    /// Output.
    #[serde(default)]
    pub output: OutputSpec,
    /// Directory that relative paths in the scene refer to.
    #[serde(skip)]
    pub base_dir: PathBuf,
}

fn default_fluid() -> Fluid {
    Fluid {
        viscosity: d_mu(),
        density: d_rho(),
    }
}
fn default_bridging() -> Box<dyn BridgingCriterion> {
    Box::new(Kinematic::default())
}
fn default_settling() -> Box<dyn SettlingLaw> {
    Box::new(NoSettling::default())
}
fn default_rheology() -> Box<dyn Rheology> {
    Box::new(Krieger::default())
}
fn default_packing() -> Box<dyn PackedBed> {
    Box::new(KozenyCarman::default())
}
fn default_leakoff() -> Box<dyn LeakOff> {
    Box::new(NoLeakOff::default())
}
fn default_solver() -> Box<dyn LinearSolverSpec> {
    Box::new(Cholesky::default())
}

/// A top-level section and the registry kind it holds, if it is a closure.
const SECTIONS: [(&str, Option<Kind>); 14] = [
    ("name", None),
    ("channel", None),
    ("fluid", None),
    ("particles", None),
    ("injection", None),
    ("grid", None),
    ("bridging", Some(Kind::Bridging)),
    ("settling", Some(Kind::Settling)),
    ("rheology", Some(Kind::Rheology)),
    ("packing", Some(Kind::Packing)),
    ("leakoff", Some(Kind::Leakoff)),
    ("linear_solver", Some(Kind::LinearSolver)),
    ("numerics", None),
    ("output", None),
];

fn scene_err(msg: impl Into<String>) -> Error {
    Error::Scene(msg.into())
}

/// Checks that the `type` of a closure table is registered, with a did-you-mean.
fn check_type(kind: Kind, value: &toml::Value) -> Result<()> {
    let key = kind.scene_key();
    let t = value
        .as_table()
        .ok_or_else(|| scene_err(format!("{key}: expected a table with a `type` key")))?;
    match t.get("type") {
        None => Err(scene_err(format!(
            "{key}.type: missing; valid names: {}",
            registry::of_kind(kind)
                .iter()
                .map(|e| e.name)
                .collect::<Vec<_>>()
                .join(", ")
        ))),
        Some(toml::Value::String(name)) => {
            if registry::find(kind, name).is_none() {
                return Err(scene_err(registry::unknown_name_message(kind, name)));
            }
            if kind == Kind::LinearSolver
                && let Some(p) = t.get("preconditioner")
            {
                check_type(Kind::Preconditioner, p)?;
            }
            Ok(())
        }
        Some(v) => Err(scene_err(format!(
            "{key}.type: expected a string name, got {v}"
        ))),
    }
}

fn strip_toml_error(e: toml::de::Error) -> String {
    e.message().trim().to_string()
}

/// Recursively rejects non-finite floats, naming the key.
fn check_finite(prefix: &str, v: &toml::Value) -> Result<()> {
    match v {
        toml::Value::Float(x) if !x.is_finite() => Err(scene_err(format!(
            "{prefix}: expected a finite number, got {x}"
        ))),
        toml::Value::Table(t) => {
            for (k, v) in t {
                let p = if prefix.is_empty() {
                    k.clone()
                } else {
                    format!("{prefix}.{k}")
                };
                check_finite(&p, v)?;
            }
            Ok(())
        }
        toml::Value::Array(a) => a.iter().try_for_each(|v| check_finite(prefix, v)),
        _ => Ok(()),
    }
}

impl Scene {
    /// Reads, overrides (`--set` pairs) and validates a scene file.
    pub fn load(path: &Path, sets: &[String]) -> Result<Scene> {
        let text = std::fs::read_to_string(path).map_err(|e| Error::io(path, e))?;
        let base = path.parent().map(Path::to_path_buf).unwrap_or_default();
        Self::from_str_with(&text, sets, &base).map_err(|e| match e {
            Error::Scene(m) => Error::Scene(format!("{}: {m}", path.display())),
            e => e,
        })
    }

    /// Parses scene text, applies `--set` overrides and validates.
    pub fn from_str_with(text: &str, sets: &[String], base_dir: &Path) -> Result<Scene> {
        let mut table: toml::Table = text
            .parse()
            .map_err(|e: toml::de::Error| scene_err(e.to_string()))?;
        for s in sets {
            apply_set(&mut table, s)?;
        }
        Self::from_table(table, base_dir)
    }

    /// Builds and validates a scene from a TOML table.
    pub fn from_table(table: toml::Table, base_dir: &Path) -> Result<Scene> {
        check_finite("", &toml::Value::Table(table.clone()))?;
        for key in table.keys() {
            if !SECTIONS.iter().any(|(s, _)| s == key) {
                let names: Vec<&str> = SECTIONS.iter().map(|(s, _)| *s).collect();
                let hint = registry::did_you_mean(key, names.iter().copied())
                    .map(|s| format!(" did you mean `{s}`?"))
                    .unwrap_or_default();
                return Err(scene_err(format!(
                    "`{key}`: unknown section;{hint} valid sections: {}",
                    names.join(", ")
                )));
            }
        }
        for (s, kind) in SECTIONS {
            if let (Some(kind), Some(v)) = (kind, table.get(s)) {
                check_type(kind, v)?;
            }
        }
        if let Some(w) = table.get("channel").and_then(|c| c.get("width")) {
            check_type(Kind::Width, w)?;
        }
        // Deserialise section by section so that every error names its section.
        for (s, _) in SECTIONS {
            if let Some(v) = table.get(s) {
                let probe = toml::Table::from_iter([(s.to_string(), v.clone())]);
                if let Err(e) = probe_section(s, probe) {
                    return Err(scene_err(format!("{s}: {e}")));
                }
            }
        }
        let mut scene: Scene = toml::Value::Table(table)
            .try_into()
            .map_err(|e| scene_err(strip_toml_error(e)))?;
        scene.base_dir = base_dir.to_path_buf();
        scene.validate()?;
        Ok(scene)
    }

    /// Range checks and closure `prepare` (which may load data files).
    pub fn validate(&mut self) -> Result<()> {
        let c = &self.channel;
        positive("channel.length", c.length)?;
        positive("channel.height", c.height)?;
        positive("channel.width_scale", c.width_scale)?;
        positive("fluid.viscosity", self.fluid.viscosity)?;
        positive("fluid.density", self.fluid.density)?;
        positive("particles.diameter", self.particles.diameter)?;
        positive("particles.density", self.particles.density)?;
        let cmax = self.particles.max_concentration;
        if !(cmax.is_finite() && cmax > 0.0 && cmax < 1.0) {
            return Err(ParamError::new(
                "particles.max_concentration",
                format!("expected a number in (0, 1), got {cmax}"),
            )
            .into());
        }
        let inj = &self.injection;
        positive("injection.duration", inj.duration)?;
        let cin = inj.concentration;
        if !(cin.is_finite() && (0.0..cmax).contains(&cin)) {
            return Err(ParamError::new(
                "injection.concentration",
                format!("expected 0 <= C_in < C_max = {cmax}, got {cin}"),
            )
            .into());
        }
        match (inj.velocity, inj.flux) {
            (Some(v), None) => positive("injection.velocity", v)?,
            (None, Some(q)) => positive("injection.flux", q)?,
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
        if g.nx < 2 {
            return Err(ParamError::new(
                "grid.nx",
                format!("expected an integer >= 2, got {}", g.nx),
            )
            .into());
        }
        if g.ny < 2 {
            return Err(ParamError::new(
                "grid.ny",
                format!("expected an integer >= 2, got {}", g.ny),
            )
            .into());
        }
        if g.nx.saturating_mul(g.ny) > 20_000_000 {
            return Err(ParamError::new(
                "grid",
                format!("nx * ny = {} exceeds 2e7 cells", g.nx.saturating_mul(g.ny)),
            )
            .into());
        }
        let n = &self.numerics;
        if !(n.cfl.is_finite() && n.cfl > 0.0 && n.cfl <= 1.0) {
            return Err(ParamError::new(
                "numerics.cfl",
                format!("expected a number in (0, 1], got {}", n.cfl),
            )
            .into());
        }
        in_range("numerics.gravity", n.gravity, 0.0, 1e3)?;
        in_range("numerics.pressure_tol", n.pressure_tol, 0.0, 1.0)?;
        int_in_range(
            "numerics.guess_order",
            n.guess_order,
            0,
            crate::impes::MAX_GUESS_ORDER,
        )?;
        int_in_range("numerics.stages", n.stages, 2, crate::impes::MAX_STAGES)?;
        if let Some(t) = n.end_time {
            positive("numerics.end_time", t)?;
        }
        if let Some(u) = n.velocity_scale {
            positive("numerics.velocity_scale", u)?;
        }
        if n.max_steps == 0 {
            return Err(
                ParamError::new("numerics.max_steps", "expected an integer >= 1, got 0").into(),
            );
        }
        let base = self.base_dir.clone();
        self.channel
            .width
            .prepare(&base)
            .map_err(|e| e.within("channel.width"))?;
        self.bridging.prepare().map_err(|e| e.within("bridging"))?;
        self.bridging
            .needs_diameter(self.particles.diameter)
            .map_err(|e| e.within("bridging"))?;
        self.settling.prepare().map_err(|e| e.within("settling"))?;
        self.rheology.prepare().map_err(|e| e.within("rheology"))?;
        self.packing.prepare().map_err(|e| e.within("packing"))?;
        self.leakoff.prepare().map_err(|e| e.within("leakoff"))?;
        self.linear_solver
            .prepare()
            .map_err(|e| e.within("linear_solver"))?;
        Ok(())
    }

    /// The fully resolved scene (every default filled in) as TOML.
    pub fn resolved_toml(&self) -> Result<String> {
        toml::to_string(self).map_err(|e| scene_err(format!("cannot serialise the scene: {e}")))
    }

    /// End time of the run [s].
    pub fn end_time(&self) -> f64 {
        self.numerics.end_time.unwrap_or(self.injection.duration)
    }
}

/// Deserialises one section alone, so its error can be prefixed with the section name.
fn probe_section(name: &str, t: toml::Table) -> std::result::Result<(), String> {
    let v = t
        .get(name)
        .cloned()
        .unwrap_or(toml::Value::Table(Default::default()));
    let r: std::result::Result<(), toml::de::Error> = match name {
        "name" => v.try_into::<String>().map(|_| ()),
        "channel" => v.try_into::<Channel>().map(|_| ()),
        "fluid" => v.try_into::<Fluid>().map(|_| ()),
        "particles" => v.try_into::<Particles>().map(|_| ()),
        "injection" => v.try_into::<Injection>().map(|_| ()),
        "grid" => v.try_into::<GridSpec>().map(|_| ()),
        "bridging" => v.try_into::<Box<dyn BridgingCriterion>>().map(|_| ()),
        "settling" => v.try_into::<Box<dyn SettlingLaw>>().map(|_| ()),
        "rheology" => v.try_into::<Box<dyn Rheology>>().map(|_| ()),
        "packing" => v.try_into::<Box<dyn PackedBed>>().map(|_| ()),
        "leakoff" => v.try_into::<Box<dyn LeakOff>>().map(|_| ()),
        "linear_solver" => v.try_into::<Box<dyn LinearSolverSpec>>().map(|_| ()),
        "numerics" => v.try_into::<Numerics>().map(|_| ()),
        "output" => v.try_into::<OutputSpec>().map(|_| ()),
        _ => Ok(()),
    };
    r.map_err(strip_toml_error)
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
    let keys: Vec<&str> = path.split('.').collect();
    if keys.iter().any(|k| k.is_empty()) {
        return Err(scene_err(format!("--set `{set}`: empty key in `{path}`")));
    }
    let value = match format!("v = {}", raw.trim()).parse::<toml::Table>() {
        Ok(mut t) => t
            .remove("v")
            .unwrap_or(toml::Value::String(raw.trim().into())),
        Err(_) => toml::Value::String(raw.trim().to_string()),
    };
    let mut cur = table;
    for (i, k) in keys[..keys.len() - 1].iter().enumerate() {
        let entry = cur
            .entry(k.to_string())
            .or_insert_with(|| toml::Value::Table(Default::default()));
        cur = entry.as_table_mut().ok_or_else(|| {
            scene_err(format!(
                "--set `{set}`: `{}` is not a table",
                keys[..=i].join(".")
            ))
        })?;
    }
    let last = keys[keys.len() - 1];
    if last == "type" && cur.get("type") != Some(&value) {
        cur.clear();
    }
    // The inlet is given by one of two alternative keys: setting one drops the other.
    if keys.len() == 2 && keys[0] == "injection" {
        match last {
            "velocity" => cur.remove("flux"),
            "flux" => cur.remove("velocity"),
            _ => None,
        };
    }
    cur.insert(last.to_string(), value);
    Ok(())
}
