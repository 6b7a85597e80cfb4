//! `proppant sweep`: a parameter study over scene values (docs/guide.md "Sweeps"). A sweep file
//! names base scenes, axes of dotted scene paths with their values, and fixed overrides; every
//! point is a scene, validated before anything runs, and runs in its own folder
//! `DIR/runs/<id>/`. Locally the points run N at a time; with `--slurm` they run as the tasks of
//! a Slurm job array (`proppant sweep-task`), each writing only its own folder, and `--collect`
//! gathers what has finished. The table `sweep.csv` and the picture `sweep.png` are built from
//! the run folders, so a rerun keeps what completed and redoes the rest.

use std::fmt::Write as _;
use std::path::{Path, PathBuf};
use std::sync::Mutex;
use std::sync::atomic::{AtomicUsize, Ordering};

use anyhow::{Context, anyhow, bail};
use serde::{Deserialize, Serialize};

use proppant::output::{self, plot, rundir::file_name_part, sha256};
use proppant::run::{RunOptions, load_resume, run_scene, run_scene_from};
use proppant::scene::Scene;

/// The sweep file.
#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
struct SweepFile {
    /// Base scenes, relative to the sweep file.
    scenes: Vec<PathBuf>,
    /// `product` (every combination) or `zip` (the axes' i-th values together).
    #[serde(default = "product")]
    mode: String,
    /// Fixed overrides of every point (dotted paths).
    #[serde(default)]
    set: toml::Table,
    /// Dotted paths and their values: a list, or `{ from, to, steps, scale }`.
    axes: toml::Table,
    /// The axis along the picture's x (default: the first axis with numbers).
    #[serde(default)]
    x: Option<String>,
    /// Run each point with a coarser companion for a Delta p error estimate (as `run
    /// --estimate-error`).
    #[serde(default)]
    estimate_error: bool,
}

fn product() -> String {
    "product".into()
}

/// One point of a sweep: its base scene, its axis values and its overrides.
#[derive(Debug, Clone, Serialize, Deserialize)]
pub struct Point {
    /// A stable id from the point's scene and values: the run's folder name.
    pub id: String,
    /// The base scene (absolute).
    pub scene: PathBuf,
    /// The scene's `name` (its file stem where it has none): the start of the id, the `scene`
    /// column of sweep.csv and the curves' labels.
    #[serde(default)]
    pub name: String,
    /// (axis, value as TOML text) in the sweep's axis order.
    pub values: Vec<(String, String)>,
    /// Every override of the point (the sweep's `[set]`, the command line's, the values').
    pub sets: Vec<String>,
    /// Whether the run estimates its discretisation error (`estimate_error` of the sweep file).
    #[serde(default)]
    pub estimate_error: bool,
    /// SHA-256 of the point's resolved scene (what a completed run's summary must hold).
    pub scene_sha256: String,
}

/// What a sweep leaves in its folder (`DIR/manifest.json`): the points, in array-index order,
/// for `--slurm`'s tasks and for `--collect`, which reads the points from it rather than from
/// the sweep file and the overrides of the moment.
#[derive(Debug, Serialize, Deserialize)]
pub struct Manifest {
    /// Program version that wrote it.
    pub version: String,
    /// The points.
    pub points: Vec<Point>,
    /// The axis of the plot's x (the first numeric one).
    #[serde(default)]
    pub x: Option<String>,
}

/// Writes `DIR/manifest.json` for `points`.
fn write_manifest(out: &Path, points: &[Point], x: Option<&str>) -> anyhow::Result<()> {
    let manifest = Manifest {
        version: env!("CARGO_PKG_VERSION").into(),
        points: points.to_vec(),
        x: x.map(String::from),
    };
    output::write_atomic(
        &out.join("manifest.json"),
        serde_json::to_string_pretty(&manifest)?.as_bytes(),
    )?;
    Ok(())
}

/// A value of an axis as a `--set` right-hand side.
fn value_text(v: &toml::Value) -> String {
    match v {
        toml::Value::String(s) => s.clone(),
        other => other.to_string(),
    }
}

