//! Immobile particles as their own field, rung 1 of their verification (docs/verification.md
//! "Immobile particles"): prescribed packs in a clean uniform channel, pressure only. A pack's
//! resistance must follow the particle volume it holds and its shape, not the cells it falls on.

use proppant::closures::packing::KozenyCarman;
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
