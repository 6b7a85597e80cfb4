//! `proppant solvers`: captures a scene's pressure systems at given simulated times and runs
//! every registered solver configuration on them (each solver's default; Krylov solvers with
//! every preconditioner), cold (x = 0) and warm (x = the previous step's pressure).

use std::fmt::Write as _;
use std::path::Path;
use std::time::Instant;

use proppant::error::{Error, Result};
use proppant::impes::Simulation;
use proppant::linsolve::{Cholesky, FivePointMatrix, LinearSolverSpec};
use proppant::output::{self, plot};
use proppant::scene::Scene;

/// One captured system.
pub struct Captured {
    /// Simulated time \[s\].
    pub time_s: f64,
    /// Matrix.
    pub a: FivePointMatrix,
    /// Right-hand side.
    pub b: Vec<f64>,
    /// The previous step's solution (warm start).
    pub x0: Vec<f64>,
}

/// Runs `scene` and captures the pressure systems at `times` \[s\] (the first step at or after
/// each time).
pub fn capture(scene: &Scene, times: &[f64]) -> Result<Vec<Captured>> {
    let mut sim = Simulation::new(scene)?;
    let mut ts: Vec<f64> = times.to_vec();
    ts.sort_by(f64::total_cmp);
    let t_end = sim.end_time();
    let mut out = Vec::new();
    for t in ts {
        let tn = (t / sim.scales.time).min(t_end);
        while sim.state.time < tn * (1.0 - 1e-12) {
            sim.step(tn - sim.state.time)?;
        }
        let x0 = sim.state.p_dev.clone();
        sim.solve_pressure()?;
        out.push(Captured {
            time_s: sim.state.time * sim.scales.time,
            a: sim.five_point_matrix(),
            b: sim.rhs().to_vec(),
            x0,
        });
    }
    Ok(out)
}

/// Matrix Market: the lower triangle of the symmetric matrix, and the vector as an array.
pub fn export(c: &mut Captured, dir: &Path, tag: &str) -> Result<()> {
    let (nx, ny) = (c.a.nx, c.a.ny);
    let a = c.a.csr();
    let lower: usize = (0..a.n)
        .map(|i| {
            (a.row_ptr[i]..a.row_ptr[i + 1])
                .filter(|&p| a.col_idx[p] <= i)
                .count()
        })
        .sum();
    let mut s = format!(
        "%%MatrixMarket matrix coordinate real symmetric\n% proppant pressure matrix at t = {} s\n% grid {} x {}\n{} {} {lower}\n",
        c.time_s, nx, ny, a.n, a.n
    );
    for i in 0..a.n {
        for p in a.row_ptr[i]..a.row_ptr[i + 1] {
            if a.col_idx[p] <= i {
                let _ = writeln!(s, "{} {} {:.17e}", i + 1, a.col_idx[p] + 1, a.vals[p]);
            }
        }
    }
    output::write_atomic(&dir.join(format!("A_{tag}.mtx")), s.as_bytes())?;
    let mut v = format!("%%MatrixMarket matrix array real general\n{} 1\n", a.n);
    for x in &c.b {
        let _ = writeln!(v, "{x:.17e}");
    }
    output::write_atomic(&dir.join(format!("b_{tag}.mtx")), v.as_bytes())
}

