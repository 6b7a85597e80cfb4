//! Immobile particles as their own field, rung 1 of their verification (docs/verification.md
//! "Immobile particles"): prescribed packs in a clean uniform channel, pressure only. A pack's
//! resistance must follow the particle volume it holds and its shape, not the cells it falls on.

mod common;

use proppant::closures::packing::{KozenyCarman, PackingContext};
use proppant::impes::{Immobile, Side, Simulation};
use proppant::scene::Scene;

/// A clean uniform channel (no particles, no gravity) on nx x ny cells, solved directly.
fn channel(nx: usize, ny: usize) -> Scene {
    let text = format!(
        r#"
name = "packs"
[channel]
length = 100.0
height = 20.0
width_scale = 5e-3
[channel.width]
type = "uniform"
[particles]
density = 1000.0
diameter = 1e-3
max_concentration = 0.65
[injection]
duration = 60.0
concentration = 0.0
velocity = 0.025
[bridging]
type = "none"
[grid]
nx = {nx}
ny = {ny}
[linear_solver]
type = "cholesky"
"#
    );
    Scene::from_str_with(&text, &[], std::path::Path::new(".")).unwrap()
}

/// Delta p of the channel with the packs `fill(i, j) -> (phi, side)`.
fn dp(nx: usize, ny: usize, fill: impl Fn(usize, usize) -> (f64, Side)) -> f64 {
    let sc = channel(nx, ny);
    let mut sim = Simulation::new(&sc).unwrap();
    let mut im = Immobile::new(nx * ny);
    for j in 0..ny {
        for i in 0..nx {
            let (phi, side) = fill(i, j);
            im.fraction[j * nx + i] = phi;
            im.side[j * nx + i] = side;
        }
    }
    sim.state.immobile = Some(im);
    sim.solve_pressure().unwrap();
    sim.pressure_drop()
}

/// The packed fraction of the cell [a, a + h] covered by [lo, hi].
fn cover(a: f64, h: f64, lo: f64, hi: f64) -> f64 {
    ((hi.min(a + h) - lo.max(a)) / h).clamp(0.0, 1.0)
}

/// The bridge line of the wall tests, on a face of every mesh.
const BRIDGE: f64 = 0.75;

/// A wall of packs across the whole section, resting against the bridge at x = 0.75 and
/// `len` long upstream of it.
fn wall(nx: usize, ny: usize, len: f64) -> f64 {
    let dx = 1.0 / nx as f64;
    dp(nx, ny, |i, _| {
        (cover(i as f64 * dx, dx, BRIDGE - len, BRIDGE), Side::East)
    })
}

/// A wall's Delta p above the clean channel's is its Darcy resistance, linear in its length for
/// lengths of 0.25 to 4 cells of the coarsest mesh (within 0.5%, the issue's tolerance; measured:
/// round-off, since the series half-cells are exact for a one-dimensional flow), on three meshes,
/// and equal to the value of the finest mesh, on whose faces every wall's front falls. The
/// slope is also the analytic one: the increment over the clean Delta p is
/// len (M_open / M_pack - 1), with M_open = w^3 / 12 and M_pack = w k / w0^2 (Kozeny-Carman).
#[test]
fn a_wall_adds_its_darcy_resistance_wherever_its_front_falls() {
    let (m_open, m_pack) = {
        let k = KozenyCarman {
            kozeny_constant: 180.0,
        }
        .permeability(1e-3, 0.65)
            / (5e-3f64).powi(2);
        (1.0 / 12.0, k)
    };
    for (nx, ny) in [(40, 8), (80, 16), (160, 32)] {
        let clean = dp(nx, ny, |_, _| (0.0, Side::East));
        for l in [0.25, 0.5, 1.0, 1.5, 2.75, 4.0] {
            let len = l / 40.0;
            let got = wall(nx, ny, len);
            let want = clean * (1.0 + len * (m_open / m_pack - 1.0));
            let aligned = wall(160, 32, len);
            eprintln!(
                "{nx} x {ny}, wall {l} cells of 40: dp {got:.6} (analytic {want:.6}, aligned {aligned:.6})"
            );
            assert!(
                (got - want).abs() < 5e-3 * (want - clean),
                "{nx} x {ny}, {l}: {got} against {want}"
            );
            assert!(
                (got - aligned).abs() < 5e-3 * (aligned - clean),
                "{nx} x {ny}, {l}: {got} against the aligned {aligned}"
            );
        }
    }
}

