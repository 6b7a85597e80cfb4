//! The sweep through a real Slurm: tests/slurm/cluster.sh brings up a single-node cluster on
//! this machine (Debian's slurm-wlm and munge, which .ci/run installs), the small sweep is
//! submitted with `--slurm` as a job array, and once its tasks are done `--collect` gives the
//! same table as the sweep run locally: every point completed, with the same Delta p to the
//! last digit (each task runs the same binary on the same scene). The cluster is stopped at
//! the end. Without Slurm the test fails, saying what to install; PROPPANT_SKIP_SLURM=1 skips it
//! on a machine where it cannot run.

#[path = "../../../tests/common/mod.rs"]
mod common;

use std::process::Command;
use std::time::{Duration, Instant};

fn found(cmd: &str) -> bool {
    Command::new("sh")
        .args(["-c", &format!("command -v {cmd}")])
        .output()
        .is_ok_and(|o| o.status.success())
}

/// The cluster's daemons, stopped (and the test's folder removed) however the test ends.
struct Cluster {
    state: std::path::PathBuf,
    base: std::path::PathBuf,
}
impl Drop for Cluster {
    fn drop(&mut self) {
        let script = common::tests_dir().join("slurm/cluster.sh");
        let _ = Command::new("sh")
            .arg(script)
            .arg("stop")
            .arg(&self.state)
            .status();
        let _ = std::fs::remove_dir_all(&self.base);
    }
}

#[test]
fn a_sweep_runs_as_a_slurm_job_array() {
    if std::env::var_os("PROPPANT_SKIP_SLURM").is_some() {
        eprintln!("PROPPANT_SKIP_SLURM is set: the Slurm test is skipped");
        return;
    }
    for cmd in ["sbatch", "slurmctld", "slurmd", "munged"] {
        assert!(
            found(cmd),
            "`{cmd}` not found: install Debian's slurm-wlm and munge as .ci/run does (apt-get install slurm-wlm munge), or set PROPPANT_SKIP_SLURM=1"
        );
    }
    let base = std::env::temp_dir().join(format!("proppant-slurm-{}", std::process::id()));
    let _ = std::fs::remove_dir_all(&base);
    let state = base.join("cluster");
    let script = common::tests_dir().join("slurm/cluster.sh");
    let up = Command::new("sh")
        .arg(&script)
        .arg("start")
        .arg(&state)
        .output()
        .unwrap();
    let _cluster = Cluster {
        state: state.clone(),
        base: base.clone(),
    };
    assert!(
        up.status.success(),
        "the cluster did not start:\n{}\n{}",
        String::from_utf8_lossy(&up.stdout),
        String::from_utf8_lossy(&up.stderr)
    );
    let conf = state.join("slurm.conf");
    let bin = env!("CARGO_BIN_EXE_proppant");
    let file = common::tests_dir().join("sweeps/small.toml");
    let (local, remote) = (base.join("local"), base.join("slurm"));
    let run = |args: &[&str]| {
        let o = Command::new(bin)
            .args(args)
            .env("SLURM_CONF", &conf)
            .output()
            .unwrap();
        assert!(
            o.status.success(),
            "proppant {args:?}:\n{}\n{}",
            String::from_utf8_lossy(&o.stdout),
            String::from_utf8_lossy(&o.stderr)
        );
        String::from_utf8_lossy(&o.stdout).to_string()
    };
    let f = file.to_str().unwrap();
    run(&["sweep", f, "--out", local.to_str().unwrap(), "--jobs", "2"]);
    let t0 = Instant::now();
    let said = run(&[
        "sweep",
        f,
        "--slurm",
        "--max-parallel",
        "2",
        "--out",
        remote.to_str().unwrap(),
    ]);
    let id = said
        .split_whitespace()
        .nth(2)
        .filter(|_| said.starts_with("submitted job"))
        .unwrap_or_else(|| panic!("no job id in: {said}"))
        .to_string();
    eprintln!("slurm: {said}");
    // Wait for the array to leave the queue.
    loop {
        let q = Command::new("squeue")
            .args(["-h", "-j", &id])
            .env("SLURM_CONF", &conf)
            .output()
            .unwrap();
        if String::from_utf8_lossy(&q.stdout).trim().is_empty() {
            break;
        }
        assert!(
            t0.elapsed() < Duration::from_secs(300),
            "job {id} still queued after 300 s"
        );
        std::thread::sleep(Duration::from_millis(500));
    }
    let collected = run(&["sweep", f, "--collect", "--out", remote.to_str().unwrap()]);
    eprintln!(
        "slurm: job {id} done in {:.1} s; {collected}",
        t0.elapsed().as_secs_f64()
    );
    let (a, b) = (common::sweep_table(&local), common::sweep_table(&remote));
    assert_eq!(a.len(), 4);
    assert!(b.iter().all(|r| r.1 == "completed"), "{b:?}\n{collected}");
    assert_eq!(a, b, "the Slurm sweep's table differs from the local one");
    // Each task wrote only its own run folder (and Slurm its log beside them).
    for (run_id, _, _) in &b {
        assert!(
            remote
                .join("runs")
                .join(run_id)
                .join("summary.json")
                .is_file()
        );
    }
}
