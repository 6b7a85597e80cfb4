//! Verification of the IMPES integrator against analytic solutions, conservation to round-off and
//! observed convergence orders. Every tolerance says where it comes from.

mod common;

use proppant::grid::Grid;
use proppant::impes::pressure::system_without_gravity;
use proppant::impes::{Quiet, Simulation};
use proppant::linsolve::{Cholesky, LinearSolverSpec};

fn observed_orders(h: &[f64], e: &[f64]) -> Vec<f64> {
    (1..e.len())
        .map(|k| (e[k - 1] / e[k]).ln() / (h[k - 1] / h[k]).ln())
        .collect()
}

/// Clean fluid in the linear channel: Delta p = 12 u_in int_0^1 w^-3 dx = 86.667 for w1 = 0.3.
#[test]
fn clean_linear_channel_pressure_drop_converges_at_second_order() {
    let exact = 12.0 * ((1.0f64 / 0.09) - 1.0) / 1.4;
    assert!((exact - 86.6667).abs() < 1e-3);
    let mut errs = Vec::new();
    let mut hs = Vec::new();
    for nx in [25, 50, 100, 200] {
        let s = common::scene(
            &common::base_scene(),
            &[&format!("grid.nx={nx}"), "injection.concentration=0.0"],
        );
        let mut sim = Simulation::new(&s).unwrap();
        sim.solve_pressure().unwrap();
        errs.push((sim.pressure_drop() - exact).abs());
        hs.push(1.0 / nx as f64);
    }
    let p = observed_orders(&hs, &errs);
    // Second order: the observed order approaches 2; 1.9 leaves room for the pre-asymptotic range.
    assert!(p.iter().all(|&p| p > 1.9), "errors {errs:?}, orders {p:?}");
    assert!(errs[3] < 1e-2, "{errs:?}");
}

/// Manufactured solution of div(M grad p) = f with p = (1 - x)^2 cos(pi y / h), M = 1 + x/2 +
/// 0.3 cos(pi y / h) (p = 0 at the outlet, no flux through the walls, the inlet flux -M p_x).
#[test]
fn manufactured_variable_coefficient_pressure_is_second_order() {
    let h = 0.2;
    let k = std::f64::consts::PI / h;
    let pe = |x: f64, y: f64| (1.0 - x).powi(2) * (k * y).cos();
    let mm = |x: f64, y: f64| 1.0 + 0.5 * x + 0.3 * (k * y).cos();
    // f = M_x p_x + M p_xx + M_y p_y + M p_yy.
    let f = |x: f64, y: f64| {
        let (c, s) = ((k * y).cos(), (k * y).sin());
        let px = -2.0 * (1.0 - x) * c;
        let pxx = 2.0 * c;
        let py = -(1.0 - x).powi(2) * k * s;
        let pyy = -(1.0 - x).powi(2) * k * k * c;
        0.5 * px + mm(x, y) * (pxx + pyy) + (-0.3 * k * s) * py
    };
    let mut errs = Vec::new();
    let mut hs = Vec::new();
    for n in [16, 32, 64, 128] {
        let g = Grid::new(n, n, h);
        let (xc, yc) = g.cell_centres();
        let mob: Vec<f64> = xc.iter().zip(&yc).map(|(&x, &y)| mm(x, y)).collect();
        let source: Vec<f64> = xc
            .iter()
            .zip(&yc)
            .map(|(&x, &y)| -f(x, y) * g.area())
            .collect();
        let inlet: Vec<f64> = (0..n)
            .map(|j| {
                let y = (j as f64 + 0.5) * g.dy;
                mm(0.0, y) * 2.0 * (k * y).cos() * g.dy
            })
            .collect();
        let (mut a, b) = system_without_gravity(&g, &mob, &inlet, Some(&source));
        let mut solver = Cholesky::default().build(&mut a.view()).unwrap();
        solver.setup(&mut a.view()).unwrap();
        let mut p = vec![0.0; g.cells()];
        solver.solve(&mut a.view(), &b, &mut p).unwrap();
        let err = p
            .iter()
            .zip(xc.iter().zip(&yc))
            .map(|(p, (&x, &y))| (p - pe(x, y)).abs())
            .fold(0.0, f64::max);
        errs.push(err);
        hs.push(1.0 / n as f64);
    }
    let p = observed_orders(&hs, &errs);
    assert!(
        p.iter().skip(1).all(|&p| p > 1.8),
        "errors {errs:?}, orders {p:?}"
    );
}

