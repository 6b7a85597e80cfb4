use serde::{Deserialize, Serialize};

use super::{BridgingCriterion, FaceState};
use crate::mechanics::{BridgeParams, Mode, PackingType, c_fl};
use crate::registry::Kind;

/// The mechanistic dynamic criterion (paper "Preparations for numerical implementation", SPEC 2):
/// from the local fluid speed v the Stokes drag P_fl = 6 pi mu R v gives b_fl(v) = w_fl/d from
/// the bridge mechanics ([`crate::mechanics`]) and C_fl = pi / (2 b_fl (1 + sin(arccos((b_fl -
/// 1)/2)))); then w_crit = min[b_fl, 1 + C/C_fl (b_fl - 1)] d and B = 1 if w* > w_crit.
/// b_fl(v) is tabulated once per run on a log-spaced speed grid and interpolated linearly in
/// log v, so a face costs little more than `kinematic`.
#[derive(Debug, Clone, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Dynamic {
    /// alpha: inter-particle friction [-].
    #[serde(default = "d_alpha")]
    pub alpha: f64,
    /// alpha_w: particle-wall friction [-].
    #[serde(default = "d_alpha_w")]
    pub alpha_w: f64,
    /// G: shear modulus of the particles [Pa].
    #[serde(default = "d_g")]
    pub shear_modulus: f64,
    /// nu: Poisson's ratio [-].
    #[serde(default = "d_nu")]
    pub poisson: f64,
    /// sigma_fr: crushing stress [Pa].
    #[serde(default = "d_sfr")]
    pub crushing_stress: f64,
    /// mu of the drag [Pa s]: a parameter of the criterion, not necessarily the carrier's.
    #[serde(default = "d_mu")]
    pub drag_viscosity: f64,
    /// `loose` or `close` packing.
    #[serde(default)]
    pub packing: PackingType,
    /// beta of the close packing [deg].
    #[serde(default)]
    pub beta_deg: f64,
    /// `paper` or `consistent` equations (SPEC section 3).
    #[serde(default)]
    pub mode: Mode,
    /// b_fl on the log-spaced speed grid (computed by `prepare_for`).
    #[serde(skip)]
    table: Vec<f64>,
    /// (b_fl - 1) / C_fl on the same grid, so a face needs no trigonometry.
    #[serde(skip)]
    slope: Vec<f64>,
    #[serde(skip)]
    slope0: f64,
    #[serde(skip)]
    lo: f64,
    #[serde(skip)]
    step: f64,
    #[serde(skip)]
    b0: f64,
}

fn d_alpha() -> f64 {
    0.2
}
fn d_alpha_w() -> f64 {
    0.6
}
fn d_g() -> f64 {
    1e9
}
fn d_nu() -> f64 {
    0.25
}
fn d_sfr() -> f64 {
    5e7
}
fn d_mu() -> f64 {
    2.2e3
}

impl Default for Dynamic {
    fn default() -> Self {
        Self {
            alpha: d_alpha(),
            alpha_w: d_alpha_w(),
            shear_modulus: d_g(),
            poisson: d_nu(),
            crushing_stress: d_sfr(),
            drag_viscosity: d_mu(),
            packing: PackingType::Loose,
            beta_deg: 0.0,
            mode: Mode::Paper,
            table: Vec::new(),
            slope: Vec::new(),
            slope0: 0.0,
            lo: 0.0,
            step: 0.0,
            b0: 0.0,
        }
    }
}

/// Speeds tabulated: 1e-9 to 1e2 m/s, 40 points per decade.
const LOG_V_MIN: f64 = -9.0;
const LOG_V_MAX: f64 = 2.0;
const PER_DECADE: usize = 40;

impl Dynamic {
    /// Mechanics parameters for particles of radius `r` [m].
    pub fn bridge(&self, r: f64) -> BridgeParams {
        BridgeParams {
            alpha: self.alpha,
            alpha_w: self.alpha_w,
            shear_modulus: self.shear_modulus,
            poisson: self.poisson,
            radius: r,
            crushing_stress: self.crushing_stress,
            viscosity: self.drag_viscosity,
            packing: self.packing,
            beta: self.beta_deg.to_radians(),
            mode: self.mode,
        }
    }

    /// b_fl at speed v [m/s] for radius r, exactly (no table).
    pub fn b_fl_exact(&self, r: f64, v: f64) -> Option<f64> {
        let b = self.bridge(r);
        b.b_fl(b.load_of_speed(v.abs()))
    }

