//! Tests of the transport and its bound.

use super::*;
use crate::closures::settling::{SettlingLaw, Stokes};

/// A deterministic pseudo-random sequence in [0, 1).
fn lcg(seed: &mut u64) -> f64 {
    *seed = seed
        .wrapping_mul(6364136223846793005)
        .wrapping_add(1442695040888963407);
    (*seed >> 11) as f64 / (1u64 << 53) as f64
}

/// C in [0, 0.6) where `on(i, j)`, 0 elsewhere.
fn field(g: &Grid, on: &dyn Fn(usize, usize) -> bool, seed: &mut u64) -> Vec<f64> {
    (0..g.cells())
        .map(|k| {
            if on(k % g.nx, k / g.nx) {
                0.6 * lcg(seed)
            } else {
                0.0
            }
        })
        .collect()
}

/// Stage inputs from fluxes q, optional mobilities b and optional settling (C* = 0.2).
fn inputs<'a>(
    g: &'a Grid,
    limiter: Limiter,
    q: (&'a [f64], &'a [f64]),
    b: Option<(&'a [f64], &'a [f64])>,
    c_in: f64,
    settle: Option<(&'a [f64], &'a dyn SettlingLaw)>,
    cmax: f64,
) -> StageInputs<'a> {
    StageInputs {
        grid: g,
        limiter,
        qx: q.0,
        qy: q.1,
        bx: b.map(|b| b.0),
        by: b.map(|b| b.1),
        c_in,
        settling: settle.map(|(coef, law)| Settling {
            coef,
            cstar: 0.2,
            law,
        }),
        cmax,
        boundary: None,
    }
}

/// The step bound over `bound_reach` keeps every Euler stage of an SSPRK(s,2) step
/// nonnegative at Courant number 1: no stage clips (the stage clamps m to [0, cap], so a
/// negative value would show as mass gained). Widths vary 50-fold and the velocities are
/// random, so clear cells next to particles or the inlet often have the smallest bound;
/// the bound over the start's cells with C != 0 alone (reach d = 0, or the inlet left out)
/// fails this.
#[test]
fn reach_bound_keeps_every_stage_nonnegative() {
    let law = Stokes::default();
    let mut cases = 0;
    for (nx, ny) in [(13, 7), (9, 1), (1, 4), (6, 6)] {
        let g = Grid::new(nx, ny, 0.4);
        let mut seed = 11u64 + nx as u64 * 31 + ny as u64;
        let w: Vec<f64> = (0..g.cells()).map(|_| 0.02 + lcg(&mut seed)).collect();
        let mut qx: Vec<f64> = (0..g.xfaces()).map(|_| lcg(&mut seed) - 0.3).collect();
        let mut qy: Vec<f64> = (0..g.yfaces()).map(|_| lcg(&mut seed) - 0.5).collect();
        // The inlet flux is never negative; walls carry no flux.
        for j in 0..ny {
            qx[j * (nx + 1)] = qx[j * (nx + 1)].abs();
        }
        qy[..nx].fill(0.0);
        qy[ny * nx..].fill(0.0);
        let bx: Vec<f64> = (0..g.xfaces()).map(|_| lcg(&mut seed)).collect();
        let by: Vec<f64> = (0..g.yfaces()).map(|_| lcg(&mut seed)).collect();
        let coef: Vec<f64> = (0..g.yfaces()).map(|_| 0.3 * lcg(&mut seed)).collect();
        let cap = vec![1e12; g.cells()];
        let (bx1, by1) = (vec![1.0; g.xfaces()], vec![1.0; g.yfaces()]);
        let patterns: [&dyn Fn(usize, usize) -> bool; 4] = [
            &|i, j| i == nx / 2 && j == ny / 2,
            &|i, j| i + 1 == nx && j % 2 == 0,
            &|i, j| i <= 2 * j && (i + j) % 3 != 0,
            &|_, _| false,
        ];
        for (pi, on) in patterns.iter().enumerate() {
            let c = field(&g, on, &mut seed);
            for stages in [2, 3, 5] {
                for (bridged, settle, c_in) in
                    [(false, false, 0.3), (true, true, 0.0), (true, false, 0.2)]
                {
                    let (bxs, bys) = if bridged { (&bx, &by) } else { (&bx1, &by1) };
                    let (mut ext, mut reach) = (Vec::new(), Vec::new());
                    bound_reach(&c, &g, stages - 1, c_in > 0.0, &mut ext, &mut reach);
                    for limiter in Limiter::ALL {
                        let h = step_bound(
                            &g,
                            &qx,
                            &qy,
                            bxs,
                            bys,
                            settle.then_some(&coef[..]),
                            &w,
                            &reach,
                            limiter,
                            false,
                        );
                        if !h.is_finite() {
                            // Nothing to move: no particles and no injection.
                            assert!(
                                c_in == 0.0 && c.iter().all(|v| *v == 0.0),
                                "{nx} x {ny} pattern {pi}"
                            );
                            continue;
                        }
                        let inp = inputs(
                            &g,
                            limiter,
                            (&qx, &qy),
                            bridged.then_some((&bx, &by)),
                            c_in,
                            settle.then_some((&coef, &law as &dyn SettlingLaw)),
                            1e12,
                        );
                        let mut t = Transport::new(&g);
                        let mut y: Vec<f64> = c.iter().zip(&w).map(|(c, w)| c * w).collect();
                        let mut out = vec![0.0; g.cells()];
                        for i in 0..stages {
                            let cy: Vec<f64> = y.iter().zip(&w).map(|(m, w)| m / w).collect();
                            t.fluxes(&inp, &cy);
                            let unknown = &mut vec![nx; ny];
                            let (inl, outl) =
                                t.stage(&g, &y, &cap, h, &mut out, unknown, None).unwrap();
                            let before: f64 = y.iter().sum();
                            let after: f64 = out.iter().sum();
                            let moved = h / g.area() * (inl - outl);
                            let scale = before + h / g.area() * (inl.abs() + outl.abs());
                            assert!(
                                (after - before - moved).abs() <= 1e-12 * scale,
                                "{nx} x {ny}, pattern {pi}, {stages} stages, stage {i}, \
                                 {limiter:?}, bridged {bridged}, settling {settle}, c_in \
                                 {c_in}: mass {after} against {}",
                                before + moved
                            );
                            std::mem::swap(&mut y, &mut out);
                        }
                        cases += 1;
                    }
                }
            }
        }
    }
    assert!(cases >= 600, "{cases}");
}

