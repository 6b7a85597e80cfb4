use serde::{Deserialize, Serialize};

use super::{WidthContext, WidthField};
use crate::registry::Kind;

/// Uniform aperture w = ratio (nondimensional, w* = ratio * w0).
#[derive(Debug, Clone, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Uniform {
    /// Aperture over the width scale w0 [-].
    #[serde(default = "one")]
    pub ratio: f64,
}

fn one() -> f64 {
    1.0
}

impl Default for Uniform {
    fn default() -> Self {
        Self { ratio: 1.0 }
    }
}

#[typetag::serde(name = "uniform")]
impl WidthField for Uniform {
    fn evaluate(&self, _: &WidthContext, _: &[f64], _: &[f64], _: f64, out: &mut [f64]) {
        out.fill(self.ratio);
    }
    fn prepare(&mut self, _: &std::path::Path) -> Result<(), crate::ParamError> {
        crate::error::positive("ratio", self.ratio)
    }
}

crate::register_closure!(
    Kind::Width,
    dyn WidthField,
    Uniform,
    "uniform",
    "w = ratio (constant aperture)",
    [("ratio", "aperture over the width scale w0 [-]")]
);
