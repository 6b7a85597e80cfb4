use serde::{Deserialize, Serialize};

use super::{PackedBed, PackingContext};
use crate::closures::rheology::Rheology;
use crate::registry::Kind;

/// Packed-bed Darcy conductance (Kozeny-Carman): the flux through a packed cell is
/// -(w* k / mu) grad p with k = d^2 (1 - C_max)^3 / (180 C_max^2), so M = max(w^3 / (12 mu_m(C)),
/// w k / w0^2). The suspension is never less conductive than the packed bed of its particles.
#[derive(Debug, Clone, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct KozenyCarman {
    /// Kozeny constant [-]: 180 for spheres (Carman).
    #[serde(default = "default_k")]
    pub kozeny_constant: f64,
}

fn default_k() -> f64 {
    180.0
}

impl Default for KozenyCarman {
    fn default() -> Self {
        Self {
            kozeny_constant: default_k(),
        }
    }
}

impl KozenyCarman {
    /// Permeability k [m^2] of a packed bed of diameter-d spheres at porosity 1 - C_max.
    pub fn permeability(&self, d: f64, cmax: f64) -> f64 {
        d * d * (1.0 - cmax).powi(3) / (self.kozeny_constant * cmax * cmax)
    }
}

#[typetag::serde(name = "kozeny_carman")]
impl PackedBed for KozenyCarman {
    fn mobility(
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
    fn prepare(&mut self) -> Result<(), crate::ParamError> {
        crate::error::positive("kozeny_constant", self.kozeny_constant)
    }
}

crate::register_closure!(
    Kind::Packing,
    dyn PackedBed,
    KozenyCarman,
    "kozeny_carman",
    "M = max(w^3 / (12 mu_m), w k / w0^2), k = d^2 (1 - C_max)^3 / (180 C_max^2) (Kozeny-Carman)",
    [("kozeny_constant", "Kozeny constant, 180 for spheres [-]")]
);
