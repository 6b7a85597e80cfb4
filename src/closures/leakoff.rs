//! Leak-off laws: the fluid velocity v_l through each wall (docs/model.md "Leak-off": the source
//! 2 v_l of the pressure equation).

use crate::ParamError;

mod carter;
mod none;

pub use carter::Carter;
pub use none::NoLeakOff;

/// Leak-off law.
/// A law of your own: a constant leak-off velocity through each wall once a cell is exposed.
///
/// ```
/// use proppant::closures::leakoff::LeakOff;
///
/// /// v_l = u_l for t > t_exposure.
/// #[proppant::params]
/// #[derive(Debug, Clone)]
/// pub struct Constant {
///     /// u_l: leak-off velocity through one wall.
///     #[param(default = 1e-7, unit = "m/s", min = 0.0)]
///     pub velocity: f64,
/// }
///
/// #[proppant::closure(tag = "doc_constant_leakoff")]
/// impl LeakOff for Constant {
///     fn velocity(&self, t: f64, dt: f64, exposure: &[f64], out: &mut [f64]) {
///         for (v, &t0) in out.iter_mut().zip(exposure) {
///             // The mean over [t, t + dt] of a rate that starts at t0.
///             let wet = ((t + dt - t0).min(dt)).max(0.0);
///             *v = self.velocity * wet / dt;
///         }
///     }
/// }
///
/// let mut v = [0.0; 3];
/// // Exposed long ago, halfway through the step, after it.
/// Constant::default().velocity(100.0, 10.0, &[0.0, 105.0, 200.0], &mut v);
/// assert_eq!((v[0], v[2]), (1e-7, 0.0));
/// assert!((v[1] - 0.5e-7).abs() < 1e-20);
/// ```
#[typetag::serde(tag = "type")]
pub trait LeakOff: Send + Sync + std::fmt::Debug {
    /// Writes the mean leak-off velocity v_l [m/s] through one wall over [t, t + dt] \[s\] (the
    /// volume leaked per unit wall area over the interval, divided by dt) of cells first exposed
    /// to fluid at `exposure[k]` \[s\]. The mean, not the rate at t: Carter's rate is infinite at
    /// exposure and integrable.
    fn velocity(&self, t: f64, dt: f64, exposure: &[f64], out: &mut [f64]);
    /// True if there is no leak-off: nothing is assembled for it.
    fn is_none(&self) -> bool {
        false
    }
    /// Checks what the declared ranges cannot (relations between parameters).
    fn prepare(&mut self) -> Result<(), ParamError> {
        Ok(())
    }
}

impl crate::registry::ClosureKind for dyn LeakOff {
    const KIND: crate::registry::Kind = crate::registry::Kind::Leakoff;
}
