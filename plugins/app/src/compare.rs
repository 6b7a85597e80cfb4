//! `proppant compare DIR...`: run folders side by side. Delta p(t) of every run overlaid
//! (`delta_p.png`, in Pa, so that runs of different scales compare), the final concentration
//! maps one above the other on one colour scale (`maps.png`), and a table of the summaries.

use std::fmt::Write as _;
use std::path::{Path, PathBuf};

use anyhow::{Context, bail};

use proppant::output::{self, plot, vtk};

/// One run folder, read.
struct Run {
    label: String,
    summary: serde_json::Value,
    /// (t [s], Delta p [Pa]) of its time series.
    dp: Vec<(f64, f64)>,
    /// C of its final (or interrupted) fields, with nx, ny, L, H [m].
    c: Option<(Vec<f64>, usize, usize, f64, f64)>,
}

fn read_run(dir: &Path) -> anyhow::Result<Run> {
    let path = dir.join("summary.json");
    let text = std::fs::read_to_string(&path)
        .with_context(|| format!("{}: not a run folder (no summary.json)", dir.display()))?;
    let summary: serde_json::Value = serde_json::from_str(&text)
        .with_context(|| format!("{}: not a proppant summary", path.display()))?;
    let criterion = summary["bridging"]["criterion"].as_str().unwrap_or("?");
    let name = dir
        .file_name()
        .map(|n| n.to_string_lossy().into_owned())
        .unwrap_or_else(|| dir.display().to_string());
    let label = format!("{name} ({criterion})");
    let csv = std::fs::read_to_string(dir.join("timeseries.csv"))
        .with_context(|| format!("{}: no timeseries.csv", dir.display()))?;
    let mut lines = csv.lines();
    let header: Vec<&str> = lines.next().unwrap_or("").split(',').collect();
    let col = |name: &str| header.iter().position(|h| *h == name);
    let (Some(t), Some(pa)) = (col("t_s"), col("pressure_drop_pa")) else {
        bail!(
            "{}: timeseries.csv has no t_s and pressure_drop_pa columns (written by an older proppant?)",
            dir.display()
        );
    };
    let dp = lines
        .filter_map(|l| {
            let f: Vec<&str> = l.split(',').collect();
            Some((f.get(t)?.parse().ok()?, f.get(pa)?.parse().ok()?))
        })
        .collect();
    let grid = &summary["grid"];
    let fields = ["fields.vti", "fields.interrupted.vti", "fields.failed.vti"]
        .iter()
        .map(|f| dir.join(f))
        .find(|p| p.is_file());
    let c = match (
        fields,
        grid[0].as_u64(),
        grid[1].as_u64(),
        summary["scales"]["length"].as_f64(),
        summary["scales"]["height"].as_f64(),
    ) {
        (Some(f), Some(nx), Some(ny), Some(l), Some(h)) => {
            let bytes = std::fs::read(&f).with_context(|| format!("reading {}", f.display()))?;
            let arrays =
                vtk::read_vti(&bytes).map_err(|e| anyhow::anyhow!("{}: {e}", f.display()))?;
            arrays
                .into_iter()
                .find(|a| a.0 == "C")
                .filter(|a| a.2.len() as u64 == nx * ny)
                .map(|a| (a.2, nx as usize, ny as usize, l, h))
        }
        _ => None,
    };
    Ok(Run {
        label,
        summary,
        dp,
        c,
    })
}

/// Compares the run folders `dirs`, writing the pictures into `out`; returns the table.
pub fn run(dirs: &[PathBuf], out: &Path) -> anyhow::Result<String> {
    if dirs.is_empty() {
        bail!("compare: give at least one run folder");
    }
    let runs: Vec<Run> = dirs.iter().map(|d| read_run(d)).collect::<Result<_, _>>()?;
    output::ensure_dir(out)?;
    let series: Vec<plot::Series> = runs
        .iter()
        .map(|r| plot::Series {
            name: r.label.clone(),
            points: r.dp.clone(),
            labels: Vec::new(),
        })
        .collect();
    plot::write_line_plot(
        "Δp over time",
        "t [s]",
        "Δp [Pa]",
        &series,
        (false, false),
        &out.join("delta_p.png"),
    )?;
    // One colour scale: from 0 to the largest C of the runs.
    let cmax = runs
        .iter()
        .filter_map(|r| r.c.as_ref())
        .flat_map(|c| c.0.iter().copied())
        .fold(0.0f64, f64::max)
        .max(1e-12);
    let maps: Vec<plot::FieldMap<'_>> = runs
        .iter()
        .filter_map(|r| {
            let (c, nx, ny, l, h) = r.c.as_ref()?;
            let dp = &r.summary["pressure_drop"];
            Some(plot::FieldMap {
                title: format!(
                    "{}: C at t = {} s, Δp = {} Pa [{}]",
                    r.label,
                    r.summary["end_time_s"]
                        .as_f64()
                        .map_or("?".into(), proppant::params::short),
                    dp["pa"]
                        .as_f64()
                        .map_or("?".into(), proppant::params::short),
                    r.summary["status"].as_str().unwrap_or("?")
                ),
                values: c,
                nx: *nx,
                ny: *ny,
                lx: *l,
                ly: *h,
                range: (0.0, cmax),
                label: "C [-]".into(),
                marks: plot::Marks::default(),
            })
        })
        .collect();
    let refs: Vec<&plot::FieldMap<'_>> = maps.iter().collect();
    let mut s = String::from(
        "| run | criterion | status | Delta p | Delta p [Pa] | steps |\n|---|---|---|---|---|---|\n",
    );
    for r in &runs {
        let sm = &r.summary;
        let _ = writeln!(
            s,
            "| {} | {} | {} | {} | {} | {} |",
            r.label,
            sm["bridging"]["criterion"].as_str().unwrap_or("?"),
            sm["status"].as_str().unwrap_or("?"),
            sm["pressure_drop"]["dimensionless"]
                .as_f64()
                .map_or("-".into(), |v| format!("{v:.4}")),
            sm["pressure_drop"]["pa"]
                .as_f64()
                .map_or("-".into(), proppant::params::short),
            sm["steps"]
        );
    }
    let _ = write!(s, "wrote {}", out.join("delta_p.png").display());
    if !refs.is_empty() {
        plot::write_field_maps(&refs, &out.join("maps.png"))?;
        let _ = write!(s, " and {}", out.join("maps.png").display());
    }
    s.push('\n');
    Ok(s)
}
