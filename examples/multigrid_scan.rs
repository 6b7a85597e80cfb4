//! Cold setup + solve of CG with multigrid variants on the benchmark matrices (clean and packed,
//! 301 x 101 and 1733 x 577 = 30k and 1e6 unknowns): iterations, best time of several repeats
//! and its cost per unknown. Quicker than criterion for comparing options or two builds side by
//! side (the machine drifts; alternate the binaries):
//!
//! ```sh
//! cargo run --release -p proppant --example multigrid_scan -- "" "sweeps=4" "kcycle=true"
//! ```
//!
//! Each argument is one configuration: `key=value` pairs of `[linear_solver.preconditioner]`
//! separated by `;` ("" = the defaults).

use std::time::Instant;

use proppant::linsolve::LinearSolverSpec;

fn main() {
    let configs: Vec<String> = std::env::args().skip(1).collect();
    let configs = if configs.is_empty() {
        vec![String::new()]
    } else {
        configs
    };
    // Every configuration is parsed before the first solve, so a typo fails at once.
    let specs: Vec<(String, Box<dyn LinearSolverSpec>)> = configs
        .into_iter()
        .map(|cfg| {
            let src = format!(
                "type = \"cg\"\n[preconditioner]\ntype = \"multigrid\"\n{}",
                cfg.replace(';', "\n")
            );
            match toml::from_str(&src) {
                Ok(s) => (cfg, s),
                Err(e) => {
                    eprintln!("configuration {cfg:?}: {e}");
                    std::process::exit(2);
                }
            }
        })
        .collect();
    for (nx, ny) in [(301, 101), (1733, 577)] {
        for packed in [false, true] {
            let (a, b) = proppant::solvers_study::model_system(nx, ny, packed);
            for (cfg, spec) in &specs {
                let mut s = match spec.build(&a) {
                    Ok(s) => s,
                    Err(e) => {
                        eprintln!("configuration {cfg:?}: {e}");
                        std::process::exit(2);
                    }
                };
                let mut x = vec![0.0; a.n];
                let repeats = if a.n > 100_000 { 5 } else { 40 };
                let (mut best, mut iterations) = (f64::INFINITY, 0);
                for _ in 0..repeats {
                    let t = Instant::now();
                    x.fill(0.0);
                    let st = s
                        .setup(&a)
                        .and_then(|_| s.solve(&a, &b, &mut x))
                        .unwrap_or_else(|e| {
                            eprintln!("configuration {cfg:?}: {e}");
                            std::process::exit(1);
                        });
                    best = best.min(t.elapsed().as_secs_f64());
                    iterations = st.iterations;
                }
                println!(
                    "{nx}x{ny} {:<6} [{cfg}]: {iterations} iterations, {:.2} ms, {:.0} ns per unknown",
                    if packed { "packed" } else { "clean" },
                    best * 1e3,
                    best * 1e9 / a.n as f64
                );
            }
        }
    }
}
