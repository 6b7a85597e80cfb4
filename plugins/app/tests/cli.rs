//! The command line, run in-process.

#[path = "../../../tests/common/mod.rs"]
mod common;

use proppant_app as _;

fn cli(args: &[&str]) -> anyhow::Result<String> {
    let mut v = vec!["proppant"];
    v.extend_from_slice(args);
    proppant_app::cli::run(v)
}

#[test]
fn list_prints_every_kind_and_plugins() {
    let out = cli(&["list"]).unwrap();
    for k in proppant::registry::Kind::ALL {
        assert!(out.contains(k.name()), "{out}");
    }
    for n in [
        "kinematic",
        "velocity_window",
        "allen_newton",
        "keck",
        "mooney",
        "kozeny_carman",
        "cholesky",
    ] {
        assert!(out.contains(n), "list lacks {n}");
    }
}

#[test]
fn list_json_is_valid() {
    let out = cli(&["list", "--json"]).unwrap();
    let v: serde_json::Value = serde_json::from_str(&out).unwrap();
    let arr = v.as_array().unwrap();
    assert_eq!(arr.len(), proppant::registry::entries().len());
    let k = arr.iter().find(|e| e["name"] == "kinematic").unwrap();
    assert_eq!(k["parameters"][0]["default"], 2.5);
    // Units and ranges, as in the text listing and docs/closures.md.
    let st = arr.iter().find(|e| e["name"] == "shields").unwrap();
    let p = &st["parameters"][0];
    assert_eq!(
        (p["name"].as_str(), p["unit"].as_str()),
        (Some("critical_shields"), Some("-"))
    );
    assert_eq!(p["expected"], "a number > 0");
    let text = cli(&["list", "erosion"]).unwrap();
    assert!(text.contains("(a number > 0)"), "{text}");
    let out = cli(&["list", "bridging", "--json"]).unwrap();
    let v: serde_json::Value = serde_json::from_str(&out).unwrap();
    assert!(
        v.as_array()
            .unwrap()
            .iter()
            .all(|e| e["kind"] == "bridging")
    );
    assert!(
        cli(&["list", "bridgin"])
            .unwrap_err()
            .to_string()
            .contains("valid kinds")
    );
}

#[test]
fn check_accepts_paper_scenes_and_the_template_plugin_scene() {
    let root = common::root();
    for (name, _) in proppant_app::paper::SCENES {
        let p = root.join(format!("examples/scenes/{name}.toml"));
        let out = cli(&["check", p.to_str().unwrap()]).unwrap();
        assert!(out.contains("valid"));
    }
    let p = root.join("tests/scenes/template.toml");
    let out = cli(&[
        "check",
        p.to_str().unwrap(),
        "--set",
        "rheology.intrinsic_viscosity=3.0",
    ])
    .unwrap();
    assert!(
        out.contains("type = \"mooney\"") && out.contains("intrinsic_viscosity = 3.0"),
        "{out}"
    );
    let e = cli(&[
        "check",
        p.to_str().unwrap(),
        "--set",
        "rheology.intrinsic_viscosity=-1",
    ])
    .unwrap_err();
    assert!(
        e.to_string().contains("rheology.intrinsic_viscosity"),
        "{e}"
    );
}

#[test]
fn run_writes_every_output_and_a_bad_scene_writes_nothing() {
    let root = common::root();
    let out = std::env::temp_dir().join(format!("proppant-cli-{}", std::process::id()));
    let p = root.join("tests/scenes/base.toml");
    let text = cli(&[
        "run",
        p.to_str().unwrap(),
        "--quiet",
        "--out",
        out.to_str().unwrap(),
    ])
    .unwrap();
    assert!(text.contains("dp ="), "{text}");
    for f in [
        "summary.json",
        "scene.resolved.toml",
        "timeseries.csv",
        "fields.vti",
        "concentration.png",
    ] {
        assert!(out.join(f).exists(), "{f} missing");
    }
    let s: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(out.join("summary.json")).unwrap()).unwrap();
    for key in [
        "pressure_drop.dimensionless",
        "pressure_drop.pa",
        "mass_balance.relative_error",
        "steps",
        "wall_time_s",
        "linear_solver.name",
        "linear_solver.total_iterations",
        "concentration.max",
        "bridged_area_fraction",
        "packed_area_fraction",
    ] {
        let v = key.split('.').fold(&s, |v, k| &v[k]);
        assert!(!v.is_null(), "summary.json lacks {key}");
    }
    // No temporary files are left behind.
    assert!(
        std::fs::read_dir(&out).unwrap().all(|e| !e
            .unwrap()
            .file_name()
            .to_string_lossy()
            .contains(".tmp."))
    );
    let bad = root.join("tests/bad_scenes/nx_one.toml");
    let out2 = out.join("bad");
    assert!(
        cli(&[
            "run",
            bad.to_str().unwrap(),
            "--quiet",
            "--out",
            out2.to_str().unwrap()
        ])
        .is_err()
    );
    assert!(!out2.exists());
    let _ = std::fs::remove_dir_all(&out);
}

