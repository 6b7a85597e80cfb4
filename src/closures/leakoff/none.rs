use serde::{Deserialize, Serialize};

use super::LeakOff;
use crate::registry::Kind;

/// Impermeable walls: v_l = 0 (the paper's runs). Costs nothing in the time loop.
#[derive(Debug, Clone, Default, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct NoLeakOff {}

#[typetag::serde(name = "none")]
impl LeakOff for NoLeakOff {
    fn velocity(&self, _: f64, _: &[f64], out: &mut [f64]) {
        out.fill(0.0);
    }
    fn is_none(&self) -> bool {
        true
    }
}

crate::register_closure!(
    Kind::Leakoff,
    dyn LeakOff,
    NoLeakOff,
    "none",
    "v_l = 0 (impermeable walls)",
    []
);
