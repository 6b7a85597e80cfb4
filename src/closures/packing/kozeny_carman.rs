use super::{PackedBed, PackingContext};
use crate::closures::rheology::Rheology;

/// Packed-bed Darcy conductance (Kozeny-Carman; docs/model.md "Packing"): the flux through a
/// packed cell is -(w* k / mu) grad p with k = d^2 (1 - C_max)^3 / (180 C_max^2), so
/// M = max(w^3 / (12 mu_m(C)), w k / w0^2). The suspension is never less conductive than the
/// packed bed of its particles.
#[crate::params]
#[derive(Debug, Clone)]
pub struct KozenyCarman {
    /// Kozeny constant: 180 for spheres (Carman); measured packs give 150-200, so the range
    /// [1, 1e4] spans every pack with room to spare.
    #[param(default = 180.0, unit = "-", min = 1.0, max = 1e4)]
    pub kozeny_constant: f64,
}

impl KozenyCarman {
    /// Permeability k [m^2] of a packed bed of diameter-d spheres at porosity 1 - C_max.
    pub fn permeability(&self, d: f64, cmax: f64) -> f64 {
        d * d * (1.0 - cmax).powi(3) / (self.kozeny_constant * cmax * cmax)
    }
}

#[crate::closure(
    tag = "kozeny_carman",
    summary = "M = max(w^3 / (12 mu_m), w k / w0^2), k = d^2 (1 - C_max)^3 / (180 C_max^2) (Kozeny-Carman)"
)]
impl PackedBed for KozenyCarman {
    fn hydraulic_mobility(
        &self,
        ctx: &PackingContext,
        rheology: &dyn Rheology,
        w: &[f64],
        c: &[f64],
        out: &mut [f64],
    ) {
        let k = self.permeability(ctx.diameter, ctx.max_concentration)
            / (ctx.width_scale * ctx.width_scale);
        rheology.relative_viscosity(c, ctx.max_concentration, out);
        for (o, &w) in out.iter_mut().zip(w) {
            *o = (w * w * w / (12.0 * *o)).max(w * k);
        }
    }
}