#[test]
fn bridging_map_writes_csv_and_pictures() {
    let out = std::env::temp_dir().join(format!("proppant-bmap-{}", std::process::id()));
    let o = out.to_str().unwrap();
    let text = cli(&["bridging-map", "--out", o]).unwrap();
    assert!(text.contains("15.84") && text.contains("9.35"), "{text}");
    assert!(out.join("bridging_map_loose_paper.csv").exists());
    assert!(
        out.join("bridging_map_loose_paper_alpha0.2_beta0.png")
            .exists()
    );
    let text = cli(&[
        "bridging-map",
        "--packing",
        "close",
        "--mode",
        "consistent",
        "--set",
        "alpha=0.2",
        "--out",
        o,
    ])
    .unwrap();
    assert!(text.matches("| 0.2 |").count() == 2, "{text}");
    assert!(
        cli(&["bridging-map", "--set", "alpha_w=-1", "--out", o])
            .unwrap_err()
            .to_string()
            .contains("alpha_w")
    );
    assert!(
        cli(&["bridging-map", "--set", "gamma=1", "--out", o])
            .unwrap_err()
            .to_string()
            .contains("unknown parameter")
    );
    let _ = std::fs::remove_dir_all(&out);
}

#[test]
fn solvers_study_runs_every_configuration_and_exports() {
    let out = std::env::temp_dir().join(format!("proppant-solvers-{}", std::process::id()));
    let mtx = out.join("mtx");
    let p = common::root().join("tests/scenes/base.toml");
    let text = cli(&[
        "solvers",
        p.to_str().unwrap(),
        "--at",
        "0",
        "--at",
        "30",
        "--out",
        out.to_str().unwrap(),
        "--export",
        mtx.to_str().unwrap(),
    ])
    .unwrap();
    let n = proppant::linsolve::configurations().len();
    assert!(n >= 17);
    // Two captures x every configuration x (cold, warm) rows.
    assert_eq!(
        text.lines()
            .filter(|l| l.contains("| cold |") || l.contains("| warm |"))
            .count(),
        2 * 2 * n,
        "{text}"
    );
    for f in ["solvers.csv", "solvers.md", "solvers.png"] {
        assert!(out.join(f).exists());
    }
    // Every row has the header's nine fields (labels such as `gmres(30,3)+ic0` hold a comma,
    // so they are quoted).
    let csv = std::fs::read_to_string(out.join("solvers.csv")).unwrap();
    for line in csv.lines() {
        let (mut fields, mut quoted) = (1, false);
        for ch in line.chars() {
            match ch {
                '"' => quoted = !quoted,
                ',' if !quoted => fields += 1,
                _ => {}
            }
        }
        assert_eq!(fields, 9, "{line}");
    }
    assert!(csv.contains("\"gmres(30,3)+ic0\""), "{csv}");
    let a = std::fs::read_to_string(mtx.join("A_t0.mtx")).unwrap();
    assert!(a.starts_with("%%MatrixMarket matrix coordinate real symmetric"));
    // 10 x 4 grid: 40 diagonal + 9*4 + 10*3 lower entries, after the two comment lines.
    assert_eq!(a.lines().nth(2), Some("% grid 10 x 4"));
    assert!(
        a.lines().nth(3).unwrap().ends_with(" 106"),
        "{}",
        a.lines().nth(3).unwrap()
    );
    assert!(cli(&["solvers", p.to_str().unwrap(), "--at", "-1"]).is_err());
    let _ = std::fs::remove_dir_all(&out);
}

