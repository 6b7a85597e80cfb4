use serde::{Deserialize, Serialize};

use super::{SettlingContext, SettlingLaw};
use crate::registry::Kind;

/// No settling (the paper's runs): v_s = 0. Costs nothing in the time loop.
#[derive(Debug, Clone, Default, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct NoSettling {}

#[typetag::serde(name = "none")]
impl SettlingLaw for NoSettling {
    fn terminal_velocity(&self, _: &SettlingContext) -> f64 {
        0.0
    }
    fn hindrance(&self, _: &[f64], _: f64, out: &mut [f64]) {
        out.fill(0.0);
    }
    fn is_none(&self) -> bool {
        true
    }
}

crate::register_closure!(
    Kind::Settling,
    dyn SettlingLaw,
    NoSettling,
    "none",
    "v_s = 0 (no settling)",
    []
);
