use serde::{Deserialize, Serialize};

use super::{BridgingCriterion, Dependence, FaceState};
use crate::registry::Kind;

/// No bridging: B = 1 on every face. Costs nothing in the time loop.
#[derive(Debug, Clone, Default, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct NoBridging {}

#[typetag::serde(name = "none")]
impl BridgingCriterion for NoBridging {
    fn mobility(&self, _: &FaceState<'_>, out: &mut [f64]) {
        out.fill(1.0);
    }
    fn dependence(&self) -> Dependence {
        Dependence::Never
    }
}

crate::register_closure!(
    Kind::Bridging,
    dyn BridgingCriterion,
    NoBridging,
    "none",
    "B = 1 (particles never bridge)",
    []
);