/// The same wall (two cells of the coarsest mesh long) with an open gap of height g above it:
/// Delta p is continuous and falls monotonically as g grows across the rows' boundaries, and
/// converges as the mesh is refined (the differences between successive meshes shrink).
#[test]
fn a_wall_with_a_gap_is_continuous_and_converges() {
    let h = 0.2; // H / L
    let len = 2.0 / 40.0;
    let gaps: Vec<f64> = (0..=24).map(|k| h * (0.2 + 0.025 * k as f64)).collect();
    let run = |nx: usize, ny: usize, g: f64| {
        let (dx, dy) = (1.0 / nx as f64, h / ny as f64);
        dp(nx, ny, |i, j| {
            let x = cover(i as f64 * dx, dx, BRIDGE - len, BRIDGE);
            if x == 0.0 {
                return (0.0, Side::East);
            }
            // The wall is whole in x; in y it fills [0, h - g], resting on the floor.
            (cover(j as f64 * dy, dy, 0.0, h - g), Side::South)
        })
    };
    let meshes = [(40, 8), (80, 16), (160, 32)];
    let table: Vec<Vec<f64>> = meshes
        .iter()
        .map(|&(nx, ny)| gaps.iter().map(|&g| run(nx, ny, g)).collect())
        .collect();
    for (m, row) in meshes.iter().zip(&table) {
        eprintln!("{m:?}: {row:.3?}");
        assert!(
            row.windows(2).all(|w| w[1] < w[0]),
            "{m:?}: not monotone in the gap: {row:?}"
        );
    }
    // Continuity across the rows' boundaries: just below and just above each of the coarse
    // mesh's row faces that the gap crosses, Delta p differs by O(eps).
    for &(nx, ny) in &meshes {
        let dy = h / ny as f64;
        for j in 1..ny {
            let g = h - j as f64 * dy;
            if g < gaps[0] || g > gaps[gaps.len() - 1] {
                continue;
            }
            let (a, b) = (run(nx, ny, g - 1e-9), run(nx, ny, g + 1e-9));
            assert!(
                (a - b).abs() < 1e-6 * a,
                "{nx} x {ny}: a jump at the row face y = {}: {a} {b}",
                h - g
            );
        }
    }
    let diff = |a: &[f64], b: &[f64]| {
        a.iter()
            .zip(b)
            .map(|(x, y)| (x - y).abs() / y)
            .fold(0.0, f64::max)
    };
    let (d1, d2) = (diff(&table[0], &table[1]), diff(&table[1], &table[2]));
    eprintln!("largest relative differences between meshes: {d1:e}, {d2:e}");
    assert!(d2 < 0.7 * d1, "not converging: {d1} then {d2}");
}

