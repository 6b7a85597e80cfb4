//! Contact mechanics of a three-sphere bridge across a slot (paper Section 2, with the
//! corrections of docs/model.md "Contact mechanics"): geometry, Hertz load, wall friction, push-through and crushing,
//! and the domain of bridge existence in the (W/d, V) plane. All functions are pure; angles are in
//! radians, lengths in metres, forces in newtons, velocities in m/s.
//!
//! Notation: theta0 is the initial angle between the line of centres and the cross-slot
//! direction; theta decreases as the central sphere is pushed by w; x = u / 2R is the relative
//! approach, cos theta = cos theta0 / (1 - x). G is the SHEAR modulus.

use serde::{Deserialize, Serialize};

crate::choice! {
    /// Which equations to use (docs/model.md "Contact mechanics").
    #[derive(Default)]
    pub enum Mode {
        /// The paper's Eq 8 friction, the corrected Eq 9, the printed 4G of the close packing,
        /// and the printed quadratic fit F_cr ~ (B/A)(w_max/d - W/d)^2 (reproduces b_fl = 2.94).
        #[default]
        Paper = "paper",
        /// Coulomb wall friction, exact theta_cr, 8G for the four-contact close packing, and
        /// the exact inversion of F_cr.
        Consistent = "consistent",
    }
}

crate::choice! {
    /// Arrangement of the bridge.
    #[derive(Default)]
    pub enum PackingType {
        /// Three spheres in the plane of the slot (two contacts).
        #[default]
        Loose = "loose",
        /// Close packing with orientation angle beta (four contacts).
        Close = "close",
    }
}

/// Parameters of a bridge. Defaults: the paper's Fig 7 set.
#[derive(Debug, Clone, Copy, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct BridgeParams {
    /// alpha: inter-particle friction coefficient [-].
    pub alpha: f64,
    /// alpha_w: particle-wall friction coefficient [-].
    pub alpha_w: f64,
    /// G: shear modulus of the particles \[Pa\].
    pub shear_modulus: f64,
    /// nu: Poisson's ratio [-].
    pub poisson: f64,
    /// R: particle radius \[m\].
    pub radius: f64,
    /// sigma_fr: crushing stress \[Pa\].
    pub crushing_stress: f64,
    /// mu: viscosity of the Stokes drag V = P / (6 pi mu R) [Pa s].
    pub viscosity: f64,
    /// Loose or close packing.
    pub packing: PackingType,
    /// beta: orientation angle of the close packing \[rad\].
    pub beta: f64,
    /// Paper or consistent equations.
    pub mode: Mode,
}

impl Default for BridgeParams {
    fn default() -> Self {
        Self::fig7(0.2)
    }
}

impl BridgeParams {
    /// The paper's Fig 7 set: alpha_w = 0.6, R = 5e-4, G = 1e9, nu = 0.25, sigma_fr = 5e7,
    /// mu = 2.2e3.
    pub fn fig7(alpha: f64) -> Self {
        Self {
            alpha,
            alpha_w: 0.6,
            shear_modulus: 1e9,
            poisson: 0.25,
            radius: 5e-4,
            crushing_stress: 5e7,
            viscosity: 2.2e3,
            packing: PackingType::Loose,
            beta: 0.0,
            mode: Mode::Paper,
        }
    }

    /// The paper's Fig 14 set: close packing, alpha_w = 0.5, G = 2e9, nu = 0.3, sigma_fr = 1e7.
    pub fn fig14(alpha: f64, beta_deg: f64) -> Self {
        Self {
            alpha,
            alpha_w: 0.5,
            shear_modulus: 2e9,
            poisson: 0.3,
            radius: 5e-4,
            crushing_stress: 1e7,
            viscosity: 2.2e3,
            packing: PackingType::Close,
            beta: beta_deg.to_radians(),
            mode: Mode::Paper,
        }
    }

    fn cos_beta(&self) -> f64 {
        match self.packing {
            PackingType::Loose => 1.0,
            PackingType::Close => self.beta.cos(),
        }
    }

    /// Force scale: P = F * 16 G R^2 / (3 (1 - nu)) \[N\].
    pub fn force_scale(&self) -> f64 {
        16.0 * self.shear_modulus * self.radius * self.radius / (3.0 * (1.0 - self.poisson))
    }

