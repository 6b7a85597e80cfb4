//! The binary as a user drives it: SIGINT stops a run at a step boundary with exit code 130, a
//! summary marked interrupted and a checkpoint; `proppant resume` then completes it with the
//! same Delta p and steps as the run done in one go; usage errors exit 2 and print `error:`
//! once; `--version` exits 0.

#[path = "../../../tests/common/mod.rs"]
mod common;

use std::process::Command;

fn bin() -> Command {
    Command::new(env!("CARGO_BIN_EXE_proppant"))
}

fn summary(dir: &std::path::Path) -> serde_json::Value {
    serde_json::from_str(&std::fs::read_to_string(dir.join("summary.json")).unwrap()).unwrap()
}

#[test]
fn sigint_checkpoints_and_resume_completes() {
    let scene = common::root().join("examples/scenes/elliptic-sand-standard.toml");
    let base = std::env::temp_dir().join(format!("proppant-sigint-{}", std::process::id()));
    let _ = std::fs::remove_dir_all(&base);
    // Long enough (about 2 s) that the signal at 0.7 s lands in the time loop.
    let grid = ["--set", "grid.nx=150", "--set", "grid.ny=50"];
    let (cut, whole) = (base.join("cut"), base.join("whole"));
    let mut child = bin()
        .args([
            "run",
            scene.to_str().unwrap(),
            "--quiet",
            "--out",
            cut.to_str().unwrap(),
        ])
        .args(grid)
        .spawn()
        .unwrap();
    std::thread::sleep(std::time::Duration::from_millis(700));
    let killed = Command::new("kill")
        .args(["-INT", &child.id().to_string()])
        .status()
        .unwrap();
    assert!(killed.success());
    let status = child.wait().unwrap();
    assert_eq!(status.code(), Some(130), "the run ended before the signal?");
    let s = summary(&cut);
    assert_eq!(s["status"], "interrupted");
    assert!(cut.join("checkpoint.cbor").is_file());
    assert!(cut.join("fields.interrupted.vti").is_file() && !cut.join("fields.vti").exists());
    let resumed = bin()
        .args(["resume", cut.to_str().unwrap(), "--quiet"])
        .output()
        .unwrap();
    assert!(resumed.status.success(), "{resumed:?}");
    let one = bin()
        .args([
            "run",
            scene.to_str().unwrap(),
            "--quiet",
            "--out",
            whole.to_str().unwrap(),
        ])
        .args(grid)
        .output()
        .unwrap();
    assert!(one.status.success());
    let (a, b) = (summary(&cut), summary(&whole));
    assert_eq!(a["status"], "completed");
    assert_eq!(
        a["pressure_drop"]["dimensionless"],
        b["pressure_drop"]["dimensionless"]
    );
    assert_eq!(a["steps"], b["steps"]);
    let _ = std::fs::remove_dir_all(&base);
}

#[test]
fn exit_codes_and_messages() {
    let v = bin().arg("--version").output().unwrap();
    assert_eq!(v.status.code(), Some(0));
    assert!(String::from_utf8_lossy(&v.stdout).starts_with("proppant "));
    let u = bin().args(["run"]).output().unwrap();
    assert_eq!(u.status.code(), Some(2));
    let err = String::from_utf8_lossy(&u.stderr);
    assert_eq!(err.matches("error:").count(), 1, "{err}");
    let scene = common::root().join("tests/scenes/base.toml");
    let bad = bin()
        .args(["check", scene.to_str().unwrap(), "--set", "grid.nx=40.5"])
        .output()
        .unwrap();
    assert_eq!(bad.status.code(), Some(2));
    assert!(
        String::from_utf8_lossy(&bad.stderr)
            .contains("grid.nx: expected a whole number >= 2, got 40.5")
    );
    let missing = bin()
        .args(["run", "/nonexistent/scene.toml"])
        .output()
        .unwrap();
    assert_eq!(missing.status.code(), Some(4));
    let err = String::from_utf8_lossy(&missing.stderr);
    assert_eq!(err.matches("No such file").count(), 1, "{err}");
    let help = bin().arg("--help").output().unwrap();
    assert!(String::from_utf8_lossy(&help.stdout).contains("130 interrupted"));
}

/// A signal during `check`'s work estimate (seconds on a grid of two million cells) ends the
/// process at once with exit 130: before a run's time loop there is nothing to save, and the
/// first signal is not merely noted (a `timeout` that sends one SIGTERM used to wait for the
/// estimate to finish).
#[test]
fn a_signal_before_the_time_loop_ends_the_process() {
    let scene = common::root().join("examples/scenes/linear-sand-standard.toml");
    let t = std::time::Instant::now();
    let mut child = bin()
        .args(["check", scene.to_str().unwrap()])
        .args(["--set", "grid.nx=1000000", "--set", "grid.ny=2"])
        .stdout(std::process::Stdio::null())
        .stderr(std::process::Stdio::null())
        .spawn()
        .unwrap();
    std::thread::sleep(std::time::Duration::from_millis(700));
    assert!(
        child.try_wait().unwrap().is_none(),
        "the estimate finished before the signal"
    );
    let killed = Command::new("kill")
        .args(["-TERM", &child.id().to_string()])
        .status()
        .unwrap();
    assert!(killed.success());
    let status = child.wait().unwrap();
    assert_eq!(status.code(), Some(130));
    // The estimate alone takes about 6 s on this grid.
    assert!(
        t.elapsed() < std::time::Duration::from_secs(4),
        "{:?}",
        t.elapsed()
    );
}
