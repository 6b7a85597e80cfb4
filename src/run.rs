//! Running a scene end to end: the time loop with a progress bar, the time series, ParaView
//! snapshots, checkpoints, and the outputs. The output folder is checked before anything is
//! computed and always holds one complete set of files ([`RunDir`]): a completed run's, or a
//! failed or interrupted one's with its status in `summary.json` and no file that looks final
//! (fields and picture of an interrupted run are named `*.interrupted.*`; a failed run writes
//! none). SIGINT and SIGTERM stop the run at the end of the current step with a checkpoint, as
//! `--until` does; `resume` continues it bit for bit.

use std::path::{Path, PathBuf};
use std::time::Instant;

use std::sync::Mutex;
use std::sync::atomic::{AtomicUsize, Ordering};

use indicatif::{MultiProgress, ProgressBar, ProgressStyle};

use crate::checkpoint::{self, Checkpoint};
use crate::error::{Error, Result};
use crate::impes::{Observer, RunEnd, Simulation, StepInfo};
use crate::output::rundir::{RunDir, utc_now};
use crate::output::summary::{CompanionDelta, Status, Summary};
use crate::output::{plot, sha256, vtk};
use crate::scene::Scene;

/// When to write periodic checkpoints (`--checkpoint-every`).
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum Every {
    /// Every this many simulated seconds.
    Seconds(f64),
    /// Every this many steps.
    Steps(usize),
}

/// How to run.
#[derive(Debug, Clone, Default)]
pub struct RunOptions {
    /// Output folder (nothing is written when None).
    pub out: Option<PathBuf>,
    /// Show a progress bar on stderr.
    pub progress: bool,
    /// Label shown before the progress bar.
    pub label: String,
    /// Also run the scene on the meshes coarser by 2 and 4 and with twice the step, and report
    /// the error bar of Delta p ([`crate::estimate`]).
    pub estimate_error: bool,
    /// Also run the scene with twice the time step and report a Delta p time-step error estimate.
    pub estimate_time_error: bool,
    /// Also run the scene with a 100 times tighter Krylov tolerance and report how far Delta p
    /// moves.
    pub estimate_solver_error: bool,
    /// Draw the bar in this group (runs on several threads share the terminal).
    pub bars: Option<MultiProgress>,
    /// Write a checkpoint (and the outputs so far, marked interrupted) this often.
    pub checkpoint_every: Option<Every>,
    /// Stop at the first step that ends at or after this simulated time \[s\], with a checkpoint.
    pub until: Option<f64>,
    /// Refuse to start when the estimated memory exceeds this many bytes (default: the
    /// machine's available memory).
    pub max_memory: Option<u64>,
    /// How an interrupted run is continued, for its message (default: `proppant resume DIR`
    /// continues it; a sweep's points continue when the sweep is rerun).
    pub continue_hint: Option<String>,
}

/// How many bed profiles bed.png shows.
const BED_PROFILES: usize = 6;

const CSV_HEADER: &str = "t_s,dt_s,pressure_drop,injected,stored,outflow,mass_error,solver_residual,solver_iterations,solver_s,bridging_changes,bank_area_fraction,bank_length_fraction,bank_height_m,suspended_area_fraction,pressure_drop_pa\n";

/// One row of timeseries.csv: the state after a step (or the initial one), whose pressure
/// columns (Delta p, the solve's residual, iterations and time) wait for the solve of that
/// state, at the start of the next step or the final solve.
fn row_of(sim: &Simulation<'_>, dt: f64, bridging_changes: u64) -> Vec<String> {
    let m = &sim.state.mass;
    let b = sim.bank();
    let e = |v: f64| format!("{v:.9e}");
    let f = |v: f64| format!("{v:.6e}");
    vec![
        e(sim.state.time * sim.scales.time),
        e(dt * sim.scales.time),
        String::new(),
        e(m.injected),
        e(m.stored),
        e(m.outflow),
        e(m.relative_error()),
        String::new(),
        String::new(),
        String::new(),
        bridging_changes.to_string(),
        f(b.area_fraction),
        f(b.length_fraction),
        f(b.height_max_m),
        f(b.suspended_area_fraction),
        String::new(),
    ]
}

/// Where the time loop's outputs go, and what a checkpoint needs beside the state.
struct Recorder<'a> {
    /// The rows whose pressure is known, after the header.
    csv: String,
    /// The last row, waiting for its pressure (None after the final solve).
    pending: Option<Vec<String>>,
    bar: Option<ProgressBar>,
    t_end: f64,
    vtk_every: usize,
    /// The time-lapse: a map every this long (nondimensional), the next one due.
    map_every: Option<f64>,
    next_map: f64,
    dir: Option<&'a mut RunDir>,
    snapshots: Vec<(f64, String)>,
    /// The deposited bed's height profile at six evenly spaced times (time \[s\], heights
    /// \[m\]), for bed.png.
    bed_profiles: Vec<(f64, Vec<f64>)>,
    meta: &'a Meta,
    until: Option<f64>,
    every: Option<Every>,
    /// The next periodic checkpoint (nondimensional time or step).
    next_checkpoint: f64,
    /// Wall time before this process's part of the run, and when that part started.
    wall_before: f64,
    t0: Instant,
    /// An I/O error of a periodic checkpoint (reported when the run ends).
    failed_write: Option<Error>,
}

/// What every output of one run shares.
struct Meta {
    resolved: String,
    sha: String,
    started: String,
    base_dir: String,
}

