use super::{Erosion, ErosionContext};

/// Shields criterion with van Rijn's pick-up function (van Rijn, "Sediment pick-up functions",
/// J. Hydraul. Eng. 110 (1984) 1494-1502; docs/model.md "Erosion"): with the Shields number
/// theta = tau / ((rho_p - rho) g d), nothing erodes while theta <= theta_c; above,
/// E = a D*^0.3 T^1.5 sqrt((s - 1) g d) [m/s], with T = (theta - theta_c) / theta_c,
/// s = rho_p / rho and the particle parameter D* = d ((s - 1) g / nu^2)^(1/3).
#[crate::params]
#[derive(Debug, Clone)]
pub struct Shields {
    /// theta_c: critical Shields number for the onset of motion; 0.047 (Meyer-Peter and
    /// Muller 1948) for sand.
    #[param(default = 0.047, unit = "-", above = 0.0)]
    pub critical_shields: f64,
    /// a: coefficient of the pick-up function; 0.00033 (van Rijn 1984).
    #[param(default = 0.00033, unit = "-", min = 0.0)]
    pub coefficient: f64,
}

#[crate::closure(
    tag = "shields",
    summary = "E = a D*^0.3 T^1.5 sqrt((s-1) g d), T = theta/theta_c - 1, theta = tau / ((rho_p - rho) g d) (Shields; van Rijn 1984)"
)]
impl Erosion for Shields {
    fn pickup(&self, ctx: &ErosionContext, tau: &[f64], out: &mut [f64]) {
        let s = ctx.particle_density / ctx.fluid_density;
        let (g, d) = (ctx.gravity, ctx.diameter);
        let nu = ctx.fluid_viscosity / ctx.fluid_density;
        let heavy = (s - 1.0) * g;
        if heavy <= 0.0 {
            // Neutral or buoyant particles do not form a bed to erode.
            out.fill(0.0);
            return;
        }
        let dstar = d * (heavy / (nu * nu)).cbrt();
        let scale = self.coefficient * dstar.powf(0.3) * (heavy * d).sqrt();
        let stress_scale = (ctx.particle_density - ctx.fluid_density) * g * d;
        for (e, t) in out.iter_mut().zip(tau) {
            let excess = t / stress_scale / self.critical_shields - 1.0;
            *e = if excess > 0.0 {
                scale * excess.powf(1.5)
            } else {
                0.0
            };
        }
    }
}