#[test]
fn run_with_error_estimate_reports_it() {
    let out = std::env::temp_dir().join(format!("proppant-ee-{}", std::process::id()));
    let p = common::root().join("tests/scenes/base.toml");
    let text = cli(&[
        "run",
        p.to_str().unwrap(),
        "--quiet",
        "--estimate-error",
        "--set",
        "grid.nx=40",
        "--set",
        "grid.ny=8",
        "--set",
        "injection.concentration=0.0",
        "--out",
        out.to_str().unwrap(),
    ])
    .unwrap();
    assert!(text.contains("error bar of dp:"), "{text}");
    let s: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(out.join("summary.json")).unwrap()).unwrap();
    let e = s["error_estimate"]["pressure_drop"].as_f64().unwrap();
    // Clean fluid: the exact dp is 86.667; the estimate (Richardson from the meshes coarser by 2
    // and 4, plus the step part, 0 for a steady flow) must give the true error within a factor
    // of two (second-order convergence, measured in tests/verification.rs).
    let dp = s["pressure_drop"]["dimensionless"].as_f64().unwrap();
    let exact = 12.0 * ((1.0f64 / 0.09) - 1.0) / 1.4;
    let true_err = (dp - exact).abs();
    assert!(
        e > 0.5 * true_err && e < 2.0 * true_err,
        "estimate {e:e}, true error {true_err:e}"
    );
    let _ = std::fs::remove_dir_all(&out);
}

/// Runs tests/scenes/base.toml at 80 x 8 with injection to 1200 s and the overrides `extra`,
/// with the estimate `flag` if given (its report line must then contain `says`); returns the
/// summary.
fn run_base(
    out: &std::path::Path,
    extra: &[&str],
    flag: Option<(&str, &str)>,
) -> anyhow::Result<serde_json::Value> {
    let p = common::root().join("tests/scenes/base.toml");
    let mut args = vec![
        "run",
        p.to_str().unwrap(),
        "--quiet",
        "--out",
        out.to_str().unwrap(),
    ];
    if let Some((f, _)) = flag {
        args.push(f);
    }
    for s in ["grid.nx=80", "grid.ny=8", "injection.duration=1200.0"]
        .iter()
        .chain(extra)
    {
        args.push("--set");
        args.push(s);
    }
    let text = cli(&args)?;
    if let Some((_, says)) = flag {
        assert!(text.contains(says), "{text}");
    }
    Ok(serde_json::from_str(&std::fs::read_to_string(
        out.join("summary.json"),
    )?)?)
}

/// `--estimate-time-error`: the companion is the same scene with twice the step (3 stages
/// instead of 2), its Delta p is the one a run with `numerics.stages=3` gives, and the estimate
/// |dp - dp_companion| bounds the error against a run at a quarter of the step without
/// exceeding it 4 times. For a pure power law e ~ dt^p the ratio of the two is
/// (2^p - 1) / (1 - 4^-p): 1.33 at p = 1, 3.2 at p = 2. This scene is not that clean (`study
/// tests/scenes/base.toml --vary stages` with the sets below: errors 5.4e-5 and 1.21e-4 at one
/// and two steps, order 1.15, measured ratio 1.22), so the window is the claim the estimate
/// makes, [1, 4]: it bounds the error and overstates it at most as a second-order one would.
#[test]
fn run_estimates_the_time_step_error_with_a_doubled_step() {
    let out = std::env::temp_dir().join(format!("proppant-dt-{}", std::process::id()));
    let flag = Some(("--estimate-time-error", "estimated time-step error"));
    let run = |extra: &[&str], flagged: bool| {
        run_base(&out, extra, if flagged { flag } else { None }).unwrap()
    };
    let s = run(&[], true);
    let est = &s["time_error_estimate"];
    assert_eq!(est["companion_stages"], 3);
    let dp = s["pressure_drop"]["dimensionless"].as_f64().unwrap();
    let twice = run(&["numerics.stages=3"], false);
    assert!(twice.get("time_error_estimate").is_none());
    assert_eq!(
        est["companion_pressure_drop"].as_f64().unwrap(),
        twice["pressure_drop"]["dimensionless"].as_f64().unwrap()
    );
    let e = est["pressure_drop"].as_f64().unwrap();
    let reference = run(&["numerics.cfl=0.225"], false)["pressure_drop"]["dimensionless"]
        .as_f64()
        .unwrap();
    let err = (dp - reference).abs();
    assert!(
        err > 0.0 && e >= err && e <= 4.0 * err,
        "estimate {e:e}, error {err:e}"
    );
    let _ = std::fs::remove_dir_all(&out);
}

