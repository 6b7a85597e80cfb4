//! The paper's comparison (Table 1): the eight scenes embedded from `examples/scenes/`, run and
//! printed next to the paper's values.

use std::fmt::Write as _;
use std::path::Path;

use serde::Deserialize;

use crate::error::{Error, Result};
use crate::output;
use crate::run::{RunOptions, run_scene};
use crate::scene::Scene;

/// The eight paper scenes: (name, TOML text).
pub const SCENES: [(&str, &str); 8] = [
    (
        "linear-neutral-standard",
        include_str!("../examples/scenes/linear-neutral-standard.toml"),
    ),
    (
        "linear-neutral-dynamic",
        include_str!("../examples/scenes/linear-neutral-dynamic.toml"),
    ),
    (
        "linear-sand-standard",
        include_str!("../examples/scenes/linear-sand-standard.toml"),
    ),
    (
        "linear-sand-dynamic",
        include_str!("../examples/scenes/linear-sand-dynamic.toml"),
    ),
    (
        "elliptic-neutral-standard",
        include_str!("../examples/scenes/elliptic-neutral-standard.toml"),
    ),
    (
        "elliptic-neutral-dynamic",
        include_str!("../examples/scenes/elliptic-neutral-dynamic.toml"),
    ),
    (
        "elliptic-sand-standard",
        include_str!("../examples/scenes/elliptic-sand-standard.toml"),
    ),
    (
        "elliptic-sand-dynamic",
        include_str!("../examples/scenes/elliptic-sand-dynamic.toml"),
    ),
];

/// The paper's Table 1 as data (`examples/scenes/table1.toml`).
pub const TABLE1: &str = include_str!("../examples/scenes/table1.toml");

/// One row of Table 1.
#[derive(Debug, Clone, Deserialize)]
pub struct Table1Row {
    /// `linear` or `elliptic`.
    pub channel: String,
    /// `neutral` or `sand`.
    pub particles: String,
    /// Injection time [min].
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

/// One scene's result.
#[derive(Debug, Clone)]
pub struct PaperResult {
    /// Scene name.
    pub name: String,
    /// Our Delta p (dimensionless).
    pub pressure_drop: f64,
    /// Steps.
    pub steps: usize,
    /// Wall time [s].
    pub wall_s: f64,
    /// Relative mass-balance error.
    pub mass_error: f64,
    /// Solver share of the wall time.
    pub solve_s: f64,
}

/// Loads an embedded paper scene with overrides.
pub fn scene(name: &str, sets: &[String]) -> Result<Scene> {
    let (_, text) = SCENES
        .iter()
        .find(|(n, _)| *n == name)
        .ok_or_else(|| Error::Scene(format!("no paper scene `{name}`")))?;
    Scene::from_str_with(text, sets, Path::new("."))
}

/// Runs the eight scenes at nx x ny (with extra overrides), writes each run into `out/NAME/`, and
/// returns the results plus the printed comparison table.
pub fn compare(
    nx: usize,
    ny: usize,
    sets: &[String],
    out: &Path,
    progress: bool,
) -> Result<(Vec<PaperResult>, String)> {
    let mut results = Vec::new();
    for (name, _) in SCENES {
        let mut all = vec![format!("grid.nx={nx}"), format!("grid.ny={ny}")];
        all.extend_from_slice(sets);
        let sc = scene(name, &all)?;
        let opts = RunOptions {
            out: Some(out.join(name)),
            progress,
            label: name.to_string(),
        };
        let s = run_scene(&sc, &opts)?;
        eprintln!(
            "{name:>28}: dp = {:>12.4} ({:.3e} Pa), {} steps, {:.1} s, mass error {:.1e}",
            s.pressure_drop.dimensionless,
            s.pressure_drop.pa,
            s.steps,
            s.wall_time_s,
            s.mass_balance.relative_error
        );
        results.push(PaperResult {
            name: name.to_string(),
            pressure_drop: s.pressure_drop.dimensionless,
            steps: s.steps,
            wall_s: s.wall_time_s,
            mass_error: s.mass_balance.relative_error,
            solve_s: s.time_per_phase_s.solve + s.time_per_phase_s.solver_setup,
        });
    }
    let table = format_table(&results, nx, ny);
    output::ensure_dir(out)?;
    output::write_atomic(&out.join("table1.md"), table.as_bytes())?;
    Ok((results, table))
}

/// Table 1 side by side with our values.
pub fn format_table(results: &[PaperResult], nx: usize, ny: usize) -> String {
    let mut s = String::new();
    let _ = writeln!(
        s,
        "Table 1 (dimensionless centre-line pressure drop at the end of injection), grid {nx} x {ny}"
    );
    let _ = writeln!(
        s,
        "| channel | particles | t_inj [min] | standard: paper | standard: proppant | dynamic: paper | dynamic: proppant |"
    );
    let _ = writeln!(s, "|---|---|---|---|---|---|---|");
    let find = |n: String| {
        results
            .iter()
            .find(|r| r.name == n)
            .map(|r| format!("{:.2}", r.pressure_drop))
            .unwrap_or_else(|| "-".into())
    };
    for row in table1() {
        let _ = writeln!(
            s,
            "| {} | {} | {} | {} | {} | {} | {} |",
            row.channel,
            row.particles,
            row.injection_min,
            row.standard,
            find(format!("{}-{}-standard", row.channel, row.particles)),
            row.dynamic,
            find(format!("{}-{}-dynamic", row.channel, row.particles)),
        );
    }
    let _ = writeln!(
        s,
        "\n| scene | steps | wall [s] | solver [s] | mass error |"
    );
    let _ = writeln!(s, "|---|---|---|---|---|");
    for r in results {
        let _ = writeln!(
            s,
            "| {} | {} | {:.2} | {:.2} | {:.1e} |",
            r.name, r.steps, r.wall_s, r.solve_s, r.mass_error
        );
    }
    s
}