impl Observer for Recorder<'_> {
    fn on_step(&mut self, sim: &Simulation<'_>, s: &StepInfo) -> Result<()> {
        // This step's solve was of the state at its start: the pending row's.
        self.complete_row(s.pressure_drop, sim.scales.pressure, s.solve.as_ref());
        self.pending = Some(row_of(sim, s.dt, s.bridging_changes));
        // The bed at t_end k / 6: the first step ending at or after each.
        let due = (self.bed_profiles.len() + 1) as f64 * self.t_end / BED_PROFILES as f64;
        if self.bed_profiles.len() < BED_PROFILES
            && s.time >= due * (1.0 - 1e-12)
            && let Some(h) = sim.bed_heights()
        {
            self.bed_profiles.push((s.time * sim.scales.time, h));
        }
        if !s.pressure_drop.is_finite() {
            return Err(Error::Run {
                time: s.time * sim.scales.time,
                step: s.step,
                msg: "the pressure drop is not finite (check fluid.viscosity, numerics.velocity_scale and the closures' parameters)".into(),
            });
        }
        if let Some(bar) = &self.bar
            && (s.step.is_multiple_of(16) || s.time >= self.t_end)
        {
            bar.set_position((1000.0 * s.time / self.t_end).round() as u64);
            bar.set_message(format!(
                "step {} dt {:.2e} s, dp {:.4}",
                s.step,
                s.dt * sim.scales.time,
                s.pressure_drop
            ));
        }
        if self.vtk_every > 0
            && s.step.is_multiple_of(self.vtk_every)
            && let Some(dir) = &self.dir
        {
            let name = format!("fields_{:07}.vti", s.step);
            vtk::write_vti(sim, &dir.work().join(&name))?;
            self.snapshots.push((s.time * sim.scales.time, name));
        }
        if let (Some(every), Some(dir)) = (self.map_every, &self.dir)
            && s.time >= self.next_map * (1.0 - 1e-12)
        {
            // Named by the frame's time (k map_every); its title gives the state's own.
            let t = s.time * sim.scales.time;
            let name = format!("map_t{:07.0}s.png", self.next_map * sim.scales.time);
            // The state after the step, whose pressure the next step solves: no Delta p.
            write_map_titled(sim, "", None, &dir.work().join(&name))?;
            self.snapshots.push((t, name));
            self.next_map = next_multiple(s.time, every);
        }
        let due = match self.every {
            Some(Every::Seconds(_)) => s.time >= self.next_checkpoint,
            Some(Every::Steps(_)) => s.step as f64 >= self.next_checkpoint,
            None => false,
        };
        if due && s.time < self.t_end * (1.0 - 1e-12) {
            self.next_checkpoint += match self.every {
                Some(Every::Seconds(dt)) => dt / sim.scales.time,
                Some(Every::Steps(n)) => n as f64,
                None => 0.0,
            };
            let summary = self.summary(sim, Status::Interrupted, Some("a periodic checkpoint of a run that was still going; `proppant resume` continues it".into()));
            if let Err(e) = self.publish(sim, &summary, false) {
                self.failed_write = Some(e);
            }
        }
        Ok(())
    }

    fn stop(&mut self, sim: &Simulation<'_>) -> bool {
        self.failed_write.is_some()
            || crate::interrupt::requested()
            || self
                .until
                .is_some_and(|u| sim.state.time * sim.scales.time >= u * (1.0 - 1e-12))
    }
}

impl Recorder<'_> {
    /// Completes the pending row with the pressure solved for its state (`solve`: None where
    /// the adaptive update predicted it) and appends it to the series.
    fn complete_row(&mut self, dp: f64, pa: f64, solve: Option<&crate::linsolve::SolveStats>) {
        let Some(mut row) = self.pending.take() else {
            return;
        };
        row[2] = format!("{dp:.9e}");
        row[15] = format!("{:.9e}", dp * pa);
        // The residual is empty on steps that reused the last pressure (numerics.pressure_tol).
        (row[7], row[8], row[9]) = match solve {
            Some(st) => (
                format!("{:.3e}", st.relative_residual),
                st.iterations.to_string(),
                format!("{:.3e}", st.setup_s + st.solve_s),
            ),
            None => (String::new(), "0".into(), format!("{:.3e}", 0.0)),
        };
        self.csv.push_str(&row.join(","));
        self.csv.push('\n');
    }

    /// timeseries.csv as it stands: the rows with their pressure, then the pending row with its
    /// pressure columns empty.
    fn series(&self) -> String {
        let mut out = self.csv.clone();
        if let Some(row) = &self.pending {
            out.push_str(&row.join(","));
            out.push('\n');
        }
        out
    }

    fn wall(&self) -> f64 {
        self.wall_before + self.t0.elapsed().as_secs_f64()
    }

    fn summary(&self, sim: &Simulation<'_>, status: Status, error: Option<String>) -> Summary {
        let mut s = Summary::of(sim, self.wall());
        s.status = status;
        s.error = error;
        s.provenance.scene_sha256 = self.meta.sha.clone();
        s.provenance.started_utc = self.meta.started.clone();
        s.provenance.ended_utc = utc_now();
        s
    }

    /// Publishes the outputs of `sim` as they are now. A completed run writes the fields and
    /// the picture; an interrupted one writes them under `*.interrupted.*` names when `fields`
    /// and always a checkpoint; a failed one writes neither. Returns the names written.
    fn publish(
        &mut self,
        sim: &Simulation<'_>,
        summary: &Summary,
        fields: bool,
    ) -> Result<Vec<String>> {
        let wall = self.wall();
        let series = self.series();
        let Some(dir) = self.dir.as_deref_mut() else {
            return Ok(Vec::new());
        };
        let json = serde_json::to_string_pretty(summary)
            .map_err(|e| Error::io("summary.json", std::io::Error::other(e)))?;
        let sum = sha256::hex(json.as_bytes());
        let mut files: Vec<(&str, Vec<u8>)> = vec![
            ("summary.json", json.into_bytes()),
            // What a sweep checks before it keeps a point.
            ("summary.sha256", format!("{sum}\n").into_bytes()),
            (
                "scene.resolved.toml",
                self.meta.resolved.clone().into_bytes(),
            ),
        ];
        let status = summary.status;
        let (vti, png) = match status {
            Status::Completed => ("fields.vti", "concentration.png"),
            _ => ("fields.interrupted.vti", "concentration.interrupted.png"),
        };
        let write_fields = status == Status::Completed || (status == Status::Interrupted && fields);
        if status == Status::Interrupted {
            let cp = Checkpoint {
                format: checkpoint::FORMAT,
                version: env!("CARGO_PKG_VERSION").into(),
                scene_sha256: self.meta.sha.clone(),
                base_dir: self.meta.base_dir.clone(),
                state: sim.state.clone(),
                stats: sim.stats,
                wall_time_s: wall,
                snapshots: self.snapshots.clone(),
                bed_profiles: self.bed_profiles.clone(),
                started_utc: self.meta.started.clone(),
                timeseries_sha256: sha256::hex(series.as_bytes()),
                solver_lag: sim.lag_memory(),
            };
            files.push((checkpoint::FILE, cp.encode()?));
        }
        // A file drawn by a writer that takes a path: written in the scratch folder, read back.
        let work = dir.work().to_path_buf();
        let staged = |name: &str, write: &dyn Fn(&Path) -> Result<()>| -> Result<Vec<u8>> {
            let tmp = work.join(format!(".{name}"));
            write(&tmp)?;
            let bytes = std::fs::read(&tmp).map_err(|e| Error::io(&tmp, e))?;
            let _ = std::fs::remove_file(&tmp);
            Ok(bytes)
        };
        if write_fields {
            files.push((vti, staged(vti, &|p| vtk::write_vti(sim, p))?));
            // The ParaView collection lists the fields, not the time-lapse's maps.
            let mut all: Vec<(f64, String)> = self
                .snapshots
                .iter()
                .filter(|s| s.1.ends_with(".vti"))
                .cloned()
                .collect();
            if !all.is_empty() && status == Status::Completed {
                all.push((sim.state.time * sim.scales.time, vti.into()));
                files.push((
                    "fields.pvd",
                    staged("fields.pvd", &|p| vtk::write_pvd(&all, p))?,
                ));
            }
            if sim.scene.output.png {
                files.push((png, staged(png, &|p| write_map(sim, summary, p))?));
                if status == Status::Completed {
                    let bank = staged("bank.png", &|p| write_bank_plot(sim, &series, p))?;
                    files.push(("bank.png", bank));
                    if !self.bed_profiles.is_empty() {
                        let bed =
                            staged("bed.png", &|p| write_bed_plot(sim, &self.bed_profiles, p))?;
                        files.push(("bed.png", bed));
                    }
                }
            }
        }
        // In its place after the scene, taking the series (the plots above read it).
        files.insert(3, ("timeseries.csv", series.into_bytes()));
        let names = files
            .iter()
            .map(|(n, _)| n.to_string())
            .chain(self.snapshots.iter().map(|s| s.1.clone()))
            .collect();
        dir.publish(&files)?;
        Ok(names)
    }
}