    fn tabulate(&mut self, r: f64) -> Result<(), String> {
        let n = ((LOG_V_MAX - LOG_V_MIN) as usize) * PER_DECADE + 1;
        self.lo = LOG_V_MIN;
        self.step = 1.0 / PER_DECADE as f64;
        self.b0 = self.b_fl_exact(r, 0.0).ok_or(
            "no bridging window for these friction coefficients (alpha_w cos beta <= alpha)",
        )?;
        self.table = (0..n)
            .map(|k| {
                self.b_fl_exact(r, 10f64.powf(self.lo + self.step * k as f64))
                    .unwrap_or(1.0)
            })
            .collect();
        let slope = |b: f64| (b - 1.0) / c_fl(b);
        self.slope = self.table.iter().map(|&b| slope(b)).collect();
        self.slope0 = slope(self.b0);
        Ok(())
    }

    /// (b_fl, (b_fl - 1) / C_fl) at speed v, interpolated linearly in log10 v.
    #[inline]
    fn lookup(&self, v: f64) -> (f64, f64) {
        if self.table.is_empty() {
            // Not prepared (used outside a scene): evaluate exactly for the paper's R = 5e-4 m.
            let b = self.b_fl_exact(5e-4, v).unwrap_or(1.0);
            return (b, (b - 1.0) / c_fl(b));
        }
        if v <= 0.0 {
            return (self.b0, self.slope0);
        }
        let s = ((v.log10() - self.lo) / self.step).max(0.0);
        let k = s as usize;
        if k + 1 >= self.table.len() {
            let last = self.table.len() - 1;
            return (self.table[last], self.slope[last]);
        }
        let f = s - k as f64;
        (
            self.table[k] * (1.0 - f) + self.table[k + 1] * f,
            self.slope[k] * (1.0 - f) + self.slope[k + 1] * f,
        )
    }

    /// The tabulated b_fl(v) (after `prepare_for`), exposed for tests and plots.
    pub fn b_fl(&self, v: f64) -> f64 {
        self.lookup(v).0
    }

    /// Builds the table for particles of diameter `d` [m].
    pub fn prepare_for(&mut self, d: f64) -> Result<(), crate::ParamError> {
        self.tabulate(0.5 * d)
            .map_err(|m| crate::ParamError::new("alpha_w", m))
    }
}

#[typetag::serde(name = "dynamic")]
impl BridgingCriterion for Dynamic {
    fn mobility(&self, f: &FaceState<'_>, out: &mut [f64]) {
        let d = f.diameter;
        for (((o, &w), &c), &v) in out
            .iter_mut()
            .zip(f.width)
            .zip(f.concentration)
            .zip(f.speed)
        {
            let (b, k) = self.lookup(v);
            let wc = b.min(1.0 + c * k) * d;
            *o = if w > wc { 1.0 } else { 0.0 };
        }
    }
    fn prepare(&mut self) -> Result<(), crate::ParamError> {
        crate::error::non_negative("alpha", self.alpha)?;
        crate::error::positive("alpha_w", self.alpha_w)?;
        crate::error::positive("shear_modulus", self.shear_modulus)?;
        crate::error::in_range("poisson", self.poisson, -1.0, 0.5)?;
        crate::error::positive("crushing_stress", self.crushing_stress)?;
        crate::error::positive("drag_viscosity", self.drag_viscosity)?;
        crate::error::in_range("beta_deg", self.beta_deg, 0.0, 89.0)?;
        if self.bridge(5e-4).window().is_none() {
            return Err(crate::ParamError::new(
                "alpha_w",
                "no bridging window: alpha_w cos beta must exceed alpha",
            ));
        }
        Ok(())
    }
    fn needs_diameter(&mut self, d: f64) -> Result<(), crate::ParamError> {
        self.prepare_for(d)
    }
}

crate::register_closure!(
    Kind::Bridging,
    dyn BridgingCriterion,
    Dynamic,
    "dynamic",
    "w_crit = min[b_fl(v), 1 + C/C_fl (b_fl - 1)] d from the three-sphere bridge mechanics (paper Sec. 2)",
    [
        ("alpha", "inter-particle friction [-]"),
        ("alpha_w", "particle-wall friction [-]"),
        ("shear_modulus", "G: particle shear modulus [Pa]"),
        ("poisson", "nu: Poisson's ratio [-]"),
        ("crushing_stress", "sigma_fr: crushing stress [Pa]"),
        ("drag_viscosity", "mu of the Stokes drag [Pa s]"),
        ("packing", "loose or close"),
        ("beta_deg", "beta of the close packing [deg]"),
        ("mode", "paper or consistent")
    ]
);
