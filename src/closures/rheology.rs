//! Suspension rheology: relative viscosity mu_m / mu as a function of C (SPEC section 1).

use crate::ParamError;

mod krieger;
mod newtonian;

pub use krieger::{Krieger, MaronPierce};
pub use newtonian::Newtonian;

/// Suspension rheology. Implementations must be non-decreasing in C (the packing closures rely on
/// it) and may return +inf at C >= C_max.
#[typetag::serde(tag = "type")]
pub trait Rheology: Send + Sync + std::fmt::Debug {
    /// Writes mu_m(C) / mu for every C [-].
    fn relative_viscosity(&self, c: &[f64], max_concentration: f64, out: &mut [f64]);
    /// True if mu_m does not depend on C.
    fn is_constant(&self) -> bool {
        false
    }
    /// Checks parameters.
    fn prepare(&mut self) -> Result<(), ParamError> {
        Ok(())
    }
}
