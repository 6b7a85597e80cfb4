use super::LeakOff;

/// Carter leak-off (docs/model.md "Leak-off"): v_l = c_L / sqrt(t - t_exposure) through each
/// wall for t > t_exposure, else 0; the volume leaked per unit area by t is 2 c_L
/// sqrt(t - t_exposure).
#[crate::params]
#[derive(Debug, Clone)]
pub struct Carter {
    /// c_L: Carter leak-off coefficient; field values are 1e-6-1e-3, and at the upper bound 1
    /// a 5 mm aperture leaks off in 6e-6 s.
    #[param(default = 1e-5, unit = "m/s^0.5", min = 0.0, max = 1.0)]
    pub coefficient: f64,
}

#[crate::closure(tag = "carter", summary = "v_l = c_L / sqrt(t - t_exposure) (Carter)")]
impl LeakOff for Carter {
    fn velocity(&self, t: f64, dt: f64, exposure: &[f64], out: &mut [f64]) {
        // The leaked volume per unit area, 2 c_L sqrt(t - t_exposure), over the interval.
        for (o, &te) in out.iter_mut().zip(exposure) {
            let (a, b) = ((t - te).max(0.0), (t + dt - te).max(0.0));
            *o = 2.0 * self.coefficient * (b.sqrt() - a.sqrt()) / dt;
        }
    }
}