/// The scene's name for a picture's title.
fn scene_label<'a>(sim: &'a Simulation<'_>) -> &'a str {
    if sim.scene.name.is_empty() {
        "scene"
    } else {
        &sim.scene.name
    }
}

/// The deposited bed's surface h(x) at the recorded times.
fn write_bed_plot(sim: &Simulation<'_>, profiles: &[(f64, Vec<f64>)], path: &Path) -> Result<()> {
    let dx = sim.scales.length / sim.grid.nx as f64;
    let series: Vec<plot::Series> = profiles
        .iter()
        .map(|(t, h)| plot::Series {
            name: format!("t = {t:.1} s"),
            points: h
                .iter()
                .enumerate()
                .map(|(i, &v)| ((i as f64 + 0.5) * dx, v))
                .collect(),
            labels: Vec::new(),
        })
        .collect();
    plot::write_line_plot(
        &format!("{}: the deposited bed's surface", scene_label(sim)),
        "x [m]",
        "bed height [m]",
        &series,
        (false, false),
        path,
    )
}

/// The bank metrics of the time series against time \[s\] (columns 12 to 15 of timeseries.csv).
fn write_bank_plot(sim: &Simulation<'_>, csv: &str, path: &Path) -> Result<()> {
    let h = sim.scales.height;
    let mut series: Vec<plot::Series> = [
        "bank area fraction",
        "bank length fraction",
        "bank height / H",
        "suspended area fraction",
    ]
    .iter()
    .map(|n| plot::Series {
        name: n.to_string(),
        points: Vec::new(),
        labels: Vec::new(),
    })
    .collect();
    // At most about 500 points a curve: every step would draw thousands of markers.
    let rows = csv.lines().count().saturating_sub(1);
    let every = rows.div_ceil(500).max(1);
    for (n, line) in csv.lines().skip(1).enumerate() {
        if n % every != 0 && n + 1 != rows {
            continue;
        }
        let v: Vec<f64> = line
            .split(',')
            .map(|f| f.parse().unwrap_or(f64::NAN))
            .collect();
        if v.len() < 15 {
            continue;
        }
        // Columns 11..=14: bank area, bank length, bank height [m], suspended area.
        for (k, s) in series.iter_mut().enumerate() {
            let y = if k == 2 { v[13] / h } else { v[11 + k] };
            s.points.push((v[0], y));
        }
    }
    let bank = sim.bank();
    plot::write_line_plot(
        &format!(
            "{}: settled bank and suspension; bank height {:.3} m at t = {:.1} s",
            scene_label(sim),
            bank.height_max_m,
            sim.state.time * sim.scales.time
        ),
        "t [s]",
        "fraction [-]",
        &series,
        (false, false),
        path,
    )
}

/// The first multiple of `every` after `t` (a `t` within round-off of a multiple counts as past it).
fn next_multiple(t: f64, every: f64) -> f64 {
    ((t / every * (1.0 + 1e-12)).floor() + 1.0) * every
}