/// `--estimate-solver-error`: the companion is the same scene with `linear_solver.rtol` / 100,
/// its Delta p is the one such a run gives, and in a run that depends smoothly on its pressures
/// (neutral particles, standard bridging: no arrest switches on a face speed, no convection)
/// Delta p moves by less than one solve's relative residual, rtol = 1e-8 (measured 1.7e-11).
/// A direct solver has no tolerance to tighten: a clear error before the run.
#[test]
fn run_estimates_the_linear_solver_error_with_a_tighter_tolerance() {
    let out = std::env::temp_dir().join(format!("proppant-rtol-{}", std::process::id()));
    let flag = Some(("--estimate-solver-error", "estimated linear-solver error"));
    let run =
        |extra: &[&str], flagged: bool| run_base(&out, extra, if flagged { flag } else { None });
    let cg = ["linear_solver.type=cg", "linear_solver.rtol=1e-8"];
    let s = run(&cg, true).unwrap();
    let est = &s["solver_error_estimate"];
    assert_eq!(est["companion_rtol"].as_f64().unwrap(), 1e-10);
    let tight = run(
        &["linear_solver.type=cg", "linear_solver.rtol=1e-10"],
        false,
    )
    .unwrap();
    assert!(tight.get("solver_error_estimate").is_none());
    let (dp, dpc) = (
        s["pressure_drop"]["dimensionless"].as_f64().unwrap(),
        tight["pressure_drop"]["dimensionless"].as_f64().unwrap(),
    );
    assert_eq!(est["companion_pressure_drop"].as_f64().unwrap(), dpc);
    // serde_json's default float parsing may miss the last bit of each value read back.
    let e = est["pressure_drop"].as_f64().unwrap();
    assert!(
        (e - (dp - dpc).abs()).abs() <= 4.0 * f64::EPSILON * dp,
        "{e:e}"
    );
    let rel = est["relative"].as_f64().unwrap();
    assert!(rel < 1e-8, "relative {rel:e}");
    let e = run(&["linear_solver.type=cholesky"], true)
        .unwrap_err()
        .to_string();
    assert!(
        e.contains("--estimate-solver-error") && e.contains("linear_solver.rtol"),
        "{e}"
    );
    // The iterative solvers it names are the registry's, each of which has the tolerance.
    assert!(e.contains("(bicgstab, cg, gmres)"), "{e}");
    for name in ["bicgstab", "cg", "gmres"] {
        let sc = common::paper_scene_with(
            "linear-sand-standard",
            &[
                format!("linear_solver.type=\"{name}\""),
                "linear_solver.rtol=3e-7".into(),
            ],
        );
        assert_eq!(sc.linear_solver.rtol(), Some(3e-7), "{name}");
    }
    let _ = std::fs::remove_dir_all(&out);
}

#[test]
fn a_failing_run_stops_with_a_clear_error_and_keeps_its_outputs() {
    let out = std::env::temp_dir().join(format!("proppant-fail-{}", std::process::id()));
    let p = common::root().join("tests/scenes/base.toml");
    let e = cli(&[
        "run",
        p.to_str().unwrap(),
        "--quiet",
        "--set",
        "linear_solver.type=cg",
        "--set",
        "linear_solver.max_iterations=1",
        "--set",
        "linear_solver.preconditioner.type=none",
        "--out",
        out.to_str().unwrap(),
    ])
    .unwrap_err()
    .to_string();
    assert!(
        e.contains("linear solver `cg+none` failed") && e.contains("did not converge"),
        "{e}"
    );
    // What was computed so far is written (whole files, no temporaries).
    for f in ["summary.json", "timeseries.csv", "scene.resolved.toml"] {
        assert!(out.join(f).exists(), "{f} missing");
    }
    let s: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(out.join("summary.json")).unwrap()).unwrap();
    assert_eq!(s["steps"], 0);
    let _ = std::fs::remove_dir_all(&out);
}

