//! Aperture fields w(x, y, t), nondimensional (scaled by the width scale w0).

use std::path::Path;

use crate::ParamError;

mod elliptic;
mod linear;
mod table;
mod uniform;

pub use elliptic::Elliptic;
pub use linear::Linear;
pub use table::Table;
pub use uniform::Uniform;

/// Geometry scales a width field may need.
#[derive(Debug, Clone, Copy)]
pub struct WidthContext {
    /// Channel length L \[m\].
    pub length: f64,
    /// Channel height H \[m\].
    pub height: f64,
    /// Width scale w0 \[m\].
    pub width_scale: f64,
}

impl WidthContext {
    /// Nondimensional height h = H / L.
    pub fn h(&self) -> f64 {
        self.height / self.length
    }
}

/// The x range, the y range and the aperture range of a field read from data, in metres.
pub type Extent = ((f64, f64), (f64, f64), (f64, f64));

/// Aperture field: nondimensional w = w* / w0 at nondimensional points (x = X/L, y = Y/L).
/// A field of your own, a slot that narrows in steps of w0 / 2 every quarter of its length:
///
/// ```
/// use proppant::closures::width::{WidthContext, WidthField};
///
/// /// w = 1 - floor(4 x) / 8: four steps from 1 down to 5/8.
/// #[proppant::params]
/// #[derive(Debug, Clone)]
/// pub struct Steps {}
///
/// #[proppant::closure(tag = "doc_steps")]
/// impl WidthField for Steps {
///     fn evaluate(&self, _ctx: &WidthContext, x: &[f64], _y: &[f64], _t: f64, out: &mut [f64]) {
///         for (w, &x) in out.iter_mut().zip(x) {
///             *w = 1.0 - (4.0 * x).floor().min(3.0) / 8.0;
///         }
///     }
/// }
///
/// let ctx = WidthContext { length: 100.0, height: 20.0, width_scale: 5e-3 };
/// let mut w = [0.0; 3];
/// Steps {}.evaluate(&ctx, &[0.1, 0.6, 1.0], &[0.1; 3], 0.0, &mut w);
/// assert_eq!(w, [1.0, 0.75, 0.625]);
/// ```
#[typetag::serde(tag = "type")]
pub trait WidthField: Send + Sync + std::fmt::Debug {
    /// Writes `w(x[k], y[k], t)` into `out[k]` (t nondimensional, scaled by L/U). Must be > 0.
    fn evaluate(&self, ctx: &WidthContext, x: &[f64], y: &[f64], t: f64, out: &mut [f64]);
    /// For a field read from data: the x and y ranges it covers and the range of its apertures,
    /// all in metres, so that the scene can check them against the channel (default: None).
    fn extent(&self) -> Option<Extent> {
        None
    }
    /// True if w does not depend on t (then dw/dt is not assembled).
    fn is_static(&self) -> bool {
        true
    }
    /// Checks what the declared ranges cannot and loads external data (paths relative to
    /// `base_dir`).
    fn prepare(&mut self, _base_dir: &Path) -> Result<(), ParamError> {
        Ok(())
    }
}

impl crate::registry::ClosureKind for dyn WidthField {
    const KIND: crate::registry::Kind = crate::registry::Kind::Width;
}
