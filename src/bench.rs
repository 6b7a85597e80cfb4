//! `proppant bench`: the whole-run benchmark of issue 6. Runs the eight paper scenes (default at
//! the paper's 301 x 101) on `jobs` threads and reports per scene the wall time, the steps, and
//! the time per step by phase; then the cost of closures that are off or vanish ("a scene pays
//! only for the physics it turns on").

use std::fmt::Write as _;
use std::path::Path;
use std::time::Instant;

use crate::error::Result;
use crate::output;
use crate::output::summary::Summary;
use crate::paper::{SCENES, scene};
use crate::run::{RunOptions, run_pool};

/// One benchmarked run.
pub struct Row {
    /// Scene or variant name.
    pub name: String,
    /// Its summary.
    pub summary: Summary,
}

/// The variants of the closure-cost comparison: the linear neutral scene (kinematic bridging,
/// settling off), bridging off, bridging on but never arresting (kinematic with factor 1e-3: the
/// criterion is evaluated on every face, once per run since it depends on the width only), and
/// Stokes settling of neutrally buoyant particles
/// (v_St = 0, so the integrator drops the term).
const OVERHEAD: [(&str, &[&str]); 4] = [
    ("scene as is", &[]),
    ("bridging none", &["bridging.type=none"]),
    (
        "bridging kinematic, factor 1e-3",
        &["bridging.type=kinematic", "bridging.factor=1e-3"],
    ),
    ("settling stokes, neutral", &["settling.type=stokes"]),
];

fn run_all(work: Vec<(String, crate::scene::Scene)>, jobs: usize) -> Result<Vec<Row>> {
    let work: Vec<_> = work
        .into_iter()
        .map(|(name, sc)| {
            let opts = RunOptions {
                label: name,
                ..RunOptions::default()
            };
            (sc, opts)
        })
        .collect();
    let done = |o: &RunOptions, s: &Summary| {
        eprintln!(
            "{:>32}: {} steps, {:.2} s, dp = {:.4}",
            o.label, s.steps, s.wall_time_s, s.pressure_drop.dimensionless
        );
    };
    run_pool(&work, jobs, &done)
        .into_iter()
        .zip(work)
        .map(|(r, (_, o))| {
            Ok(Row {
                name: o.label,
                summary: r?,
            })
        })
        .collect()
}

fn table(rows: &[Row]) -> String {
    let mut s = String::from(
        "| run | Delta p | steps | wall [s] | assembly | solver setup | solve | transport | total [ms/step] | iterations/solve |\n|---|---|---|---|---|---|---|---|---|---|\n",
    );
    for r in rows {
        let m = &r.summary;
        let per = |t: f64| 1e3 * t / m.steps.max(1) as f64;
        let p = &m.time_per_phase_s;
        let _ = writeln!(
            s,
            "| {} | {:.4} | {} | {:.2} | {:.3} | {:.3} | {:.3} | {:.3} | {:.3} | {:.2} |",
            r.name,
            m.pressure_drop.dimensionless,
            m.steps,
            m.wall_time_s,
            per(p.assembly),
            per(p.solver_setup),
            per(p.solve),
            per(p.transport),
            per(m.wall_time_s),
            m.linear_solver.total_iterations as f64 / m.linear_solver.solves.max(1) as f64,
        );
    }
    s
}

fn csv(rows: &[Row], group: &str, out: &mut String) {
    for r in rows {
        let m = &r.summary;
        let p = &m.time_per_phase_s;
        let _ = writeln!(
            out,
            "{group},{},{:.9e},{},{:.6},{:.6},{:.6},{:.6},{:.6},{},{}",
            r.name,
            m.pressure_drop.dimensionless,
            m.steps,
            m.wall_time_s,
            p.assembly,
            p.solver_setup,
            p.solve,
            p.transport,
            m.linear_solver.total_iterations,
            m.linear_solver.name,
        );
    }
}

/// Runs the benchmark at nx x ny with overrides `sets` on `jobs` threads; writes `bench.md` and
/// `bench.csv` into `out` and returns the report.
pub fn run(nx: usize, ny: usize, jobs: usize, sets: &[String], out: &Path) -> Result<String> {
    let grid = [format!("grid.nx={nx}"), format!("grid.ny={ny}")];
    let with = |extra: &[&str]| -> Vec<String> {
        let mut v: Vec<String> = grid.to_vec();
        v.extend(extra.iter().map(|s| s.to_string()));
        v.extend_from_slice(sets);
        v
    };
    let mut work = Vec::new();
    for (name, _) in SCENES {
        work.push((name.to_string(), scene(name, &with(&[]))?));
    }
    let t0 = Instant::now();
    let scenes = run_all(work, jobs)?;
    let total = t0.elapsed().as_secs_f64();
    // The closure-cost runs: the first 300 s of the linear neutral scene, one at a time.
    let mut work = Vec::new();
    for (label, extra) in OVERHEAD {
        let mut v: Vec<&str> = vec!["numerics.end_time=300"];
        v.extend_from_slice(extra);
        work.push((
            label.to_string(),
            scene("linear-neutral-standard", &with(&v))?,
        ));
    }
    let overhead = run_all(work, 1)?;
    let mut s = String::new();
    let _ = writeln!(
        s,
        "Paper scenes at {nx} x {ny}, {jobs} job(s), linear solver {}{}: {total:.1} s wall in total (sum of runs {:.1} s)\n",
        scenes
            .first()
            .map(|r| r.summary.linear_solver.name.clone())
            .unwrap_or_default(),
        // The overrides, so that a saved report says what it measured.
        if sets.is_empty() {
            String::new()
        } else {
            format!(", --set {}", sets.join(" --set "))
        },
        scenes.iter().map(|r| r.summary.wall_time_s).sum::<f64>()
    );
    s += &table(&scenes);
    let _ = writeln!(
        s,
        "\nClosure cost (linear-neutral-standard, first 300 s, one job; phases in ms/step):\n"
    );
    s += &table(&overhead);
    output::ensure_dir(out)?;
    output::write_atomic(&out.join("bench.md"), s.as_bytes())?;
    let mut c = String::from(
        "group,run,pressure_drop,steps,wall_s,assembly_s,solver_setup_s,solve_s,transport_s,iterations,solver\n",
    );
    csv(&scenes, "scenes", &mut c);
    csv(&overhead, "closure_cost", &mut c);
    output::write_atomic(&out.join("bench.csv"), c.as_bytes())?;
    let _ = writeln!(s, "\nwrote {}/bench.md and bench.csv", out.display());
    Ok(s)
}