/// The limiter's face factor is attained: on the profile C = 0, 1, r along a uniform 1D
/// flow, with r large enough for the limiter's steepest slope, the middle cell empties at
/// exactly the step bound and one part in 1e6 more drives it negative (clipped: mass
/// appears). Van Leer's phi only tends to 2, so there the bound holds with room.
#[test]
fn face_factor_is_attained() {
    let g = Grid::new(3, 1, 1.0);
    let (qx, qy) = (vec![1.0; g.xfaces()], vec![0.0; g.yfaces()]);
    let (bx, by) = (vec![1.0; g.xfaces()], vec![1.0; g.yfaces()]);
    let w = vec![1.0; 3];
    let cap = vec![1e12; 3];
    let reach = [(0, 3)];
    for (limiter, r) in [
        (Limiter::Upwind, 1.0),
        (Limiter::Minmod, 2.0),
        (Limiter::Superbee, 3.0),
        (Limiter::Mc, 4.0),
        (Limiter::VanLeer, 1e3),
    ] {
        let c = [0.0, 1.0, r];
        let h = step_bound(&g, &qx, &qy, &bx, &by, None, &w, &reach, limiter, false);
        assert_eq!(h, g.area() / limiter.face_factor(), "{limiter:?}");
        let inp = inputs(&g, limiter, (&qx, &qy), None, 0.0, None, 1e12);
        let mut t = Transport::new(&g);
        let mut out = vec![0.0; 3];
        let middle = |t: &mut Transport, dt: f64, out: &mut Vec<f64>| {
            t.fluxes(&inp, &c);
            let (inl, outl) = t.stage(&g, &c, &cap, dt, out, &mut [3], None).unwrap();
            let before: f64 = c.iter().sum();
            let after: f64 = out.iter().sum();
            (out[1], after - before - dt / g.area() * (inl - outl))
        };
        let (m, gained) = middle(&mut t, h, &mut out);
        if limiter == Limiter::VanLeer {
            // Face value 1 + 1e3 / 1001 < 2: the bound is not reached.
            assert!(m > 1e-4, "{m}");
        } else {
            assert!(m.abs() <= 1e-15, "{limiter:?}: {m}");
            assert!(gained.abs() <= 1e-15, "{limiter:?}: {gained}");
            let (m, gained) = middle(&mut t, h * (1.0 + 1e-6), &mut out);
            assert_eq!(m, 0.0, "{limiter:?}");
            assert!(gained > 1e-7, "{limiter:?}: {gained}");
        }
    }
}

/// The blocked scan finds the same range as a cell-by-cell one, for rows of 0-40 cells
/// (blocks of 8, partial last blocks) with nonzero cells anywhere, NaN counting as nonzero.
#[test]
fn nonzero_range_matches_a_plain_scan() {
    let plain = |row: &[f64]| match row.iter().position(|v| *v != 0.0) {
        Some(a) => (a, row.iter().rposition(|v| *v != 0.0).unwrap() + 1),
        None => (0, 0),
    };
    let mut seed = 7u64;
    for n in 0..=40 {
        for _ in 0..200 {
            let mut row = vec![0.0; n];
            for v in row.iter_mut() {
                let u = lcg(&mut seed);
                *v = if u < 0.1 {
                    u
                } else if u < 0.11 {
                    f64::NAN
                } else {
                    0.0
                };
            }
            assert_eq!(nonzero_range(&row), plain(&row), "{row:?}");
        }
        // Single nonzero cells at every position.
        for k in 0..n {
            let mut row = vec![0.0; n];
            row[k] = 1.0;
            assert_eq!(nonzero_range(&row), (k, k + 1), "n = {n}, k = {k}");
        }
    }
}

