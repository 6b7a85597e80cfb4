use serde::{Deserialize, Serialize};

use super::{WidthContext, WidthField, default_outlet_ratio};
use crate::registry::Kind;

/// "Elliptic" cross-section (paper Section 3, "EllipticChannel"):
/// w(x, y) = ((w1 - 1) x + 1) (w2 + sqrt(1 - ((2y - h)/h)^2)), nondimensional, h = H/L.
#[derive(Debug, Clone, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Elliptic {
    /// w1: outlet over inlet aperture of the taper [-]; paper: 0.3.
    #[serde(default = "default_outlet_ratio")]
    pub outlet_ratio: f64,
    /// w2: aperture at the top and bottom edges over the taper [-]; paper: 0.65.
    #[serde(default = "default_edge")]
    pub edge_ratio: f64,
}

fn default_edge() -> f64 {
    0.65
}

impl Default for Elliptic {
    fn default() -> Self {
        Self {
            outlet_ratio: default_outlet_ratio(),
            edge_ratio: default_edge(),
        }
    }
}

#[typetag::serde(name = "elliptic")]
impl WidthField for Elliptic {
    fn evaluate(&self, ctx: &WidthContext, x: &[f64], y: &[f64], _: f64, out: &mut [f64]) {
        let h = ctx.h();
        for ((o, &x), &y) in out.iter_mut().zip(x).zip(y) {
            let s = (2.0 * y - h) / h;
            let e = (1.0 - s * s).max(0.0).sqrt();
            *o = ((self.outlet_ratio - 1.0) * x + 1.0) * (self.edge_ratio + e);
        }
    }
    fn prepare(&mut self, _: &std::path::Path) -> Result<(), crate::ParamError> {
        crate::error::positive("outlet_ratio", self.outlet_ratio)?;
        crate::error::positive("edge_ratio", self.edge_ratio)
    }
}

crate::register_closure!(
    Kind::Width,
    dyn WidthField,
    Elliptic,
    "elliptic",
    "w = ((w1 - 1) x + 1)(w2 + sqrt(1 - ((2y - h)/h)^2)) (paper, elliptic channel)",
    [
        ("outlet_ratio", "w1: outlet over inlet aperture [-]"),
        (
            "edge_ratio",
            "w2: aperture at the top and bottom edges over the taper [-]"
        )
    ]
);
