use serde::{Deserialize, Serialize};

use super::{BridgingCriterion, Dependence, FaceState, default_factor};
use crate::registry::Kind;

/// Standard kinematic criterion (paper eq. Bridg_Std): B = 1 if w* > b d, else 0.
/// b = 2.5 by default (Van der Vlis: 2.6; industry range 2.5-3).
#[derive(Debug, Clone, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Kinematic {
    /// b: critical aperture over particle diameter [-].
    #[serde(default = "default_factor")]
    pub factor: f64,
}

impl Default for Kinematic {
    fn default() -> Self {
        Self {
            factor: default_factor(),
        }
    }
}

#[typetag::serde(name = "kinematic")]
impl BridgingCriterion for Kinematic {
    fn mobility(&self, f: &FaceState<'_>, out: &mut [f64]) {
        let wc = self.factor * f.diameter;
        for (o, &w) in out.iter_mut().zip(f.width) {
            *o = if w > wc { 1.0 } else { 0.0 };
        }
    }
    fn dependence(&self) -> Dependence {
        Dependence::Width
    }
    fn prepare(&mut self) -> Result<(), crate::ParamError> {
        crate::error::positive("factor", self.factor)
    }
}

crate::register_closure!(
    Kind::Bridging,
    dyn BridgingCriterion,
    Kinematic,
    "kinematic",
    "B = 1 if w* > b d (paper eq. Bridg_Std)",
    [("factor", "b: critical aperture over particle diameter [-]")]
);
