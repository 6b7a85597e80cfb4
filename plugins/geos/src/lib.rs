//! The GEOS proppant closure set as a proppant plugin: Allen/Newton settling regimes with
//! exponential hindrance, and Keck's suspension viscosity. It depends only on the framework's
//! public traits; the application crate links it (see docs/extending.md).

use proppant::closures::rheology::Rheology;
use proppant::closures::settling::{SettlingContext, SettlingLaw};

/// Terminal velocity by flow regime (Perry's handbook, as in GEOS): Stokes d^2 dRho g / (18 mu)
/// while Re_p <= 2; Allen 0.153 g^0.71 d^1.14 dRho^0.71 / (rho^0.29 mu^0.43) for 2 < Re_p <= 500;
/// Newton 1.74 sqrt(g d dRho / rho) beyond. Re_p = rho v d / mu of the regime's own velocity.
/// Hindrance exp(-k C) (GEOS: k = 5.9); packed cells are held by the packing limiter.
#[proppant::params]
#[derive(Debug, Clone)]
pub struct AllenNewton {
    /// k of the exponential hindrance exp(-k C).
    #[param(default = 5.9, unit = "-", min = 0.0)]
    pub coefficient: f64,
}

impl AllenNewton {
    /// Terminal speed [m/s] of one particle (sign: positive downward).
    pub fn speed(c: &SettlingContext) -> f64 {
        let drho = c.particle_density - c.fluid_density;
        let sign = drho.signum();
        let drho = drho.abs();
        let re = |v: f64| c.fluid_density * v * c.diameter / c.fluid_viscosity;
        let stokes = c.diameter * c.diameter * drho * c.gravity / (18.0 * c.fluid_viscosity);
        if re(stokes) <= 2.0 {
            return sign * stokes;
        }
        let allen = 0.153 * c.gravity.powf(0.71) * c.diameter.powf(1.14) * drho.powf(0.71)
            / (c.fluid_density.powf(0.29) * c.fluid_viscosity.powf(0.43));
        if re(allen) <= 500.0 {
            return sign * allen;
        }
        sign * 1.74 * (c.gravity * c.diameter * drho / c.fluid_density).sqrt()
    }
}

#[proppant::closure(
    tag = "allen_newton",
    summary = "Stokes / Allen / Newton terminal velocity by Re_p, hindrance exp(-k C) (GEOS)"
)]
impl SettlingLaw for AllenNewton {
    fn terminal_velocity(&self, ctx: &SettlingContext) -> f64 {
        Self::speed(ctx)
    }
    fn hindrance(&self, c: &[f64], _cmax: f64, out: &mut [f64]) {
        for (o, &c) in out.iter_mut().zip(c) {
            *o = (-self.coefficient * c).exp();
        }
    }
}

/// Keck's suspension viscosity (GEOS): mu_m / mu = [1 + 1.25 C / (1 - C/C_max)]^2, +inf at C_max.
#[proppant::params]
#[derive(Debug, Clone)]
pub struct Keck {}

#[proppant::closure(
    tag = "keck",
    summary = "mu_m / mu = [1 + 1.25 C / (1 - C/C_max)]^2 (Keck, GEOS)"
)]
impl Rheology for Keck {
    fn relative_viscosity(&self, c: &[f64], cmax: f64, out: &mut [f64]) {
        for (o, &c) in out.iter_mut().zip(c) {
            let r = 1.0 - c / cmax;
            *o = if r > 0.0 {
                (1.0 + 1.25 * c / r).powi(2)
            } else {
                f64::INFINITY
            };
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn ctx(d: f64, rho_p: f64, mu: f64) -> SettlingContext {
        SettlingContext {
            diameter: d,
            particle_density: rho_p,
            fluid_density: 1000.0,
            fluid_viscosity: mu,
            gravity: 9.81,
        }
    }

    #[test]
    fn stokes_regime_in_viscous_fluid() {
        // d = 0.5 mm sand in 0.1 Pa s: Stokes v = 2.5e-7 * 1600 * 9.81 / 1.8 = 2.18e-3 m/s, Re = 0.011.
        let c = ctx(5e-4, 2600.0, 0.1);
        let v = AllenNewton::speed(&c);
        let stokes = 5e-4f64.powi(2) * 1600.0 * 9.81 / (18.0 * 0.1);
        assert!((v - stokes).abs() <= 1e-15 * stokes, "{v} vs {stokes}");
    }

    #[test]
    fn allen_regime_in_water_by_hand() {
        // d = 1 mm sand in water: Stokes would give 0.87 m/s (Re = 290 > 2), so Allen:
        // 0.153 * 9.81^0.71 * 1e-3^1.14 * 1600^0.71 / (1000^0.29 * 1e-3^0.43), worked by hand:
        // 9.81^0.71 = 5.0592, 1e-3^1.14 = 3.8019e-4, 1600^0.71 = 188.33, 1000^0.29 = 7.4131,
        // 1e-3^0.43 = 0.051286 -> 0.145781 (to the 6 digits carried by hand).
        let v = AllenNewton::speed(&ctx(1e-3, 2600.0, 1e-3));
        assert!((v - 0.145781).abs() < 1e-6, "{v}");
        // Its Reynolds number 1000 * 0.1458 * 1e-3 / 1e-3 = 145.8 is inside Allen's range.
    }

    #[test]
    fn newton_regime_for_gravel() {
        // d = 10 mm gravel in water: Allen gives Re > 500, so Newton 1.74 sqrt(9.81 * 0.01 * 1.6).
        let v = AllenNewton::speed(&ctx(1e-2, 2600.0, 1e-3));
        let newton = 1.74 * (9.81f64 * 1e-2 * 1.6).sqrt();
        assert!((v - newton).abs() <= 1e-12, "{v} vs {newton}");
    }

    #[test]
    fn buoyant_particles_rise() {
        let v = AllenNewton::speed(&ctx(5e-4, 900.0, 0.1));
        assert!(v < 0.0);
    }

    #[test]
    fn keck_by_hand_and_monotone() {
        let k = Keck {};
        let mut out = [0.0; 3];
        k.relative_viscosity(&[0.0, 0.325, 0.65], 0.65, &mut out);
        // C = 0.325 = C_max / 2: [1 + 1.25 * 0.325 / 0.5]^2 = 1.8125^2 = 3.28515625.
        assert_eq!(out[0], 1.0);
        assert!((out[1] - 3.28515625).abs() < 1e-12);
        assert!(out[2].is_infinite());
        let cs: Vec<f64> = (0..100).map(|i| 0.6499 * i as f64 / 99.0).collect();
        let mut mu = vec![0.0; 100];
        k.relative_viscosity(&cs, 0.65, &mut mu);
        assert!(mu.windows(2).all(|p| p[1] > p[0]));
    }

    #[test]
    fn hindrance_exponential() {
        let mut f = [0.0; 2];
        AllenNewton::default().hindrance(&[0.0, 0.1], 0.65, &mut f);
        assert_eq!(f[0], 1.0);
        assert!((f[1] - (-0.59f64).exp()).abs() < 1e-15);
    }
}
