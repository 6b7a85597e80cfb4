//! `proppant study`: runs a scene at a sequence of settings and reports speed against error:
//! wall time, steps, Delta p, mass balance, the error against the most accurate level or a
//! Richardson extrapolation, the observed order, and the estimated error of each setting.

use std::fmt::Write as _;
use std::path::Path;

use proppant::error::{Error, Result};
use proppant::impes::{Quiet, Simulation};
use proppant::output::{self, plot};
use proppant::scene::{Limiter, Scene};

/// What to vary.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Vary {
    /// Grids refined by 2 in each direction (nested, so C can be compared cell by cell).
    Grid,
    /// The Courant number, halved each level.
    Cfl,
    /// The Krylov tolerance (cg + multigrid), 1e-4 down by 1e-2 per level.
    Tolerance,
    /// Every slope limiter (reference: the scene's limiter on the grid refined by 2).
    Limiter,
    /// A set of solver configurations (reference: cholesky).
    Solver,
    /// The adaptive pressure update: `numerics.pressure_tol` from 1e-1 down by 10 per level,
    /// then 0 (a solve every step, the reference).
    Pressure,
    /// The stages of the transport's SSPRK(s,2) (`numerics.stages`): the last `levels` of 8, 6,
    /// 4, 3, 2, then the reference: 2 stages at a quarter of the Courant number.
    Stages,
}

/// One level's result.
#[derive(Debug, Clone)]
pub struct Level {
    /// The setting, as text.
    pub setting: String,
    /// Wall time \[s\].
    pub wall_s: f64,
    /// Steps.
    pub steps: usize,
    /// Pressure solves.
    pub solves: usize,
    /// Delta p (dimensionless).
    pub dp: f64,
    /// Relative mass-balance error.
    pub mass_error: f64,
    /// Bridging-mobility changes and reversals (the reversals grow with the steps when the
    /// criterion chatters at the time step).
    pub bridging: proppant::impes::ChangeReport,
    /// Final C (with its grid) for the L1 comparison.
    pub c: Vec<f64>,
    /// Grid.
    pub grid: (usize, usize),
}

fn run_level(text: &str, base: &Path, sets: &[String]) -> Result<Level> {
    let sc = Scene::from_str_with(text, sets, base)?;
    let mut sim = Simulation::new(&sc)?;
    let t0 = std::time::Instant::now();
    sim.run(&mut Quiet)?;
    Ok(Level {
        setting: String::new(),
        wall_s: t0.elapsed().as_secs_f64(),
        steps: sim.state.step,
        solves: sim.stats.pressure_solves,
        dp: sim.pressure_drop(),
        mass_error: sim.state.mass.relative_error(),
        bridging: sim.bridging_changes(),
        c: sim.state.c.clone(),
        grid: (sim.grid.nx, sim.grid.ny),
    })
}

/// Block average of a fine field onto a grid coarser by `f` in each direction.
fn restrict(c: &[f64], (nx, ny): (usize, usize), f: usize) -> Vec<f64> {
    let (cx, cy) = (nx / f, ny / f);
    let mut out = vec![0.0; cx * cy];
    for j in 0..cy * f {
        for i in 0..cx * f {
            out[(j / f) * cx + i / f] += c[j * nx + i] / (f * f) as f64;
        }
    }
    out
}

