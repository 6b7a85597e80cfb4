use super::{Erosion, ErosionContext};

/// No erosion: the bank only grows (the default). Costs nothing in the time loop.
#[crate::params]
#[derive(Debug, Clone)]
pub struct NoErosion {}

#[crate::closure(tag = "none", summary = "E = 0 (the bank is never eroded)")]
impl Erosion for NoErosion {
    fn pickup(&self, _: &ErosionContext, _: &[f64], out: &mut [f64]) {
        out.fill(0.0);
    }
    fn is_none(&self) -> bool {
        true
    }
}
