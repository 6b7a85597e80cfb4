//! The paper's comparison (Table 1): the eight scenes embedded from `examples/scenes/`, run and
//! printed next to the paper's values.

use std::fmt::Write as _;
use std::path::Path;

use indicatif::MultiProgress;
use serde::Deserialize;

use proppant::error::{Error, Result};
use proppant::output;
use proppant::output::summary::Summary;
use proppant::run::{RunOptions, run_pool};
use proppant::scene::Scene;

/// The eight paper scenes: (name, TOML text).
pub const SCENES: [(&str, &str); 8] = [
    (
        "linear-neutral-standard",
        include_str!("../../../examples/scenes/linear-neutral-standard.toml"),
    ),
    (
        "linear-neutral-dynamic",
        include_str!("../../../examples/scenes/linear-neutral-dynamic.toml"),
    ),
    (
        "linear-sand-standard",
        include_str!("../../../examples/scenes/linear-sand-standard.toml"),
    ),
    (
        "linear-sand-dynamic",
        include_str!("../../../examples/scenes/linear-sand-dynamic.toml"),
    ),
    (
        "elliptic-neutral-standard",
        include_str!("../../../examples/scenes/elliptic-neutral-standard.toml"),
    ),
    (
        "elliptic-neutral-dynamic",
        include_str!("../../../examples/scenes/elliptic-neutral-dynamic.toml"),
    ),
    (
        "elliptic-sand-standard",
        include_str!("../../../examples/scenes/elliptic-sand-standard.toml"),
    ),
    (
        "elliptic-sand-dynamic",
        include_str!("../../../examples/scenes/elliptic-sand-dynamic.toml"),
    ),
];

/// The paper's Table 1 as data (`examples/scenes/table1.toml`).
pub const TABLE1: &str = include_str!("../../../examples/scenes/table1.toml");

/// One row of Table 1.
#[derive(Debug, Clone, Deserialize)]
pub struct Table1Row {
    /// `linear` or `elliptic`.
    pub channel: String,
    /// `neutral` or `sand`.
    pub particles: String,
    /// Injection time \[min\].
    pub injection_min: f64,
    /// Delta p with the standard criterion.
    pub standard: f64,
    /// Delta p with the velocity-window criterion.
    pub dynamic: f64,
}

/// Parses Table 1.
pub fn table1() -> Vec<Table1Row> {
    #[derive(Deserialize)]
    struct T {
        row: Vec<Table1Row>,
    }
    toml::from_str::<T>(TABLE1)
        .map(|t| t.row)
        .unwrap_or_default()
}

/// One scene's result (one object of `table1.json`).
#[derive(Debug, Clone, serde::Serialize)]
pub struct PaperResult {
    /// Run name (`-mechanistic`: the standard scene with `bridging.type = "mechanistic"`).
    pub run: String,
    /// `linear` or `elliptic`.
    pub channel: String,
    /// `neutral` or `sand`.
    pub particles: String,
    /// The bridging criterion's tag (`kinematic`, `velocity_window`, `mechanistic`).
    pub criterion: String,
    /// How it was evaluated (`explicit`, `sliding`).
    pub bridging_evaluation: String,
    /// Our Delta p (dimensionless).
    pub dp: f64,
    /// The same in Pa.
    pub dp_pa: f64,
    /// The estimated absolute error of `dp` (None with `--no-estimates`).
    pub dp_error: Option<f64>,
    /// How the error was estimated, in words.
    pub error_method: Option<String>,
    /// The companions and the mesh and time parts of the error.
    pub error_estimate: Option<proppant::estimate::ErrorEstimate>,
    /// Mesh.
    pub grid: [usize; 2],
    /// Steps.
    pub steps: usize,
    /// Wall time of the run's time loop \[s\] (the companions' are in `error_estimate`).
    pub wall_time_s: f64,
    /// Relative mass-balance error.
    pub mass_error: f64,
    /// Pressure solves (fewer than the steps with the adaptive pressure update).
    pub pressure_solves: usize,
    /// Time per phase \[s\].
    pub phases: proppant::impes::PhaseTimes,
    /// How often the bridging mobility changed and reversed (chattering, `summary.json`).
    pub bridging_changes: proppant::impes::ChangeReport,
}

/// Loads an embedded paper scene with overrides.
pub fn scene(name: &str, sets: &[String]) -> Result<Scene> {
    let (_, text) = SCENES
        .iter()
        .find(|(n, _)| *n == name)
        .ok_or_else(|| Error::Scene(format!("no paper scene `{name}`")))?;
    Scene::from_str_with(text, sets, Path::new("."))
}