#[test]
fn study_of_the_clean_channel_shows_second_order() {
    let out = std::env::temp_dir().join(format!("proppant-study-{}", std::process::id()));
    let p = common::root().join("tests/scenes/base.toml");
    let text = cli(&[
        "study",
        p.to_str().unwrap(),
        "--levels",
        "4",
        "--set",
        "grid.nx=160",
        "--set",
        "grid.ny=16",
        "--set",
        "injection.concentration=0.0",
        "--out",
        out.to_str().unwrap(),
    ])
    .unwrap();
    let order: f64 = text
        .lines()
        .find_map(|l| l.strip_prefix("observed order of dp: "))
        .and_then(|r| r.split(';').next())
        .and_then(|v| v.trim().parse().ok())
        .unwrap_or_else(|| panic!("{text}"));
    // The clean-channel pressure drop converges at second order (tests/verification.rs).
    assert!((order - 2.0).abs() < 0.2, "{text}");
    assert!(out.join("study_base_grid.csv").exists() && out.join("study_base_grid.png").exists());
    let text = cli(&[
        "study",
        p.to_str().unwrap(),
        "--vary",
        "limiter",
        "--out",
        out.to_str().unwrap(),
    ])
    .unwrap();
    // Five limiters and the reference, the scene's limiter on the grid refined by 2. Upwind is
    // first order, so its C is the farthest from the reference (the L1 error column).
    let header: Vec<&str> = text
        .lines()
        .find(|l| l.starts_with("| setting"))
        .unwrap_or_else(|| panic!("{text}"))
        .split('|')
        .map(str::trim)
        .collect();
    let col = header.iter().position(|h| *h == "L1 error of C").unwrap();
    let rows: Vec<Vec<&str>> = text
        .lines()
        .filter(|l| l.starts_with("| ") && !l.starts_with("| setting"))
        .map(|l| l.split('|').map(str::trim).collect())
        .collect();
    assert_eq!(rows.len(), 6, "{text}");
    assert!(rows[5][1].starts_with("reference: mc at"), "{text}");
    let l1 = |r: &Vec<&str>| -> f64 { r[col].parse().unwrap() };
    let upwind = rows.iter().find(|r| r[1] == "upwind").unwrap();
    for r in &rows[..5] {
        assert!(l1(r) > 0.0 && l1(r) <= l1(upwind), "{text}");
    }
    assert!(cli(&["study", p.to_str().unwrap(), "--levels", "1"]).is_err());
    // Stages 4, 3, 2 and the reference (2 stages at a quarter of the Courant number): a step is
    // s - 1 Euler bounds, so the steps fall as 1 / (s - 1) (the last step of each run is cut to
    // the end time: +-1); every CSV row has the header's ten fields.
    cli(&[
        "study",
        p.to_str().unwrap(),
        "--vary",
        "stages",
        "--levels",
        "3",
        "--set",
        "grid.nx=80",
        "--set",
        "grid.ny=8",
        "--set",
        "injection.duration=1200.0",
        "--out",
        out.to_str().unwrap(),
    ])
    .unwrap();
    let csv = std::fs::read_to_string(out.join("study_base_stages.csv")).unwrap();
    let rows: Vec<Vec<&str>> = csv.lines().map(|l| l.split(',').collect()).collect();
    assert_eq!(rows.len(), 5, "{csv}");
    assert!(rows.iter().all(|r| r.len() == 10), "{csv}");
    let steps: Vec<f64> = rows[1..].iter().map(|r| r[2].parse().unwrap()).collect();
    let (s4, s3, s2, reference) = (steps[0], steps[1], steps[2], steps[3]);
    assert!(s4 >= 20.0, "too few steps to tell: {csv}");
    assert!((s2 - 2.0 * s3).abs() <= 2.0, "{csv}");
    assert!((s2 - 3.0 * s4).abs() <= 3.0, "{csv}");
    assert!((reference - 4.0 * s2).abs() <= 4.0, "{csv}");
    let _ = std::fs::remove_dir_all(&out);
}

