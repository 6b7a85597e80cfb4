use serde::{Deserialize, Serialize};

use super::{BridgingCriterion, FaceState, default_factor};
use crate::registry::Kind;

/// The paper's "dynamic" stand-in (eq. Bridg_Sim, read as SPEC section 2 says it must mean):
/// B = 1 if w* > 3d, or if b d < w* <= 3d and |v| > v_crit, else 0, with
/// v_crit = v_crit0 (1 - 2 (w*/d - b)).
#[derive(Debug, Clone, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct VelocityWindow {
    /// b: lower edge of the window, aperture over diameter [-].
    #[serde(default = "default_factor")]
    pub factor: f64,
    /// Upper edge of the window, aperture over diameter [-]; 3 in the paper.
    #[serde(default = "default_upper")]
    pub upper: f64,
    /// v_crit0: critical speed at w* = b d [m/s]; 0.05 in the paper.
    #[serde(default = "default_vcrit")]
    pub critical_speed: f64,
}

fn default_upper() -> f64 {
    3.0
}
fn default_vcrit() -> f64 {
    0.05
}

impl Default for VelocityWindow {
    fn default() -> Self {
        Self {
            factor: default_factor(),
            upper: default_upper(),
            critical_speed: default_vcrit(),
        }
    }
}

#[typetag::serde(name = "velocity_window")]
impl BridgingCriterion for VelocityWindow {
    fn dependence(&self) -> super::Dependence {
        super::Dependence::Flow(super::Reads {
            concentration: false,
            speed: true,
        })
    }
    fn mobility(&self, f: &FaceState<'_>, out: &mut [f64]) {
        let inv_d = 1.0 / f.diameter;
        for ((o, &w), &v) in out.iter_mut().zip(f.width).zip(f.speed) {
            let r = w * inv_d;
            let moves = r > self.upper
                || (r > self.factor && v > self.critical_speed * (1.0 - 2.0 * (r - self.factor)));
            *o = if moves { 1.0 } else { 0.0 };
        }
    }
    fn prepare(&mut self) -> Result<(), crate::ParamError> {
        crate::error::positive("factor", self.factor)?;
        crate::error::positive("critical_speed", self.critical_speed)?;
        if !(self.upper.is_finite() && self.upper > self.factor) {
            return Err(crate::ParamError::new(
                "upper",
                format!(
                    "expected a number > factor = {}, got {}",
                    self.factor, self.upper
                ),
            ));
        }
        Ok(())
    }
}

crate::register_closure!(
    Kind::Bridging,
    dyn BridgingCriterion,
    VelocityWindow,
    "velocity_window",
    "B = 1 if w* > 3d, or b d < w* <= 3d and |v| > v_crit0 (1 - 2(w*/d - b)) (paper eq. Bridg_Sim)",
    [
        (
            "factor",
            "b: lower edge of the window, aperture over diameter [-]"
        ),
        (
            "upper",
            "upper edge of the window, aperture over diameter [-]"
        ),
        (
            "critical_speed",
            "v_crit0: critical speed at w* = b d [m/s]"
        )
    ]
);
