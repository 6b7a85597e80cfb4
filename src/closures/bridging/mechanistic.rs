use super::{BridgingCriterion, FaceState};
use crate::mechanics::{BridgeParams, Mode, PackingType, c_fl};

/// The mechanistic criterion (paper "Preparations for numerical implementation",
/// docs/model.md "Bridging criteria"): from the local fluid speed v the Stokes drag
/// P_fl = 6 pi mu R v gives b_fl(v) = w_fl/d from the bridge mechanics ([`crate::mechanics`]) and
/// C_fl = pi / (2 b_fl (1 + sin(arccos((b_fl - 1)/2)))); then w_crit = min[b_fl, 1 + C/C_fl
/// (b_fl - 1)] d and B = 1 if w* > w_crit. b_fl(v) is tabulated once per run on a log-spaced
/// speed grid and interpolated linearly in log v, so a face costs little more than `kinematic`.
#[crate::params]
#[derive(Debug, Clone)]
pub struct Mechanistic {
    /// alpha: inter-particle friction coefficient.
    #[param(default = 0.2, unit = "-", min = 0.0)]
    pub alpha: f64,
    /// alpha_w: particle-wall friction coefficient (alpha_w cos beta must exceed alpha).
    #[param(default = 0.6, unit = "-", above = 0.0)]
    pub alpha_w: f64,
    /// G: shear modulus of the particles.
    #[param(default = 1e9, unit = "Pa", above = 0.0)]
    pub shear_modulus: f64,
    /// nu: Poisson's ratio of the particles.
    #[param(default = 0.25, unit = "-", min = -1.0, max = 0.5)]
    pub poisson: f64,
    /// sigma_fr: crushing stress of the particles.
    #[param(default = 5e7, unit = "Pa", above = 0.0)]
    pub crushing_stress: f64,
    /// mu_d of the Stokes drag P = 6 pi mu_d R v that the flow puts on the bridge (docs/model.md
    /// "Bridging criteria"): a parameter of the criterion, not necessarily the carrier fluid's
    /// viscosity. The mechanics see only the drag, so b_fl depends on mu_d v alone: multiplying
    /// mu_d by k divides every speed of the bridging window by k. For a Newtonian fluid take
    /// its viscosity (water 1e-3, linear gels 1e-2-1e-1, crosslinked gels 0.1-1 Pa s); for a
    /// shear-thinning one its apparent viscosity at the shear rate v / d of the gap. The paper's
    /// 2.2e3 Pa s places its windows at speeds of about 1e-2 m/s; with water's 1e-3 Pa s the
    /// same bridges break only at 2.2e6 times those speeds, so drag never breaks them.
    #[param(default = 2.2e3, unit = "Pa s", above = 0.0)]
    pub drag_viscosity: f64,
    /// Arrangement of the bridge: `loose` (three spheres) or `close` (four contacts).
    #[param]
    pub packing: PackingType,
    /// beta: orientation angle of the close packing.
    #[param(default = 0.0, unit = "deg", min = 0.0, max = 89.0)]
    pub beta_deg: f64,
    /// Equations: `paper` (as printed, corrected) or `consistent` (docs/model.md).
    #[param]
    pub mode: Mode,
    /// b_fl on the log-spaced speed grid (computed by `prepare_for`).
    #[state]
    table: Vec<f64>,
    /// (b_fl - 1) / C_fl on the same grid, so a face needs no trigonometry.
    #[state]
    slope: Vec<f64>,
    #[state]
    slope0: f64,
    #[state]
    lo: f64,
    #[state]
    step: f64,
    #[state]
    b0: f64,
}

/// Speeds tabulated: 1e-9 to 1e2 m/s, 40 points per decade.
const LOG_V_MIN: f64 = -9.0;
const LOG_V_MAX: f64 = 2.0;
const PER_DECADE: usize = 40;

impl Mechanistic {
    /// Mechanics parameters for particles of radius `r` \[m\].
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

    /// Builds the table for particles of diameter `d` \[m\].
    pub fn prepare_for(&mut self, d: f64) -> Result<(), crate::ParamError> {
        self.tabulate(0.5 * d)
            .map_err(|m| crate::ParamError::new("alpha_w", m))
    }
}

#[crate::closure(
    tag = "mechanistic",
    alias = "dynamic",
    summary = "w_crit = min[b_fl(v), 1 + C/C_fl (b_fl - 1)] d from the three-sphere bridge mechanics (paper Sec. 2)"
)]
impl BridgingCriterion for Mechanistic {
    fn particle_mobility(&self, f: &FaceState<'_>, out: &mut [f64]) {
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