/// `bench` runs the eight scenes on two threads: every run gives exactly the Delta p and the steps
/// of the same scene run alone (the threads share nothing), bench.csv lists the eight scenes
/// and the four closure-cost variants, and bench.png is written.
#[test]
fn bench_on_two_jobs_matches_single_runs() {
    let dir = std::env::temp_dir().join(format!("proppant-bench-{}", std::process::id()));
    // `bench` at 24 x 8 into `out`, with the options `extra`.
    let bench = |out: &std::path::Path, extra: &[&str]| {
        let mut args = vec![
            "bench",
            "--nx",
            "24",
            "--ny",
            "8",
            "--out",
            out.to_str().unwrap(),
        ];
        args.extend_from_slice(extra);
        cli(&args)
    };
    let out = bench(&dir, &["--jobs", "2"]).unwrap();
    assert!(out.contains("wall in total"), "{out}");
    let png = std::fs::read(dir.join("bench.png")).unwrap();
    assert!(
        png.starts_with(b"\x89PNG\r\n\x1a\n"),
        "bench.png is not a PNG"
    );
    let csv = std::fs::read_to_string(dir.join("bench.csv")).unwrap();
    let rows: Vec<Vec<&str>> = csv
        .lines()
        .skip(1)
        .map(|l| l.split(',').collect())
        .collect();
    assert_eq!(rows.iter().filter(|r| r[0] == "scenes").count(), 8);
    assert_eq!(rows.iter().filter(|r| r[0] == "closure_cost").count(), 4);
    for (name, _) in proppant_app::paper::SCENES {
        let row = rows
            .iter()
            .find(|r| r[0] == "scenes" && r[1] == name)
            .unwrap();
        let sc =
            proppant_app::paper::scene(name, &["grid.nx=24".into(), "grid.ny=8".into()]).unwrap();
        let mut sim = proppant::impes::Simulation::new(&sc).unwrap();
        sim.run(&mut proppant::impes::Quiet).unwrap();
        let dp: f64 = row[2].parse().unwrap();
        assert!(
            // The CSV keeps 10 significant digits (rounding: 5e-10 relative).
            (dp - sim.pressure_drop()).abs() <= 1e-9 * dp.abs(),
            "{name}: bench {dp} vs alone {}",
            sim.pressure_drop()
        );
        assert_eq!(row[3], sim.state.step.to_string(), "{name}: steps");
    }
    // Against that bench as the reference, a bench at half the Courant number reports each
    // scene's relative Delta p change, in bench.md and in bench.csv's last column.
    let dir2 = dir.join("half");
    let reference = dir.join("bench.csv");
    let out = bench(
        &dir2,
        &[
            "--set",
            "numerics.cfl=0.45",
            "--reference",
            reference.to_str().unwrap(),
        ],
    )
    .unwrap();
    assert!(out.contains("error vs reference"), "{out}");
    let csv2 = std::fs::read_to_string(dir2.join("bench.csv")).unwrap();
    let mut moved = 0;
    for line in csv2.lines().skip(1) {
        let r: Vec<&str> = line.split(',').collect();
        assert_eq!(r.len(), 12, "{line}");
        if r[0] != "scenes" {
            assert_eq!(r[11], "", "{line}");
            continue;
        }
        let base = rows
            .iter()
            .find(|b| b[0] == "scenes" && b[1] == r[1])
            .unwrap();
        let (dp, dp0): (f64, f64) = (r[2].parse().unwrap(), base[2].parse().unwrap());
        let err: f64 = r[11].parse().unwrap();
        // The error is written to 4 digits (5e-4 relative), both Delta p to 10 (5e-10 each).
        assert!(
            (err - ((dp - dp0) / dp0).abs()).abs() <= 1e-3 * err + 2e-9,
            "{line}: {err} against {dp} / {dp0}"
        );
        moved += (err > 1e-6) as usize;
    }
    assert!(moved >= 4, "{csv2}");
    // A file that is not a bench.csv is refused before anything runs, naming the option.
    let e = cli(&[
        "bench",
        "--reference",
        dir.join("bench.md").to_str().unwrap(),
    ])
    .unwrap_err()
    .to_string();
    assert!(
        e.contains("--reference") && e.contains("group,run,pressure_drop"),
        "{e}"
    );
    let _ = std::fs::remove_dir_all(&dir);
}

/// `run` says when the bridging chattered (some face's B reversed 10 times or more), with the
/// counts `summary.json` holds, and says nothing for a criterion evaluated once; the sliding
/// evaluation (the scene's) says how many faces slid instead.
#[test]
fn run_reports_chattering_bridging() {
    let root = common::root();
    let out = std::env::temp_dir().join(format!("proppant-chatter-{}", std::process::id()));
    let run = |name: &str, evaluation: &str| {
        let p = root.join(format!("examples/scenes/{name}.toml"));
        let eval = format!("numerics.bridging_evaluation={evaluation}");
        let text = cli(&[
            "run",
            p.to_str().unwrap(),
            "--quiet",
            "--set",
            "grid.nx=60",
            "--set",
            "grid.ny=20",
            "--set",
            &eval,
            "--out",
            out.to_str().unwrap(),
        ])
        .unwrap();
        let s: serde_json::Value =
            serde_json::from_str(&std::fs::read_to_string(out.join("summary.json")).unwrap())
                .unwrap();
        let (changes, steps) = (s["bridging_changes"].clone(), s["steps"].clone());
        (text, s, changes, steps)
    };
    let (text, s, _, steps) = run("linear-sand-dynamic", "sliding");
    let r = &s["bridging"]["sliding"];
    assert!(r["steps_sliding"].as_u64().unwrap() > 0, "{r}");
    let want = format!(
        "bridging slid: {} faces at most in one step (in {} of {} steps)",
        r["max_sliding_faces"], r["steps_sliding"], steps
    );
    assert!(text.contains(&want), "{text}\nwanted: {want}");
    assert!(!text.contains("chattered"), "{text}");
    let (text, _, c, steps) = run("linear-sand-dynamic", "explicit");
    assert!(c["max_face_reversals"].as_u64().unwrap() >= 10, "{c}");
    let want = format!(
        "bridging chattered: B reversed {} times on {} faces (up to {} times on one face in {} steps)",
        c["reversals"], c["reversing_faces"], c["max_face_reversals"], steps
    );
    assert!(text.contains(&want), "{text}\nwanted: {want}");
    let (text, _, c, _) = run("linear-sand-standard", "explicit");
    assert_eq!(c["changes"], 0, "{c}");
    assert!(!text.contains("chattered"), "{text}");
    let _ = std::fs::remove_dir_all(&out);
}

