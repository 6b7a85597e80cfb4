//! The command line. The application binary (`plugins/app`) links every plugin and calls
//! [`main`]; tests call [`run`] in-process.

use std::path::PathBuf;

use anyhow::{Context, anyhow, bail};
use clap::{Parser, Subcommand};

use proppant::registry::{self, Kind};
use proppant::run::{Every, RunOptions, run_scene, run_scene_from};
use proppant::scene::Scene;

/// Exit codes, as `--help` states them.
const EXIT_CODES: &str = "Exit codes: 0 completed; 2 usage or scene error (nothing was run); 3 numerical failure (divergence, non-finite values, numerics.max_steps reached); 4 I/O error; 130 interrupted (SIGINT, SIGTERM or --until: a checkpoint was written, `proppant resume DIR` continues the run).";

/// proppant: proppant transport and bridging in hydraulic fractures.
#[derive(Debug, Parser)]
#[command(name = "proppant", version, about, long_about = None, after_help = EXIT_CODES)]
pub struct Cli {
    #[command(subcommand)]
    command: Option<Command>,
    /// Without a command: run the paper comparison at the paper's 301 x 101 mesh.
    #[arg(long)]
    full: bool,
    /// Without a command: output folder of the paper comparison.
    #[arg(long, default_value = "out/paper")]
    out: PathBuf,
}

