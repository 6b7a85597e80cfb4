//! Scenes mutated at random (a deterministic generator, 400 cases): no input panics the program;
//! every refused scene's error names the key that was changed (or its section); every accepted
//! scene runs (on a small grid, briefly) to completion or fails with an error whose exit code
//! is that of a numerical failure, a scene error or an I/O error, never a panic.

mod common;

use std::path::Path;

use proppant::impes::{Quiet, Simulation};
use proppant::scene::Scene;

struct Lcg(u64);

impl Lcg {
    fn next(&mut self) -> u64 {
        self.0 = self
            .0
            .wrapping_mul(6364136223846793005)
            .wrapping_add(1442695040888963407);
        self.0 >> 33
    }
    fn pick<'a, T>(&mut self, v: &'a [T]) -> &'a T {
        &v[(self.next() as usize) % v.len()]
    }
}

/// The dotted paths of every leaf value of a table.
fn leaves(prefix: &str, t: &toml::Table, out: &mut Vec<String>) {
    for (k, v) in t {
        let p = if prefix.is_empty() {
            k.clone()
        } else {
            format!("{prefix}.{k}")
        };
        match v {
            toml::Value::Table(t) => leaves(&p, t, out),
            _ => out.push(p),
        }
    }
}

#[test]
fn mutated_scenes_never_panic_and_errors_name_the_key() {
    let base = common::paper_scene("elliptic-sand-dynamic", &[])
        .resolved_toml()
        .unwrap();
    let table: toml::Table = base.parse().unwrap();
    let mut paths = Vec::new();
    leaves("", &table, &mut paths);
    let values = [
        "-1",
        "0",
        "1e308",
        "-1e308",
        "nan",
        "inf",
        "2.5",
        "7",
        "1e3",
        "\"text\"",
        "true",
        "[1, 2]",
        "{ a = 1 }",
        "\"none\"",
        "\"kinematic\"",
        "0.999",
        "-0.0",
        "40.5",
    ];
    let mut rng = Lcg(12345);
    let (mut refused, mut completed, mut failed) = (0, 0, 0);
    for case in 0..400 {
        let path = rng.pick(&paths).clone();
        let set = match rng.next() % 10 {
            // An unknown key beside a known one.
            0 => format!("{path}_x=1"),
            _ => format!("{path}={}", rng.pick(&values)),
        };
        let res = std::panic::catch_unwind(std::panic::AssertUnwindSafe(|| {
            Scene::from_str_with(&base, std::slice::from_ref(&set), Path::new("."))
        }));
        let scene = match res.unwrap_or_else(|_| panic!("case {case}: `{set}` panicked")) {
            Err(e) => {
                let msg = e.to_string();
                let section = path.split('.').next().unwrap();
                assert!(
                    msg.contains(section),
                    "case {case}: `{set}` refused without naming {section}: {msg}"
                );
                refused += 1;
                continue;
            }
            Ok(s) => s,
        };
        // Accepted: run it small and short, from its own resolved text.
        let small = [
            "grid.nx=8".to_string(),
            "grid.ny=4".to_string(),
            "numerics.end_time=20.0".to_string(),
            "numerics.max_steps=3000".to_string(),
        ];
        let text = scene.resolved_toml().unwrap();
        let Ok(small) = Scene::from_str_with(&text, &small, Path::new(".")) else {
            continue;
        };
        let outcome = std::panic::catch_unwind(std::panic::AssertUnwindSafe(|| {
            Simulation::new(&small).and_then(|mut sim| sim.run(&mut Quiet).map(|_| ()))
        }))
        .unwrap_or_else(|_| panic!("case {case}: running `{set}` panicked"));
        match outcome {
            Ok(()) => completed += 1,
            Err(e) => {
                assert!([2, 3, 4].contains(&e.exit_code()), "case {case}: {e}");
                failed += 1;
            }
        }
    }
    eprintln!("{refused} refused, {completed} completed, {failed} failed");
    // Both branches are exercised (the values are chosen so that most mutations are refused).
    assert!(
        refused > 100 && completed > 20,
        "{refused} refused, {completed} completed"
    );
}

/// GMRES's restart length and augmentation have ranges (they panicked with "capacity overflow"
/// at i64 max and aborted allocating 80 GB at restart = 100000), and the memory estimate counts
/// the vectors they ask for.
#[test]
fn gmres_sizes_have_ranges_the_memory_estimate_honours() {
    let base = common::paper_scene("linear-sand-standard", &[])
        .resolved_toml()
        .unwrap();
    let load = |sets: &[&str]| {
        let sets: Vec<String> = sets.iter().map(|s| s.to_string()).collect();
        Scene::from_str_with(&base, &sets, Path::new("."))
    };
    for (key, value) in [
        ("augment", "9223372036854775807"),
        ("restart", "100000"),
        ("restart", "9223372036854775807"),
        ("augment", "1001"),
    ] {
        let set = format!("linear_solver.{key}={value}");
        let err = load(&["linear_solver.type=gmres", &set])
            .map(|_| ())
            .expect_err(&set)
            .to_string();
        assert!(
            err.contains(&format!("linear_solver.{key}")),
            "{set}: {err}"
        );
    }
    // The largest restart is accepted, and the estimate grows with it by 2 vectors a step.
    let small = load(&["linear_solver.type=gmres"]).unwrap();
    let big = load(&["linear_solver.type=gmres", "linear_solver.restart=10000"]).unwrap();
    let n = (small.grid.nx * small.grid.ny) as u64;
    let (a, b) = (
        proppant::run::memory_estimate(&small),
        proppant::run::memory_estimate(&big),
    );
    // (to 1 byte: the estimate is a sum of floats truncated to bytes)
    let want = 8 * n * 2 * (10_000 - 30);
    assert!(
        (b - a).abs_diff(want) <= 1,
        "{a} {b}: {} against {want}",
        b - a
    );
}