/// Skipping clear fluid changes nothing: fluxes and both stages equal those with every face
/// computed, for fields with clear rows, isolated cells, particles at the inlet and at the
/// outlet, with and without bridging and settling, for every limiter, after a field with
/// particles everywhere has filled the buffers.
#[test]
fn clear_fluid_skipping_is_exact() {
    let law = Stokes::default();
    for (nx, ny) in [(13, 7), (1, 4), (2, 3), (9, 1)] {
        let g = Grid::new(nx, ny, 0.4);
        let mut seed = 7u64 + nx as u64;
        let qx: Vec<f64> = (0..g.xfaces()).map(|_| lcg(&mut seed) - 0.3).collect();
        let qy: Vec<f64> = (0..g.yfaces()).map(|_| lcg(&mut seed) - 0.5).collect();
        let bx: Vec<f64> = (0..g.xfaces())
            .map(|_| (lcg(&mut seed) > 0.2) as u8 as f64)
            .collect();
        let by: Vec<f64> = (0..g.yfaces())
            .map(|_| (lcg(&mut seed) > 0.2) as u8 as f64)
            .collect();
        let coef: Vec<f64> = (0..g.yfaces()).map(|_| 0.3 * lcg(&mut seed)).collect();
        let cap = vec![0.65; g.cells()];
        let dense: Vec<f64> = (0..g.cells()).map(|_| 0.6 * lcg(&mut seed)).collect();
        let patterns: Vec<Box<dyn Fn(usize, usize) -> bool>> = vec![
            Box::new(|_, _| false),
            Box::new(|i, j| i == nx / 2 && j == ny / 2),
            Box::new(|i, _| i == 0),
            Box::new(|i, j| i + 1 == nx && j % 2 == 0),
            Box::new(|i, j| (i * 7 + j * 3) % 5 == 0),
            Box::new(|i, j| i < 3 && j > 0),
            // Ranges that widen and narrow from row to row.
            Box::new(|i, j| i <= 2 * j),
            Box::new(|i, j| 2 * i + 3 * j >= nx && i < nx - j),
            Box::new(|_, _| true),
        ];
        for (pi, on) in patterns.iter().enumerate() {
            let c = field(&g, on, &mut seed);
            let m: Vec<f64> = c.clone();
            for limiter in Limiter::ALL {
                for (bridged, settle, c_in) in [
                    (false, false, 0.3),
                    (true, false, 0.0),
                    (true, true, 0.2),
                    (false, true, 0.0),
                ] {
                    let inp = inputs(
                        &g,
                        limiter,
                        (&qx, &qy),
                        bridged.then_some((&bx, &by)),
                        c_in,
                        settle.then_some((&coef, &law as &dyn SettlingLaw)),
                        0.65,
                    );
                    let run = |skip: bool| {
                        let mut t = Transport::new(&g);
                        t.skip_clear = skip;
                        // A field with particles everywhere first: what its fluxes leave
                        // in the buffers must not survive where c is clear.
                        // The same for the stage's output: a stale buffer (of unknown
                        // content) first, then the dense field's stage, whose row tails
                        // must be zeroed where c is clear.
                        let mut out = vec![9.0; g.cells()];
                        let mut zero = vec![nx; ny];
                        t.fluxes(&inp, &dense);
                        t.stage(&g, &dense, &cap, 0.01, &mut out, &mut zero, None)
                            .unwrap();
                        t.fluxes(&inp, &dense);
                        t.fluxes(&inp, &c);
                        let (fx, fy) = (t.fx.clone(), t.fy.clone());
                        let io = t
                            .stage(&g, &m, &cap, 0.01, &mut out, &mut zero, None)
                            .unwrap();
                        (fx, fy, out, io)
                    };
                    let (a, b) = (run(true), run(false));
                    let case = format!(
                        "{nx} x {ny}, pattern {pi}, {limiter:?}, bridged {bridged}, settling {settle}"
                    );
                    assert_eq!(a.0, b.0, "x fluxes, {case}");
                    assert_eq!(a.1, b.1, "y fluxes, {case}");
                    assert_eq!(a.2, b.2, "stage, {case}");
                    assert_eq!(a.3, b.3, "inlet and outlet, {case}");
                }
            }
        }
    }
}