    /// P / (force_scale x^(3/2) (sin theta + alpha cos theta)): 1 for the loose packing (two
    /// contacts) and the close packing with the paper's printed 4G; 2 for the close packing with
    /// the consistent 8G (four contacts). The corrected model writes the same as F = P 3(1-nu)/(16 G R^2) / 2.
    fn load_factor(&self) -> f64 {
        match (self.packing, self.mode) {
            (PackingType::Close, Mode::Consistent) => 2.0,
            _ => 1.0,
        }
    }

    /// cos theta0 of an aperture W/d (loose: W/d = 1 + 2 cos theta0; close: 1 + 2 cos theta0
    /// cos beta), or None outside the geometric range.
    pub fn cos_theta0(&self, w_over_d: f64) -> Option<f64> {
        let c = (w_over_d - 1.0) / (2.0 * self.cos_beta());
        // Round-off at the window's upper edge 1 + 2 cos beta must not drop the edge itself.
        let c = if c > 1.0 && c <= 1.0 + 1e-12 { 1.0 } else { c };
        (c.is_finite() && (0.0..=1.0).contains(&c)).then_some(c)
    }

    /// Wall-friction margin D(theta): the side spheres hold while D > 0.
    pub fn friction_margin(&self, theta: f64) -> f64 {
        let (s, c) = theta.sin_cos();
        let (a, aw, cb) = (self.alpha, self.alpha_w, self.cos_beta());
        match (self.packing, self.mode) {
            (PackingType::Loose, Mode::Paper) => aw / (c + 2.0 * aw * s) - (s + a * c),
            (PackingType::Loose, Mode::Consistent) => aw / (c + aw * s) - (s + a * c),
            (PackingType::Close, _) => aw * cb / (c + aw * s * cb) - (a * c + s),
        }
    }

    /// theta_max from the closed form (None where there is no window: D(0) <= 0).
    pub fn theta_max_closed_form(&self) -> Option<f64> {
        let (a, aw, cb) = (self.alpha, self.alpha_w, self.cos_beta());
        match (self.packing, self.mode) {
            (PackingType::Loose, Mode::Paper) => {
                if aw <= a {
                    return None;
                }
                let q = (1.0 + a * a) * (1.0 + 4.0 * aw * aw);
                let big_a = -(q + a * (a - 2.0 * aw)) / (2.0 * q);
                let big_b = (aw - a) * (aw - a) / q;
                let s2 = -big_a - (big_a * big_a - big_b).sqrt();
                (s2 >= 0.0).then(|| s2.sqrt().asin())
            }
            (PackingType::Loose, Mode::Consistent) => (aw > a).then(|| aw.atan() - a.atan()),
            (PackingType::Close, _) => (aw * cb > a).then(|| (aw * cb).atan() - a.atan()),
        }
    }

    /// theta_max by bracketed root finding of D = 0 on [0, pi/2].
    pub fn theta_max(&self) -> Option<f64> {
        if self.friction_margin(0.0) <= 0.0 {
            return None;
        }
        bisect(
            |t| self.friction_margin(t),
            0.0,
            std::f64::consts::FRAC_PI_2 - 1e-12,
        )
    }

    /// The W/d window where a bridge can form: [1 + 2 cos theta_max cos beta, 1 + 2 cos beta].
    pub fn window(&self) -> Option<(f64, f64)> {
        let tm = self.theta_max()?;
        let cb = self.cos_beta();
        Some((1.0 + 2.0 * tm.cos() * cb, 1.0 + 2.0 * cb))
    }

    /// Nondimensional load F(theta) = x^(3/2) (sin theta + alpha cos theta) (times the close
    /// packing's factor), x = 1 - cos theta0 / cos theta.
    pub fn load(&self, cos_theta0: f64, theta: f64) -> f64 {
        let x = (1.0 - cos_theta0 / theta.cos()).max(0.0);
        self.load_factor() * x.powf(1.5) * (theta.sin() + self.alpha * theta.cos())
    }

