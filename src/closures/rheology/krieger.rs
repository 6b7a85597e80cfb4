use super::Rheology;

/// mu_m / mu = (1 - C/C_max)^(-exponent) for every cell: +inf at and beyond C_max (never NaN),
/// exactly 1 in clear fluid. exp(-exponent ln x) with the branch-free `ln` and `exp` below, so
/// the loop vectorises (libm's `pow` is a call per cell); the rare exponent outside +-700 (a
/// huge user exponent) is redone with `powf` in a second pass.
fn power_law(c: &[f64], cmax: f64, exponent: f64, out: &mut [f64]) {
    let p = -exponent;
    let mut rare = false;
    // By blocks of eight: a block of clear fluid (most of the channel early in a run) is written
    // as ones without evaluating the power.
    for (o, c) in out.chunks_mut(8).zip(c.chunks(8)) {
        if c.iter().fold(true, |z, c| z & (*c == 0.0)) {
            o.fill(1.0);
            continue;
        }
        for (o, &c) in o.iter_mut().zip(c) {
            let x = (1.0 - c / cmax).max(0.0);
            let y = p * ln(x);
            // (Clear fluid gives x = 1, ln x = 0 exactly: never flagged.)
            rare |= !(y.abs() <= 700.0) & (x > 0.0);
            let v = if x > 0.0 { exp(y) } else { f64::INFINITY };
            *o = if c == 0.0 { 1.0 } else { v };
        }
    }
    if rare {
        for (o, &c) in out.iter_mut().zip(c) {
            if c != 0.0 {
                *o = (1.0 - c / cmax).max(0.0).powf(p);
            }
        }
    }
}

// The constants below are fdlibm's, with its published digits (more than an f64 holds).
/// ln 2 split so that k LN2_HI is exact for |k| < 2^20 (fdlibm).
#[allow(clippy::excessive_precision)]
const LN2_HI: f64 = 6.931_471_803_691_238_164_90e-1;
#[allow(clippy::excessive_precision)]
const LN2_LO: f64 = 1.908_214_929_270_587_700_02e-10;

/// ln x for finite x > 0 (normal), branch-free: fdlibm's e_log.c (x = 2^k m with m in
/// [sqrt(1/2), sqrt(2)), ln m = 2 atanh(f / (2 + f)) with f = m - 1, a degree-14 odd polynomial;
/// error below 1 ulp). Garbage, never UB, for other x (callers select those out).
#[inline(always)]
#[allow(clippy::excessive_precision)]
fn ln(x: f64) -> f64 {
    const LG: [f64; 7] = [
        6.666_666_666_666_735_130e-1,
        3.999_999_999_940_941_908e-1,
        2.857_142_874_366_239_149e-1,
        2.222_219_843_214_978_396e-1,
        1.818_357_216_161_805_012e-1,
        1.531_383_769_920_937_332e-1,
        1.479_819_860_511_658_591e-1,
    ];
    // Move the exponent so that m lands in [sqrt(1/2), sqrt(2)) (0x3fe6a09e: the high word of
    // sqrt(1/2)).
    let u = x.to_bits().wrapping_add((0x3ff0_0000 - 0x3fe6_a09e) << 32);
    // k + 1023 into a double by the 2^52 trick (AVX2 has no vector i64 -> f64 conversion).
    let dk = f64::from_bits(0x4330_0000_0000_0000 | (u >> 52)) - (4_503_599_627_370_496.0 + 1023.0);
    let m = f64::from_bits((u & 0x000f_ffff_ffff_ffff).wrapping_add(0x3fe6_a09e << 32));
    let f = m - 1.0;
    let hfsq = 0.5 * f * f;
    let s = f / (2.0 + f);
    let z = s * s;
    let w = z * z;
    let t1 = w * (LG[1] + w * (LG[3] + w * LG[5]));
    let t2 = z * (LG[0] + w * (LG[2] + w * (LG[4] + w * LG[6])));
    s * (hfsq + (t2 + t1)) + dk * LN2_LO - hfsq + f + dk * LN2_HI
}

/// e^y for |y| <= 700, branch-free: fdlibm's e_exp.c (y = k ln 2 + r, |r| <= ln 2 / 2, a
/// rational approximation of e^r; error below 1 ulp). Garbage, never UB, outside that range.
#[inline(always)]
#[allow(clippy::excessive_precision)]
fn exp(y: f64) -> f64 {
    // fdlibm's invln2, 1.44269504088896338700: the same f64.
    const INV_LN2: f64 = std::f64::consts::LOG2_E;
    const P: [f64; 5] = [
        1.666_666_666_666_660_190_37e-1,
        -2.777_777_777_701_559_338_42e-3,
        6.613_756_321_437_934_361_17e-5,
        -1.653_390_220_546_525_153_90e-6,
        4.138_136_797_057_238_460_39e-8,
    ];
    // k = round(y / ln 2) by adding 1.5 * 2^52: the sum's low bits then hold k + 2^51.
    const MAGIC: f64 = 6_755_399_441_055_744.0;
    let t = y * INV_LN2 + MAGIC;
    let k = t - MAGIC;
    let hi = y - k * LN2_HI;
    let lo = k * LN2_LO;
    let r = hi - lo;
    let r2 = r * r;
    let c = r - r2 * (P[0] + r2 * (P[1] + r2 * (P[2] + r2 * (P[3] + r2 * P[4]))));
    let e = 1.0 - ((lo - (r * c) / (2.0 - c)) - hi);
    // 2^k: k + 1023 in the exponent field.
    let scale = f64::from_bits(t.to_bits().wrapping_sub(0x4338_0000_0000_0000 - 1023) << 52);
    e * scale
}