#[derive(Debug, Subcommand)]
enum Command {
    /// List registered closures and solvers with their parameters and defaults.
    List {
        /// Only this kind (width, bridging, settling, rheology, packing, leakoff, deposition, erosion, linear_solver, preconditioner).
        kind: Option<String>,
        /// Print JSON.
        #[arg(long)]
        json: bool,
        /// Print Markdown (docs/closures.md; every kind).
        #[arg(long, conflicts_with_all = ["json", "kind"])]
        markdown: bool,
    },
    /// Regenerate the generated parts of the documentation (docs/closures.md, the scene keys and
    /// the command line in docs/guide.md) from the registry and the declarations.
    Docs {
        /// The documentation folder.
        #[arg(default_value = "docs")]
        dir: PathBuf,
        /// Write nothing; fail (exit code 2) naming each file that is out of date.
        #[arg(long)]
        check: bool,
    },
    /// Validate a scene and print it fully resolved (every default filled in).
    Check {
        /// Scene file (TOML, SI units).
        scene: PathBuf,
        /// Override a value by its dotted TOML path, e.g. --set bridging.factor=2.6.
        #[arg(long = "set", value_name = "KEY=VALUE")]
        sets: Vec<String>,
    },
    /// Run a scene.
    Run {
        /// Scene file (TOML, SI units).
        scene: PathBuf,
        /// Override a value by its dotted TOML path.
        #[arg(long = "set", value_name = "KEY=VALUE")]
        sets: Vec<String>,
        /// Output folder.
        #[arg(long, default_value = "out/run")]
        out: PathBuf,
        /// No progress bar.
        #[arg(long)]
        quiet: bool,
        /// Also run on the meshes coarser by 2 and 4 and with twice the time step, and report
        /// the error bar of Delta p (Richardson where the observed order is in [0.5, 3], else
        /// the coarse difference marked not converged, plus the time-step part).
        #[arg(long)]
        estimate_error: bool,
        /// Also run with twice the time step (numerics.stages 2 s - 1) and report a Delta p
        /// time-step error estimate.
        #[arg(long)]
        estimate_time_error: bool,
        /// Also run with every pressure solve converged 100 times further (linear_solver.rtol /
        /// 100) and report how far Delta p moves.
        #[arg(long)]
        estimate_solver_error: bool,
        #[command(flatten)]
        stops: Stops,
    },
    /// Continue an interrupted or checkpointed run in its folder, to the same result, bit for
    /// bit, as the run done in one go.
    Resume {
        /// The run's output folder (it holds checkpoint.cbor).
        dir: PathBuf,
        /// No progress bar.
        #[arg(long)]
        quiet: bool,
        #[command(flatten)]
        stops: Stops,
    },
    /// Compare finished (or stopped) run folders: Delta p over time overlaid, the final maps
    /// one above the other, and a table of their summaries.
    Compare {
        /// Run folders (each written by `proppant run`).
        #[arg(required = true)]
        dirs: Vec<PathBuf>,
        /// Folder for delta_p.png and maps.png.
        #[arg(long, default_value = "out/compare")]
        out: PathBuf,
    },
    /// Run a scene at a sequence of settings and report speed against error.
    Study {
        /// Scene file.
        scene: PathBuf,
        /// Number of levels.
        #[arg(long, default_value_t = 4)]
        levels: usize,
        /// What to vary.
        #[arg(long, value_enum, default_value = "grid")]
        vary: VaryArg,
        /// Override a scene value (every level).
        #[arg(long = "set", value_name = "KEY=VALUE")]
        sets: Vec<String>,
        /// Output folder.
        #[arg(long, default_value = "out/study")]
        out: PathBuf,
    },
    /// Capture a scene's pressure systems and run every registered solver configuration on them.
    Solvers {
        /// Scene file.
        scene: PathBuf,
        /// Simulated times in seconds at which to capture (default: start and end).
        #[arg(long = "at", value_name = "SECONDS")]
        at: Vec<f64>,
        /// Override a scene value.
        #[arg(long = "set", value_name = "KEY=VALUE")]
        sets: Vec<String>,
        /// Output folder for the table, CSV and bar chart.
        #[arg(long, default_value = "out/solvers")]
        out: PathBuf,
        /// Also write the matrices and right-hand sides in Matrix Market format here.
        #[arg(long)]
        export: Option<PathBuf>,
    },
    /// Draw the domain of bridge existence (paper Figs 7 and 14) and print its numbers.
    BridgingMap {
        /// Loose (Fig 7 parameters) or close (Fig 14) packing.
        #[arg(long, value_enum, default_value = "loose")]
        packing: PackingArg,
        /// Paper or consistent equations.
        #[arg(long, value_enum, default_value = "paper")]
        mode: ModeArg,
        /// Override a parameter: alpha, alpha_w, shear_modulus, poisson, radius, crushing_stress, viscosity, beta_deg.
        #[arg(long = "set", value_name = "NAME=VALUE")]
        sets: Vec<String>,
        /// Output folder.
        #[arg(long, default_value = "out/bridging-map")]
        out: PathBuf,
    },
    /// Benchmark whole runs: the eight paper scenes, per-scene wall time, steps and time per
    /// step by phase, and the cost of closures that are off.
    Bench {
        /// Cells along x.
        #[arg(long, default_value_t = 301)]
        nx: usize,
        /// Cells along y.
        #[arg(long, default_value_t = 101)]
        ny: usize,
        /// Scenes run at once (one thread each).
        #[arg(long, default_value_t = 2)]
        jobs: usize,
        /// Override a value in every scene, e.g. --set linear_solver.type=cholesky.
        #[arg(long = "set", value_name = "KEY=VALUE")]
        sets: Vec<String>,
        /// An earlier bench.csv of the same grid (e.g. from `bench --set numerics.cfl=0.05625`;
        /// examples/reference/ has that one at 301 x 101): adds each scene's relative Delta p
        /// error against it.
        #[arg(long, value_name = "BENCH_CSV")]
        reference: Option<PathBuf>,
        /// Output folder for bench.md, bench.csv and bench.png.
        #[arg(long, default_value = "out/bench")]
        out: PathBuf,
    },
    /// Run a parameter sweep: every point of a sweep file's axes, N at a time or as a Slurm
    /// job array; rerun, it keeps the completed points and runs the rest.
    Sweep {
        /// Sweep file (TOML): `scenes`, `[axes]`, `mode`, `[set]` (docs/guide.md "Sweeps").
        file: PathBuf,
        /// Output folder: runs/<id>/ per point, sweep.csv, sweep.png.
        #[arg(long, default_value = "out/sweep")]
        out: PathBuf,
        /// Runs at once (default: the cores).
        #[arg(long)]
        jobs: Option<usize>,
        /// Override a value in every point.
        #[arg(long = "set", value_name = "KEY=VALUE")]
        sets: Vec<String>,
        /// Run nothing: build sweep.csv and sweep.png from the finished points and list the
        /// missing and failed ones.
        #[arg(long, conflicts_with = "slurm")]
        collect: bool,
        /// Submit the points not completed as a Slurm job array (sbatch) instead of running them.
        #[arg(long)]
        slurm: bool,
        /// Slurm partition.
        #[arg(long, requires = "slurm")]
        partition: Option<String>,
        /// Slurm time limit per task, HH:MM:SS.
        #[arg(long, requires = "slurm")]
        time: Option<String>,
        /// Slurm array tasks at once.
        #[arg(long, requires = "slurm")]
        max_parallel: Option<usize>,
        /// A further #SBATCH argument, e.g. --slurm-arg=--account=abc (repeatable).
        #[arg(long = "slurm-arg", requires = "slurm", allow_hyphen_values = true)]
        slurm_args: Vec<String>,
    },
    /// One point of a submitted sweep (what each Slurm array task runs).
    #[command(hide = true)]
    SweepTask {
        /// The sweep's output folder (it holds manifest.json).
        dir: PathBuf,
        /// The point's index in the manifest (SLURM_ARRAY_TASK_ID).
        index: usize,
    },
    /// Run the paper's eight scenes and print Table 1 beside the paper's values.
    Paper {
        /// The paper's 301 x 101 mesh (default: 150 x 50).
        #[arg(long)]
        full: bool,
        /// Cells along x (overrides --full).
        #[arg(long)]
        nx: Option<usize>,
        /// Cells along y.
        #[arg(long)]
        ny: Option<usize>,
        /// Override a value in every scene.
        #[arg(long = "set", value_name = "KEY=VALUE")]
        sets: Vec<String>,
        /// Output folder.
        #[arg(long, default_value = "out/paper")]
        out: PathBuf,
        /// No progress bar.
        #[arg(long)]
        quiet: bool,
        /// Runs at once (one thread each; default 2).
        #[arg(long, default_value_t = 2)]
        jobs: usize,
        /// No error bars: skip the three companion runs of every entry.
        #[arg(long)]
        no_estimates: bool,
    },
}