#[test]
fn paper_table_has_four_rows() {
    let t = proppant_app::paper::table1();
    assert_eq!(t.len(), 4);
    assert_eq!(t[0].standard, 89.15);
    assert_eq!(t[2].standard, 327.96);
}

/// The slot test and the field example run as shipped: the slot in seconds, with the bank
/// metrics in the summary (a floor bank of about 0.137 m: the injected 7.9e-4 m^3 of sand at
/// C_max = 0.62 fill 45% of the slot) and in every row of the time series, and bank.png; the
/// segments reported as snapped.
#[test]
fn slot_and_field_scenes_run() {
    let root = common::root();
    let out = std::env::temp_dir().join(format!("proppant-slot-{}", std::process::id()));
    let _ = std::fs::remove_dir_all(&out);
    let slot = root.join("examples/scenes/slot-chun2020.toml");
    cli(&[
        "run",
        slot.to_str().unwrap(),
        "--quiet",
        "--out",
        out.to_str().unwrap(),
    ])
    .unwrap();
    let s: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(out.join("summary.json")).unwrap()).unwrap();
    assert_eq!(s["status"], "completed");
    let h = s["bank_height_max"].as_f64().unwrap();
    assert!((0.12..0.16).contains(&h), "bank height {h}");
    assert!(s["bank_area_fraction"].as_f64().unwrap() > 0.3);
    assert!(s["mass_balance"]["relative_error"].as_f64().unwrap().abs() < 1e-12);
    assert_eq!(s["segments"].as_array().unwrap().len(), 4);
    let ts = std::fs::read_to_string(out.join("timeseries.csv")).unwrap();
    let header: Vec<&str> = ts.lines().next().unwrap().split(',').collect();
    assert_eq!(
        &header[11..],
        [
            "bank_area_fraction",
            "bank_length_fraction",
            "bank_height_m",
            "suspended_area_fraction",
            "pressure_drop_pa"
        ]
    );
    assert!(
        ts.lines()
            .skip(1)
            .all(|l| l.split(',').count() == header.len())
    );
    assert!(out.join("bank.png").is_file());
    // The deposited bed's surface over time.
    assert!(out.join("bed.png").is_file());
    let field = root.join("examples/scenes/field-perforations.toml");
    cli(&["check", field.to_str().unwrap()]).unwrap();
    let _ = std::fs::remove_dir_all(&out);
}

/// A run that cannot finish within `numerics.max_steps` (a step bound of 1e-299 s, or an end
/// time of 1e300 s) is refused before it starts, by `run` and by `check` alike, naming the key
/// (both ran until max_steps = 1e7 before), and a FIFO given as the scene is refused at once
/// instead of blocking.
#[test]
fn endless_runs_and_special_files_are_refused_at_once() {
    let root = common::root();
    let s = root.join("examples/scenes/linear-sand-standard.toml");
    let out = std::env::temp_dir().join(format!("proppant-endless-{}", std::process::id()));
    for set in [
        "numerics.end_time=1e300",
        "numerics.cfl=1e-300",
        "numerics.end_time=1e9",
    ] {
        for cmd in ["run", "check"] {
            let mut args = vec![cmd, s.to_str().unwrap(), "--set", set];
            args.extend(["--set", "grid.nx=40", "--set", "grid.ny=14"]);
            if cmd == "run" {
                args.extend(["--quiet", "--out", out.to_str().unwrap()]);
            }
            let t0 = std::time::Instant::now();
            let e = cli(&args).expect_err(set);
            assert!(
                format!("{e:#}").contains("numerics.max_steps: this run needs at least"),
                "{cmd} {set}: {e:#}"
            );
            // A scene error: exit code 2.
            assert!(
                matches!(
                    e.downcast_ref::<proppant::error::Error>(),
                    Some(proppant::error::Error::Scene(_))
                ),
                "{cmd} {set}: {e:?}"
            );
            assert!(t0.elapsed().as_secs() < 10, "{cmd} {set}: not at once");
        }
    }
    assert!(!out.exists(), "a refused run left {}", out.display());
    let fifo = std::env::temp_dir().join(format!("proppant-fifo-{}", std::process::id()));
    assert!(
        std::process::Command::new("mkfifo")
            .arg(&fifo)
            .status()
            .unwrap()
            .success()
    );
    let e = cli(&["check", fifo.to_str().unwrap()]).unwrap_err();
    assert!(format!("{e:#}").contains("not a regular file"), "{e:#}");
    let _ = std::fs::remove_file(&fifo);
}

