//! A run stopped at a step boundary and resumed from its checkpoint ends exactly as the same run
//! done in one go: the time series (every column but the solve's wall time), the final fields
//! and Delta p, bit for bit, at several interruption points, with the closures that carry
//! history (bridged faces, packed cells, the adaptive pressure update's predictor, the initial
//! guess's earlier solutions, the bridging change counts, lagged preconditioners).

mod common;

use std::path::{Path, PathBuf};

use proppant::error::Error;
use proppant::run::{RunOptions, load_resume, run_scene, run_scene_from};

fn tmp(name: &str) -> PathBuf {
    let d = std::env::temp_dir().join(format!("proppant-resume-{}-{name}", std::process::id()));
    let _ = std::fs::remove_dir_all(&d);
    d
}

fn opts(out: &Path, until: Option<f64>) -> RunOptions {
    RunOptions {
        out: Some(out.to_path_buf()),
        until,
        ..RunOptions::default()
    }
}

/// The time series without the solve's wall time (column 10).
fn series(dir: &Path) -> String {
    let text = std::fs::read_to_string(dir.join("timeseries.csv")).unwrap();
    text.lines()
        .map(|l| {
            let mut f: Vec<&str> = l.split(',').collect();
            f.remove(9);
            f.join(",")
        })
        .collect::<Vec<_>>()
        .join("\n")
}

#[test]
fn resume_is_bit_identical() {
    let cases: [(&str, &[&str]); 5] = [
        ("linear-sand-dynamic", &["numerics.pressure_tol=5e-3"]),
        // Lagged preconditioners: the checkpoint carries the matrix of their last rebuild
        // (resume gave 106.20 against 105.21 at 150 x 50 with lagged_cholesky before).
        (
            "linear-sand-dynamic",
            &["linear_solver.preconditioner.type=\"lagged_cholesky\""],
        ),
        (
            "elliptic-sand-dynamic",
            &[
                "linear_solver.preconditioner.type=\"multigrid\"",
                "linear_solver.preconditioner.lag=5",
                "linear_solver.preconditioner.semicoarsening=true",
            ],
        ),
        ("elliptic-sand-standard", &["numerics.guess=\"projection\""]),
        ("linear-neutral-standard", &["injection.concentration=0.3"]),
    ];
    for (name, extra) in cases {
        let mut sets = vec!["grid.nx=40".to_string(), "grid.ny=14".to_string()];
        sets.extend(extra.iter().map(|s| s.to_string()));
        let sc = common::paper_scene_with(name, &sets);
        assert_resumes_bit_identical(&sc, name, &[&[0.1], &[0.45, 0.8]]);
    }
}

/// Runs `sc` in one go and, for each list of fractions of its end time, stopped at each of them
/// and resumed to the end: Delta p, steps, bridging changes, iterations, the time series and
/// the fields must equal the run in one go's, bit for bit, and the completed folder keeps no
/// checkpoint.
fn assert_resumes_bit_identical(sc: &proppant::scene::Scene, label: &str, splits: &[&[f64]]) {
    let tag: String = label
        .chars()
        .map(|c| if c.is_ascii_alphanumeric() { c } else { '-' })
        .collect();
    let whole = tmp(&format!("{tag}-whole"));
    let one = run_scene(sc, &opts(&whole, None)).unwrap();
    let end = sc.end_time();
    for fractions in splits {
        let dir = tmp(&format!("{tag}-{}", fractions.len()));
        let first = run_scene(sc, &opts(&dir, Some(fractions[0] * end)));
        assert!(
            matches!(first, Err(Error::Interrupted(_))),
            "{label}: {first:?}"
        );
        for f in fractions[1..].iter().map(|f| Some(f * end)).chain([None]) {
            let (scene, resume) = load_resume(&dir).unwrap();
            let r = run_scene_from(&scene, &opts(&dir, f), Some(resume));
            match f {
                Some(_) => assert!(matches!(r, Err(Error::Interrupted(_))), "{label}"),
                None => {
                    let s = r.unwrap();
                    assert_eq!(
                        s.pressure_drop.dimensionless.to_bits(),
                        one.pressure_drop.dimensionless.to_bits(),
                        "{label} {fractions:?}"
                    );
                    assert_eq!(s.steps, one.steps, "{label}");
                    assert_eq!(s.bridging_changes, one.bridging_changes, "{label}");
                    assert_eq!(
                        s.linear_solver.total_iterations, one.linear_solver.total_iterations,
                        "{label}"
                    );
                }
            }
        }
        assert_eq!(
            series(&dir),
            series(&whole),
            "{label} {fractions:?}: series"
        );
        assert_eq!(
            std::fs::read(dir.join("fields.vti")).unwrap(),
            std::fs::read(whole.join("fields.vti")).unwrap(),
            "{label} {fractions:?}: fields"
        );
        assert!(
            !dir.join("checkpoint.cbor").exists(),
            "a completed run keeps no checkpoint"
        );
        let _ = std::fs::remove_dir_all(&dir);
    }
    let _ = std::fs::remove_dir_all(&whole);
}

