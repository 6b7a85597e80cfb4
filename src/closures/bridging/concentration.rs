use serde::{Deserialize, Serialize};

use super::{BridgingCriterion, FaceState, default_factor};
use crate::registry::Kind;

/// Concentration-dependent criterion (Gruesbeck and Collins 1982; Mack and Warpinski 2000):
/// w_crit = min[b, 1 + (C / C_ref)(b - 1)] d, B = 1 if w* > w_crit.
#[derive(Debug, Clone, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Concentration {
    /// b: critical aperture over diameter at high concentration [-].
    #[serde(default = "default_factor")]
    pub factor: f64,
    /// C_ref: concentration at which w_crit reaches b d [-]; 0.17 by default.
    #[serde(default = "default_reference")]
    pub reference_concentration: f64,
}

fn default_reference() -> f64 {
    0.17
}

impl Default for Concentration {
    fn default() -> Self {
        Self {
            factor: default_factor(),
            reference_concentration: default_reference(),
        }
    }
}

#[typetag::serde(name = "concentration")]
impl BridgingCriterion for Concentration {
    fn dependence(&self) -> super::Dependence {
        super::Dependence::Flow(super::Reads {
            concentration: true,
            speed: false,
        })
    }
    fn mobility(&self, f: &FaceState<'_>, out: &mut [f64]) {
        let b = self.factor;
        let k = (b - 1.0) / self.reference_concentration;
        for ((o, &w), &c) in out.iter_mut().zip(f.width).zip(f.concentration) {
            let wc = b.min(1.0 + c * k) * f.diameter;
            *o = if w > wc { 1.0 } else { 0.0 };
        }
    }
    fn prepare(&mut self) -> Result<(), crate::ParamError> {
        crate::error::positive("factor", self.factor)?;
        crate::error::positive("reference_concentration", self.reference_concentration)
    }
}

crate::register_closure!(
    Kind::Bridging,
    dyn BridgingCriterion,
    Concentration,
    "concentration",
    "B = 1 if w* > min[b, 1 + C/C_ref (b - 1)] d (Gruesbeck-Collins, Mack-Warpinski)",
    [
        (
            "factor",
            "b: critical aperture over diameter at high concentration [-]"
        ),
        (
            "reference_concentration",
            "C_ref: concentration at which w_crit reaches b d [-]"
        )
    ]
);