/// The values of one axis.
fn axis_values(name: &str, v: &toml::Value) -> anyhow::Result<Vec<toml::Value>> {
    let vals = match v {
        toml::Value::Array(a) => a.clone(),
        toml::Value::Table(t) => {
            let num = |k: &str| -> anyhow::Result<f64> {
                match t.get(k) {
                    Some(toml::Value::Float(x)) => Ok(*x),
                    Some(toml::Value::Integer(i)) => Ok(*i as f64),
                    _ => bail!(
                        "axis `{name}`: `{k}` must be a number in a range {{ from, to, steps, scale }}"
                    ),
                }
            };
            for k in t.keys() {
                if !["from", "to", "steps", "scale"].contains(&k.as_str()) {
                    bail!(
                        "axis `{name}`: unknown key `{k}` in a range; expected from, to, steps, scale"
                    );
                }
            }
            let (a, b) = (num("from")?, num("to")?);
            let n = match t.get("steps") {
                Some(toml::Value::Integer(n)) if *n >= 2 => *n as usize,
                _ => bail!("axis `{name}`: `steps` must be a whole number >= 2"),
            };
            let log = match t.get("scale").and_then(|s| s.as_str()) {
                None | Some("linear") => false,
                Some("log") => true,
                Some(s) => bail!("axis `{name}`: scale `{s}`; expected \"linear\" or \"log\""),
            };
            if log && !(a > 0.0 && b > 0.0) {
                bail!("axis `{name}`: a log range needs from > 0 and to > 0");
            }
            (0..n)
                .map(|k| {
                    let f = k as f64 / (n - 1) as f64;
                    let x = if log {
                        (a.ln() + f * (b.ln() - a.ln())).exp()
                    } else {
                        a + f * (b - a)
                    };
                    // Twelve significant digits: 0.1 + 2 * 0.05 prints as 0.2.
                    toml::Value::Float(format!("{x:.12e}").parse().unwrap_or(x))
                })
                .collect()
        }
        _ => bail!("axis `{name}`: expected a list of values or {{ from, to, steps, scale }}"),
    };
    if vals.is_empty() {
        bail!("axis `{name}`: no values");
    }
    Ok(vals)
}

/// The points of a sweep file, each validated as a scene.
pub fn points(path: &Path, extra: &[String]) -> anyhow::Result<(Vec<Point>, Option<String>)> {
    let text =
        std::fs::read_to_string(path).with_context(|| format!("reading {}", path.display()))?;
    let file: SweepFile =
        toml::from_str(&text).map_err(|e| anyhow!("{}: {}", path.display(), e.message()))?;
    let base = path.parent().unwrap_or(Path::new("."));
    if file.scenes.is_empty() {
        bail!("{}: `scenes`: no base scene", path.display());
    }
    if file.axes.is_empty() {
        bail!("{}: `[axes]`: no axis", path.display());
    }
    let axes: Vec<(String, Vec<toml::Value>)> = file
        .axes
        .iter()
        .map(|(k, v)| Ok((k.clone(), axis_values(k, v)?)))
        .collect::<anyhow::Result<_>>()?;
    let combos: Vec<Vec<usize>> = match file.mode.as_str() {
        "product" => {
            let mut all = vec![vec![]];
            for (_, vals) in &axes {
                all = all
                    .into_iter()
                    .flat_map(|c: Vec<usize>| {
                        (0..vals.len()).map(move |k| {
                            let mut c = c.clone();
                            c.push(k);
                            c
                        })
                    })
                    .collect();
            }
            all
        }
        "zip" => {
            let n = axes[0].1.len();
            if let Some((k, v)) = axes.iter().find(|(_, v)| v.len() != n) {
                bail!(
                    "axis `{k}`: {} values, but `{}` has {n}; mode = \"zip\" takes the axes' values together",
                    v.len(),
                    axes[0].0
                );
            }
            (0..n).map(|k| vec![k; axes.len()]).collect()
        }
        m => bail!(
            "{}: mode `{m}`; expected \"product\" or \"zip\"",
            path.display()
        ),
    };
    let fixed: Vec<String> = file
        .set
        .iter()
        .map(|(k, v)| format!("{k}={}", value_text(v)))
        .chain(extra.iter().cloned())
        .collect();
    let mut out = Vec::new();
    for scene in &file.scenes {
        let scene = base.join(scene);
        let stem = scene
            .file_stem()
            .and_then(|s| s.to_str())
            .unwrap_or("scene")
            .to_string();
        for combo in &combos {
            let values: Vec<(String, String)> = axes
                .iter()
                .zip(combo)
                .map(|((k, vals), &i)| (k.clone(), value_text(&vals[i])))
                .collect();
            let mut sets = fixed.clone();
            sets.extend(values.iter().map(|(k, v)| format!("{k}={v}")));
            let loaded = Scene::load(&scene, &sets)
                .and_then(|s| s.resolved_toml().map(|r| (r, s.name.clone())));
            let (resolved, name) = match loaded {
                Ok((r, n)) => (r, if n.is_empty() { stem.clone() } else { n }),
                Err(e) => {
                    let at = values
                        .iter()
                        .map(|(k, v)| format!("{k} = {v}"))
                        .collect::<Vec<_>>()
                        .join(", ");
                    bail!("axis point {at} of {}: {e}", scene.display());
                }
            };
            let key = format!("{stem}|{}", sets.join("|"));
            let digest = &sha256::hex(key.as_bytes())[..8];
            let readable = values
                .iter()
                .map(|(k, v)| format!("{}={}", k.rsplit('.').next().unwrap_or(k), v))
                .collect::<Vec<_>>()
                .join("_");
            let mut id = file_name_part(&format!("{name}_{readable}"));
            id.truncate(80);
            out.push(Point {
                id: format!("{id}_{digest}"),
                scene: scene.canonicalize().unwrap_or(scene.clone()),
                name,
                values,
                sets,
                estimate_error: file.estimate_error,
                scene_sha256: sha256::hex(resolved.as_bytes()),
            });
        }
    }
    let x = match file.x {
        Some(x) if !axes.iter().any(|(k, _)| *k == x) => {
            bail!("{}: `x = \"{x}\"` is not an axis", path.display())
        }
        Some(x) => Some(x),
        None => axes
            .iter()
            .find(|(_, v)| v.iter().all(|v| v.is_float() || v.is_integer()))
            .map(|(k, _)| k.clone()),
    };
    Ok((out, x))
}