/// The marks of the concentration map: the arrested faces that hold particles back, the inlet
/// and outlet faces, and the packed cells, in metres.
fn map_marks(sim: &Simulation<'_>, total: &[f64]) -> plot::Marks {
    let g = &sim.grid;
    let (l, h) = (sim.scales.length, sim.scales.height);
    let (dx, dy) = (l / g.nx as f64, h / g.ny as f64);
    let (bx, by) = sim.state.face_b.split_at(g.xfaces());
    let mut m = plot::Marks::default();
    // A face counts where it stops particles: arrested, with suspension on one side
    // (output.suspended_threshold; a region of clear fluid whose faces all fail the criterion,
    // downstream of the bridge, is not marked face by face).
    let c_min = sim.scene.output.suspended_threshold;
    let holds = |i: usize, j: usize| total[j * g.nx + i] >= c_min;
    for j in 0..g.ny {
        for i in 0..=g.nx {
            let near = (i > 0 && holds(i - 1, j)) || (i < g.nx && holds(i, j));
            if bx[g.xface(i, j)] == 0.0 && near {
                let x = i as f64 * dx;
                m.arrested
                    .push(((x, j as f64 * dy), (x, (j + 1) as f64 * dy)));
            }
        }
    }
    for j in 0..=g.ny {
        for i in 0..g.nx {
            let near = (j > 0 && holds(i, j - 1)) || (j < g.ny && holds(i, j));
            if by[g.yface(i, j)] == 0.0 && near {
                let y = j as f64 * dy;
                m.arrested
                    .push(((i as f64 * dx, y), ((i + 1) as f64 * dx, y)));
            }
        }
    }
    let cmax = sim.scene.particles.max_concentration;
    for (k, &c) in total.iter().enumerate() {
        if c >= cmax * (1.0 - 1e-9) {
            let (i, j) = (k % g.nx, k / g.nx);
            m.packed
                .push(((i as f64 + 0.5) * dx, (j as f64 + 0.5) * dy));
        }
    }
    // The boundary faces the run uses (segments snapped to faces, the whole left edge where
    // there are outlet segments only); without segments the paper's left inlet and right outlet.
    match &sim.boundary {
        Some(b) => {
            for f in &b.faces {
                let (i, j) = (f.cell % g.nx, f.cell / g.nx);
                let seg = if f.y_face {
                    let y = if f.sign > 0.0 { 0.0 } else { h };
                    ((i as f64 * dx, y), ((i + 1) as f64 * dx, y))
                } else {
                    let x = if f.sign > 0.0 { 0.0 } else { l };
                    ((x, j as f64 * dy), (x, (j + 1) as f64 * dy))
                };
                if f.inlet {
                    &mut m.inlets
                } else {
                    &mut m.outlets
                }
                .push(seg);
            }
        }
        None => {
            m.inlets.push(((0.0, 0.0), (0.0, h)));
            m.outlets.push(((l, 0.0), (l, h)));
        }
    }
    m
}

/// The concentration map with the status and Delta p in the title.
fn write_map(sim: &Simulation<'_>, summary: &Summary, path: &Path) -> Result<()> {
    let status = match summary.status {
        Status::Completed => String::new(),
        s => format!("[{}] ", s.name().to_uppercase()),
    };
    let dp = &summary.pressure_drop;
    write_map_titled(sim, &status, Some((dp.dimensionless, dp.pa)), path)
}

/// The concentration map of the current state, `status` and Delta p (dimensionless, Pa; None
/// where the state's pressure is not solved yet) in its title.
fn write_map_titled(
    sim: &Simulation<'_>,
    status: &str,
    dp: Option<(f64, f64)>,
    path: &Path,
) -> Result<()> {
    let sc = &sim.scales;
    let total = sim.total_concentration();
    let map = plot::FieldMap {
        title: format!(
            "{status}{} ({}): C at t = {}{}",
            scene_label(sim),
            // The criterion the run used (the paper's "dynamic" scenes run velocity_window).
            sim.scene.bridging.typetag_name(),
            {
                let t = sim.state.time * sc.time;
                if t < 120.0 {
                    format!("{t:.1} s")
                } else {
                    format!("{:.1} min", t / 60.0)
                }
            },
            dp.map(|(d, pa)| format!(";  Δp = {d:.2} (dimensionless) = {pa:.4e} Pa"))
                .unwrap_or_default()
        ),
        values: &total,
        nx: sim.grid.nx,
        ny: sim.grid.ny,
        lx: sc.length,
        ly: sc.height,
        range: (0.0, sim.scene.particles.max_concentration),
        label: "C, particle volume fraction [-]".into(),
        marks: map_marks(sim, &total),
    };
    plot::write_field_map(&map, path)
}

/// Bytes a run of `scene` allocates, estimated from its grid and solver: the integrator's
/// fields and scratch (about 45 values per cell), and the solver's storage (multigrid: its
/// levels, about 1.4 times the finest level's vectors and operators; a direct factor: about
/// 2.3 n log2 n entries of L for the five-point matrix in a fill-reducing order, with its
/// indices; a Krylov method's work vectors).
pub fn memory_estimate(scene: &Scene) -> u64 {
    let n = (scene.grid.nx * scene.grid.ny) as f64;
    let faces = 2.0 * n + (scene.grid.nx + scene.grid.ny) as f64;
    let fields = 8.0 * (45.0 * n + 12.0 * faces);
    let label = scene.linear_solver.label();
    let solver = if label == "cholesky" || label == "lu" || label.contains("lagged_cholesky") {
        let factor = 2.3 * n * n.max(2.0).log2() * 16.0;
        if label == "lu" { 2.0 * factor } else { factor }
    } else {
        // GMRES's cycles may double up to MAX_CYCLE_BYTES of Arnoldi vectors.
        let vectors = scene.linear_solver.work_vectors().unwrap_or(10) as f64;
        let krylov = 8.0 * n * vectors
            + if label.starts_with("gmres") {
                crate::linsolve::ksp::MAX_CYCLE_BYTES as f64
            } else {
                0.0
            };
        let pc = if label.contains("multigrid") {
            1.4 * 110.0 * n
        } else {
            8.0 * 6.0 * n
        };
        krylov + pc
    };
    (fields + solver + 8.0 * 6.0 * n) as u64
}