/// Options that were accepted silently: `--until nan`, a `--max-memory` no machine has, and
/// `solvers --at` beyond the scene's end.
#[test]
fn out_of_range_options_are_refused() {
    let s = common::root().join("examples/scenes/linear-sand-standard.toml");
    let s = s.to_str().unwrap();
    for (args, want) in [
        (
            vec!["run", s, "--until", "nan"],
            "expected simulated seconds >= 0",
        ),
        (
            vec!["run", s, "--until=-5"],
            "expected simulated seconds >= 0",
        ),
        (
            vec!["run", s, "--max-memory", "99999999999999999999G"],
            "expected at most 1000000G",
        ),
        (
            vec!["solvers", s, "--at", "1e300"],
            "--at: expected times in [0,",
        ),
    ] {
        let e = cli(&args).expect_err(&args.join(" "));
        assert!(format!("{e:#}").contains(want), "{args:?}: {e:#}");
    }
}

/// An unknown closure name that is no typo of a known one says how a plugin crate's closures
/// become known (a crate missing from plugins/app's dependencies gave only "unknown bridging").
#[test]
fn an_unknown_closure_says_how_plugins_are_linked() {
    let scene = common::root().join("examples/scenes/linear-sand-standard.toml");
    let err = cli(&[
        "check",
        scene.to_str().unwrap(),
        "--set",
        "bridging.type=\"affine_plugin\"",
    ])
    .unwrap_err()
    .to_string();
    assert!(
        err.contains("bridging.type: unknown bridging `affine_plugin`")
            && err.contains("plugins/app")
            && err.contains("use my_crate as _;"),
        "{err}"
    );
    // A typo gets the suggestion, not the linking note.
    let err = cli(&[
        "check",
        scene.to_str().unwrap(),
        "--set",
        "bridging.type=\"kinematik\"",
    ])
    .unwrap_err()
    .to_string();
    assert!(
        err.contains("did you mean `kinematic`?") && !err.contains("plugins/app"),
        "{err}"
    );
}

/// `proppant compare`: the pictures of two runs and a table whose Delta p are the summaries'; a
/// folder that holds no run is named in the error.
#[test]
fn compare_draws_and_tabulates_runs() {
    let scene = common::root().join("examples/scenes/linear-sand-standard.toml");
    let base = std::env::temp_dir().join(format!("proppant-compare-{}", std::process::id()));
    let _ = std::fs::remove_dir_all(&base);
    let mut dps = Vec::new();
    for c in ["kinematic", "velocity_window"] {
        let dir = base.join(c);
        cli(&[
            "run",
            scene.to_str().unwrap(),
            "--quiet",
            "--set",
            "grid.nx=30",
            "--set",
            "grid.ny=10",
            "--set",
            &format!("bridging.type=\"{c}\""),
            "--out",
            dir.to_str().unwrap(),
        ])
        .unwrap();
        let s: serde_json::Value =
            serde_json::from_str(&std::fs::read_to_string(dir.join("summary.json")).unwrap())
                .unwrap();
        dps.push(s["pressure_drop"]["dimensionless"].as_f64().unwrap());
    }
    let out = base.join("cmp");
    let k = base.join("kinematic");
    let v = base.join("velocity_window");
    let table = cli(&[
        "compare",
        k.to_str().unwrap(),
        v.to_str().unwrap(),
        "--out",
        out.to_str().unwrap(),
    ])
    .unwrap();
    for (c, dp) in ["kinematic", "velocity_window"].iter().zip(&dps) {
        assert!(
            table.contains(&format!("| {c} ({c}) | {c} | completed | {dp:.4} |")),
            "{table}"
        );
    }
    for f in ["delta_p.png", "maps.png"] {
        let bytes = std::fs::read(out.join(f)).unwrap();
        assert!(bytes.starts_with(b"\x89PNG"), "{f}");
    }
    let err = cli(&["compare", base.to_str().unwrap()])
        .unwrap_err()
        .to_string();
    assert!(
        err.contains("not a run folder") && err.contains(base.to_str().unwrap()),
        "{err}"
    );
    let _ = std::fs::remove_dir_all(&base);
}