/// Whether the point's folder holds a completed run of the same scene: its summary.json says
/// so, names the point's scene hash, and matches the checksum the run wrote beside it
/// (`summary.sha256`), so an edited or damaged summary is run again.
fn completed(dir: &Path, p: &Point) -> bool {
    let Ok(text) = std::fs::read_to_string(dir.join("summary.json")) else {
        return false;
    };
    let sum = std::fs::read_to_string(dir.join("summary.sha256")).unwrap_or_default();
    if sum.trim() != proppant::output::sha256::hex(text.as_bytes()) {
        return false;
    }
    let Ok(s) = serde_json::from_str::<serde_json::Value>(&text) else {
        return false;
    };
    s["status"] == "completed" && s["provenance"]["scene_sha256"] == p.scene_sha256.as_str()
}

/// Runs one point in `dir` (resumed from its checkpoint when it has one for the same scene).
pub fn run_point(p: &Point, dir: &Path) -> anyhow::Result<()> {
    let scene = Scene::load(&p.scene, &p.sets)?;
    let opts = RunOptions {
        out: Some(dir.to_path_buf()),
        label: p.id.clone(),
        estimate_error: p.estimate_error,
        continue_hint: Some("rerunning the sweep continues it".into()),
        ..RunOptions::default()
    };
    if dir.join(proppant::checkpoint::FILE).is_file()
        && let Ok((sc, resume)) = load_resume(dir)
        && sc.resolved_toml()? == scene.resolved_toml()?
    {
        run_scene_from(&sc, &opts, Some(resume))?;
        return Ok(());
    }
    // The sweep owns its point folders: one that is not completed (a deleted or edited
    // summary, a failed run, another scene's) is run again from scratch.
    if dir.is_dir() {
        std::fs::remove_dir_all(dir).with_context(|| format!("clearing {}", dir.display()))?;
    }
    run_scene(&scene, &opts)?;
    Ok(())
}