/// What `check` verifies beyond the scene's own validation, as `run` does before it starts: the
/// memory estimate, the set-up (the scales it derives and their keys), and the work estimate.
pub fn preflight(scene: &Scene, max_memory: Option<u64>) -> Result<()> {
    refuse_if_too_big(scene, max_memory)?;
    // Its set-up is the run's own.
    refuse_endless(scene)
}

/// Cells above which the work estimate probes a coarsened copy of the grid: its set-up and
/// first solve cost about one step of the run itself, which on a grid of tens of millions of
/// cells is minutes.
const PROBE_CELLS: usize = 200_000;

/// Refuses a run that cannot finish within `numerics.max_steps`, or whose work (steps times
/// cells) exceeds `numerics.max_cell_steps`: the first step's bound (after the first pressure
/// solve, on a set-up of its own so the run is unchanged) is at least every later one's
/// wherever the particles spread into more cells, so the end time over it is a lower estimate
/// of the steps. On a grid of more than `PROBE_CELLS` cells the probe runs on a copy coarsened
/// by factors (rx, ry), and the fine grid's bound is at most 1 / max(rx / dt_x, ry / dt_y) from
/// the coarse one's x- and y-parts (a cell's rates scale with its size in each direction).
fn refuse_endless(scene: &Scene) -> Result<()> {
    let (nx, ny) = (scene.grid.nx, scene.grid.ny);
    let cells = (nx * ny) as f64;
    let (mut fx, mut fy) = (1usize, 1usize);
    while (nx / fx).max(1) * (ny / fy).max(1) > PROBE_CELLS {
        // Coarsen the direction with the smaller cells (in the unit square's terms) first.
        if nx / fx >= ny / fy { fx *= 2 } else { fy *= 2 }
    }
    let coarse;
    let probe_scene = if fx * fy > 1 {
        let sets = [
            format!("grid.nx={}", (nx / fx).max(1)),
            format!("grid.ny={}", (ny / fy).max(1)),
        ];
        coarse = Scene::from_str_with(&scene.resolved_toml()?, &sets, &scene.base_dir)?;
        &coarse
    } else {
        scene
    };
    let mut probe = match Simulation::new(probe_scene) {
        Ok(p) => p,
        // A coarse copy that does not set up (a segment narrower than its cells) gives no
        // estimate; the scene's own set-up error is the run's.
        Err(_) if fx * fy > 1 => return Ok(()),
        Err(e) => return Err(e),
    };
    if probe.solve_pressure().is_err() {
        // The run's own first solve fails the same way, and reports it with its outputs.
        return Ok(());
    }
    let c_in = if scene.injection.inlets.is_empty() {
        scene.injection.concentration
    } else {
        0.0
    };
    let stages = (scene.numerics.stages - 1) as f64;
    let t_end = probe.end_time();
    let dt = if fx * fy > 1 {
        let (rx, ry) = (
            nx as f64 / probe.grid.nx as f64,
            ny as f64 / probe.grid.ny as f64,
        );
        let (dx, dy) = probe.directional_dt(c_in);
        1.0 / (rx / dx).max(ry / dy)
    } else {
        probe.stable_dt(c_in)
    };
    let dt = (dt * stages).min(t_end);
    let steps = t_end / dt;
    let max = scene.numerics.max_steps as f64;
    if !(steps <= max) {
        return Err(Error::Scene(format!(
            "numerics.max_steps: this run needs at least {steps:.2e} steps (the first step is at most {} s of the {} s to simulate, numerics.end_time or injection.duration), more than numerics.max_steps = {}; check numerics.end_time, injection.duration, numerics.cfl, the inlet rate ({}) and the particles' settling velocity (particles.diameter, particles.density, fluid.density, fluid.viscosity, settling)",
            crate::params::short(dt * probe.scales.time),
            crate::params::short(scene.end_time()),
            scene.numerics.max_steps,
            scene.rate_keys()
        )));
    }
    let work = steps * cells;
    if !(work <= scene.numerics.max_cell_steps) {
        return Err(Error::Scene(format!(
            "numerics.max_cell_steps: this run needs at least {steps:.2e} steps of {cells:.2e} cells ({work:.2e} cell-steps), more than numerics.max_cell_steps = {:.2e}; use a coarser grid (grid.nx, grid.ny) or a shorter numerics.end_time, or raise numerics.max_cell_steps",
            scene.numerics.max_cell_steps
        )));
    }
    Ok(())
}

/// MemAvailable of /proc/meminfo \[bytes\], if it can be read.
pub fn available_memory() -> Option<u64> {
    let text = std::fs::read_to_string("/proc/meminfo").ok()?;
    let line = text.lines().find(|l| l.starts_with("MemAvailable:"))?;
    let kb: u64 = line.split_whitespace().nth(1)?.parse().ok()?;
    Some(kb * 1024)
}

fn refuse_if_too_big(scene: &Scene, limit: Option<u64>) -> Result<()> {
    let need = memory_estimate(scene);
    let (limit, what) = match limit {
        Some(l) => (l, "--max-memory"),
        None => match available_memory() {
            Some(a) => (a, "the machine's available memory"),
            None => return Ok(()),
        },
    };
    if need > 1_000_000_000 {
        eprintln!(
            "memory estimate of the {} x {} run: {:.1} GB (limit {:.1} GB)",
            scene.grid.nx,
            scene.grid.ny,
            need as f64 / 1e9,
            limit as f64 / 1e9
        );
    }
    if need > limit {
        return Err(Error::Scene(format!(
            "grid: a {} x {} run with {} needs about {:.2} GB, more than {what} ({:.2} GB); use a coarser grid",
            scene.grid.nx,
            scene.grid.ny,
            scene.linear_solver.label(),
            need as f64 / 1e9,
            limit as f64 / 1e9
        )));
    }
    Ok(())
}

/// A previous part of the run to continue (`resume`).
pub struct Resume {
    /// The checkpoint.
    pub checkpoint: Checkpoint,
    /// The time series up to it.
    pub csv: String,
}

