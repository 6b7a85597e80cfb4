use serde::{Deserialize, Serialize};

use super::{WidthContext, WidthField, default_outlet_ratio};
use crate::registry::Kind;

/// Linear taper (paper Section 3, "LinearChannel"): w(x) = (w1 - 1) x + 1, so w(0) = 1 and
/// w(1) = w1 (nondimensional, scaled by w0).
#[derive(Debug, Clone, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Linear {
    /// w1: outlet aperture over inlet aperture [-]; paper: 0.3.
    #[serde(default = "default_outlet_ratio")]
    pub outlet_ratio: f64,
}

impl Default for Linear {
    fn default() -> Self {
        Self {
            outlet_ratio: default_outlet_ratio(),
        }
    }
}

#[typetag::serde(name = "linear")]
impl WidthField for Linear {
    fn evaluate(&self, _: &WidthContext, x: &[f64], _: &[f64], _: f64, out: &mut [f64]) {
        for (o, &x) in out.iter_mut().zip(x) {
            *o = (self.outlet_ratio - 1.0) * x + 1.0;
        }
    }
    fn prepare(&mut self, _: &std::path::Path) -> Result<(), crate::ParamError> {
        crate::error::positive("outlet_ratio", self.outlet_ratio)
    }
}

crate::register_closure!(
    Kind::Width,
    dyn WidthField,
    Linear,
    "linear",
    "w = (w1 - 1) x + 1 (paper, linear channel)",
    [("outlet_ratio", "w1: outlet over inlet aperture [-]")]
);
