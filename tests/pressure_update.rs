//! The adaptive pressure update (`numerics.pressure_tol`): between solves transport uses fluxes
//! extrapolated from the last two solves. They must stay divergence-free, the run conservative
//! and bounded, and the result must approach the solve-every-step run as the tolerance shrinks.

mod common;

use proppant::impes::{Quiet, Simulation};

use common::paper_scene as paper;

fn run(name: &str, extra: &[&str]) -> (f64, usize, usize, f64) {
    let s = paper(name, extra);
    let mut sim = Simulation::new(&s).unwrap();
    sim.run(&mut Quiet).unwrap();
    let cmax = s.particles.max_concentration;
    assert!(
        sim.state.c.iter().all(|c| *c >= 0.0 && *c <= cmax),
        "{name} {extra:?}: C outside [0, C_max]"
    );
    // Conservative scheme: round-off of ~1e3 steps (as tests/hard_cases.rs).
    let e = sim.state.mass.relative_error();
    assert!(e.abs() < 1e-12, "{name} {extra:?}: mass error {e:e}");
    (
        sim.pressure_drop(),
        sim.state.step,
        sim.stats.pressure_solves,
        sim.stats.max_predictor_error,
    )
}

/// Largest |net outflow| over the cells, relative to the largest face flux.
fn divergence(sim: &Simulation<'_>) -> f64 {
    let g = &sim.grid;
    let (mut d, mut q) = (0.0f64, 0.0f64);
    for j in 0..g.ny {
        for i in 0..g.nx {
            let net = sim.state.qx[g.xface(i + 1, j)] - sim.state.qx[g.xface(i, j)]
                + sim.state.qy[g.yface(i, j + 1)]
                - sim.state.qy[g.yface(i, j)];
            d = d.max(net.abs());
        }
    }
    for v in sim.state.qx.iter().chain(&sim.state.qy) {
        q = q.max(v.abs());
    }
    d / q
}

/// Neutral particles in the linear channel: every column has one C, so the flow stays 1D and the
/// fluxes do not change (only the pressure does). The update then solves a handful of times, and
/// the result equals the every-step run to the Krylov tolerance, set to 1e-8 here (the scene's
/// 1e-6 would leave solve-to-solve noise of that size in the predictor's error).
#[test]
fn steady_fluxes_need_few_solves() {
    let tol = "linear_solver.rtol=1e-8";
    let (dp0, steps0, solves0, _) =
        run("linear-neutral-standard", &[tol, "numerics.pressure_tol=0"]);
    let (dp, steps, solves, change) = run(
        "linear-neutral-standard",
        &[tol, "numerics.pressure_tol=1e-3"],
    );
    assert_eq!(steps, steps0);
    assert_eq!(solves0, steps0 + 1);
    assert!(
        solves * 10 < steps,
        "{solves} solves in {steps} steps: the fluxes are steady"
    );
    assert!(change < 1e-6, "predictor error {change:e} on steady fluxes");
    assert!(
        (dp - dp0).abs() < 1e-8 * dp0,
        "dp {dp} against {dp0} solving every step"
    );
}

/// The predicted fluxes are a combination of two solves' fluxes with the same inlet fluxes,
/// (1 + r) q_new - r q_old with the extrapolation ratio 0 <= r <= 2, so their divergence is at
/// most (1 + 2 r) <= 5 times the larger of the two solves' (measured here with a direct solver),
/// plus the combination's own round-off (a few eps of max |q|).
#[test]
fn predicted_fluxes_are_divergence_free() {
    let s = paper(
        "linear-sand-standard",
        &["numerics.pressure_tol=1e-2", "linear_solver.type=cholesky"],
    );
    let mut sim = Simulation::new(&s).unwrap();
    let (mut reused, mut solved, mut predicted) = (0, 0.0f64, 0.0f64);
    for _ in 0..400 {
        let info = sim.step(f64::INFINITY).unwrap();
        let d = divergence(&sim);
        if info.solve.is_none() {
            reused += 1;
            predicted = predicted.max(d);
        } else {
            solved = solved.max(d);
        }
    }
    eprintln!("divergence / max |q|: solves {solved:e}, predictions {predicted:e}");
    assert!(
        reused > 100,
        "only {reused} of 400 steps reused the pressure"
    );
    assert!(
        predicted <= 5.0 * solved + 8.0 * f64::EPSILON,
        "divergence {predicted:e} of predicted fluxes, {solved:e} of solved ones"
    );
}

/// Sand slumping changes the fluxes every step: the update still conserves mass and stays
/// bounded in every paper scene, and in linear-sand-standard its error falls with the tolerance
/// while the number of solves grows.
#[test]
fn error_falls_with_the_tolerance() {
    for name in common::PAPER_SCENES {
        run(name, &["numerics.pressure_tol=1e-2"]);
    }
    let (dp0, _, solves0, _) = run("linear-sand-standard", &["numerics.pressure_tol=0"]);
    let mut last = (f64::INFINITY, 0usize);
    for tol in ["1e-1", "1e-2", "1e-3"] {
        let (dp, _, solves, _) = run(
            "linear-sand-standard",
            &[&format!("numerics.pressure_tol={tol}")],
        );
        let err = (dp - dp0).abs() / dp0;
        eprintln!("pressure_tol {tol}: {solves} solves of {solves0}, dp error {err:e}");
        assert!(
            err < last.0,
            "tol {tol}: error {err:e} not below {:e}",
            last.0
        );
        assert!(
            solves > last.1 && solves < solves0,
            "tol {tol}: {solves} solves"
        );
        last = (err, solves);
    }
    // Tighter than the predictor's error on every interval: a solve every step, as tol = 0.
    let (dp, _, solves, _) = run("linear-sand-standard", &["numerics.pressure_tol=1e-5"]);
    assert_eq!((dp, solves), (dp0, solves0));
}