/// `proppant sweep FILE`: runs the points not completed yet, `jobs` at a time, then the table.
pub fn run(path: &Path, out: &Path, jobs: usize, sets: &[String]) -> anyhow::Result<String> {
    let (points, x) = points(path, sets)?;
    let runs = out.join("runs");
    output::ensure_dir(&runs)?;
    write_manifest(out, &points, x.as_deref())?;
    let todo: Vec<&Point> = points
        .iter()
        .filter(|p| !completed(&runs.join(&p.id), p))
        .collect();
    let kept = points.len() - todo.len();
    proppant::interrupt::arm();
    let bar = indicatif::ProgressBar::new(todo.len() as u64);
    bar.set_style(
        indicatif::ProgressStyle::with_template(
            "sweep [{bar:30}] {pos}/{len} runs {elapsed_precise} ETA {eta} {msg}",
        )
        .unwrap_or_else(|_| indicatif::ProgressStyle::default_bar())
        .progress_chars("=> "),
    );
    let next = AtomicUsize::new(0);
    let failures: Mutex<Vec<String>> = Mutex::new(Vec::new());
    std::thread::scope(|s| {
        for _ in 0..jobs.clamp(1, todo.len().max(1)) {
            s.spawn(|| {
                while let Some(p) = todo.get(next.fetch_add(1, Ordering::SeqCst)) {
                    // After an interrupt, no new point starts: the rerun continues.
                    if proppant::interrupt::requested() {
                        break;
                    }
                    if let Err(e) = run_point(p, &runs.join(&p.id))
                        && let Ok(mut f) = failures.lock()
                    {
                        f.push(format!("{}: {e}", p.id));
                    }
                    bar.inc(1);
                }
            });
        }
    });
    bar.finish_and_clear();
    let mut report = collect_points(&points, out, x.as_deref())?;
    let _ = writeln!(
        report,
        "{} point(s): {kept} already completed, {} run now",
        points.len(),
        todo.len()
    );
    let failures = failures.into_inner().unwrap_or_default();
    if !failures.is_empty() {
        let _ = writeln!(report, "not completed:\n  {}", failures.join("\n  "));
    }
    // The exit code says whether every point completed: 130 after an interrupt (rerun to
    // continue), 3 when a point failed, as for `run`.
    let done = points
        .iter()
        .filter(|p| completed(&runs.join(&p.id), p))
        .count();
    if done < points.len() {
        let msg = format!("{report}{} of {} point(s) completed", done, points.len());
        return Err(if proppant::interrupt::requested() {
            proppant::Error::Interrupted(format!("{msg}; interrupted: rerun the sweep to continue"))
        } else {
            proppant::Error::Incomplete(msg)
        }
        .into());
    }
    Ok(report)
}

const COLUMNS: [&str; 11] = [
    "status",
    "dp",
    "dp_pa",
    "steps",
    "wall_s",
    "mass_error",
    "bridged_area_fraction",
    "packed_area_fraction",
    "bank_area_fraction",
    "error_estimate",
    "error",
];

