//! Suspension rheology: relative viscosity mu_m / mu as a function of C (docs/model.md
//! "Equations").

use crate::ParamError;

mod krieger;
mod newtonian;

pub use krieger::{Krieger, MaronPierce};
pub use newtonian::Newtonian;

/// Suspension rheology. Implementations must be non-decreasing in C (the packing closures rely on
/// it) and may return +inf at C >= C_max.
/// A rheology of your own, Batchelor's mu_m / mu = 1 + 2.5 C + k C^2:
///
/// ```
/// use proppant::closures::rheology::Rheology;
///
/// /// Batchelor (1977): mu_m / mu = 1 + 2.5 C + k C^2.
/// #[proppant::params]
/// #[derive(Debug, Clone)]
/// pub struct Batchelor {
///     /// k: the second-order coefficient; 6.2 for Brownian spheres.
///     #[param(default = 6.2, unit = "-", min = 0.0)]
///     pub coefficient: f64,
/// }
///
/// #[proppant::closure(tag = "doc_batchelor")]
/// impl Rheology for Batchelor {
///     fn relative_viscosity(&self, c: &[f64], _cmax: f64, out: &mut [f64]) {
///         for (o, &c) in out.iter_mut().zip(c) {
///             *o = 1.0 + 2.5 * c + self.coefficient * c * c;
///         }
///     }
/// }
///
/// let mut mu = [0.0; 2];
/// Batchelor::default().relative_viscosity(&[0.0, 0.1], 0.65, &mut mu);
/// assert_eq!(mu[0], 1.0);
/// assert!((mu[1] - 1.312).abs() < 1e-12);
/// ```
#[typetag::serde(tag = "type")]
pub trait Rheology: Send + Sync + std::fmt::Debug {
    /// Writes mu_m(C) / mu for every C [-].
    fn relative_viscosity(&self, c: &[f64], max_concentration: f64, out: &mut [f64]);
    /// True if mu_m does not depend on C.
    fn is_constant(&self) -> bool {
        false
    }
    /// Checks what the declared ranges cannot (relations between parameters).
    fn prepare(&mut self) -> Result<(), ParamError> {
        Ok(())
    }
}

impl crate::registry::ClosureKind for dyn Rheology {
    const KIND: crate::registry::Kind = crate::registry::Kind::Rheology;
}