/// Runs the study. `text` is the scene file's text (overrides `sets` applied to every level).
pub fn run(
    text: &str,
    base: &Path,
    sets: &[String],
    vary: Vary,
    levels: usize,
    out: &Path,
) -> Result<String> {
    let levels = levels.max(2);
    let scene = Scene::from_str_with(text, sets, base)?;
    let mut runs: Vec<(String, Vec<String>)> = Vec::new();
    let with = |extra: Vec<String>| -> Vec<String> { sets.iter().cloned().chain(extra).collect() };
    match vary {
        Vary::Grid => {
            let (nx0, ny0) = (
                (scene.grid.nx >> (levels - 1)).max(2),
                (scene.grid.ny >> (levels - 1)).max(2),
            );
            for k in 0..levels {
                let (nx, ny) = (nx0 << k, ny0 << k);
                runs.push((
                    format!("{nx}x{ny}"),
                    with(vec![format!("grid.nx={nx}"), format!("grid.ny={ny}")]),
                ));
            }
        }
        Vary::Cfl => {
            for k in 0..levels {
                let c = scene.numerics.cfl / (1 << k) as f64;
                runs.push((format!("cfl={c}"), with(vec![format!("numerics.cfl={c}")])));
            }
        }
        Vary::Tolerance => {
            for k in 0..levels {
                let r = 1e-4 * 1e-2f64.powi(k as i32);
                runs.push((
                    format!("rtol={r:.0e}"),
                    with(vec![
                        "linear_solver.type=cg".into(),
                        format!("linear_solver.rtol={r:e}"),
                        "linear_solver.preconditioner.type=multigrid".into(),
                    ]),
                ));
            }
        }
        Vary::Pressure => {
            for k in 0..levels - 1 {
                let t = 1e-1 * 1e-1f64.powi(k as i32);
                runs.push((
                    format!("pressure_tol={t:.0e}"),
                    with(vec![format!("numerics.pressure_tol={t:e}")]),
                ));
            }
            runs.push((
                "pressure_tol=0".into(),
                with(vec!["numerics.pressure_tol=0".into()]),
            ));
        }
        Vary::Stages => {
            let all = [8usize, 6, 4, 3, 2];
            for st in &all[all.len() - levels.min(all.len())..] {
                runs.push((
                    format!("stages={st}"),
                    with(vec![format!("numerics.stages={st}")]),
                ));
            }
            let c = scene.numerics.cfl / 4.0;
            runs.push((
                format!("stages=2 cfl={c}"),
                with(vec![
                    "numerics.stages=2".into(),
                    format!("numerics.cfl={c}"),
                ]),
            ));
        }
        Vary::Limiter => {
            for l in Limiter::ALL.iter().rev() {
                runs.push((
                    l.name().to_string(),
                    with(vec![format!("numerics.limiter={}", l.name())]),
                ));
            }
            runs.rotate_left(1);
            // No limiter is the reference of the others: the scene's own on the grid refined by
            // 2 in each direction (nested, so C restricts to the study's grid cell by cell).
            let (nx, ny) = (2 * scene.grid.nx, 2 * scene.grid.ny);
            runs.push((
                format!("reference: {} at {nx}x{ny}", scene.numerics.limiter.name()),
                with(vec![format!("grid.nx={nx}"), format!("grid.ny={ny}")]),
            ));
        }
        Vary::Solver => {
            for (label, s) in [
                (
                    "cg+multigrid",
                    vec![
                        "linear_solver.type=cg",
                        "linear_solver.preconditioner.type=multigrid",
                    ],
                ),
                (
                    "cg+lagged_cholesky",
                    vec![
                        "linear_solver.type=cg",
                        "linear_solver.preconditioner.type=lagged_cholesky",
                    ],
                ),
                (
                    "cg+ic0",
                    vec![
                        "linear_solver.type=cg",
                        "linear_solver.preconditioner.type=ic0",
                    ],
                ),
                ("cholesky", vec!["linear_solver.type=cholesky"]),
            ] {
                runs.push((
                    label.to_string(),
                    with(s.into_iter().map(String::from).collect()),
                ));
            }
        }
    }
    let mut results = Vec::new();
    for (setting, s) in &runs {
        eprintln!("study: {} {setting} ...", scene.name);
        let mut l = run_level(text, base, s)?;
        l.setting = setting.clone();
        results.push(l);
    }
    let reference = results
        .last()
        .ok_or_else(|| Error::Scene("study: no levels".into()))?
        .clone();
    // Richardson extrapolation from the three most accurate grid levels.
    let (order, extrapolated) = if vary == Vary::Grid && results.len() >= 3 {
        let n = results.len();
        let (a, b, c) = (results[n - 3].dp, results[n - 2].dp, results[n - 1].dp);
        let p = ((a - b).abs() / (b - c).abs()).log2();
        // The scheme is at most second order: an observed order far outside [0.5, 3] means the
        // levels are not in the asymptotic range, where extrapolation would only mislead.
        if p.is_finite() && (0.5..=3.0).contains(&p) {
            (Some(p), Some(c + (c - b) / (2f64.powf(p) - 1.0)))
        } else {
            (Some(p), None)
        }
    } else {
        (None, None)
    };
    let dp_ref = extrapolated.unwrap_or(reference.dp);
    let mut s = String::new();
    let _ = writeln!(
        s,
        "study of {} varying {:?} (reference: {})",
        scene.name,
        vary,
        if extrapolated.is_some() {
            "Richardson extrapolation of the three finest grids"
        } else {
            "the last level"
        }
    );
    let _ = writeln!(
        s,
        "| setting | wall [s] | steps | pressure solves | dp | mass error | error of dp | L1 error of C | B reversals (most on a face) |"
    );
    let _ = writeln!(s, "|---|---|---|---|---|---|---|---|---|");
    let mut csv = String::from(
        "setting,wall_s,steps,pressure_solves,dp,mass_error,dp_error,c_l1_error,b_reversals,b_max_face_reversals\n",
    );
    let (mut pts, mut labels) = (Vec::new(), Vec::new());
    for l in &results {
        let err = (l.dp - dp_ref).abs();
        let l1 = if l.grid == reference.grid {
            l.c.iter()
                .zip(&reference.c)
                .map(|(a, b)| (a - b).abs())
                .sum::<f64>()
                / l.c.len() as f64
        } else {
            let f = reference.grid.0 / l.grid.0;
            let r = restrict(&reference.c, reference.grid, f);
            l.c.iter().zip(&r).map(|(a, b)| (a - b).abs()).sum::<f64>() / l.c.len() as f64
        };
        let (set, wall, steps, solves, dp, mass) =
            (&l.setting, l.wall_s, l.steps, l.solves, l.dp, l.mass_error);
        let (rev, most) = (l.bridging.reversals, l.bridging.max_face_reversals);
        let _ = writeln!(
            s,
            "| {set} | {wall:.2} | {steps} | {solves} | {dp:.6} | {mass:.1e} | {err:.3e} | {l1:.3e} | {rev} ({most}) |"
        );
        let _ = writeln!(
            csv,
            "{set},{wall},{steps},{solves},{dp},{mass:e},{err:e},{l1:e},{rev},{most}"
        );
        if err > 0.0 {
            pts.push((l.wall_s, err));
            labels.push(l.setting.clone());
        }
    }
    if let (Some(p), Some(e)) = (order, extrapolated) {
        let _ = writeln!(
            s,
            "observed order of dp: {p:.2}; extrapolated dp = {e:.6}; estimated error of the finest level {:.3e}",
            (reference.dp - e).abs()
        );
    } else if let Some(p) = order {
        let _ = writeln!(
            s,
            "observed order of dp: {p:.2} (not in the asymptotic range: no extrapolation)"
        );
    }
    output::ensure_dir(out)?;
    let stem = format!(
        "study_{}_{:?}",
        proppant::output::rundir::file_name_part(&scene.name),
        vary
    )
    .to_lowercase();
    output::write_atomic(&out.join(format!("{stem}.csv")), csv.as_bytes())?;
    plot::write_line_plot(
        &format!(
            "{}: error of Δp against wall time, varying {:?}",
            scene.name, vary
        ),
        "wall time [s]",
        "|Δp - reference| (dimensionless)",
        &[plot::Series {
            name: format!("{vary:?}"),
            points: pts,
            labels,
        }],
        (true, true),
        &out.join(format!("{stem}.png")),
    )?;
    let _ = writeln!(s, "wrote {}/{stem}.{{csv,png}}", out.display());
    Ok(s)
}