#[test]
fn a_changed_or_foreign_checkpoint_is_refused() {
    let sc = common::paper_scene_with(
        "linear-sand-standard",
        &["grid.nx=20".into(), "grid.ny=6".into()],
    );
    let dir = tmp("refused");
    let _ = run_scene(&sc, &opts(&dir, Some(300.0)));
    let scene_file = dir.join("scene.resolved.toml");
    let text = std::fs::read_to_string(&scene_file).unwrap();
    std::fs::write(&scene_file, text.replace("nx = 20", "nx = 21")).unwrap();
    let e = load_resume(&dir).err().unwrap().to_string();
    assert!(e.contains("SHA-256"), "{e}");
    std::fs::write(dir.join("checkpoint.cbor"), b"not a checkpoint").unwrap();
    let e = load_resume(&dir).err().unwrap().to_string();
    assert!(e.contains("not a proppant checkpoint"), "{e}");
    let _ = std::fs::remove_dir_all(&dir);
    // A completed run, and no folder at all, say so (it was "checkpoint.cbor: No such file").
    run_scene(&sc, &opts(&dir, None)).unwrap();
    let e = load_resume(&dir).err().unwrap().to_string();
    assert!(
        e.contains("holds a completed run: there is nothing to resume"),
        "{e}"
    );
    let _ = std::fs::remove_dir_all(&dir);
    let e = load_resume(&dir).err().unwrap().to_string();
    assert!(e.contains("is not a folder"), "{e}");
}

/// Whatever resume reads is checksummed: every single-byte flip of the checkpoint (at 40 places
/// spread over the file, header and body), and a changed row of the time series up to the
/// checkpoint, are refused naming the file (40 flips resumed with exit 0 and other results in
/// 16 cases before the checksums); the untouched folder still resumes.
#[test]
fn a_damaged_checkpoint_or_time_series_is_refused() {
    let sc = common::paper_scene_with(
        "linear-sand-standard",
        &["grid.nx=20".into(), "grid.ny=6".into()],
    );
    let dir = tmp("damaged");
    let _ = run_scene(&sc, &opts(&dir, Some(300.0)));
    let cp_file = dir.join("checkpoint.cbor");
    let good = std::fs::read(&cp_file).unwrap();
    assert!(load_resume(&dir).is_ok());
    for n in 0..40 {
        let at = n * (good.len() - 1) / 39;
        let mut bad = good.clone();
        bad[at] ^= 0x20;
        std::fs::write(&cp_file, &bad).unwrap();
        match load_resume(&dir) {
            Err(Error::Scene(e)) => assert!(e.contains("checkpoint.cbor"), "byte {at}: {e}"),
            other => panic!("byte {at} of {}: {:?}", good.len(), other.err()),
        }
    }
    std::fs::write(&cp_file, &good).unwrap();
    let ts = dir.join("timeseries.csv");
    let text = std::fs::read_to_string(&ts).unwrap();
    let mut lines: Vec<String> = text.lines().map(String::from).collect();
    lines[3] = lines[3].replacen('1', "2", 1);
    std::fs::write(&ts, lines.join("\n") + "\n").unwrap();
    let e = load_resume(&dir).err().unwrap().to_string();
    assert!(e.contains("timeseries.csv"), "{e}");
    std::fs::write(&ts, &text).unwrap();
    assert!(load_resume(&dir).is_ok());
    let _ = std::fs::remove_dir_all(&dir);
}

