use serde::{Deserialize, Serialize};

use super::Rheology;
use crate::registry::Kind;

fn power_law(c: &[f64], cmax: f64, exponent: f64, out: &mut [f64]) {
    for (o, &c) in out.iter_mut().zip(c) {
        // max(.., 0): at and beyond C_max the viscosity is +inf, never NaN. Clear fluid (most of
        // the channel for most of a run) skips the powf.
        *o = if c == 0.0 {
            1.0
        } else {
            (1.0 - c / cmax).max(0.0).powf(-exponent)
        };
    }
}

/// Krieger-Dougherty: mu_m / mu = (1 - C/C_max)^(-beta); the paper uses beta = 1.89.
#[derive(Debug, Clone, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Krieger {
    /// beta: exponent [-] (Krieger's [eta] C_max); 1.89 in the paper.
    #[serde(default = "default_beta")]
    pub exponent: f64,
}

fn default_beta() -> f64 {
    1.89
}

impl Default for Krieger {
    fn default() -> Self {
        Self {
            exponent: default_beta(),
        }
    }
}

#[typetag::serde(name = "krieger")]
impl Rheology for Krieger {
    fn relative_viscosity(&self, c: &[f64], cmax: f64, out: &mut [f64]) {
        power_law(c, cmax, self.exponent, out);
    }
    fn prepare(&mut self) -> Result<(), crate::ParamError> {
        crate::error::positive("exponent", self.exponent)
    }
}

/// Maron-Pierce: mu_m / mu = (1 - C/C_max)^(-2).
#[derive(Debug, Clone, Default, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct MaronPierce {}

#[typetag::serde(name = "maron_pierce")]
impl Rheology for MaronPierce {
    fn relative_viscosity(&self, c: &[f64], cmax: f64, out: &mut [f64]) {
        power_law(c, cmax, 2.0, out);
    }
}

crate::register_closure!(
    Kind::Rheology,
    dyn Rheology,
    Krieger,
    "krieger",
    "mu_m / mu = (1 - C/C_max)^(-beta) (Krieger-Dougherty; paper beta = 1.89)",
    [("exponent", "beta: exponent [-]")]
);
crate::register_closure!(
    Kind::Rheology,
    dyn Rheology,
    MaronPierce,
    "maron_pierce",
    "mu_m / mu = (1 - C/C_max)^(-2) (Maron-Pierce)",
    []
);