/// Builds `sweep.csv` and `sweep.png` from the run folders; says which points are missing or
/// did not complete.
pub fn collect_points(points: &[Point], out: &Path, x: Option<&str>) -> anyhow::Result<String> {
    let axes: Vec<String> = points
        .first()
        .map(|p| p.values.iter().map(|v| v.0.clone()).collect())
        .unwrap_or_default();
    let mut csv = String::from("run,scene");
    for a in &axes {
        let _ = write!(csv, ",{a}");
    }
    for c in COLUMNS {
        let _ = write!(csv, ",{c}");
    }
    csv.push('\n');
    let quote = |s: &str| format!("\"{}\"", s.replace('"', "'"));
    let (mut missing, mut bad) = (Vec::new(), Vec::new());
    // (curve label, x, dp) of the completed points.
    let mut pts: Vec<(String, f64, f64)> = Vec::new();
    for p in points {
        let dir = out.join("runs").join(&p.id);
        let stem = if p.name.is_empty() {
            p.scene.file_stem().and_then(|s| s.to_str()).unwrap_or("")
        } else {
            p.name.as_str()
        };
        let _ = write!(csv, "{},{}", p.id, stem);
        for (_, v) in &p.values {
            let _ = write!(csv, ",{}", quote(v));
        }
        let summary = std::fs::read_to_string(dir.join("summary.json"))
            .ok()
            .and_then(|t| serde_json::from_str::<serde_json::Value>(&t).ok());
        let Some(s) = summary else {
            missing.push(p.id.clone());
            csv.push_str(",missing,,,,,,,,,,\n");
            continue;
        };
        let num = |v: &serde_json::Value| v.as_f64().map(|x| format!("{x:e}")).unwrap_or_default();
        let status = s["status"].as_str().unwrap_or("unknown").to_string();
        let _ = writeln!(
            csv,
            ",{status},{},{},{},{},{},{},{},{},{},{}",
            num(&s["pressure_drop"]["dimensionless"]),
            num(&s["pressure_drop"]["pa"]),
            s["steps"],
            num(&s["wall_time_s"]),
            num(&s["mass_balance"]["relative_error"]),
            num(&s["bridged_area_fraction"]),
            num(&s["packed_area_fraction"]),
            num(&s["bank_area_fraction"]),
            num(&s["error_estimate"]["pressure_drop"]),
            quote(s["error"].as_str().unwrap_or(""))
        );
        if status != "completed" {
            bad.push(format!("{} ({status})", p.id));
            continue;
        }
        if let (Some(x), Some(dp)) = (x, s["pressure_drop"]["dimensionless"].as_f64()) {
            let xv = p
                .values
                .iter()
                .find(|v| v.0 == x)
                .and_then(|v| v.1.parse::<f64>().ok());
            let label = std::iter::once(stem.to_string())
                .chain(
                    p.values
                        .iter()
                        .filter(|v| v.0 != x)
                        .map(|v| format!("{} = {}", v.0, v.1)),
                )
                .collect::<Vec<_>>()
                .join(", ");
            if let Some(xv) = xv {
                pts.push((label, xv, dp));
            }
        }
    }
    output::ensure_dir(out)?;
    output::write_atomic(&out.join("sweep.csv"), csv.as_bytes())?;
    let mut curves: Vec<plot::Series> = Vec::new();
    for (label, xv, dp) in pts {
        match curves.iter_mut().find(|c| c.name == label) {
            Some(c) => c.points.push((xv, dp)),
            None => curves.push(plot::Series {
                name: label,
                points: vec![(xv, dp)],
                labels: Vec::new(),
            }),
        }
    }
    for c in &mut curves {
        c.points.sort_by(|a, b| a.0.total_cmp(&b.0));
    }
    let mut s = format!(
        "wrote {}/sweep.csv ({} points)",
        out.display(),
        points.len()
    );
    if let Some(x) = x
        && !curves.is_empty()
    {
        // A log axis only where Delta p spans more than a decade (a narrower one gets too few
        // labelled ticks to read).
        let dps = curves.iter().flat_map(|c| &c.points).map(|p| p.1);
        let (lo, hi) = dps.fold((f64::INFINITY, f64::NEG_INFINITY), |(l, h), v| {
            (l.min(v), h.max(v))
        });
        let log_y = lo > 0.0 && hi / lo > 10.0;
        let unit = points
            .first()
            .and_then(|p| Scene::load(&p.scene, &p.sets).ok())
            .and_then(|s| s.resolved_toml().ok())
            .and_then(|t| t.parse::<toml::Table>().ok())
            .and_then(|t| {
                proppant::params::info_at(x, <Scene as proppant::params::Params>::PARAMS, &t)
            })
            .map(|i| i.unit)
            .filter(|u| !u.is_empty());
        let xlabel = match unit {
            Some(u) => format!("{x} [{u}]"),
            None => x.to_string(),
        };
        plot::write_line_plot(
            &format!("Δp at the end against {x}"),
            &xlabel,
            "Δp, dimensionless (Δp / (μ U L / w0²))",
            &curves,
            (false, log_y),
            &out.join("sweep.png"),
        )?;
        s.push_str(" and sweep.png");
    }
    s.push('\n');
    if !missing.is_empty() {
        let _ = writeln!(s, "missing: {}", missing.join(", "));
    }
    if !bad.is_empty() {
        let _ = writeln!(s, "not completed: {}", bad.join(", "));
    }
    Ok(s)
}

/// `proppant sweep FILE --collect`: the points of `DIR/manifest.json` when the sweep wrote one
/// (whatever the overrides now), else of the sweep file; exit code 3 when a point is missing or
/// did not complete.
pub fn collect(path: &Path, out: &Path, sets: &[String]) -> anyhow::Result<String> {
    let manifest = out.join("manifest.json");
    let (points, x) = if manifest.is_file() {
        let text = std::fs::read_to_string(&manifest)
            .with_context(|| format!("reading {}", manifest.display()))?;
        let m: Manifest = serde_json::from_str(&text)
            .with_context(|| format!("{}: not a sweep manifest", manifest.display()))?;
        (m.points, m.x)
    } else {
        points(path, sets)?
    };
    let report = collect_points(&points, out, x.as_deref())?;
    let runs = out.join("runs");
    let done = points
        .iter()
        .filter(|p| completed(&runs.join(&p.id), p))
        .count();
    if done < points.len() {
        return Err(proppant::Error::Incomplete(format!(
            "{report}{done} of {} point(s) completed",
            points.len()
        ))
        .into());
    }
    Ok(report)
}