/// Checkpoints and stops of `run` and `resume`.
#[derive(Debug, clap::Args)]
struct Stops {
    /// Write a checkpoint (and the outputs so far, marked interrupted) every this many
    /// simulated seconds (`600`, `600s`) or steps (`500steps`).
    #[arg(long, value_name = "EVERY", value_parser = parse_every)]
    checkpoint_every: Option<Every>,
    /// Stop at the first step ending at or after this simulated time (seconds), with a checkpoint
    /// (exit code 130).
    #[arg(long, value_name = "SECONDS", value_parser = parse_seconds)]
    until: Option<f64>,
    /// Refuse to start a run whose estimated memory exceeds this (bytes, or with K, M, G);
    /// default: the machine's available memory.
    #[arg(long, value_name = "BYTES", value_parser = parse_bytes)]
    max_memory: Option<u64>,
}

fn parse_every(s: &str) -> Result<Every, String> {
    let t = s.trim();
    let bad = || format!("expected simulated seconds (600, 600s) or steps (500steps), got `{s}`");
    if let Some(n) = t.strip_suffix("steps").or_else(|| t.strip_suffix("step")) {
        let n: usize = n.trim().parse().map_err(|_| bad())?;
        return if n >= 1 {
            Ok(Every::Steps(n))
        } else {
            Err(bad())
        };
    }
    let v: f64 = t
        .strip_suffix('s')
        .unwrap_or(t)
        .trim()
        .parse()
        .map_err(|_| bad())?;
    if v.is_finite() && v > 0.0 {
        Ok(Every::Seconds(v))
    } else {
        Err(bad())
    }
}

fn parse_seconds(s: &str) -> Result<f64, String> {
    match s
        .trim()
        .strip_suffix('s')
        .unwrap_or(s.trim())
        .trim()
        .parse::<f64>()
    {
        Ok(v) if v.is_finite() && v >= 0.0 => Ok(v),
        _ => Err(format!("expected simulated seconds >= 0, got `{s}`")),
    }
}

/// The largest `--max-memory`: 1 PB (above it the limit means nothing on any machine, and a
/// float of that size no longer converts to bytes).
const MAX_MEMORY_LIMIT: f64 = 1e15;

