//! Shared helpers of the integration tests: the framework's (tests/, which need no plugin) and
//! the application's (plugins/app/tests/, which include this file and link the plugins).

#![allow(dead_code)]

use std::path::{Path, PathBuf};

/// Repository root (the test crate's manifest directory or the first one above it that holds
/// examples/scenes/).
pub fn root() -> PathBuf {
    let here = PathBuf::from(env!("CARGO_MANIFEST_DIR"));
    here.ancestors()
        .find(|p| p.join("examples/scenes").is_dir())
        .map(Path::to_path_buf)
        .unwrap_or(here)
}

/// A path under tests/.
pub fn tests_dir() -> PathBuf {
    root().join("tests")
}

/// A scene from text with overrides, validated.
pub fn scene(text: &str, sets: &[&str]) -> proppant::scene::Scene {
    let sets: Vec<String> = sets.iter().map(|s| s.to_string()).collect();
    proppant::scene::Scene::from_str_with(text, &sets, Path::new(".")).expect("valid scene")
}

/// The minimal valid scene text.
pub fn base_scene() -> String {
    std::fs::read_to_string(tests_dir().join("scenes/base.toml")).expect("tests/scenes/base.toml")
}

/// The eight paper scenes in examples/scenes/.
pub const PAPER_SCENES: [&str; 8] = [
    "linear-neutral-standard",
    "linear-neutral-dynamic",
    "linear-sand-standard",
    "linear-sand-dynamic",
    "elliptic-neutral-standard",
    "elliptic-neutral-dynamic",
    "elliptic-sand-standard",
    "elliptic-sand-dynamic",
];

/// A paper scene from examples/scenes/ with overrides.
pub fn paper_scene_with(name: &str, sets: &[String]) -> proppant::scene::Scene {
    let path = root().join(format!("examples/scenes/{name}.toml"));
    proppant::scene::Scene::load(&path, sets).unwrap_or_else(|e| panic!("{name}: {e}"))
}

/// A paper scene on the tests' 60 x 20 mesh, with overrides.
pub fn paper_scene(name: &str, extra: &[&str]) -> proppant::scene::Scene {
    let mut sets: Vec<String> = vec!["grid.nx=60".into(), "grid.ny=20".into()];
    sets.extend(extra.iter().map(|s| s.to_string()));
    paper_scene_with(name, &sets)
}

/// kappa_2(A) = lambda_max / lambda_min of the SPD matrix, by 300 power iterations on A and on
/// A^-1 (Cholesky solves); each estimate approaches its eigenvalue from inside, so this is at
/// most the true kappa.
pub fn condition_number(a: &mut proppant::linsolve::FivePointMatrix) -> f64 {
    let n = a.nx * a.ny;
    let chol: Box<dyn proppant::linsolve::LinearSolverSpec> =
        Box::new(proppant::linsolve::Cholesky::default());
    let mut inv = chol.build(&mut a.view()).unwrap();
    inv.setup(&mut a.view()).unwrap();
    let csr = a.csr().clone();
    let power = |apply: &mut dyn FnMut(&[f64], &mut [f64])| {
        let mut v: Vec<f64> = (0..n).map(|k| 1.0 + (k as f64 * 0.37).sin()).collect();
        let mut w = vec![0.0; n];
        let mut lambda = 0.0;
        for _ in 0..300 {
            let vn = v.iter().map(|x| x * x).sum::<f64>().sqrt();
            v.iter_mut().for_each(|x| *x /= vn);
            apply(&v, &mut w);
            lambda = v.iter().zip(&w).map(|(p, q)| p * q).sum::<f64>();
            std::mem::swap(&mut v, &mut w);
        }
        lambda
    };
    let lmax = power(&mut |x, y| csr.spmv(x, y));
    let inv_min = power(&mut |x, y| {
        inv.solve(&mut a.view(), x, y).unwrap();
    });
    lmax * inv_min
}

/// (run id, status, dp) of each row of a sweep's sweep.csv.
pub fn sweep_table(out: &Path) -> Vec<(String, String, String)> {
    std::fs::read_to_string(out.join("sweep.csv"))
        .expect("sweep.csv")
        .lines()
        .skip(1)
        .map(|l| {
            let f: Vec<&str> = l.split(',').collect();
            (f[0].into(), f[4].into(), f[5].into())
        })
        .collect()
}

/// A stratified concentration for rest-state tests: C = 0.3 in the upper half of the rows when
/// `heavy_on_top`, else in the lower half, and 0 elsewhere.
pub fn stratified(sim: &proppant::impes::Simulation<'_>, heavy_on_top: bool) -> Vec<f64> {
    (0..sim.grid.cells())
        .map(|k| {
            let top = k / sim.grid.nx >= sim.grid.ny / 2;
            if top == heavy_on_top { 0.3 } else { 0.0 }
        })
        .collect()
}

/// max |a_k - b_k|.
pub fn max_abs_diff(a: &[f64], b: &[f64]) -> f64 {
    a.iter()
        .zip(b)
        .map(|(x, y)| (x - y).abs())
        .fold(0.0, f64::max)
}

/// Simpson's rule for the integral of `f` over [a, b] on `n` (even) sub-intervals.
pub fn simpson(f: impl Fn(f64) -> f64, a: f64, b: f64, n: usize) -> f64 {
    let h = (b - a) / n as f64;
    (0..=n)
        .map(|k| {
            let w = if k == 0 || k == n {
                1.0
            } else if k % 2 == 1 {
                4.0
            } else {
                2.0
            };
            w * f(a + k as f64 * h)
        })
        .sum::<f64>()
        * h
        / 3.0
}