    /// Exact push-through angle: the root in (0, theta0) of dP/dtheta = 0 (0 when theta0 = 0),
    /// 2 cos t (cos t - c0)(cos t - alpha sin t) = 3 c0 sin t (sin t + alpha cos t).
    pub fn theta_cr(&self, cos_theta0: f64) -> Option<f64> {
        let c0 = cos_theta0;
        let t0 = c0.clamp(-1.0, 1.0).acos();
        if t0 <= 0.0 {
            // theta0 = 0 (W/d at the window's upper edge): no arch, push-through at once.
            return Some(0.0);
        }
        let a = self.alpha;
        let g = |t: f64| {
            let (s, c) = t.sin_cos();
            2.0 * c * (c - c0) * (c - a * s) - 3.0 * c0 * s * (s + a * c)
        };
        bisect(g, 0.0, t0)
    }

    /// The paper's Eq 11 approximation of theta_cr (inaccurate; for comparison).
    pub fn theta_cr_eq11(&self, c0: f64) -> f64 {
        let k = self.alpha * (2.0 + c0) / (6.0 * c0);
        -k + (k * k + 2.0 * (1.0 - c0) / (3.0 * c0)).sqrt()
    }

    /// The consistent small-angle approximation: (1 + 3c0) t^2 + alpha (2 + c0) t - 2 (1 - c0) = 0.
    pub fn theta_cr_small_angle(&self, c0: f64) -> f64 {
        let (qa, qb, qc) = (1.0 + 3.0 * c0, self.alpha * (2.0 + c0), -2.0 * (1.0 - c0));
        (-qb + (qb * qb - 4.0 * qa * qc).sqrt()) / (2.0 * qa)
    }

    /// Crushing: relative approach x_fr at which the mean contact stress
    /// sigma = [8G / (3 pi (1 - nu))] sqrt(x) / (2 - x) reaches sigma_fr.
    pub fn x_fr(&self) -> f64 {
        let m = 8.0 * self.shear_modulus
            / (3.0 * std::f64::consts::PI * (1.0 - self.poisson) * self.crushing_stress);
        let h = (m * m + 4.0) / 2.0;
        h - (h * h - 4.0).sqrt()
    }

    /// Upper edge of the bridge's existence at an aperture: the nondimensional F_cr of
    /// push-through, the crushing F_fr where crushing comes first (theta_fr >= theta_cr), and
    /// which one governs.
    pub fn limits(&self, w_over_d: f64) -> Option<Limits> {
        let c0 = self.cos_theta0(w_over_d)?;
        let t_cr = self.theta_cr(c0)?;
        let f_cr = self.load(c0, t_cr);
        let xfr = self.x_fr();
        let cos_fr = c0 / (1.0 - xfr);
        let crush = (cos_fr <= 1.0)
            .then(|| cos_fr.acos())
            .filter(|&t_fr| t_fr >= t_cr)
            .map(|t_fr| (t_fr, self.load(c0, t_fr)));
        Some(Limits {
            theta_cr: t_cr,
            f_cr,
            crushing: crush,
        })
    }

    /// Stokes-drag velocity of a nondimensional load: V = F * force_scale / (6 pi mu R).
    pub fn velocity_of(&self, f: f64) -> f64 {
        f * self.force_scale() / (6.0 * std::f64::consts::PI * self.viscosity * self.radius)
    }

    /// Nondimensional load of the drag at speed v: F = 6 pi mu R v / force_scale (the units of
    /// [`Self::load`]).
    pub fn load_of_speed(&self, v: f64) -> f64 {
        6.0 * std::f64::consts::PI * self.viscosity * self.radius * v / self.force_scale()
    }

    /// F_cr of push-through alone at W/d (0 outside the geometric range).
    pub fn f_cr(&self, w_over_d: f64) -> f64 {
        self.cos_theta0(w_over_d)
            .and_then(|c0| self.theta_cr(c0).map(|t| self.load(c0, t)))
            .unwrap_or(0.0)
    }

    /// b_fl = w_fl / d: the widest aperture whose bridge withstands the drag F_fl. Paper mode:
    /// w_max/d - sqrt(F_fl A / B) with the printed A = 0.076, B = 2.5e-3; consistent mode: the
    /// exact root of F_cr(W/d) = F_fl in the window (its lower edge if no arch holds).
    pub fn b_fl(&self, f_fl: f64) -> Option<f64> {
        let (wmin, wmax) = self.window()?;
        match self.mode {
            Mode::Paper => Some((wmax - (f_fl * PAPER_FIT_A / PAPER_FIT_B).sqrt()).max(1.0)),
            Mode::Consistent => {
                if f_fl <= 0.0 {
                    return Some(wmax);
                }
                if self.f_cr(wmin) <= f_fl {
                    return Some(wmin);
                }
                bisect(|r| self.f_cr(r) - f_fl, wmin, wmax)
            }
        }
    }

