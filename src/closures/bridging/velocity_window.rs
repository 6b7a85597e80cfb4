use super::{BridgingCriterion, Dependence, FaceState, Reads};

/// The paper's "dynamic" stand-in (eq. Bridg_Sim, read as docs/model.md "Bridging criteria"
/// explains it must mean): B = 1 if w* > 3d, or if b d < w* <= 3d and |v| > v_crit, else 0, with
/// v_crit = v_crit0 (1 - 2 (w*/d - b)).
#[crate::params]
#[derive(Debug, Clone)]
pub struct VelocityWindow {
    /// b: lower edge of the window, aperture over diameter.
    #[param(default = 2.5, unit = "-", above = 0.0)]
    pub factor: f64,
    /// Upper edge of the window, aperture over diameter; 3 in the paper (must exceed `factor`).
    #[param(default = 3.0, unit = "-", above = 0.0)]
    pub upper: f64,
    /// v_crit0: critical speed at w* = b d; 0.05 in the paper.
    #[param(default = 0.05, unit = "m/s", above = 0.0)]
    pub critical_speed: f64,
}

#[crate::closure(
    tag = "velocity_window",
    summary = "B = 1 if w* > 3d, or b d < w* <= 3d and |v| > v_crit0 (1 - 2(w*/d - b)) (paper eq. Bridg_Sim)"
)]
impl BridgingCriterion for VelocityWindow {
    fn dependence(&self) -> Dependence {
        Dependence::Flow(Reads {
            concentration: false,
            speed: true,
        })
    }
    fn particle_mobility(&self, f: &FaceState<'_>, out: &mut [f64]) {
        let inv_d = 1.0 / f.diameter;
        for ((o, &w), &v) in out.iter_mut().zip(f.width).zip(f.speed) {
            let r = w * inv_d;
            let moves = r > self.upper
                || (r > self.factor && v > self.critical_speed * (1.0 - 2.0 * (r - self.factor)));
            *o = if moves { 1.0 } else { 0.0 };
        }
    }
    fn switching_speed(&self, f: &FaceState<'_>, out: &mut [f64]) -> bool {
        let inv_d = 1.0 / f.diameter;
        for (o, &w) in out.iter_mut().zip(f.width) {
            let r = w * inv_d;
            *o = if r > self.upper {
                -1.0
            } else if r > self.factor {
                self.critical_speed * (1.0 - 2.0 * (r - self.factor))
            } else {
                f64::INFINITY
            };
        }
        true
    }
    fn prepare(&mut self) -> Result<(), crate::ParamError> {
        if !(self.upper > self.factor) {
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