fn parse_bytes(s: &str) -> Result<u64, String> {
    let t = s.trim();
    let (num, mult) = match t.chars().last() {
        Some('K' | 'k') => (&t[..t.len() - 1], 1e3),
        Some('M' | 'm') => (&t[..t.len() - 1], 1e6),
        Some('G' | 'g') => (&t[..t.len() - 1], 1e9),
        _ => (t, 1.0),
    };
    let v: f64 = num
        .trim()
        .parse()
        .map_err(|_| format!("expected bytes (e.g. 4G, 500M), got `{s}`"))?;
    if v.is_finite() && v > 0.0 && v * mult <= MAX_MEMORY_LIMIT {
        Ok((v * mult) as u64)
    } else if v.is_finite() && v > 0.0 {
        Err(format!("expected at most 1000000G, got `{s}`"))
    } else {
        Err(format!("expected bytes > 0, got `{s}`"))
    }
}

#[derive(Debug, Clone, Copy, clap::ValueEnum)]
enum VaryArg {
    Grid,
    Cfl,
    Tolerance,
    Limiter,
    Solver,
    /// The adaptive pressure update's `numerics.pressure_tol`.
    Pressure,
    /// The transport's Runge-Kutta stages `numerics.stages` (8, 6, 4, 3, 2; reference: 2 stages
    /// at a quarter of the Courant number).
    Stages,
}

#[derive(Debug, Clone, Copy, clap::ValueEnum)]
enum PackingArg {
    Loose,
    Close,
}

#[derive(Debug, Clone, Copy, clap::ValueEnum)]
enum ModeArg {
    Paper,
    Consistent,
}

/// The default mesh of the no-argument run: chosen so the newcomer's first command takes a few
/// minutes on a 2-core machine (see README for the measurement).
pub const DEFAULT_PAPER_GRID: (usize, usize) = (150, 50);

fn list(kind: Option<&str>, json: bool) -> anyhow::Result<String> {
    let kinds: Vec<Kind> = match kind {
        None => Kind::ALL.to_vec(),
        Some(k) => vec![Kind::from_name(k).with_context(|| {
            format!(
                "unknown kind `{k}`; valid kinds: {}",
                Kind::ALL
                    .iter()
                    .map(|k| k.name())
                    .collect::<Vec<_>>()
                    .join(", ")
            )
        })?],
    };
    if json {
        let mut v = Vec::new();
        for e in registry::entries()
            .into_iter()
            .filter(|e| kinds.contains(&e.kind))
        {
            let default = (e.default)();
            v.push(serde_json::json!({
                "kind": e.kind.name(),
                "name": e.name,
                "summary": e.summary,
                "crate": e.crate_name,
                "scene_key": e.kind.scene_key(),
                "parameters": e.params.iter().map(|p| serde_json::json!({
                    "name": p.name, "doc": p.doc,
                    "unit": p.unit,
                    "expected": p.expected(),
                    "default": default.get(p.name).map(|v| serde_json::to_value(v).unwrap_or_default()),
                })).collect::<Vec<_>>(),
            }));
        }
        return Ok(serde_json::to_string_pretty(&v)?);
    }
    let mut s = String::new();
    for k in kinds {
        s.push_str(&format!("{} ([{}] type = ...)\n", k.name(), k.scene_key()));
        for e in registry::of_kind(k) {
            s.push_str(&format!(
                "  {:<16} {}  [{}]\n",
                e.name, e.summary, e.crate_name
            ));
            let default = (e.default)();
            for p in e.params {
                let d = default
                    .get(p.name)
                    .map(|v| v.to_string())
                    .unwrap_or_else(|| "-".into());
                let unit = if p.unit.is_empty() || p.unit == "-" {
                    String::new()
                } else {
                    format!(" [{}]", p.unit)
                };
                s.push_str(&format!(
                    "      {:<24} = {:<10} {} ({}{unit})\n",
                    p.name,
                    d,
                    p.doc,
                    p.expected()
                ));
            }
        }
    }
    Ok(s)
}