/// A run that fails leaves a summary that says so, and no fields or picture that look final.
#[test]
fn a_failed_run_says_so() {
    let sc = common::paper_scene_with(
        "linear-sand-standard",
        &[
            "grid.nx=20".into(),
            "grid.ny=6".into(),
            // The run takes 82 steps; the first step's bound foresees 20, so 30 passes the
            // work estimate and stops the run part way (5 was refused before it started).
            "numerics.max_steps=30".into(),
        ],
    );
    let dir = tmp("failed");
    let e = run_scene(&sc, &opts(&dir, None)).unwrap_err();
    assert_eq!(e.exit_code(), 3, "{e}");
    let s: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(dir.join("summary.json")).unwrap()).unwrap();
    assert_eq!(s["status"], "failed");
    assert!(s["error"].as_str().unwrap().contains("numerics.max_steps"));
    assert_eq!(s["provenance"]["scene_sha256"].as_str().unwrap().len(), 64);
    for f in ["fields.vti", "concentration.png", "fields.interrupted.vti"] {
        assert!(!dir.join(f).exists(), "{f}");
    }
    let _ = std::fs::remove_dir_all(&dir);
}

/// Each row of the time series holds the pressure of its own state: the first row the initial
/// state's, the last the final state's. So the summary's Delta p is the last row's and the rows'
/// solver iterations sum to the summary's total (the final solve was missing from the sum and
/// every row's Delta p was a step old). An interrupted series ends with its last state's row,
/// whose pressure columns are empty until the resumed run solves it; a run that fails at its
/// first solve reports no Delta p (null), not the unsolved initial pressure.
#[test]
fn every_row_holds_its_own_states_pressure() {
    let sc = common::paper_scene_with(
        "linear-sand-standard",
        &["grid.nx=20".into(), "grid.ny=6".into()],
    );
    let rows = |dir: &Path| -> Vec<Vec<String>> {
        std::fs::read_to_string(dir.join("timeseries.csv"))
            .unwrap()
            .lines()
            .skip(1)
            .map(|l| l.split(',').map(String::from).collect())
            .collect()
    };
    let dir = tmp("rows");
    let s = run_scene(&sc, &opts(&dir, None)).unwrap();
    let r = rows(&dir);
    assert_eq!(r.len(), s.steps + 1);
    assert_eq!(r[0][0].parse::<f64>().unwrap(), 0.0);
    let last: f64 = r[r.len() - 1][2].parse().unwrap();
    assert_eq!(
        format!("{last:.9e}"),
        format!("{:.9e}", s.pressure_drop.dimensionless)
    );
    let sum: usize = r.iter().map(|r| r[8].parse::<usize>().unwrap()).sum();
    assert_eq!(sum, s.linear_solver.total_iterations);
    let _ = std::fs::remove_dir_all(&dir);
    let _ = run_scene(&sc, &opts(&dir, Some(300.0)));
    let r = rows(&dir);
    let (done, last) = r.split_at(r.len() - 1);
    assert!(
        last[0][2].is_empty() && last[0][8].is_empty(),
        "{:?}",
        last[0]
    );
    assert!(done.iter().all(|r| !r[2].is_empty()));
    let _ = std::fs::remove_dir_all(&dir);
    let failing = common::paper_scene_with(
        "linear-sand-standard",
        &[
            "grid.nx=20".into(),
            "grid.ny=6".into(),
            "linear_solver.type=cg".into(),
            "linear_solver.max_iterations=1".into(),
            "linear_solver.rtol=1e-12".into(),
        ],
    );
    let _ = run_scene(&failing, &opts(&dir, None)).unwrap_err();
    let s: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(dir.join("summary.json")).unwrap()).unwrap();
    assert_eq!(s["status"], "failed");
    assert!(s["pressure_drop"]["dimensionless"].is_null(), "{s}");
    let _ = std::fs::remove_dir_all(&dir);
}