/// Krieger-Dougherty (docs/model.md "Equations"): mu_m / mu = (1 - C/C_max)^(-beta); the paper
/// uses beta = 1.89.
#[crate::params]
#[derive(Debug, Clone)]
pub struct Krieger {
    /// beta: exponent (Krieger's \[eta\] C_max); 1.89 in the paper.
    #[param(default = 1.89, unit = "-", above = 0.0)]
    pub exponent: f64,
}

#[crate::closure(
    tag = "krieger",
    summary = "mu_m / mu = (1 - C/C_max)^(-beta) (Krieger-Dougherty; paper beta = 1.89)"
)]
impl Rheology for Krieger {
    fn relative_viscosity(&self, c: &[f64], cmax: f64, out: &mut [f64]) {
        power_law(c, cmax, self.exponent, out);
    }
}

/// Maron-Pierce: mu_m / mu = (1 - C/C_max)^(-2).
#[crate::params]
#[derive(Debug, Clone)]
pub struct MaronPierce {}

#[crate::closure(
    tag = "maron_pierce",
    summary = "mu_m / mu = (1 - C/C_max)^(-2) (Maron-Pierce)"
)]
impl Rheology for MaronPierce {
    fn relative_viscosity(&self, c: &[f64], cmax: f64, out: &mut [f64]) {
        power_law(c, cmax, 2.0, out);
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// ln and exp each err by under 1 ulp (fdlibm's bounds), and exp(p ln x) turns ln's absolute
    /// error into a relative error of |p| |ln x| ulp, so the power is within (|y| + 2) ulp of
    /// libm's, y = p ln x (and libm's own error is under 1 ulp). Over x from 1e-16 to 1 and
    /// exponents 0.5 to 7.
    #[test]
    fn power_law_matches_libm_pow() {
        let cmax = 0.65;
        let c: Vec<f64> = (0..20_000)
            .map(|i| {
                let x = 10f64.powf(-16.0 * (i as f64 / 19_999.0).sqrt());
                (1.0 - x) * cmax
            })
            .collect();
        let mut out = vec![0.0; c.len()];
        for beta in [0.5, 1.89, 2.0, 2.5, 7.0] {
            power_law(&c, cmax, beta, &mut out);
            for (&c, &o) in c.iter().zip(&out) {
                let x = (1.0 - c / cmax).max(0.0);
                let want = x.powf(-beta);
                let y = beta * x.ln();
                let bound = (y.abs() + 2.0) * f64::EPSILON;
                assert!(
                    ((o - want) / want).abs() <= bound,
                    "beta {beta}, x {x:e}: {o:e} against {want:e}"
                );
            }
        }
    }

    /// Clear fluid gives exactly 1, C >= C_max gives +inf (never NaN), an exponent whose power
    /// overflows falls back to libm (inf, not garbage), and (1/2)^-2 is 4 within (|y| + 2) ulp.
    #[test]
    fn power_law_edge_cases() {
        let c = [0.0, 0.65, 0.7, 1e-300, 0.6499999];
        let mut out = [0.0; 5];
        power_law(&c, 0.65, 1.89, &mut out);
        assert_eq!(out[0], 1.0);
        assert_eq!(out[1], f64::INFINITY);
        assert_eq!(out[2], f64::INFINITY);
        assert_eq!(out[3], 1.0);
        assert!(out[4].is_finite() && out[4] > 1e10);
        power_law(&c, 0.65, 500.0, &mut out);
        assert_eq!(out[4], f64::INFINITY);
        assert_eq!(out[0], 1.0);
        // A block of eight clear cells is skipped; the partial block after it is not.
        let mut c = vec![0.0; 11];
        c[9] = 0.325;
        let mut out = vec![f64::NAN; 11];
        power_law(&c, 0.65, 2.0, &mut out);
        let bound = (2.0 * 2f64.ln() + 2.0) * f64::EPSILON;
        for (k, o) in out.iter().enumerate() {
            let want = if k == 9 { 4.0 } else { 1.0 };
            assert!((o - want).abs() <= bound * want, "cell {k}: {o}");
        }
    }
}