/// Runs the command line with `args` (the first is the program name); returns what to print.
pub fn run<I, T>(args: I) -> anyhow::Result<String>
where
    I: IntoIterator<Item = T>,
    T: Into<std::ffi::OsString> + Clone,
{
    let cli = match Cli::try_parse_from(args) {
        Ok(c) => c,
        // Help and version are answers, not errors.
        Err(e) if !e.use_stderr() => return Ok(e.render().to_string()),
        Err(e) => return Err(Usage(e.render().to_string()).into()),
    };
    dispatch(cli)
}

/// A command-line usage error, already worded by clap (exit code 2).
#[derive(Debug)]
struct Usage(String);

impl std::fmt::Display for Usage {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        let s = self.0.trim_end();
        write!(f, "{}", s.strip_prefix("error: ").unwrap_or(s))
    }
}

impl std::error::Error for Usage {}

/// The exit code of an error: the library's own (see `EXIT_CODES`), 2 for usage errors.
fn exit_code(e: &anyhow::Error) -> u8 {
    e.chain()
        .find_map(|c| c.downcast_ref::<proppant::Error>())
        .map_or(2, proppant::Error::exit_code)
}

/// The line of a finished or continued run.
fn run_report(name: &str, s: &proppant::output::summary::Summary, out: &std::path::Path) -> String {
    format!(
        "{}: dp = {:.6} ({:.6e} Pa), {} steps, {:.2} s wall (solve {:.2} s), mass error {:.2e}, max C {:.4}\nwrote {}\n",
        name,
        s.pressure_drop.dimensionless,
        s.pressure_drop.pa,
        s.steps,
        s.wall_time_s,
        s.time_per_phase_s.solve + s.time_per_phase_s.solver_setup,
        s.mass_balance.relative_error,
        s.concentration.max,
        out.display()
    )
}