/// One run at a time writes to a folder: a second run into an `--out` that a running process has
/// locked is refused before it computes anything (two runs into one folder failed late, or one
/// silently replaced the other); a lock or scratch folder left by a killed process (whose id no
/// longer runs) is cleared, and a finished run leaves neither.
#[test]
fn an_output_folder_has_one_writer() {
    let sc = common::paper_scene_with(
        "linear-sand-standard",
        &["grid.nx=20".into(), "grid.ny=6".into()],
    );
    let dir = tmp("locked");
    let parent = dir.parent().unwrap().to_path_buf();
    let name = dir.file_name().unwrap().to_string_lossy().into_owned();
    let lock = parent.join(format!(".{name}.lock"));
    // This test's own process is running.
    std::fs::write(&lock, std::process::id().to_string()).unwrap();
    let e = run_scene(&sc, &opts(&dir, None)).unwrap_err().to_string();
    assert!(e.contains("another proppant run"), "{e}");
    assert!(!dir.exists(), "a refused run wrote {}", dir.display());
    // No process has this id (above Linux's largest pid_max, 2^22).
    std::fs::write(&lock, "99999999").unwrap();
    let stale = parent.join(format!(".{name}.work-99999999-0"));
    std::fs::create_dir_all(&stale).unwrap();
    run_scene(&sc, &opts(&dir, None)).unwrap();
    assert!(!lock.exists() && !stale.exists());
    let left: Vec<String> = std::fs::read_dir(&parent)
        .unwrap()
        .flatten()
        .map(|e| e.file_name().to_string_lossy().into_owned())
        .filter(|f| f.starts_with(&format!(".{name}.")))
        .collect();
    assert!(left.is_empty(), "{left:?}");
    let _ = std::fs::remove_dir_all(&dir);
}

/// Every registered linear solver, each iterative one with every registered preconditioner:
/// a run stopped at 40% of its time and resumed gives the Delta p, steps, iterations, time
/// series and fields of the run done in one go, bit for bit.
#[test]
fn resume_is_bit_identical_for_every_solver_and_preconditioner() {
    use proppant::registry::{Kind, of_kind};
    let mut combos: Vec<Vec<String>> = Vec::new();
    for s in of_kind(Kind::LinearSolver) {
        let solver = format!("linear_solver.type=\"{}\"", s.name);
        if (s.default)().contains_key("preconditioner") {
            for p in of_kind(Kind::Preconditioner) {
                combos.push(vec![
                    solver.clone(),
                    format!("linear_solver.preconditioner.type=\"{}\"", p.name),
                ]);
            }
        } else {
            combos.push(vec![solver]);
        }
    }
    assert!(combos.len() >= 10, "{combos:?}");
    for extra in combos {
        let mut sets = vec!["grid.nx=30".to_string(), "grid.ny=10".to_string()];
        sets.extend(extra.iter().cloned());
        let sc = common::paper_scene_with("linear-sand-dynamic", &sets);
        assert_resumes_bit_identical(&sc, &extra.join(" "), &[&[0.4]]);
    }
}

/// The time-lapse (`output.map_every`): a map at the first step ending at or after each multiple
/// of it, named by its time; a run interrupted and resumed holds the same maps as the run done in
/// one go, and the ParaView collection lists only the fields.
#[test]
fn the_time_lapse_survives_a_resume() {
    let sets: Vec<String> = [
        "grid.nx=30",
        "grid.ny=10",
        "output.map_every=300",
        "output.vtk_every=500",
    ]
    .map(String::from)
    .to_vec();
    let sc = common::paper_scene_with("linear-sand-standard", &sets);
    let maps = |dir: &Path| -> Vec<String> {
        let mut v: Vec<String> = std::fs::read_dir(dir)
            .unwrap()
            .filter_map(|e| e.ok()?.file_name().into_string().ok())
            .filter(|n| n.starts_with("map_t"))
            .collect();
        v.sort();
        v
    };
    let whole = tmp("lapse-whole");
    run_scene(&sc, &opts(&whole, None)).unwrap();
    let want: Vec<String> = (1..=6)
        .map(|k| format!("map_t{:07}s.png", 300 * k))
        .collect();
    assert_eq!(maps(&whole), want);
    let pvd = std::fs::read_to_string(whole.join("fields.pvd")).unwrap();
    assert!(pvd.contains(".vti") && !pvd.contains(".png"), "{pvd}");
    let cut = tmp("lapse-cut");
    let first = run_scene(&sc, &opts(&cut, Some(0.4 * sc.end_time())));
    assert!(matches!(first, Err(Error::Interrupted(_))));
    assert_eq!(maps(&cut), want[..2].to_vec());
    let (scene, resume) = load_resume(&cut).unwrap();
    run_scene_from(&scene, &opts(&cut, None), Some(resume)).unwrap();
    assert_eq!(maps(&cut), want);
    for m in &want {
        assert_eq!(
            std::fs::read(cut.join(m)).unwrap(),
            std::fs::read(whole.join(m)).unwrap(),
            "{m}"
        );
    }
    let _ = std::fs::remove_dir_all(&whole);
    let _ = std::fs::remove_dir_all(&cut);
}
