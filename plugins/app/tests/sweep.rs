//! `proppant sweep`: a sweep reruns only its unfinished points (a deleted one, a failed one, an
//! interrupted one resumed from its checkpoint to the same result), and bad sweep files fail
//! before any run with a message naming the axis.

#[path = "../../../tests/common/mod.rs"]
mod common;
use proppant_app as _;

use std::path::PathBuf;

use proppant_app::sweep;

fn tmp(name: &str) -> PathBuf {
    let d = std::env::temp_dir().join(format!("proppant-sweep-{}-{name}", std::process::id()));
    let _ = std::fs::remove_dir_all(&d);
    d
}

/// The exit code `proppant` gives an error.
fn exit_code(e: &anyhow::Error) -> Option<u8> {
    e.downcast_ref::<proppant::Error>()
        .map(proppant::Error::exit_code)
}

#[test]
fn a_rerun_redoes_only_the_unfinished_points() {
    let file = common::tests_dir().join("sweeps/small.toml");
    let out = tmp("rerun");
    let report = sweep::run(&file, &out, 2, &[]).unwrap();
    assert!(
        report.contains("4 point(s): 0 already completed, 4 run now"),
        "{report}"
    );
    let first = common::sweep_table(&out);
    assert_eq!(first.len(), 4);
    assert!(first.iter().all(|r| r.1 == "completed"), "{first:?}");
    // The standard criterion at b = 3 arrests far more than at b = 1: the points differ.
    assert_ne!(first[0].2, first[2].2);
    let runs = out.join("runs");
    let kept = runs.join(&first[0].0).join("summary.json");
    let kept_text = std::fs::read_to_string(&kept).unwrap();
    // One point deleted, one failed, one interrupted with a checkpoint half-way.
    std::fs::remove_dir_all(runs.join(&first[1].0)).unwrap();
    let failed = runs.join(&first[2].0).join("summary.json");
    let text = std::fs::read_to_string(&failed).unwrap();
    std::fs::write(
        &failed,
        text.replace("\"status\": \"completed\"", "\"status\": \"failed\""),
    )
    .unwrap();
    // With points missing or failed, --collect builds the table and exits 3 (it exited 0).
    let e = sweep::collect(&file, &out, &[]).unwrap_err();
    let code = exit_code(&e);
    assert_eq!(code, Some(3), "{e:#}");
    assert!(
        format!("{e:#}").contains("2 of 4 point(s) completed"),
        "{e:#}"
    );
    let (points, _) = sweep::points(&file, &[]).unwrap();
    let p3 = &points[3];
    let dir3 = runs.join(&p3.id);
    std::fs::remove_dir_all(&dir3).unwrap();
    let scene = proppant::scene::Scene::load(&p3.scene, &p3.sets).unwrap();
    let e = proppant::run::run_scene(
        &scene,
        &proppant::run::RunOptions {
            out: Some(dir3.clone()),
            until: Some(1500.0),
            ..Default::default()
        },
    )
    .unwrap_err();
    assert_eq!(e.exit_code(), 130, "{e}");
    assert!(dir3.join("checkpoint.cbor").is_file());
    let report = sweep::run(&file, &out, 2, &[]).unwrap();
    assert!(
        report.contains("4 point(s): 1 already completed, 3 run now"),
        "{report}"
    );
    // The completed point was not run again; every point ends as the first time, the
    // interrupted one resumed (bit for bit) rather than restarted.
    assert_eq!(std::fs::read_to_string(&kept).unwrap(), kept_text);
    assert_eq!(common::sweep_table(&out), first);
    let s: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(dir3.join("summary.json")).unwrap()).unwrap();
    assert_eq!(s["status"], "completed");
    assert!(!dir3.join("checkpoint.cbor").exists());
    // --collect reads the same table from the folders.
    let collected = sweep::collect(&file, &out, &[]).unwrap();
    assert!(
        !collected.contains("missing") && !collected.contains("not completed"),
        "{collected}"
    );
    assert_eq!(common::sweep_table(&out), first);
    let _ = std::fs::remove_dir_all(&out);
}

/// A sweep whose points fail exits 3 (it exited 0), after writing its table.
#[test]
fn a_sweep_with_failed_points_exits_3() {
    let file = common::tests_dir().join("sweeps/small.toml");
    let out = tmp("failing");
    let e = sweep::run(&file, &out, 2, &["numerics.max_steps=3".into()]).unwrap_err();
    let code = exit_code(&e);
    assert_eq!(code, Some(3), "{e:#}");
    assert!(
        format!("{e:#}").contains("0 of 4 point(s) completed"),
        "{e:#}"
    );
    assert!(out.join("sweep.csv").is_file());
    let _ = std::fs::remove_dir_all(&out);
}