/// Runs the study; returns the printed table.
pub fn run(scene: &Scene, times: &[f64], out: &Path, export_dir: Option<&Path>) -> Result<String> {
    output::ensure_dir(out)?;
    let mut systems = capture(scene, times)?;
    let last = systems.len();
    let mut table = String::new();
    let mut csv = String::from(
        "time_s,solver,start,setup_ms,solve_ms,iterations,relative_residual,relative_error,status\n",
    );
    let (nx, ny) = (scene.grid.nx, scene.grid.ny);
    let mut bars = Vec::new();
    for (k, sys) in systems.iter_mut().enumerate() {
        if let Some(d) = export_dir {
            output::ensure_dir(d)?;
            export(sys, d, &format!("t{k}"))?;
        }
        let mut chol = Cholesky::default()
            .build(&mut sys.a.view())
            .map_err(|m| Error::Solver {
                solver: "cholesky".into(),
                msg: m,
            })?;
        chol.setup(&mut sys.a.view()).map_err(|m| Error::Solver {
            solver: "cholesky".into(),
            msg: m,
        })?;
        let mut reference = vec![0.0; sys.b.len()];
        chol.solve(&mut sys.a.view(), &sys.b, &mut reference)
            .map_err(|m| Error::Solver {
                solver: "cholesky".into(),
                msg: m,
            })?;
        let rn = reference
            .iter()
            .map(|v| v * v)
            .sum::<f64>()
            .sqrt()
            .max(1e-300);
        let csr = sys.a.csr();
        let d = csr
            .diag
            .iter()
            .map(|&p| csr.vals[p])
            .fold((f64::INFINITY, 0.0f64), |(lo, hi), v| {
                (lo.min(v), hi.max(v))
            });
        let _ = writeln!(
            table,
            "\n{} {}x{} at t = {:.1} s (diagonal from {:.3e} to {:.3e}, contrast {:.1e})",
            scene.name,
            nx,
            ny,
            sys.time_s,
            d.0,
            d.1,
            d.1 / d.0
        );
        let _ = writeln!(
            table,
            "| solver | start | setup [ms] | solve [ms] | iterations | residual | error vs cholesky |"
        );
        let _ = writeln!(table, "|---|---|---|---|---|---|---|");
        for spec in proppant::linsolve::configurations() {
            for (start, x0) in [("cold", None), ("warm", Some(&sys.x0))] {
                let label = spec.label();
                let row = spec.build(&mut sys.a.view()).and_then(|mut s| {
                    let t1 = Instant::now();
                    s.setup(&mut sys.a.view())?;
                    let setup = t1.elapsed().as_secs_f64();
                    let mut x = x0.cloned().unwrap_or_else(|| vec![0.0; sys.b.len()]);
                    let st = s.solve(&mut sys.a.view(), &sys.b, &mut x)?;
                    let err = x
                        .iter()
                        .zip(&reference)
                        .map(|(p, q)| (p - q) * (p - q))
                        .sum::<f64>()
                        .sqrt()
                        / rn;
                    Ok((setup, st, err))
                });
                match row {
                    Ok((setup, st, err)) => {
                        let _ = writeln!(
                            table,
                            "| {label} | {start} | {:.2} | {:.2} | {} | {:.1e} | {:.1e} |",
                            setup * 1e3,
                            st.solve_s * 1e3,
                            st.iterations,
                            st.relative_residual,
                            err
                        );
                        let _ = writeln!(
                            csv,
                            "{},\"{label}\",{start},{},{},{},{:e},{:e},converged",
                            sys.time_s,
                            setup * 1e3,
                            st.solve_s * 1e3,
                            st.iterations,
                            st.relative_residual,
                            err
                        );
                        if start == "warm" && k + 1 == last {
                            bars.push((label.clone(), (setup + st.solve_s) * 1e3));
                        }
                    }
                    Err(m) => {
                        let _ =
                            writeln!(table, "| {label} | {start} | - | - | - | failed: {m} | - |");
                        let reason = m.replace(',', ";").replace('"', "'");
                        let _ = writeln!(
                            csv,
                            "{},\"{label}\",{start},,,,,,\"failed: {}\"",
                            sys.time_s,
                            reason.replace('"', "'")
                        );
                        // The chart keeps a failed configuration's row, empty and so labelled.
                        if start == "warm" && k + 1 == last {
                            bars.push((format!("{label} (failed)"), f64::NAN));
                        }
                    }
                }
            }
        }
    }
    output::write_atomic(&out.join("solvers.csv"), csv.as_bytes())?;
    output::write_atomic(&out.join("solvers.md"), table.as_bytes())?;
    let last_t = systems.last().map_or(0.0, |s| s.time_s);
    plot::write_bar_chart(
        &format!(
            "{} {nx}x{ny}: setup + warm solve at t = {last_t:.0} s",
            scene.name
        ),
        "time [ms] (log)",
        &bars,
        true,
        &out.join("solvers.png"),
    )?;
    let _ = writeln!(table, "\nwrote {}/solvers.{{md,csv,png}}", out.display());
    Ok(table)
}
