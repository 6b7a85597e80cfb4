//! Template plugin: the smallest complete closure crate (see plugins/README.md, which walks
//! through this file). It adds Mooney's suspension viscosity.

use proppant::closures::rheology::Rheology;
use proppant::registry::Kind;
use serde::{Deserialize, Serialize};

/// Mooney (1951): mu_m / mu = exp(2.5 C / (1 - C / C_max)), +inf at C_max.
#[derive(Debug, Clone, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Mooney {
    /// Intrinsic viscosity [eta] [-]; 2.5 for spheres (Einstein).
    #[serde(default = "default_intrinsic")]
    pub intrinsic_viscosity: f64,
}

fn default_intrinsic() -> f64 {
    2.5
}

impl Default for Mooney {
    fn default() -> Self {
        Self {
            intrinsic_viscosity: default_intrinsic(),
        }
    }
}

#[typetag::serde(name = "mooney")]
impl Rheology for Mooney {
    fn relative_viscosity(&self, c: &[f64], cmax: f64, out: &mut [f64]) {
        for (o, &c) in out.iter_mut().zip(c) {
            let r = 1.0 - c / cmax;
            *o = if r > 0.0 {
                (self.intrinsic_viscosity * c / r).exp()
            } else {
                f64::INFINITY
            };
        }
    }
    fn prepare(&mut self) -> Result<(), proppant::ParamError> {
        proppant::error::positive("intrinsic_viscosity", self.intrinsic_viscosity)
    }
}

proppant::register_closure!(
    Kind::Rheology,
    dyn Rheology,
    Mooney,
    "mooney",
    "mu_m / mu = exp([eta] C / (1 - C/C_max)) (Mooney 1951)",
    [(
        "intrinsic_viscosity",
        "[eta]: intrinsic viscosity, 2.5 for spheres [-]"
    )]
);

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn mooney_by_hand() {
        let mut out = [0.0; 3];
        Mooney::default().relative_viscosity(&[0.0, 0.1, 0.65], 0.65, &mut out);
        // C = 0.1: exp(0.25 / (1 - 0.1/0.65)) = exp(0.2954545) = 1.3437370
        assert_eq!(out[0], 1.0);
        assert!((out[1] - (0.25f64 / (1.0 - 0.1 / 0.65)).exp()).abs() < 1e-15);
        assert!((out[1] - 1.343737).abs() < 1e-6);
        assert!(out[2].is_infinite());
    }

    #[test]
    fn negative_intrinsic_viscosity_is_rejected() {
        let mut m = Mooney {
            intrinsic_viscosity: -1.0,
        };
        assert_eq!(m.prepare().unwrap_err().key, "intrinsic_viscosity");
    }
}