#[test]
fn bad_sweep_files_fail_naming_the_axis() {
    let dir = tmp("bad");
    std::fs::create_dir_all(&dir).unwrap();
    let scene = common::tests_dir().join("scenes/base.toml");
    let head = format!("scenes = [{:?}]\n", scene.display().to_string());
    for (body, want) in [
        (
            "[axis]\n\"bridging.factor\" = [2.0]\n",
            "unknown field `axis`",
        ),
        (
            "[axes]\n\"bridging.factor\" = []\n",
            "axis `bridging.factor`: no values",
        ),
        (
            "[axes]\n\"injection.concentration\" = [0.05, 0.9]\n",
            "axis point injection.concentration = 0.9",
        ),
        ("[axes]\n\"bridging.factr\" = [2.0]\n", "bridging.factr"),
        (
            "mode = \"zip\"\n[axes]\n\"bridging.factor\" = [2.0, 3.0]\n\"grid.nx\" = [10]\n",
            "axis `grid.nx`: 1 values, but `bridging.factor` has 2",
        ),
        (
            "[axes]\n\"grid.nx\" = { from = 10, to = 20 }\n",
            "axis `grid.nx`: `steps` must be a whole number >= 2",
        ),
        (
            "mode = \"cross\"\n[axes]\n\"grid.nx\" = [10]\n",
            "mode `cross`",
        ),
        ("[axes]\n", "`[axes]`: no axis"),
    ] {
        let f = dir.join("s.toml");
        std::fs::write(&f, format!("{head}{body}")).unwrap();
        let out = dir.join("out");
        let err = sweep::run(&f, &out, 1, &[]).unwrap_err().to_string();
        assert!(err.contains(want), "{body}\n  gave: {err}\n  want: {want}");
        // Nothing ran.
        assert!(
            !out.join("runs").exists()
                || std::fs::read_dir(out.join("runs"))
                    .unwrap()
                    .next()
                    .is_none()
        );
    }
    let _ = std::fs::remove_dir_all(&dir);
}

/// A point is kept only with an intact summary: one whose summary.json was deleted is run again
/// (it was refused as a folder that "holds no proppant run"), one whose Delta p was edited is run
/// again (it was kept: nothing checked it), and `--collect` reads the points from the sweep's
/// manifest, so the overrides the sweep was run with need not be repeated (following the
/// `--slurm` hint without them reported every point missing).
#[test]
fn points_are_kept_only_with_an_intact_summary() {
    let file = common::tests_dir().join("sweeps/small.toml");
    let out = tmp("intact");
    let sets = vec!["grid.nx=24".to_string()];
    sweep::run(&file, &out, 2, &sets).unwrap();
    let first = common::sweep_table(&out);
    assert!(first.iter().all(|r| r.1 == "completed"), "{first:?}");
    let runs = out.join("runs");
    std::fs::remove_file(runs.join(&first[0].0).join("summary.json")).unwrap();
    let edited = runs.join(&first[1].0).join("summary.json");
    let text = std::fs::read_to_string(&edited).unwrap();
    let v: serde_json::Value = serde_json::from_str(&text).unwrap();
    let dp = v["pressure_drop"]["dimensionless"].to_string();
    std::fs::write(&edited, text.replacen(&dp, "-1.0", 1)).unwrap();
    let e = sweep::collect(&file, &out, &[]).unwrap_err();
    assert_eq!(exit_code(&e), Some(3), "{e:#}");
    assert!(
        format!("{e:#}").contains("2 of 4 point(s) completed"),
        "{e:#}"
    );
    let report = sweep::run(&file, &out, 2, &sets).unwrap();
    assert!(
        report.contains("4 point(s): 2 already completed, 2 run now"),
        "{report}"
    );
    assert_eq!(common::sweep_table(&out), first);
    sweep::collect(&file, &out, &[]).unwrap();
    let _ = std::fs::remove_dir_all(&out);
}

/// A point's id and the `scene` column start with the scene's `name` (they used the file
/// stem, which a user's scene files seldom share with the names their runs carry).
#[test]
fn point_ids_start_with_the_scenes_name() {
    let file = common::tests_dir().join("sweeps/small.toml");
    let (named, _) = sweep::points(&file, &["name=\"channel-a\"".to_string()]).unwrap();
    assert_eq!(named.len(), 4);
    for n in &named {
        assert!(n.id.starts_with("channel-a_factor_"), "{}", n.id);
        assert_eq!(n.name, "channel-a");
    }
}
