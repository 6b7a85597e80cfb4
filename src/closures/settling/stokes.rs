use serde::{Deserialize, Serialize};

use super::{SettlingContext, SettlingLaw};
use crate::registry::Kind;

/// Hindrance factor of a Stokes settling law.
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum Hindrance {
    /// Richardson and Zaki (1954): f = (1 - C/C_max)^n (the paper: n = 5).
    #[default]
    RichardsonZaki,
    /// Exponential: f = exp(-k C) (1 - C/C_max), the last factor so that f(C_max) = 0.
    Exponential,
}

/// Stokes settling: v_St = d^2 (rho_p - rho) g / (18 mu) (SPEC section 1: 2 a^2 ... / 9), times
/// a hindrance factor.
#[derive(Debug, Clone, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Stokes {
    /// Hindrance law: `richardson_zaki` or `exponential`.
    #[serde(default)]
    pub hindrance: Hindrance,
    /// n of Richardson-Zaki [-]; 5 by default.
    #[serde(default = "default_n")]
    pub exponent: f64,
    /// k of the exponential law [-]; 5.9 by default (GEOS).
    #[serde(default = "default_k")]
    pub coefficient: f64,
}

fn default_n() -> f64 {
    5.0
}
fn default_k() -> f64 {
    5.9
}

impl Default for Stokes {
    fn default() -> Self {
        Self {
            hindrance: Hindrance::RichardsonZaki,
            exponent: default_n(),
            coefficient: default_k(),
        }
    }
}

#[typetag::serde(name = "stokes")]
impl SettlingLaw for Stokes {
    fn terminal_velocity(&self, c: &SettlingContext) -> f64 {
        c.diameter * c.diameter * (c.particle_density - c.fluid_density) * c.gravity
            / (18.0 * c.fluid_viscosity)
    }
    fn hindrance(&self, c: &[f64], cmax: f64, out: &mut [f64]) {
        match self.hindrance {
            Hindrance::RichardsonZaki => {
                for (o, &c) in out.iter_mut().zip(c) {
                    *o = (1.0 - c / cmax).clamp(0.0, 1.0).powf(self.exponent);
                }
            }
            Hindrance::Exponential => {
                for (o, &c) in out.iter_mut().zip(c) {
                    *o = (-self.coefficient * c).exp() * (1.0 - c / cmax).clamp(0.0, 1.0);
                }
            }
        }
    }
    fn prepare(&mut self) -> Result<(), crate::ParamError> {
        crate::error::positive("exponent", self.exponent)?;
        crate::error::non_negative("coefficient", self.coefficient)
    }
}

crate::register_closure!(
    Kind::Settling,
    dyn SettlingLaw,
    Stokes,
    "stokes",
    "v_s = d^2 (rho_p - rho) g / (18 mu) f(C), f = (1 - C/C_max)^n (Richardson-Zaki) or exp(-k C)(1 - C/C_max)",
    [
        ("hindrance", "hindrance law: richardson_zaki or exponential"),
        ("exponent", "n of Richardson-Zaki [-]"),
        ("coefficient", "k of the exponential hindrance [-]")
    ]
);