/// A stratified fluid at rest (no injection) keeps zero face fluxes to round-off, for stable and
/// unstable stratification (sand suspension below or above clear fluid).
#[test]
fn stratified_rest_state_is_well_balanced() {
    for heavy_on_top in [false, true] {
        let s = common::scene(
            &common::base_scene(),
            &[
                "particles.density=2600.0",
                "grid.nx=20",
                "grid.ny=20",
                "channel.width.type=uniform",
                "injection.concentration=0.0",
                "bridging.type=none",
            ],
        );
        let mut sim = Simulation::new(&s).unwrap();
        assert!(sim.scales.buoyancy_number > 3000.0);
        sim.set_inlet_velocity(0.0);
        let c0 = common::stratified(&sim, heavy_on_top);
        sim.set_concentration(&c0).unwrap();
        for _ in 0..200 {
            sim.step(1e-3).unwrap();
            // Round-off: |p| ~ Bu h rho ~ 1e3, eps 2.2e-16, transmissibility ~ 0.1 -> ~1e-14.
            assert!(
                sim.max_face_flux() <= 1e-12,
                "heavy_on_top {heavy_on_top}: max flux {}",
                sim.max_face_flux()
            );
        }
        // Round-off fluxes (<= 1e-12) over 200 steps of dt = 1e-3 move at most
        // 200 dt 1e-12 C / area = 200 * 1e-3 * 1e-12 * 0.3 / 5e-4 = 1.2e-10 of concentration.
        let drift = common::max_abs_diff(&sim.state.c, &c0);
        assert!(drift <= 1.2e-10, "concentration drifted by {drift}");
    }
}

fn uniform_channel(nx: usize, extra: &[&str]) -> proppant::scene::Scene {
    let mut sets = vec![
        format!("grid.nx={nx}"),
        "grid.ny=2".into(),
        "channel.width.type=uniform".into(),
        "bridging.type=none".into(),
        "rheology.type=newtonian".into(),
    ];
    sets.extend(extra.iter().map(|s| s.to_string()));
    let refs: Vec<&str> = sets.iter().map(String::as_str).collect();
    common::scene(&common::base_scene(), &refs)
}

/// A step of C_in entering a clean uniform channel: no new extrema, C in [0, C_in], the profile
/// stays monotone along x (total variation = C_in) with every limiter, for SSPRK(s,2) with 2, 4
/// and 8 stages (steps of s - 1 times the Euler bound: the SSP property, not the bound, is tested).
#[test]
fn step_profile_is_tvd_for_every_limiter() {
    for (lim, stages) in proppant::scene::Limiter::ALL
        .into_iter()
        .flat_map(|l| [2, 4, 8].map(|s| (l, s)))
    {
        let s = uniform_channel(
            100,
            &[
                "injection.concentration=0.3",
                "injection.duration=2000.0",
                &format!("numerics.limiter={}", lim.name()),
                &format!("numerics.stages={stages}"),
            ],
        );
        let mut sim = Simulation::new(&s).unwrap();
        sim.run(&mut Quiet).unwrap();
        let nx = sim.grid.nx;
        for j in 0..sim.grid.ny {
            let row = &sim.state.c[j * nx..(j + 1) * nx];
            assert!(
                row.iter()
                    .all(|&c| (0.0..=0.3 * (1.0 + 1e-12)).contains(&c)),
                "{lim:?}, {stages} stages: out of [0, C_in]"
            );
            // Monotone (up to round-off) means no new extrema.
            let worst = row
                .windows(2)
                .enumerate()
                .map(|(i, p)| (p[1] - p[0], i))
                .fold((f64::MIN, 0), |a, b| if b.0 > a.0 { b } else { a });
            assert!(
                worst.0 <= 1e-13,
                "{lim:?}, {stages} stages: not monotone, rises by {} at cell {}: {:?}",
                worst.0,
                worst.1,
                &row[worst.1.saturating_sub(3)..(worst.1 + 4).min(nx)]
            );
            let tv: f64 =
                row.windows(2).map(|p| (p[1] - p[0]).abs()).sum::<f64>() + (0.3 - row[0]).abs();
            assert!(
                tv <= 0.3 * (1.0 + 1e-12),
                "{lim:?}, {stages} stages: TV {tv}"
            );
        }
        // The front has reached x = 0.5 (t = 0.5 with u = 1).
        assert!(
            sim.state.c[nx / 2 - 5] > 0.2 && sim.state.c[nx / 2 + 5] < 0.1,
            "{lim:?}, {stages} stages"
        );
    }
}

/// A smooth (C^3) bump of height 0.05 on x in (0.1, 0.5).
fn bump(x: f64) -> f64 {
    if (0.1..0.5).contains(&x) {
        0.05 * (std::f64::consts::PI * (x - 0.1) / 0.4).sin().powi(4)
    } else {
        0.0
    }
}