/// Options of `--slurm`.
pub struct Slurm {
    /// `--partition`.
    pub partition: Option<String>,
    /// `--time HH:MM:SS` per task.
    pub time: Option<String>,
    /// Tasks at once (`%K`).
    pub max_parallel: Option<usize>,
    /// Further `#SBATCH` arguments.
    pub args: Vec<String>,
}

/// `proppant sweep FILE --slurm`: writes the manifest and the array script, submits it, and
/// returns what to print (the job id).
pub fn submit(path: &Path, out: &Path, sets: &[String], slurm: &Slurm) -> anyhow::Result<String> {
    let (points, x) = points(path, sets)?;
    let runs = out.join("runs");
    output::ensure_dir(&runs)?;
    let out_abs = out.canonicalize().unwrap_or(out.to_path_buf());
    let todo: Vec<usize> = (0..points.len())
        .filter(|&i| !completed(&runs.join(&points[i].id), &points[i]))
        .collect();
    write_manifest(out, &points, x.as_deref())?;
    if todo.is_empty() {
        return Ok(format!(
            "every point of {} has completed; nothing submitted\n",
            path.display()
        ));
    }
    let exe = std::env::current_exe().context("finding the proppant binary")?;
    let array = todo
        .iter()
        .map(|i| i.to_string())
        .collect::<Vec<_>>()
        .join(",");
    let mut script = String::from("#!/bin/sh\n");
    let _ = writeln!(script, "#SBATCH --job-name=proppant-sweep");
    let _ = writeln!(
        script,
        "#SBATCH --array={array}{}",
        slurm
            .max_parallel
            .map(|k| format!("%{k}"))
            .unwrap_or_default()
    );
    let _ = writeln!(script, "#SBATCH --ntasks=1\n#SBATCH --cpus-per-task=1");
    let _ = writeln!(
        script,
        "#SBATCH --output={}/runs/slurm-%A_%a.out",
        out_abs.display()
    );
    if let Some(p) = &slurm.partition {
        let _ = writeln!(script, "#SBATCH --partition={p}");
    }
    if let Some(t) = &slurm.time {
        let _ = writeln!(script, "#SBATCH --time={t}");
    }
    for a in &slurm.args {
        let _ = writeln!(script, "#SBATCH {a}");
    }
    let _ = writeln!(
        script,
        "exec '{}' sweep-task '{}' \"$SLURM_ARRAY_TASK_ID\"",
        exe.display(),
        out_abs.display()
    );
    let sbatch = out.join("sweep.sbatch");
    output::write_atomic(&sbatch, script.as_bytes())?;
    let res = std::process::Command::new("sbatch")
        .arg("--parsable")
        .arg(&sbatch)
        .output()
        .context("running sbatch (is Slurm installed and on PATH?)")?;
    if !res.status.success() {
        bail!(
            "sbatch failed: {}",
            String::from_utf8_lossy(&res.stderr).trim()
        );
    }
    let id = String::from_utf8_lossy(&res.stdout).trim().to_string();
    Ok(format!(
        "submitted job {id}: {} task(s) of {} point(s) ({}); `proppant sweep {} --collect --out {}` gathers them (the points and their overrides are read from its manifest.json)\n",
        todo.len(),
        points.len(),
        sbatch.display(),
        path.display(),
        out.display()
    ))
}

/// `proppant sweep-task DIR INDEX`: runs point INDEX of DIR/manifest.json in its own folder.
pub fn task(dir: &Path, index: usize) -> anyhow::Result<String> {
    let text = std::fs::read_to_string(dir.join("manifest.json"))
        .with_context(|| format!("reading {}/manifest.json", dir.display()))?;
    let m: Manifest = serde_json::from_str(&text)?;
    let p = m
        .points
        .get(index)
        .ok_or_else(|| anyhow!("index {index}: the manifest has {} points", m.points.len()))?;
    run_point(p, &dir.join("runs").join(&p.id))?;
    Ok(format!("{}: completed\n", p.id))
}
