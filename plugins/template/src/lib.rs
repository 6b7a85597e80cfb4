//! Template plugin: the smallest complete closure crate (docs/extending.md walks
//! through this file). It adds Mooney's suspension viscosity.

use proppant::closures::rheology::Rheology;

/// Mooney (1951): mu_m / mu = exp(\[eta\] C / (1 - C / C_max)), +inf at C_max.
#[proppant::params]
#[derive(Debug, Clone)]
pub struct Mooney {
    /// \[eta\]: intrinsic viscosity; 2.5 for spheres (Einstein).
    #[param(default = 2.5, unit = "-", above = 0.0)]
    pub intrinsic_viscosity: f64,
}

#[proppant::closure(tag = "mooney")]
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
}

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

    /// The declared range rejects a negative \[eta\] in a scene, naming the key.
    #[test]
    fn negative_intrinsic_viscosity_is_rejected() {
        let mut v = toml::Value::Table(toml::toml! {
            type = "mooney"
            intrinsic_viscosity = -1.0
        });
        let err = proppant::params::check_closure(
            "rheology",
            &mut v,
            proppant::registry::Kind::Rheology,
            &mut Vec::new(),
        )
        .unwrap_err();
        assert!(
            err.starts_with("rheology.intrinsic_viscosity: expected a number > 0"),
            "{err}"
        );
    }
}