/// A smooth bump advected by u = 1 for t = 0.3 converges in L1 at order >= 1.8 (MUSCL with a
/// limiter loses a little at the extremum, so 2 is not expected exactly).
#[test]
fn smooth_profile_converges_at_second_order() {
    let mut errs = Vec::new();
    let mut hs = Vec::new();
    for nx in [100, 200, 400, 800] {
        let s = uniform_channel(
            nx,
            &[
                "injection.concentration=0.0",
                "numerics.limiter=van_leer",
                "numerics.end_time=1200.0",
                "numerics.cfl=0.5",
            ],
        );
        let mut sim = Simulation::new(&s).unwrap();
        let (xc, _) = sim.grid.cell_centres();
        // Cell averages of the bump (Simpson on 8 sub-intervals), so the initial error is O(h^4).
        let dx = sim.grid.dx;
        let avg = |x: f64| common::simpson(bump, x - 0.5 * dx, x + 0.5 * dx, 8) / dx;
        let c0: Vec<f64> = xc.iter().map(|&x| avg(x)).collect();
        sim.set_concentration(&c0).unwrap();
        sim.run(&mut Quiet).unwrap();
        let t = sim.state.time;
        assert!((t - 0.3).abs() < 1e-12);
        let e: f64 = sim
            .state
            .c
            .iter()
            .zip(&xc)
            .map(|(c, &x)| (c - avg(x - t)).abs())
            .sum::<f64>()
            / xc.len() as f64;
        errs.push(e);
        hs.push(dx);
    }
    let p = observed_orders(&hs, &errs);
    assert!(
        p.last().copied().unwrap_or(0.0) >= 1.8,
        "errors {errs:?}, orders {p:?}"
    );
}

/// SSPRK(s,2) is second order in time: on a fixed grid (the first-order upwind reconstruction,
/// a linear semi-discretisation, so no limiter switches), halving the Courant number divides the
/// error against a run at 1/64 of the coarsest step by 4. The reference's own error is 1/256 of
/// the finest level's (second order), so it shifts the observed order by under 0.01; observed
/// 1.97-2.00 for s = 2, 3, 4, 6, hence the window [1.95, 2.05]. A wrong combination weight or
/// stage step gives order 1 or no convergence (both mutations were tried and fail).
#[test]
fn ssprk_stages_are_second_order_in_time() {
    let run = |stages: usize, cfl: f64| -> Vec<f64> {
        let s = uniform_channel(
            200,
            &[
                "injection.concentration=0.0",
                "numerics.limiter=upwind",
                "numerics.end_time=1200.0",
                &format!("numerics.cfl={cfl}"),
                &format!("numerics.stages={stages}"),
                // No cap on the step from the time series' row spacing (a twentieth of the
                // run by default), which six stages at Courant number 0.8 would reach: the
                // test measures the step's own order.
                "output.timeseries_every=1e9",
            ],
        );
        let mut sim = Simulation::new(&s).unwrap();
        let (xc, _) = sim.grid.cell_centres();
        let c0: Vec<f64> = xc.iter().map(|&x| bump(x)).collect();
        sim.set_concentration(&c0).unwrap();
        sim.run(&mut Quiet).unwrap();
        assert!((sim.state.time - 0.3).abs() < 1e-12);
        sim.state.c.clone()
    };
    let reference = run(2, 0.8 / 64.0);
    for stages in [2, 3, 4, 6] {
        let cfls = [0.8, 0.4, 0.2];
        let errs: Vec<f64> = cfls
            .iter()
            .map(|&cfl| {
                let c = run(stages, cfl);
                c.iter()
                    .zip(&reference)
                    .map(|(a, b)| (a - b).abs())
                    .sum::<f64>()
                    / c.len() as f64
            })
            .collect();
        let p = observed_orders(&cfls, &errs);
        assert!(
            p.iter().all(|&p| (1.95..=2.05).contains(&p)),
            "{stages} stages: errors {errs:?}, orders {p:?}"
        );
    }
}

/// The error bar of a run whose error is known: clean fluid in the linear channel, whose Delta p
/// is 12 u_in int_0^1 w^-3 dx (analytic). On 32 x 8, 64 x 8 and 128 x 8 cells the three
/// companions (meshes coarser by 2 and 4, twice the step) give a Richardson estimate of observed
/// order near 2 that brackets the true error of the run, and is within a factor 2 of it (the
/// estimate is exact for a pure power law; the factor leaves room for the higher-order terms at
/// these coarse meshes).
#[test]
fn error_bar_brackets_the_known_error_of_the_clean_channel() {
    let exact = 12.0 * ((1.0f64 / 0.09) - 1.0) / 1.4;
    for nx in [32, 64, 128] {
        let s = common::scene(
            &common::base_scene(),
            &[
                &format!("grid.nx={nx}"),
                "grid.ny=8",
                "injection.concentration=0.0",
                "injection.duration=60",
            ],
        );
        let opts = proppant::run::RunOptions {
            estimate_error: true,
            ..Default::default()
        };
        let sum = proppant::run::run_scene(&s, &opts).unwrap();
        let e = sum.error_estimate.expect("an error estimate");
        let truth = (sum.pressure_drop.dimensionless - exact).abs();
        let p = e.mesh.order.expect("an order");
        assert!(e.converged && (1.8..2.2).contains(&p), "{nx}: {e:?}");
        assert!(
            e.pressure_drop >= truth && e.pressure_drop <= 2.0 * truth,
            "{nx}: bar {} against the true error {truth}",
            e.pressure_drop
        );
    }
}
