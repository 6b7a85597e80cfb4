//! Erosion of the settled bank (docs/model.md "Erosion"): the volume of particles per unit bed
//! area and time that the flow over the bank picks up from its surface.

use crate::ParamError;

mod none;
mod shields;

pub use none::NoErosion;
pub use shields::Shields;

/// What an erosion law may need: the particles and the fluid, in SI units (the data a settling
/// law gets).
pub type ErosionContext = crate::closures::settling::SettlingContext;

/// Erosion law: the pick-up rate of particles from the bank's surface under a bed shear stress.
///
/// ```
/// use proppant::closures::erosion::{Erosion, ErosionContext};
///
/// /// E = k max(0, tau - tau_c): erosion linear in the excess shear stress.
/// #[proppant::params]
/// #[derive(Debug, Clone)]
/// pub struct Linear {
///     /// tau_c: critical shear stress.
///     #[param(default = 0.1, unit = "Pa", min = 0.0)]
///     pub critical_stress: f64,
///     /// k: erodibility.
///     #[param(default = 1e-4, unit = "m/(Pa s)", min = 0.0)]
///     pub erodibility: f64,
/// }
///
/// #[proppant::closure(tag = "doc_linear_erosion")]
/// impl Erosion for Linear {
///     fn pickup(&self, _ctx: &ErosionContext, tau: &[f64], out: &mut [f64]) {
///         for (e, t) in out.iter_mut().zip(tau) {
///             *e = self.erodibility * (t - self.critical_stress).max(0.0);
///         }
///     }
/// }
///
/// let ctx = ErosionContext {
///     diameter: 4.5e-4,
///     particle_density: 2550.0,
///     fluid_density: 1000.0,
///     fluid_viscosity: 1e-3,
///     gravity: 9.81,
/// };
/// let mut e = [0.0; 2];
/// Linear::default().pickup(&ctx, &[0.05, 0.3], &mut e);
/// assert_eq!(e[0], 0.0);
/// assert!((e[1] - 2e-5).abs() < 1e-18);
/// ```
#[typetag::serde(tag = "type")]
pub trait Erosion: Send + Sync + std::fmt::Debug {
    /// Writes the pick-up rate E [m/s] (particle volume per unit bed area and time) of every
    /// bed face from its bed shear stress tau \[Pa\]. Must not allocate.
    fn pickup(&self, ctx: &ErosionContext, tau: &[f64], out: &mut [f64]);
    /// True if nothing erodes: the integrator does not look for the bank's surface at all.
    fn is_none(&self) -> bool {
        false
    }
    /// Checks what the declared ranges cannot (relations between parameters).
    fn prepare(&mut self) -> Result<(), ParamError> {
        Ok(())
    }
}

impl crate::registry::ClosureKind for dyn Erosion {
    const KIND: crate::registry::Kind = crate::registry::Kind::Erosion;
}
