use serde::{Deserialize, Serialize};

use super::Rheology;
use crate::registry::Kind;

/// Newtonian suspension: mu_m = mu (particles do not change the viscosity).
#[derive(Debug, Clone, Default, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Newtonian {}

#[typetag::serde(name = "newtonian")]
impl Rheology for Newtonian {
    fn relative_viscosity(&self, _: &[f64], _: f64, out: &mut [f64]) {
        out.fill(1.0);
    }
    fn is_constant(&self) -> bool {
        true
    }
}

crate::register_closure!(
    Kind::Rheology,
    dyn Rheology,
    Newtonian,
    "newtonian",
    "mu_m / mu = 1",
    []
);