fn dispatch(cli: Cli) -> anyhow::Result<String> {
    match cli.command {
        Some(Command::List { markdown: true, .. }) => Ok(crate::docs::closures_markdown()),
        Some(Command::List { kind, json, .. }) => list(kind.as_deref(), json),
        Some(Command::Docs { dir, check }) => crate::docs::run(&dir, check),
        Some(Command::Sweep {
            file,
            out,
            jobs,
            sets,
            collect,
            slurm,
            partition,
            time,
            max_parallel,
            slurm_args,
        }) => {
            if collect {
                crate::sweep::collect(&file, &out, &sets)
            } else if slurm {
                crate::sweep::submit(
                    &file,
                    &out,
                    &sets,
                    &crate::sweep::Slurm {
                        partition,
                        time,
                        max_parallel,
                        args: slurm_args,
                    },
                )
            } else {
                let jobs = jobs
                    .unwrap_or_else(|| std::thread::available_parallelism().map_or(1, |n| n.get()));
                crate::sweep::run(&file, &out, jobs, &sets)
            }
        }
        Some(Command::SweepTask { dir, index }) => crate::sweep::task(&dir, index),
        Some(Command::Check { scene, sets }) => {
            let sc = load_scene(&scene, &sets)?;
            // What `run` checks before it starts: memory, set-up, work.
            proppant::run::preflight(&sc, None)?;
            Ok(format!(
                "# {}: valid\n{}",
                scene.display(),
                sc.resolved_toml()?
            ))
        }
        Some(Command::Run {
            scene,
            sets,
            out,
            quiet,
            estimate_error,
            estimate_time_error,
            estimate_solver_error,
            stops,
        }) => {
            let sc = load_scene(&scene, &sets)?;
            let label = if sc.name.is_empty() {
                scene.display().to_string()
            } else {
                sc.name.clone()
            };
            let s = run_scene(
                &sc,
                &RunOptions {
                    out: Some(out.clone()),
                    progress: !quiet,
                    label,
                    estimate_error,
                    estimate_time_error,
                    estimate_solver_error,
                    bars: None,
                    checkpoint_every: stops.checkpoint_every,
                    until: stops.until,
                    max_memory: stops.max_memory,
                    continue_hint: None,
                },
            )?;
            let est = s
                .error_estimate
                .as_ref()
                .map(|e| {
                    let [h, q] = &e.mesh.companions;
                    let t = &e.time.companion;
                    let (meshes, doubled) = e.companions_text(4);
                    format!(
                        "error bar of dp: {} ({:.2e} relative; {}): mesh {:.3e} ({meshes}), step {:.3e} (twice the step: {doubled}); companions {:.2} s\n",
                        e.format(s.pressure_drop.dimensionless),
                        e.relative,
                        e.method,
                        e.mesh.error,
                        e.time.error,
                        h.wall_time_s + q.wall_time_s + t.wall_time_s
                    )
                })
                .unwrap_or_default()
                + &s.time_error_estimate
                    .as_ref()
                    .map(|e| {
                        format!(
                            "estimated time-step error of dp: {:.3e} ({:.2e} relative; companion with {} stages {:.4}, {:.2} s)\n",
                            e.delta.pressure_drop,
                            e.delta.relative,
                            e.companion_stages,
                            e.delta.companion_pressure_drop,
                            e.delta.wall_time_s
                        )
                    })
                    .unwrap_or_default()
                + &s.solver_error_estimate
                    .as_ref()
                    .map(|e| {
                        format!(
                            "estimated linear-solver error of dp: {:.3e} ({:.2e} relative; companion at rtol {:.0e} {:.4}, {:.2} s)\n",
                            e.delta.pressure_drop,
                            e.delta.relative,
                            e.companion_rtol,
                            e.delta.companion_pressure_drop,
                            e.delta.wall_time_s
                        )
                    })
                    .unwrap_or_default()
                + &chatter_note(&s);
            Ok(est + &run_report(&sc.name, &s, &out))
        }
        Some(Command::Resume { dir, quiet, stops }) => {
            let (sc, resume) = proppant::run::load_resume(&dir)?;
            let s = run_scene_from(
                &sc,
                &RunOptions {
                    out: Some(dir.clone()),
                    progress: !quiet,
                    label: sc.name.clone(),
                    checkpoint_every: stops.checkpoint_every,
                    until: stops.until,
                    max_memory: stops.max_memory,
                    ..RunOptions::default()
                },
                Some(resume),
            )?;
            Ok(run_report(&sc.name, &s, &dir) + &chatter_note(&s))
        }
        Some(Command::Compare { dirs, out }) => crate::compare::run(&dirs, &out),
        Some(Command::Study {
            scene,
            levels,
            vary,
            sets,
            out,
        }) => {
            use crate::study::Vary;
            let text = std::fs::read_to_string(&scene)
                .with_context(|| format!("cannot read {}", scene.display()))?;
            let base = scene
                .parent()
                .map(std::path::Path::to_path_buf)
                .unwrap_or_default();
            let vary = match vary {
                VaryArg::Grid => Vary::Grid,
                VaryArg::Cfl => Vary::Cfl,
                VaryArg::Tolerance => Vary::Tolerance,
                VaryArg::Limiter => Vary::Limiter,
                VaryArg::Solver => Vary::Solver,
                VaryArg::Pressure => Vary::Pressure,
                VaryArg::Stages => Vary::Stages,
            };
            if !(2..=8).contains(&levels) {
                bail!("--levels: expected 2 to 8, got {levels}");
            }
            Ok(crate::study::run(&text, &base, &sets, vary, levels, &out)?)
        }
        Some(Command::Solvers {
            scene,
            at,
            sets,
            out,
            export,
        }) => {
            let sc = load_scene(&scene, &sets)?;
            let t_end = sc.end_time();
            if let Some(t) = at
                .iter()
                .find(|t| !(t.is_finite() && **t >= 0.0 && **t <= t_end))
            {
                bail!("--at: expected times in [0, {t_end}] s (the scene's end time), got {t}");
            }
            let times = if at.is_empty() {
                vec![0.0, sc.end_time()]
            } else {
                at
            };
            Ok(crate::solvers::run(&sc, &times, &out, export.as_deref())?)
        }
        Some(Command::BridgingMap {
            packing,
            mode,
            sets,
            out,
        }) => {
            let packing = match packing {
                PackingArg::Loose => proppant::mechanics::PackingType::Loose,
                PackingArg::Close => proppant::mechanics::PackingType::Close,
            };
            let mode = match mode {
                ModeArg::Paper => proppant::mechanics::Mode::Paper,
                ModeArg::Consistent => proppant::mechanics::Mode::Consistent,
            };
            Ok(crate::bridging_map::run(packing, mode, &sets, &out)?)
        }
        Some(Command::Bench {
            nx,
            ny,
            jobs,
            sets,
            reference,
            out,
        }) => {
            if nx < 2 || ny < 2 || !(1..=64).contains(&jobs) {
                bail!("bench: --nx and --ny must be >= 2 and --jobs in 1..=64");
            }
            // Read before anything runs, so a bad file costs nothing.
            let table = match &reference {
                Some(p) => Some(
                    crate::bench::read_reference(p)
                        .map_err(|e| anyhow!("bench --reference: {e}"))?,
                ),
                None => None,
            };
            let r = reference.as_deref().zip(table.as_ref());
            Ok(crate::bench::run(nx, ny, jobs, &sets, r, &out)?)
        }
        Some(Command::Paper {
            full,
            nx,
            ny,
            sets,
            out,
            quiet,
            jobs,
            no_estimates,
        }) => paper(full, (nx, ny), &sets, &out, !quiet, jobs, !no_estimates),
        None => paper(cli.full, (None, None), &[], &cli.out, true, 2, true),
    }
}