/// A bed on the floor, 0.3 of the height, from x = 0.25 to 0.75 (away from the inlet, whose
/// flux is prescribed per row), with the flow along it: it does not seal the flow over it (the
/// two parts conduct in parallel), and Delta p on meshes whose rows cut the bed's top converges
/// to the value of the meshes whose faces hold it.
#[test]
fn a_bed_along_the_flow_converges_to_the_aligned_value() {
    let h = 0.2;
    let top = 0.3 * h;
    let bed = |ny: usize| {
        // nx = 4 ny: the bed's ends fall on faces of every mesh.
        let (nx, dy) = (4 * ny, h / ny as f64);
        let dx = 1.0 / nx as f64;
        dp(nx, ny, |i, j| {
            let x = cover(i as f64 * dx, dx, 0.25, 0.75);
            (x * cover(j as f64 * dy, dy, 0.0, top), Side::South)
        })
    };
    let clean = dp(40, 8, |_, _| (0.0, Side::East));
    // Cut (2.4, 4.8, 9.6 rows of bed) and aligned (3, 6, 12 rows).
    let cut: Vec<f64> = [8, 16, 32].iter().map(|&n| bed(n)).collect();
    let aligned: Vec<f64> = [10, 20, 40].iter().map(|&n| bed(n)).collect();
    eprintln!("clean {clean}, cut {cut:?}, aligned {aligned:?}");
    // Open above the bed: 0.7 of the section open over half the length gives about
    // clean (0.5 + 0.5 / 0.7) = 1.2 clean (plus the contraction at the bed's ends); a bed that
    // sealed its cut row would push the flow through the pack, 1e3 times less conductive.
    assert!(
        cut.iter().all(|d| *d > clean && *d < 1.5 * clean),
        "{cut:?}"
    );
    // The aligned meshes' limit, by Richardson from their observed order.
    let (d1, d2) = (aligned[0] - aligned[1], aligned[1] - aligned[2]);
    let order = (d1 / d2).log2();
    let limit = aligned[2] - d2 / (2f64.powf(order) - 1.0);
    let errs: Vec<f64> = cut.iter().map(|d| (d - limit).abs()).collect();
    let own = (aligned[2] - limit).abs();
    eprintln!(
        "aligned order {order:.2}, limit {limit:.6}; cut meshes' distance to it {errs:?}, the finest aligned mesh's {own:.2e}"
    );
    assert!((0.5..3.0).contains(&order), "aligned order {order}");
    // The cut meshes approach the same limit: the finest as close as twice the aligned meshes'
    // own error there, and closer than the mesh before it.
    assert!(
        errs[2] < 2.0 * own && errs[2] < errs[1],
        "cut meshes against the aligned limit: {errs:?} (aligned: {own:e})"
    );
}

/// Rung 2, the pack grows from the arrested flux in one dimension: the linear-neutral scene
/// (linear channel w = 1 - 0.7 x, C_in = 0.05 for 1830 s, kinematic bridging at w* = 2.5 d) run
/// for 3600 s on nx x 3 cells with `numerics.packs = "immobile"`, against its sharp-front
/// solution. The suspension travels with the fluid (neutral particles, steady flow); injection
/// ends before its head reaches the bridge, so at t the slug lies between the tail x_t, where
/// V(x_t) = t - t_inj (V(x) = x - 0.35 x^2: the channel's volume to x per unit height, inlet
/// flux 1), and the pack's front x_f; the pack, at C_max from x_f to the bridge x_b, holds the
/// injected particles I = C_in t_inj less the slug's: C_max (V(x_b) - V(x_f)) + C_in (V(x_f) -
/// V(x_t)) = I. Delta p = int_0^1 dx / M(x), with M the clean fluid's w^3 / 12, the slug's
/// w^3 / (12 mu_r(C_in)) and the pack's w k / w0^2 (Kozeny-Carman), from the scene's closures.
/// The bridge is the mesh's (the first face where the criterion arrests): its place is the
/// criterion's discretisation, not the pack's. Measured before the field existed: 4690 at
/// nx = 150 (7% low, `packs = "suspension"`).
#[test]
fn a_pack_grows_to_the_sharp_front_solution_in_one_dimension() {
    let errs: Vec<f64> = [150, 301, 601]
        .iter()
        .map(|&nx| {
            let sets = [
                format!("grid.nx={nx}"),
                "grid.ny=3".to_string(),
                "numerics.end_time=3600".to_string(),
                "numerics.packs=immobile".to_string(),
                "numerics.pressure_tol=0".to_string(),
            ];
            let sc = common::paper_scene_with("linear-neutral-standard", &sets);
            let sim = Simulation::new(&sc).unwrap();
            let ib = (0..=nx)
                .find(|&i| sim.bx()[sim.grid.xface(i, 1)] == 0.0)
                .unwrap();
            let end = proppant::run::run_scene(&sc, &proppant::run::RunOptions::default())
                .unwrap();
            let got = end.pressure_drop.dimensionless;
            // The particles the run injected (per unit height: over h = 0.2), which its inlet
            // discretisation sets; the sharp front takes the same.
            let injected = end.mass_balance.terms.injected / 0.2;
            let want = sharp_front(&sc, ib as f64 / nx as f64, 0.9, injected);
            let e = (got - want) / want;
            eprintln!("nx = {nx}: dp {got:.2}, sharp front {want:.2}, error {e:+.4}, injected {injected:.6}");
            e.abs()
        })
        .collect();
    // Within 1% at nx = 150 (the issue's tolerance; measured 0.19%), and within 0.5% on every
    // mesh: the errors, 0.1-0.2%, do not fall further at this Courant number (they change sign
    // between 301 and 601 cells and move by the same amount with the step: the deposition is
    // split from the transport at first order, and a front cell completes at a discrete event),
    // so no order is asserted; with the suspension they were -8.0%, -3.0% and -0.15%.
    assert!(errs[0] < 0.01, "nx = 150: {errs:?}");
    assert!(errs.iter().all(|e| *e < 5e-3), "{errs:?}");
}