/// Reads a run directory's checkpoint and scene to continue it: the scene (with its relative
/// paths resolved as in the original run) and what `run_scene` needs to go on.
pub fn load_resume(dir: &Path) -> Result<(Scene, Resume)> {
    let read = |name: &str| {
        let p = dir.join(name);
        std::fs::read(&p).map_err(|e| Error::io(&p, e))
    };
    if !dir.join(checkpoint::FILE).is_file() {
        // Say what the folder holds instead of only that the checkpoint is missing.
        let status = std::fs::read_to_string(dir.join("summary.json"))
            .ok()
            .and_then(|t| serde_json::from_str::<serde_json::Value>(&t).ok())
            .and_then(|v| v["status"].as_str().map(String::from));
        let what = match status.as_deref() {
            _ if !dir.is_dir() => "is not a folder".to_string(),
            Some("completed") => {
                "holds a completed run: there is nothing to resume (`proppant run` computes it again)"
                    .to_string()
            }
            Some("failed") => "holds a failed run, which leaves no checkpoint: start it again with `proppant run`".to_string(),
            Some(s) => format!("holds a run with status `{s}` but no {}", checkpoint::FILE),
            None => format!("holds no proppant run (no {} and no summary.json)", checkpoint::FILE),
        };
        return Err(Error::Scene(format!("{}: {what}", dir.display())));
    }
    let cp = Checkpoint::decode(&read(checkpoint::FILE)?)?;
    let text = String::from_utf8(read("scene.resolved.toml")?)
        .map_err(|_| Error::Scene("scene.resolved.toml: not UTF-8".into()))?;
    if sha256::hex(text.as_bytes()) != cp.scene_sha256 {
        return Err(Error::Scene(format!(
            "{}: scene.resolved.toml does not match the checkpoint's scene (SHA-256 differs); the folder was changed after the checkpoint",
            dir.display()
        )));
    }
    let scene = Scene::from_str_with(&text, &[], Path::new(&cp.base_dir))?;
    let csv = String::from_utf8(read("timeseries.csv")?)
        .map_err(|_| Error::Scene("timeseries.csv: not UTF-8".into()))?;
    // The series up to the checkpoint: its header, the initial state's row and one row per step
    // (the last one without its pressure, which the resumed run solves first).
    let rows: Vec<&str> = csv.lines().collect();
    if rows.len() < cp.state.step + 2 {
        return Err(Error::Scene(format!(
            "{}: timeseries.csv has {} rows, fewer than the checkpoint's {} steps",
            dir.display(),
            rows.len().saturating_sub(2),
            cp.state.step
        )));
    }
    // The checkpoint's last row, whose pressure the resumed run fills in, has every column.
    let columns = CSV_HEADER.trim_end().split(',').count();
    if rows[cp.state.step + 1].split(',').count() != columns {
        return Err(Error::Scene(format!(
            "{}: the last row of timeseries.csv up to the checkpoint does not have the {columns} columns of this version's series",
            dir.display()
        )));
    }
    let mut kept = rows[..cp.state.step + 2].join("\n");
    kept.push('\n');
    if sha256::hex(kept.as_bytes()) != cp.timeseries_sha256 {
        return Err(Error::Scene(format!(
            "{}: timeseries.csv does not match the checkpoint's (SHA-256 of its first {} rows differs); the folder was changed after the checkpoint",
            dir.display(),
            cp.state.step
        )));
    }
    for (_, name) in &cp.snapshots {
        let p = dir.join(name);
        if !p.is_file() {
            return Err(Error::io(
                &p,
                std::io::Error::other("a snapshot the checkpoint lists is missing"),
            ));
        }
    }
    Ok((
        scene,
        Resume {
            checkpoint: cp,
            csv: kept,
        },
    ))
}

/// Runs `scene` to its end time (or until stopped) and writes its outputs. The error of a run
/// that did not complete is returned after its outputs (status `failed` or `interrupted`) are
/// written; [`Error::exit_code`] gives the process's exit code.
pub fn run_scene(scene: &Scene, opts: &RunOptions) -> Result<Summary> {
    run_scene_from(scene, opts, None)
}

