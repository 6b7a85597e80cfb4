//! Hydraulic mobility of the suspension up to and at packing, M = w^3 / (12 mu_m), kept finite at
//! C_max so the pressure equation stays well posed (docs/model.md "Packing").

use super::rheology::Rheology;
use crate::ParamError;

mod kozeny_carman;
mod viscosity_cap;

pub use kozeny_carman::KozenyCarman;
pub use viscosity_cap::ViscosityCap;

/// Data a packed-bed closure may need.
#[derive(Debug, Clone, Copy)]
pub struct PackingContext {
    /// Packing concentration C_max [-].
    pub max_concentration: f64,
    /// Particle diameter d \[m\].
    pub diameter: f64,
    /// Width scale w0 \[m\] (mobility is nondimensionalised by w0^3 / mu).
    pub width_scale: f64,
}

/// Cell mobility of the pressure equation, including packed cells.
/// A packed-bed closure of your own: the suspension's w^3 / (12 mu_m), with a floor of a fixed
/// fraction of the clean fluid's w^3 / 12 (a crude regularisation, for illustration):
///
/// ```
/// use proppant::closures::packing::{PackedBed, PackingContext};
/// use proppant::closures::rheology::{Krieger, Rheology};
///
/// /// M = max(w^3 / (12 mu_m(C)), f w^3 / 12).
/// #[proppant::params]
/// #[derive(Debug, Clone)]
/// pub struct Floor {
///     /// f: the floor over the clean fluid's mobility.
///     #[param(default = 1e-4, unit = "-", above = 0.0, max = 1.0)]
///     pub fraction: f64,
/// }
///
/// #[proppant::closure(tag = "doc_floor")]
/// impl PackedBed for Floor {
///     fn hydraulic_mobility(
///         &self,
///         ctx: &PackingContext,
///         rheology: &dyn Rheology,
///         w: &[f64],
///         c: &[f64],
///         out: &mut [f64],
///     ) {
///         rheology.relative_viscosity(c, ctx.max_concentration, out);
///         for (m, &w) in out.iter_mut().zip(w) {
///             *m = (w.powi(3) / (12.0 * *m)).max(self.fraction * w.powi(3) / 12.0);
///         }
///     }
/// }
///
/// let ctx = PackingContext { max_concentration: 0.65, diameter: 1e-3, width_scale: 5e-3 };
/// let mut m = [0.0; 2];
/// Floor::default().hydraulic_mobility(&ctx, &Krieger::default(), &[1.0, 1.0], &[0.0, 0.65], &mut m);
/// assert_eq!(m[0], 1.0 / 12.0);     // clean fluid
/// assert_eq!(m[1], 1e-4 / 12.0);    // packed: mu_m is infinite, the floor holds
/// ```
#[typetag::serde(tag = "type")]
pub trait PackedBed: Send + Sync + std::fmt::Debug {
    /// Writes the nondimensional mobility M (> 0) of every cell from its aperture w (nondimensional)
    /// and concentration C, using `rheology` for the suspension. `out` may be used as scratch.
    fn hydraulic_mobility(
        &self,
        ctx: &PackingContext,
        rheology: &dyn Rheology,
        w: &[f64],
        c: &[f64],
        out: &mut [f64],
    );
    /// Checks what the declared ranges cannot (relations between parameters).
    fn prepare(&mut self) -> Result<(), ParamError> {
        Ok(())
    }
}

impl crate::registry::ClosureKind for dyn PackedBed {
    const KIND: crate::registry::Kind = crate::registry::Kind::Packing;
}