/// Delta p of the sharp-front solution at the nondimensional time t (see the test above).
fn sharp_front(sc: &Scene, xb: f64, t: f64, i_total: f64) -> f64 {
    let r = 0.3;
    let w = |x: f64| 1.0 - (1.0 - r) * x;
    let v = |x: f64| x - 0.5 * (1.0 - r) * x * x;
    let v_inv = |y: f64| {
        // x - 0.35 x^2 = y on [0, 1].
        let a = 0.5 * (1.0 - r);
        (1.0 - (1.0 - 4.0 * a * y).sqrt()) / (2.0 * a)
    };
    let (cin, cmax) = (0.05, 0.65);
    let t_inj = 1830.0 / 4000.0;
    let xt = v_inv(t - t_inj);
    let vf = (cmax * v(xb) - cin * v(xt) - i_total) / (cmax - cin);
    let xf = v_inv(vf);
    assert!(xt < xf && xf < xb, "{xt} {xf} {xb}");
    let ctx = PackingContext {
        max_concentration: cmax,
        diameter: sc.particles.diameter,
        width_scale: sc.channel.width_scale,
    };
    let mob = |x: f64, c: f64| {
        let mut out = [0.0];
        sc.packing
            .hydraulic_mobility(&ctx, sc.rheology.as_ref(), &[w(x)], &[c], &mut out);
        out[0]
    };
    // Simpson on each piece.
    let piece = |a: f64, b: f64, c: f64| common::simpson(|x| 1.0 / mob(x, c), a, b, 2000);
    piece(0.0, xt, 0.0) + piece(xt, xf, cin) + piece(xf, xb, cmax) + piece(xb, 1.0, 0.0)
}

/// In two dimensions, with gravity and slumping sand (linear-sand-standard at 60 x 20, to the
/// end of its injection): the particle volume, mobile plus immobile, is conserved to round-off,
/// every pack fraction lies in [0, 1], and the suspension in every open part stays within
/// [0, C_max].
#[test]
fn packs_conserve_particles_and_stay_bounded_in_two_dimensions() {
    let sc = common::paper_scene(
        "linear-sand-standard",
        &["numerics.packs=immobile", "numerics.pressure_tol=0"],
    );
    let mut sim = Simulation::new(&sc).unwrap();
    let t_end = sim.end_time();
    let cmax = sc.particles.max_concentration;
    let mut packed_steps = 0;
    while sim.state.time < t_end * (1.0 - 1e-12) {
        sim.step(t_end - sim.state.time).unwrap();
        let im = sim.state.immobile.as_ref().unwrap();
        assert!(im.fraction.iter().all(|p| (0.0..=1.0).contains(p)));
        for (c, p) in sim.state.c.iter().zip(&im.fraction) {
            assert!(
                *c >= 0.0 && *c <= cmax * (1.0 - p) * (1.0 + 1e-9),
                "C {c} with phi {p}"
            );
        }
        if im.fraction.iter().any(|p| *p > 0.0) {
            packed_steps += 1;
        }
        let m = &sim.state.mass;
        let err = (m.stored - m.initial - m.injected + m.outflow) / m.injected.max(1e-300);
        assert!(
            err.abs() < 1e-12,
            "mass error {err:e} at step {}",
            sim.state.step
        );
    }
    assert!(
        packed_steps > 100,
        "the pack formed in {packed_steps} steps only"
    );
}