    /// The domain of existence sampled at `n` apertures across the window: (W/d, V_cr, V_fr if
    /// crushing governs there, V_up).
    pub fn domain(&self, n: usize) -> Vec<DomainPoint> {
        let Some((lo, hi)) = self.window() else {
            return Vec::new();
        };
        (0..n)
            .filter_map(|k| {
                let r = lo + (hi - lo) * k as f64 / (n - 1).max(1) as f64;
                let l = self.limits(r)?;
                let v_cr = self.velocity_of(l.f_cr);
                let v_fr = l.crushing.map(|(_, f)| self.velocity_of(f));
                Some(DomainPoint {
                    w_over_d: r,
                    v_cr,
                    v_fr,
                    v_up: v_fr.unwrap_or(v_cr),
                })
            })
            .collect()
    }
}

/// The paper's printed fit constants for alpha = 0.2, alpha_w = 0.6 (F_cr ~ (B/A) Delta^2).
pub const PAPER_FIT_A: f64 = 0.076;
/// See [`PAPER_FIT_A`].
pub const PAPER_FIT_B: f64 = 2.5e-3;

/// C_fl = pi / (2 b_fl (1 + sin(arccos((b_fl - 1)/2)))) (paper, "Preparations").
pub fn c_fl(b_fl: f64) -> f64 {
    let s = ((b_fl - 1.0) / 2.0).clamp(-1.0, 1.0).acos().sin();
    std::f64::consts::PI / (2.0 * b_fl * (1.0 + s))
}

/// Upper limits of a bridge at one aperture.
#[derive(Debug, Clone, Copy)]
pub struct Limits {
    /// Push-through angle \[rad\].
    pub theta_cr: f64,
    /// Nondimensional push-through load.
    pub f_cr: f64,
    /// (theta_fr, F_fr) where crushing comes before push-through.
    pub crushing: Option<(f64, f64)>,
}

/// One point of the domain of existence.
#[derive(Debug, Clone, Copy, Serialize)]
pub struct DomainPoint {
    /// Aperture over diameter.
    pub w_over_d: f64,
    /// Push-through velocity [m/s].
    pub v_cr: f64,
    /// Crushing velocity where crushing governs [m/s].
    pub v_fr: Option<f64>,
    /// Upper edge of existence [m/s].
    pub v_up: f64,
}

/// Least-squares fit F = k Delta^p through log F = log k + p log Delta (nalgebra SVD); returns
/// (k, p). Used to show how far the paper's quadratic fit is from F_cr.
pub fn fit_power_law(delta: &[f64], f: &[f64]) -> Option<(f64, f64)> {
    let pts: Vec<(f64, f64)> = delta
        .iter()
        .zip(f)
        .filter(|(d, f)| **d > 0.0 && **f > 0.0)
        .map(|(d, f)| (d.ln(), f.ln()))
        .collect();
    if pts.len() < 2 {
        return None;
    }
    let a = nalgebra::DMatrix::from_fn(pts.len(), 2, |i, j| if j == 0 { 1.0 } else { pts[i].0 });
    let b = nalgebra::DVector::from_iterator(pts.len(), pts.iter().map(|p| p.1));
    let sol = a.svd(true, true).solve(&b, 1e-14).ok()?;
    Some((sol[0].exp(), sol[1]))
}

/// Bracketed bisection of a sign change of `f` on [a, b] to 1e-15 relative (None without one).
pub fn bisect(f: impl Fn(f64) -> f64, mut a: f64, mut b: f64) -> Option<f64> {
    let (mut fa, fb) = (f(a), f(b));
    if !(fa.is_finite() && fb.is_finite()) || fa * fb > 0.0 {
        return None;
    }
    if fa == 0.0 {
        return Some(a);
    }
    if fb == 0.0 {
        return Some(b);
    }
    for _ in 0..200 {
        let m = 0.5 * (a + b);
        let fm = f(m);
        if fm == 0.0 || (b - a) <= 1e-15 * m.abs().max(1e-300) {
            return Some(m);
        }
        if (fm > 0.0) == (fa > 0.0) {
            a = m;
            fa = fm;
        } else {
            b = m;
        }
    }
    Some(0.5 * (a + b))
}