/// `proppant paper`: the grid (`--nx`, `--ny`) defaults to 150 x 50, or 301 x 101 with `--full`.
fn paper(
    full: bool,
    (nx, ny): (Option<usize>, Option<usize>),
    sets: &[String],
    out: &std::path::Path,
    progress: bool,
    jobs: usize,
    estimates: bool,
) -> anyhow::Result<String> {
    let (dx, dy) = if full { (301, 101) } else { DEFAULT_PAPER_GRID };
    let (nx, ny) = (nx.unwrap_or(dx), ny.unwrap_or(dy));
    if nx < 2 || ny < 2 || !(1..=64).contains(&jobs) {
        bail!("--nx and --ny must be >= 2 and --jobs in 1..=64");
    }
    let (_, table) = crate::paper::compare(nx, ny, sets, out, progress, jobs, estimates)?;
    Ok(format!(
        "{table}\nwrote {}/ (summary.json, concentration.png, fields.vti per scene; table1.md, table1.json)\n",
        out.display()
    ))
}

/// Loads a scene and prints its deprecation warnings on stderr.
fn load_scene(path: &std::path::Path, sets: &[String]) -> proppant::error::Result<Scene> {
    let sc = Scene::load(path, sets)?;
    for w in &sc.warnings {
        eprintln!("warning: {w}");
    }
    Ok(sc)
}

/// Entry point of the binary: prints the result or the error, and sets the exit code
/// (`EXIT_CODES`).
pub fn main() -> std::process::ExitCode {
    proppant::interrupt::install();
    match run(std::env::args_os()) {
        Ok(s) => {
            print!("{s}");
            std::process::ExitCode::SUCCESS
        }
        Err(e) => {
            eprintln!("error: {e:#}");
            std::process::ExitCode::from(exit_code(&e))
        }
    }
}

/// A line on a run whose bridging chattered ([`proppant::impes::ChangeReport::chattered`]), else
/// empty.
fn chatter_note(s: &proppant::output::summary::Summary) -> String {
    if let Some(r) = &s.bridging.sliding {
        if r.steps_sliding == 0 {
            return String::new();
        }
        return format!(
            "bridging slid: {} faces at most in one step (in {} of {} steps) took an arrested fraction, {:.3} on average, that holds their speed at the criterion's switching speed\n",
            r.max_sliding_faces, r.steps_sliding, s.steps, r.mean_arrested_fraction
        );
    }
    let c = s.bridging_changes;
    if !c.chattered() {
        return String::new();
    }
    format!(
        "bridging chattered: B reversed {} times on {} faces (up to {} times on one face in {} steps), so dp depends on the time step; check it with `proppant study SCENE --vary cfl --levels 6`, or compute its zero-step limit with `--set numerics.bridging_evaluation=sliding`\n",
        c.reversals, c.reversing_faces, c.max_face_reversals, s.steps
    )
}