/// The runs of the comparison: the eight scenes, then the four standard scenes with the
/// mechanistic `dynamic` criterion (paper Section 2) in place of `kinematic`.
pub fn runs() -> Vec<(String, &'static str, Vec<String>)> {
    let mut v: Vec<(String, &'static str, Vec<String>)> = SCENES
        .iter()
        .map(|(n, _)| (n.to_string(), *n, Vec::new()))
        .collect();
    for (n, _) in SCENES.iter().filter(|(n, _)| n.ends_with("-standard")) {
        v.push((
            n.replace("-standard", "-mechanistic"),
            *n,
            vec!["bridging.type=mechanistic".to_string()],
        ));
    }
    v
}

/// Runs the comparison at nx x ny (with extra overrides), writes each run into `out/NAME/`,
/// `out/table1.md` and `out/table1.json`, and returns the results plus the printed table. With
/// `estimates`, every run has its error bar from three companions ([`proppant::estimate`]).
pub fn compare(
    nx: usize,
    ny: usize,
    sets: &[String],
    out: &Path,
    progress: bool,
    jobs: usize,
    estimates: bool,
) -> Result<(Vec<PaperResult>, String)> {
    let bars = progress.then(MultiProgress::new);
    let mut work = Vec::new();
    for (name, base, extra) in runs() {
        let mut all = vec![format!("grid.nx={nx}"), format!("grid.ny={ny}")];
        all.extend(extra);
        all.extend_from_slice(sets);
        let mut sc = scene(base, &all)?;
        sc.name = name.clone();
        let opts = RunOptions {
            out: Some(out.join(&name)),
            progress,
            label: name,
            estimate_error: estimates,
            estimate_time_error: false,
            estimate_solver_error: false,
            bars: bars.clone(),
            ..RunOptions::default()
        };
        work.push((sc, opts));
    }
    let done = |o: &RunOptions, s: &Summary| {
        let err = s
            .error_estimate
            .as_ref()
            .map(|e| format!(" ± {:.2e}", e.pressure_drop))
            .unwrap_or_default();
        let line = format!(
            "{:>28}: dp = {:>12.4}{err} ({:.3e} Pa), {} steps, {:.1} s, mass error {:.1e}",
            o.label,
            s.pressure_drop.dimensionless,
            s.pressure_drop.pa,
            s.steps,
            s.wall_time_s,
            s.mass_balance.relative_error
        );
        match &bars {
            Some(m) => m.suspend(|| eprintln!("{line}")),
            None => eprintln!("{line}"),
        }
    };
    let t0 = std::time::Instant::now();
    let summaries = run_pool(&work, jobs, &done);
    let wall = t0.elapsed().as_secs_f64();
    let mut results = Vec::new();
    for (r, (sc, o)) in summaries.into_iter().zip(work) {
        let s = r?;
        let mut parts = o.label.splitn(3, '-');
        let (channel, particles) = (
            parts.next().unwrap_or_default().to_string(),
            parts.next().unwrap_or_default().to_string(),
        );
        results.push(PaperResult {
            run: o.label,
            channel,
            particles,
            criterion: sc.bridging.typetag_name().to_string(),
            bridging_evaluation: sc.numerics.bridging_evaluation.name().to_string(),
            dp: s.pressure_drop.dimensionless,
            dp_pa: s.pressure_drop.pa,
            dp_error: s.error_estimate.as_ref().map(|e| e.pressure_drop),
            error_method: s.error_estimate.as_ref().map(|e| e.method.clone()),
            error_estimate: s.error_estimate.clone(),
            grid: s.grid,
            steps: s.steps,
            wall_time_s: s.wall_time_s,
            mass_error: s.mass_balance.relative_error,
            pressure_solves: s.linear_solver.solves,
            phases: s.time_per_phase_s,
            bridging_changes: s.bridging_changes,
        });
    }
    let table = format_table(&results, nx, ny, jobs, wall);
    output::ensure_dir(out)?;
    output::write_atomic(&out.join("table1.md"), table.as_bytes())?;
    let json = serde_json::to_string_pretty(&results)
        .map_err(|e| Error::Scene(format!("table1.json: {e}")))?;
    output::write_atomic(&out.join("table1.json"), json.as_bytes())?;
    Ok((results, table))
}

/// The largest estimated relative error an entry may carry without a note in `table1.md`.
pub const ERROR_TARGET: f64 = 0.05;

/// Table 1 side by side with our values, and the cost of every run by phase.
/// `jobs` runs ran at once, in `wall` seconds in all.
pub fn format_table(
    results: &[PaperResult],
    nx: usize,
    ny: usize,
    jobs: usize,
    wall: f64,
) -> String {
    let mut s = String::new();
    let _ = writeln!(
        s,
        "Table 1 (dimensionless centre-line pressure drop at the end of injection), grid {nx} x {ny}"
    );
    let _ = writeln!(
        s,
        "| channel | particles | t_inj [min] | standard: paper | standard (kinematic): proppant | dynamic: paper | dynamic (velocity_window): proppant | mechanistic: proppant |"
    );
    let _ = writeln!(s, "|---|---|---|---|---|---|---|---|");
    let find = |n: String| {
        results
            .iter()
            .find(|r| r.run == n)
            .map(|r| match &r.error_estimate {
                Some(e) => e.format(r.dp),
                None => format!("{:.2}", r.dp),
            })
            .unwrap_or_else(|| "-".into())
    };
    for row in table1() {
        let stem = format!("{}-{}", row.channel, row.particles);
        let _ = writeln!(
            s,
            "| {} | {} | {} | {} | {} | {} | {} | {} |",
            row.channel,
            row.particles,
            row.injection_min,
            row.standard,
            find(format!("{stem}-standard")),
            row.dynamic,
            find(format!("{stem}-dynamic")),
            find(format!("{stem}-mechanistic")),
        );
    }
    if results.iter().any(|r| r.error_estimate.is_some()) {
        let _ = writeln!(
            s,
            "\n± is the estimated error: the mesh part from the meshes coarser by 2 and 4 (Richardson where the observed order is in [0.5, 3]; else the coarse difference, marked (n.c.): not converged, and no bound) plus the time part (the distance to the run with twice the step). table1.json has the companions and both parts."
        );
        let over: Vec<String> = results
            .iter()
            .filter_map(|r| {
                let e = r.error_estimate.as_ref()?;
                (!e.converged || e.relative > ERROR_TARGET).then(|| {
                    let (meshes, doubled) = e.companions_text(2);
                    format!(
                        "- {} ({}, {}): {:.1}% (mesh {:.3}, step {:.3}; {}; {meshes}, twice the step: {doubled}): `proppant study examples/scenes/{}.toml --vary grid --levels 4{}` shows how it moves with the mesh",
                        r.run,
                        r.criterion,
                        r.bridging_evaluation,
                        100.0 * e.relative,
                        e.mesh.error,
                        e.time.error,
                        e.method,
                        base_scene(&r.run),
                        if r.run.ends_with("-mechanistic") {
                            " --set bridging.type=mechanistic"
                        } else {
                            ""
                        }
                    )
                })
            })
            .collect();
        if !over.is_empty() {
            let _ = writeln!(
                s,
                "\nEntries above {:.0}% estimated error or not converged at this mesh:\n{}",
                100.0 * ERROR_TARGET,
                over.join("\n")
            );
        }
    }
    let _ = writeln!(
        s,
        "\n| run | criterion | evaluation | steps | solves | wall [s] | assembly [ms/step] | solver setup [ms/step] | solve [ms/step] | transport [ms/step] | mass error | B reversals (most on a face) |"
    );
    let _ = writeln!(s, "|---|---|---|---|---|---|---|---|---|---|---|---|");
    let mut total = 0.0;
    for r in results {
        let per = |t: f64| 1e3 * t / r.steps.max(1) as f64;
        total += r.wall_time_s;
        let _ = writeln!(
            s,
            "| {} | {} | {} | {} | {} | {:.2} | {:.3} | {:.3} | {:.3} | {:.3} | {:.1e} | {} ({}) |",
            r.run,
            r.criterion,
            r.bridging_evaluation,
            r.steps,
            r.pressure_solves,
            r.wall_time_s,
            per(r.phases.assembly),
            per(r.phases.solver_setup),
            per(r.phases.solve),
            per(r.phases.transport),
            r.mass_error,
            r.bridging_changes.reversals,
            r.bridging_changes.max_face_reversals
        );
    }
    let companions: f64 = results
        .iter()
        .filter_map(|r| r.error_estimate.as_ref())
        .map(|e| {
            let [h, q] = &e.mesh.companions;
            h.wall_time_s + q.wall_time_s + e.time.companion.wall_time_s
        })
        .sum();
    let companions = if results.iter().any(|r| r.error_estimate.is_some()) {
        format!(", of their companions' {companions:.1} s")
    } else {
        String::new()
    };
    let _ = writeln!(
        s,
        "{wall:.1} s wall on {jobs} thread(s) (sum of the runs' time loops {total:.1} s{companions})"
    );
    if results
        .iter()
        .any(|r| r.bridging_evaluation == "explicit" && r.bridging_changes.chattered())
    {
        let _ = writeln!(
            s,
            "Runs evaluated explicitly with a face whose B reversed {} times or more chatter at the time step: their Delta p depends on the step (`proppant study SCENE --vary cfl`; `--set numerics.bridging_evaluation=sliding` computes the limit).",
            proppant::impes::CHATTER_REVERSALS
        );
    }
    s
}

/// The paper scene a run comes from.
fn base_scene(run: &str) -> String {
    run.replace("-mechanistic", "-standard")
}