/// [`run_scene`], continuing from `resume` (whose run directory is `opts.out`).
pub fn run_scene_from(scene: &Scene, opts: &RunOptions, resume: Option<Resume>) -> Result<Summary> {
    // The time-step companion takes 2 s - 1 stages (twice the step); refuse before the run.
    let twice_stages = 2 * scene.numerics.stages - 1;
    if opts.estimate_time_error && twice_stages > crate::impes::MAX_STAGES {
        return Err(Error::Scene(format!(
            "--estimate-time-error: numerics.stages = {} needs a companion with {twice_stages} stages, more than {}; expected numerics.stages <= {}",
            scene.numerics.stages,
            crate::impes::MAX_STAGES,
            crate::impes::MAX_STAGES.div_ceil(2)
        )));
    }
    // The solver companion needs an iterative solve's tolerance; refuse before the run.
    let tight_rtol = if opts.estimate_solver_error {
        Some(solver_rtol(scene)? / 100.0)
    } else {
        None
    };
    let error_sets = if opts.estimate_error {
        Some(crate::estimate::companion_overrides(scene)?)
    } else {
        None
    };
    refuse_if_too_big(scene, opts.max_memory)?;
    if resume.is_none() {
        refuse_endless(scene)?;
    }
    // From here a signal stops the run cleanly, with its outputs marked interrupted.
    crate::interrupt::arm();
    let mut dir = match &opts.out {
        Some(d) => Some(RunDir::prepare(d)?),
        None => None,
    };
    let resolved = scene.resolved_toml()?;
    let meta = Meta {
        sha: sha256::hex(resolved.as_bytes()),
        resolved,
        started: resume
            .as_ref()
            .map(|r| r.checkpoint.started_utc.clone())
            .unwrap_or_else(utc_now),
        base_dir: scene.base_dir.display().to_string(),
    };
    let mut sim = Simulation::new(scene)?;
    let (mut csv, mut snapshots, mut wall_before) = (String::from(CSV_HEADER), Vec::new(), 0.0);
    let mut bed_profiles = Vec::new();
    if let Some(r) = resume {
        if r.checkpoint.scene_sha256 != meta.sha {
            return Err(Error::Scene(
                "the checkpoint belongs to another scene".into(),
            ));
        }
        if let Some(d) = &dir {
            // The snapshots so far join the new sets.
            for (_, name) in &r.checkpoint.snapshots {
                let from = d.target().join(name);
                std::fs::copy(&from, d.work().join(name)).map_err(|e| Error::io(&from, e))?;
            }
        }
        sim.restore(r.checkpoint.state, r.checkpoint.stats)?;
        if let Some(m) = &r.checkpoint.solver_lag {
            sim.restore_lag(m)?;
        }
        csv = r.csv;
        snapshots = r.checkpoint.snapshots;
        bed_profiles = r.checkpoint.bed_profiles;
        wall_before = r.checkpoint.wall_time_s;
    }
    // A series starts with the initial state: clean fluid, and the pressure of its first
    // solve (on a copy of the set-up, so the run itself, its guesses included, is unchanged).
    if scene.output.vtk_every > 0
        && sim.state.step == 0
        && let Some(d) = &dir
    {
        let mut first = Simulation::new(scene)?;
        first.solve_pressure()?;
        let name = format!("fields_{:07}.vti", 0);
        vtk::write_vti(&first, &d.work().join(&name))?;
        snapshots.push((0.0, name));
    }
    let bar = opts.progress.then(|| {
        let b = ProgressBar::new(1000);
        b.set_style(
            ProgressStyle::with_template(
                "{prefix:>28} [{bar:30}] {percent:>3}% {elapsed_precise} ETA {eta} {msg}",
            )
            .unwrap_or_else(|_| ProgressStyle::default_bar())
            .progress_chars("=> "),
        );
        b.set_prefix(opts.label.clone());
        match &opts.bars {
            Some(m) => m.add(b),
            None => b,
        }
    });
    let next_checkpoint = match opts.checkpoint_every {
        Some(Every::Seconds(dt)) => sim.state.time + dt / sim.scales.time,
        Some(Every::Steps(n)) => (sim.state.step + n) as f64,
        None => f64::INFINITY,
    };
    // The last row of the series waits for its state's pressure: the initial state's, or the
    // checkpoint's last row.
    let pending = match csv.trim_end().rsplit_once('\n') {
        Some((done, last)) if sim.state.step > 0 => {
            let row = last.split(',').map(String::from).collect();
            csv = format!("{done}\n");
            row
        }
        _ => row_of(&sim, 0.0, 0),
    };
    // The first multiple of output.map_every after the state's time (a resumed run's maps so
    // far are among its snapshots).
    let map_every = scene
        .output
        .map_every
        .filter(|_| scene.output.png)
        .map(|s| s / sim.scales.time);
    let next_map = map_every.map_or(f64::INFINITY, |e| next_multiple(sim.state.time, e));
    let mut rec = Recorder {
        csv,
        pending: Some(pending),
        bar,
        t_end: sim.end_time(),
        vtk_every: scene.output.vtk_every,
        map_every,
        next_map,
        dir: dir.as_mut(),
        snapshots,
        bed_profiles,
        meta: &meta,
        until: opts.until,
        every: opts.checkpoint_every,
        next_checkpoint,
        wall_before,
        t0: Instant::now(),
        failed_write: None,
    };
    let res = sim.run(&mut rec);
    if let Some(bar) = &rec.bar {
        bar.finish_and_clear();
    }
    if matches!(res, Ok(RunEnd::Completed)) {
        rec.complete_row(
            sim.pressure_drop(),
            sim.scales.pressure,
            sim.final_solve.as_ref(),
        );
    }
    let (status, err) = match res {
        _ if rec.failed_write.is_some() => (Status::Failed, rec.failed_write.take()),
        Ok(RunEnd::Completed) => match plausible(&sim) {
            Ok(()) => (Status::Completed, None),
            Err(e) => (Status::Failed, Some(e)),
        },
        Ok(RunEnd::Stopped) => {
            let why = if crate::interrupt::requested() {
                "interrupted by a signal".to_string()
            } else {
                format!("stopped at --until {} s", opts.until.unwrap_or(0.0))
            };
            let e = Error::Interrupted(format!(
                "{why} at t = {} s (step {}); {}",
                crate::params::short(sim.state.time * sim.scales.time),
                sim.state.step,
                opts.continue_hint
                    .as_deref()
                    .unwrap_or("`proppant resume DIR` continues it")
            ));
            (Status::Interrupted, Some(e))
        }
        Err(e) => (Status::Failed, Some(e)),
    };
    let mut summary = rec.summary(&sim, status, err.as_ref().map(|e| e.to_string()));
    let dp = summary.pressure_drop.dimensionless;
    if status == Status::Completed {
        if let Some(sets) = &error_sets {
            let mut runs = Vec::with_capacity(3);
            for set in sets {
                runs.push(companion_run(scene, set)?);
            }
            if let Ok(runs) = <[_; 3]>::try_from(runs) {
                summary.error_estimate =
                    Some(crate::estimate::ErrorEstimate::from_companions(dp, runs));
            }
        }
        if opts.estimate_time_error {
            summary.time_error_estimate = Some(crate::output::summary::TimeErrorEstimate {
                companion_stages: twice_stages,
                delta: companion(scene, &[format!("numerics.stages={twice_stages}")], dp)?,
            });
        }
        if let Some(rtol) = tight_rtol {
            summary.solver_error_estimate = Some(crate::output::summary::SolverErrorEstimate {
                companion_rtol: rtol,
                delta: companion(scene, &[format!("linear_solver.rtol={rtol:e}")], dp)?,
            });
        }
    }
    if rec.dir.is_some() {
        let written = rec.publish(&sim, &summary, true)?;
        if status != Status::Completed
            && let Some(d) = &opts.out
        {
            eprintln!(
                "{}: status {}; wrote {}",
                d.display(),
                status.name(),
                written.join(", ")
            );
        }
    }
    match err {
        Some(e) => Err(e),
        None => Ok(summary),
    }
}

