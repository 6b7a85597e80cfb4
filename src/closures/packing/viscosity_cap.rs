use serde::{Deserialize, Serialize};

use super::{PackedBed, PackingContext};
use crate::closures::rheology::Rheology;
use crate::registry::Kind;

/// Viscosity cap: M = w^3 / (12 mu_m(min(C, C_max (1 - eps)))). Since mu_m is non-decreasing in C
/// this is w^3 / (12 min(mu_m(C), mu_m(C_max (1 - eps)))). SPEC section 1 shows Delta p of a closed
/// section then depends on eps, not on the physics.
#[derive(Debug, Clone, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct ViscosityCap {
    /// eps: relative distance of the cap below C_max [-].
    #[serde(default = "default_eps")]
    pub epsilon: f64,
}

fn default_eps() -> f64 {
    1e-2
}

impl Default for ViscosityCap {
    fn default() -> Self {
        Self {
            epsilon: default_eps(),
        }
    }
}

#[typetag::serde(name = "viscosity_cap")]
impl PackedBed for ViscosityCap {
    fn mobility(
        &self,
        ctx: &PackingContext,
        rheology: &dyn Rheology,
        w: &[f64],
        c: &[f64],
        out: &mut [f64],
    ) {
        let mut cap = [0.0];
        rheology.relative_viscosity(
            &[ctx.max_concentration * (1.0 - self.epsilon)],
            ctx.max_concentration,
            &mut cap,
        );
        rheology.relative_viscosity(c, ctx.max_concentration, out);
        for (o, &w) in out.iter_mut().zip(w) {
            *o = w * w * w / (12.0 * o.min(cap[0]));
        }
    }
    fn prepare(&mut self) -> Result<(), crate::ParamError> {
        if !(self.epsilon.is_finite() && self.epsilon > 0.0 && self.epsilon < 1.0) {
            return Err(crate::ParamError::new(
                "epsilon",
                format!("expected a number in (0, 1), got {}", self.epsilon),
            ));
        }
        Ok(())
    }
}

crate::register_closure!(
    Kind::Packing,
    dyn PackedBed,
    ViscosityCap,
    "viscosity_cap",
    "M = w^3 / (12 mu_m(min(C, C_max (1 - eps)))) (documented regularisation)",
    [("epsilon", "eps: cap at C_max (1 - eps) [-]")]
);