/// A completed run's final state is checked for what cannot be physical: non-finite fields or
/// pressure, and a negative pressure drop while fluid is injected into a channel that loses none
/// (with leak-off or opening walls, a loss above the injection draws fluid in through the
/// outlet, and the drop is then negative).
fn plausible(sim: &Simulation<'_>) -> Result<()> {
    let dp = sim.pressure_drop();
    let fail = |msg: String| Error::Run {
        time: sim.state.time * sim.scales.time,
        step: sim.state.step,
        msg,
    };
    if !crate::kernels::all_finite(&sim.state.c) || !crate::kernels::all_finite(&sim.state.p) {
        return Err(fail("the final fields are not finite".into()));
    }
    if !(dp * sim.scales.pressure).is_finite() {
        return Err(fail(format!(
            "the pressure drop {dp} (x {:e} Pa) is not finite: check fluid.viscosity and numerics.velocity_scale",
            sim.scales.pressure
        )));
    }
    let sinks = !sim.scene.leakoff.is_none() || !sim.scene.channel.width.is_static();
    // With segments the drop is taken above each column's hydrostatic pressure, which a heavy
    // slurry column at the inlets can make negative.
    if dp < 0.0 && sim.scales.inlet_velocity > 0.0 && !sinks && sim.boundary.is_none() {
        return Err(fail(format!(
            "the pressure drop {dp:e} is negative while fluid is injected, which no physical run gives: check numerics.velocity_scale (U = {:e} m/s against an inlet velocity of {:e} m/s) and the closures' parameters",
            sim.scales.velocity, sim.scales.inlet_velocity_si
        )));
    }
    Ok(())
}

/// The scene's Krylov tolerance `linear_solver.rtol` (an error for a direct solver).
fn solver_rtol(scene: &Scene) -> Result<f64> {
    scene.linear_solver.rtol().ok_or_else(|| {
        let iterative: Vec<String> = crate::registry::of_kind(crate::registry::Kind::LinearSolver)
            .iter()
            .filter(|e| (e.default)().contains_key("rtol"))
            .map(|e| e.name.to_string())
            .collect();
        Error::Scene(format!(
            "--estimate-solver-error: linear_solver.type = \"{}\" has no linear_solver.rtol; expected an iterative solver ({}) whose tolerance the companion tightens",
            scene.linear_solver.typetag_name(),
            iterative.join(", ")
        ))
    })
}

/// A quiet companion run of `scene` with the overrides `sets`.
pub fn companion_run(scene: &Scene, sets: &[String]) -> Result<crate::estimate::CompanionRun> {
    let sc = Scene::from_str_with(&scene.resolved_toml()?, sets, &scene.base_dir)?;
    let mut c = Simulation::new(&sc)?;
    let t = Instant::now();
    c.run(&mut crate::impes::Quiet)?;
    Ok(crate::estimate::CompanionRun {
        grid: [sc.grid.nx, sc.grid.ny],
        stages: sc.numerics.stages,
        pressure_drop: c.pressure_drop(),
        wall_time_s: t.elapsed().as_secs_f64(),
    })
}

/// A quiet companion run of `scene` with the overrides `sets`: its Delta p, its distance from
/// the run's `dp`, and its wall time.
fn companion(scene: &Scene, sets: &[String], dp: f64) -> Result<CompanionDelta> {
    let c = companion_run(scene, sets)?;
    let e = (dp - c.pressure_drop).abs();
    Ok(CompanionDelta {
        companion_pressure_drop: c.pressure_drop,
        pressure_drop: e,
        relative: e / dp.abs().max(1e-300),
        wall_time_s: c.wall_time_s,
    })
}

/// Runs every scene of `work` with its options on `jobs` threads (each run is single-threaded;
/// two runs on two cores share the memory bandwidth). `done` is called as each run finishes.
/// Results come back in the order of `work`.
///
/// The runs expected to be longest start first, so that the jobs finish close together (a long
/// run started last runs alone on one core): heavier particles first (their gravity currents
/// shorten the step: the sand scenes take 7-20 times the steps of the neutral ones), then longer
/// end times; ties keep the order of `work`.
pub fn run_pool(
    work: &[(Scene, RunOptions)],
    jobs: usize,
    done: &(dyn Fn(&RunOptions, &Summary) + Sync),
) -> Vec<Result<Summary>> {
    let key = |sc: &Scene| {
        let contrast = (sc.particles.density - sc.fluid.density).abs() / sc.fluid.density;
        (contrast, sc.end_time())
    };
    let mut order: Vec<usize> = (0..work.len()).collect();
    // Descending; the sort is stable.
    order.sort_by(|&a, &b| {
        let (ka, kb) = (key(&work[a].0), key(&work[b].0));
        kb.0.total_cmp(&ka.0).then(kb.1.total_cmp(&ka.1))
    });
    let next = AtomicUsize::new(0);
    let results: Mutex<Vec<Option<Result<Summary>>>> =
        Mutex::new((0..work.len()).map(|_| None).collect());
    std::thread::scope(|s| {
        for _ in 0..jobs.clamp(1, work.len().max(1)) {
            s.spawn(|| {
                while let Some(&i) = order.get(next.fetch_add(1, Ordering::SeqCst)) {
                    let (sc, opts) = &work[i];
                    let r = run_scene(sc, opts);
                    if let Ok(summary) = &r {
                        done(opts, summary);
                    }
                    if let Ok(mut v) = results.lock() {
                        v[i] = Some(r);
                    }
                }
            });
        }
    });
    let results = results.into_inner().unwrap_or_else(|e| e.into_inner());
    results
        .into_iter()
        .zip(work)
        .map(|(r, (_, opts))| {
            r.unwrap_or_else(|| {
                Err(Error::Run {
                    time: 0.0,
                    step: 0,
                    msg: format!("{}: the run's thread panicked", opts.label),
                })
            })
        })
        .collect()
}
