//! Hostile input through the binary, as a user gives it: every declared numeric key of three
//! scenes (the linear sand scene, the perforated field scene with segments, the slot test with a
//! bed) at the edges of its declared range and beyond (nan, +-inf, -1, 0, 1e+-300, each bound
//! and the next number outside it), every integer key at -5, 0, 1, 2.5 and i64 max, every choice
//! and closure at an unknown name, wrong types, segment geometry against the default edges,
//! damaged files, bad `--set` and option syntax, and sweep files. Each case is run with `check`
//! and with `run`, each invocation bounded in time, and it is asserted that
//! - no invocation panics, aborts or dies of a signal (exit codes 0, 2, 3, 4 only);
//! - no invocation runs longer than `BOUND` (a hang is killed and reported);
//! - every refusal (exit 2) names the key it was given, or its table;
//! - `check` and `run` agree: a scene that `check` accepts is not refused by `run` (exit 2),
//!   and one it refuses, `run` refuses too;
//! - no run that exits 0 has a mass error above 1e-9.
//!
//! `cargo test --release -p proppant-app --test hostile -- --nocapture` prints the counts.

use std::path::{Path, PathBuf};
use std::process::{Command, Stdio};
use std::sync::Mutex;
use std::sync::atomic::{AtomicUsize, Ordering};
use std::time::{Duration, Instant};

use proppant::params::{ParamInfo, ParamType, Params};
use proppant::scene::Scene;
use proppant_app as _;

/// The longest any one invocation may take.
const BOUND: Duration = Duration::from_secs(60);

fn root() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("../..")
}

struct Case {
    /// What it does, for the report.
    what: String,
    /// Arguments of `check` (None: the case has no check form) and of `run` (before `--out`).
    check: Option<Vec<String>>,
    run: Option<Vec<String>>,
    /// Words of which a refusal must name at least one (the key path, its table).
    names: Vec<String>,
}

/// A base scene: its file, the overrides that make it small (and choose its closures), and the
/// subtree whose keys are mutated (None: all).
struct Base {
    file: &'static str,
    small: Vec<String>,
    only: Option<String>,
}

fn strings(v: &[&str]) -> Vec<String> {
    v.iter().map(|s| s.to_string()).collect()
}

/// The three scenes, whole; then the linear sand scene with each other registered closure in
/// its place (a linear solver with each preconditioner), its own keys mutated.
fn bases() -> Vec<Base> {
    let lin = "examples/scenes/linear-sand-standard.toml";
    let mut v = vec![
        Base {
            file: lin,
            small: strings(&["grid.nx=40", "grid.ny=14"]),
            only: None,
        },
        Base {
            file: "examples/scenes/field-perforations.toml",
            small: strings(&["grid.nx=40", "grid.ny=25", "numerics.end_time=300"]),
            only: None,
        },
        Base {
            file: "examples/scenes/slot-chun2020.toml",
            small: strings(&["grid.nx=40", "grid.ny=20", "numerics.end_time=2"]),
            only: None,
        },
    ];
    use proppant::registry::{Kind, of_kind};
    for kind in Kind::ALL {
        if kind == Kind::Preconditioner {
            continue;
        }
        for e in of_kind(kind) {
            if e.name == "table" {
                continue; // needs a file: the width tables below
            }
            let key = kind.scene_key();
            let mut small = strings(&["grid.nx=40", "grid.ny=14"]);
            small.push(format!("{key}.type=\"{}\"", e.name));
            if kind == Kind::LinearSolver && !["cholesky", "lu"].contains(&e.name) {
                for pc in of_kind(Kind::Preconditioner) {
                    let mut s = small.clone();
                    s.push(format!("{key}.preconditioner.type=\"{}\"", pc.name));
                    v.push(Base {
                        file: lin,
                        small: s,
                        only: Some(key.to_string()),
                    });
                }
            } else {
                v.push(Base {
                    file: lin,
                    small,
                    only: Some(key.to_string()),
                });
            }
        }
    }
    v
}

/// Every leaf of a table as (dotted path, value); arrays of tables by index.
fn leaves(prefix: &str, t: &toml::Table, out: &mut Vec<(String, toml::Value)>) {
    for (k, v) in t {
        let p = if prefix.is_empty() {
            k.clone()
        } else {
            format!("{prefix}.{k}")
        };
        match v {
            toml::Value::Table(t) => leaves(&p, t, out),
            toml::Value::Array(a) if a.iter().all(|x| x.is_table()) && !a.is_empty() => {
                for (i, x) in a.iter().enumerate() {
                    leaves(&format!("{p}[{i}]"), x.as_table().unwrap(), out);
                }
            }
            _ => out.push((p, v.clone())),
        }
    }
}

fn fmt(x: f64) -> String {
    if x.is_nan() {
        "nan".into()
    } else if x.is_infinite() {
        if x > 0.0 { "inf".into() } else { "-inf".into() }
    } else {
        format!("{x:e}")
    }
}

/// The next number past a bound, on its outside.
fn beyond(b: f64, up: bool) -> f64 {
    if up { b.next_up() } else { b.next_down() }
}

/// The values a numeric key is tried at.
fn numbers(p: &ParamInfo) -> Vec<String> {
    let mut v: Vec<f64> = vec![
        f64::NAN,
        f64::INFINITY,
        f64::NEG_INFINITY,
        -1.0,
        0.0,
        1e300,
        1e-300,
    ];
    if let Some(lo) = p.lo {
        v.extend([lo.value, beyond(lo.value, false)]);
    }
    if let Some(hi) = p.hi {
        v.extend([hi.value, beyond(hi.value, true), hi.value * 10.0]);
    }
    v.iter().map(|&x| fmt(x)).collect()
}

fn whole_numbers() -> Vec<String> {
    [
        "-5",
        "0",
        "1",
        "2.5",
        "1000000",
        "9223372036854775807",
        "1e300",
        "\"3\"",
    ]
    .map(String::from)
    .to_vec()
}

/// The parent path of a dotted path (`a.b[0].c` -> `a.b[0]`), or the path itself at the top.
fn parent(path: &str) -> String {
    path.rsplit_once('.').map_or(path, |(a, _)| a).to_string()
}

fn set_case(base: &Base, sets: Vec<String>, what: String, names: Vec<String>) -> Case {
    let mut args = vec![root().join(base.file).display().to_string()];
    for s in base.small.iter().cloned().chain(sets) {
        args.push("--set".into());
        args.push(s);
    }
    Case {
        what,
        check: Some(args.clone()),
        run: Some(args),
        names,
    }
}

/// Writes a file for a case under `dir` and returns its path.
fn file(dir: &Path, name: &str, bytes: &[u8]) -> String {
    let p = dir.join(name);
    std::fs::write(&p, bytes).unwrap();
    p.display().to_string()
}

fn corpus(dir: &Path) -> Vec<Case> {
    let mut cases = Vec::new();
    let bases = bases();
    for base in &bases {
        let scene = Scene::load(&root().join(base.file), &base.small).unwrap();
        let table: toml::Table = scene.resolved_toml().unwrap().parse().unwrap();
        let mut all = Vec::new();
        leaves("", &table, &mut all);
        all.retain(|(p, _)| {
            base.only
                .as_ref()
                .is_none_or(|o| p.starts_with(&format!("{o}.")))
        });
        for (path, value) in &all {
            let info = proppant::params::info_at(path, Scene::PARAMS, &table);
            let names = vec![path.clone(), parent(path)];
            let mut add = |v: String| {
                cases.push(set_case(
                    base,
                    vec![format!("{path}={v}")],
                    format!("{}: {path}={v}", base.file),
                    names.clone(),
                ))
            };
            match info.map(|i| (i, (i.ty)())) {
                Some((i, ParamType::Number)) => numbers(&i).into_iter().for_each(&mut add),
                Some((_, ParamType::WholeNumber)) => whole_numbers().into_iter().for_each(&mut add),
                Some((_, ParamType::Choice(_))) => ["\"no_such_name\"", "\"\"", "1"]
                    .map(String::from)
                    .into_iter()
                    .for_each(&mut add),
                Some((_, ParamType::Bool)) => ["1", "\"yes\""]
                    .map(String::from)
                    .into_iter()
                    .for_each(&mut add),
                Some((_, ParamType::Text | ParamType::Path)) => {
                    ["\"\"", "\"/\"", "\"/no/such/file\"", "5"]
                        .map(String::from)
                        .into_iter()
                        .for_each(&mut add)
                }
                Some((_, ParamType::Array(_))) => {
                    ["[]", "[[1, 2], [\"a\"]]", "[[0.0, nan], [1e300, -1]]", "3"]
                        .map(String::from)
                        .into_iter()
                        .for_each(&mut add)
                }
                _ => {
                    // A closure's `type`, or a key the declarations do not reach.
                    if path.ends_with(".type") {
                        add("\"no_such_closure\"".into());
                        add("3".into());
                    } else if value.is_float() || value.is_integer() {
                        add("nan".into());
                    }
                }
            }
            // An unknown key beside each known one.
            let unknown = format!("{}_x", path);
            cases.push(set_case(
                base,
                vec![format!("{unknown}=1")],
                format!("{}: {unknown}=1", base.file),
                vec![unknown.clone(), parent(path)],
            ));
        }
        // Whole tables replaced by the wrong type.
        for (k, _) in table.iter().filter(|_| base.only.is_none()) {
            cases.push(set_case(
                base,
                vec![format!("{k}=1")],
                format!("{}: {k}=1", base.file),
                vec![k.clone()],
            ));
        }
    }
    // Segment geometry against the default whole-edge inlet and outlet, and against each other.
    let lin = &bases[0];
    let edges = ["left", "right", "bottom", "top", "middle"];
    let spans: [(f64, f64); 8] = [
        (0.0, 20.0),
        (5.0, 10.0),
        (19.0, 25.0),
        (-5.0, 1.0),
        (10.0, 5.0),
        (3.0, 3.0),
        (0.0, 100.0),
        (f64::NAN, 1.0),
    ];
    for e in edges {
        for (a, b) in spans {
            let seg = format!("{{edge=\"{e}\",from={},to={}}}", fmt(a), fmt(b));
            cases.push(set_case(
                lin,
                vec![format!("outlets=[{seg}]")],
                format!("outlet {seg}"),
                vec!["outlets".into()],
            ));
            cases.push(set_case(
                lin,
                vec![format!("injection.inlets=[{{edge=\"{e}\",from={},to={},rate=1e-4,concentration=0.05}}]", fmt(a), fmt(b))],
                format!("inlet {seg}"),
                vec!["injection.inlets".into(), "injection".into()],
            ));
            cases.push(set_case(
                lin,
                vec![
                    "injection.inlets=[{edge=\"left\",from=0.0,to=10.0,rate=1e-4,concentration=0.05}]".into(),
                    format!("outlets=[{seg}]"),
                ],
                format!("inlet on the lower left, outlet {seg}"),
                vec!["outlets".into(), "injection.inlets".into()],
            ));
        }
    }
    // Inlet rates at the extremes, and zero schedules.
    for r in ["0", "1e300", "-1", "1e-300", "nan"] {
        cases.push(set_case(
            lin,
            vec![format!(
                "injection.inlets=[{{edge=\"left\",from=0.0,to=20.0,rate={r},concentration=0.05}}]"
            )],
            format!("inlet rate {r}"),
            vec!["injection.inlets".into()],
        ));
    }
    cases.push(set_case(
        lin,
        vec!["injection.inlets=[{edge=\"left\",from=0.0,to=20.0,schedule=[[0.0,0.0,0.0],[100.0,0.0,0.0]]}]".into()],
        "an all-zero schedule".into(),
        vec!["injection.inlets".into(), "numerics.velocity_scale".into()],
    ));
    // Width tables.
    let tables: [(&str, &[u8]); 6] = [
        (
            "nan.csv",
            b"x,y,w\n0,0,nan\n100,0,0.01\n0,20,0.01\n100,20,0.01\n",
        ),
        (
            "negative.csv",
            b"x,y,w\n0,0,-1\n100,0,0.01\n0,20,0.01\n100,20,0.01\n",
        ),
        ("header.csv", b"a,b,c\n0,0,1\n"),
        ("ragged.csv", b"x,y,w\n0,0\n1,2,3,4\n"),
        ("empty.csv", b""),
        (
            "huge.csv",
            b"x,y,w\n0,0,1e300\n100,0,1e300\n0,20,1e300\n100,20,1e300\n",
        ),
    ];
    for (name, bytes) in tables {
        let p = file(dir, name, bytes);
        cases.push(set_case(
            lin,
            vec![
                "channel.width.type=\"table\"".into(),
                format!("channel.width.file=\"{p}\""),
            ],
            format!("width table {name}"),
            vec!["channel.width".into(), p.clone(), name.into()],
        ));
    }
    // Damaged scene files.
    let text = std::fs::read_to_string(root().join(lin.file)).unwrap();
    let mut garbage: Vec<(&str, Vec<u8>)> = vec![
        ("empty.toml", vec![]),
        ("binary.toml", (0..=255u8).cycle().take(4096).collect()),
        ("truncated.toml", text.as_bytes()[..text.len() / 2].to_vec()),
        (
            "utf16.toml",
            text.encode_utf16().flat_map(u16::to_le_bytes).collect(),
        ),
        ("nul.toml", text.replace('\n', "\n\0").into_bytes()),
        ("big.toml", {
            let mut v = text.clone().into_bytes();
            v.extend(std::iter::repeat_n(b'#', 17 << 20));
            v
        }),
    ];
    garbage.push((
        "duplicate.toml",
        format!("{text}\n[grid]\nnx = 3\n").into_bytes(),
    ));
    for (name, bytes) in garbage {
        let p = file(dir, name, &bytes);
        cases.push(Case {
            what: format!("scene file {name}"),
            check: Some(vec![p.clone()]),
            run: Some(vec![p.clone()]),
            names: vec![p],
        });
    }
    let fifo = dir.join("fifo.toml");
    assert!(
        Command::new("mkfifo")
            .arg(&fifo)
            .status()
            .unwrap()
            .success()
    );
    for p in [
        fifo.display().to_string(),
        dir.display().to_string(),
        "/no/such/scene.toml".into(),
        "/dev/zero".into(),
    ] {
        cases.push(Case {
            what: format!("scene path {p}"),
            check: Some(vec![p.clone()]),
            run: Some(vec![p.clone()]),
            names: vec![p],
        });
    }
    // --set syntax.
    for s in [
        "grid",
        "=1",
        "grid.nx=",
        "grid.nx",
        "a[0=1",
        "injection.inlets[99].rate=1",
        "injection.inlets[-1].rate=1",
        "grid..nx=1",
        "grid.nx=[",
        "grid.nx=1=2",
        "injection.inlets[18446744073709551616].rate=1",
    ] {
        cases.push(set_case(
            lin,
            vec![s.to_string()],
            format!("--set {s}"),
            vec![
                "--set".into(),
                s.to_string(),
                s.split('=').next().unwrap().to_string(),
            ],
        ));
    }
    // Options.
    for opts in [
        &["--until", "nan"][..],
        &["--until=-1"],
        &["--until", "1e300"],
        &["--checkpoint-every", "0"],
        &["--checkpoint-every=-1s"],
        &["--checkpoint-every", "nan"],
        &["--max-memory", "99999999999999999999G"],
        &["--max-memory", "0"],
        &["--max-memory=-1G"],
        &[
            "--estimate-error",
            "--set",
            "grid.nx=2",
            "--set",
            "grid.ny=2",
        ],
    ] {
        let mut args = vec![root().join(lin.file).display().to_string()];
        for s in &lin.small {
            args.extend(["--set".into(), s.clone()]);
        }
        args.extend(opts.iter().map(|s| s.to_string()));
        cases.push(Case {
            what: format!("run {}", opts.join(" ")),
            check: None,
            run: Some(args),
            names: vec![
                opts[0]
                    .split('=')
                    .next()
                    .unwrap()
                    .trim_start_matches("--")
                    .into(),
                "grid".into(),
            ],
        });
    }
    // Sweep files.
    let sweeps = [
        "scene = \"S\"\n[[axes]]\nkey = \"grid.nx\"\nfrom = 10\nto = 20\nsteps = 1e8\n",
        "scene = \"S\"\n[[axes]]\nkey = \"no.such\"\nvalues = [1, 2]\n",
        "scene = \"S\"\n[[axes]]\nkey = \"fluid.viscosity\"\nvalues = [nan, -1]\n",
        "scene = \"S\"\n[[axes]]\nkey = \"fluid.viscosity\"\nfrom = 1\nto = 2\nsteps = -3\n",
        "scene = \"S\"\n[[axes]]\nkey = \"injection.inlets[7].rate\"\nvalues = [1]\n",
        "scene = \"/no/such.toml\"\n[[axes]]\nkey = \"grid.nx\"\nvalues = [10]\n",
        "scene = \"S\"\naxes = 3\n",
        "",
    ];
    let scene_path = root().join(lin.file).display().to_string();
    for (k, text) in sweeps.iter().enumerate() {
        let p = file(
            dir,
            &format!("sweep{k}.toml"),
            text.replace('S', &scene_path).as_bytes(),
        );
        cases.push(Case {
            what: format!("sweep {text:?}"),
            check: None,
            run: Some(vec!["sweep".into(), p.clone()]),
            names: vec![
                "axes".into(),
                "scene".into(),
                p,
                "steps".into(),
                "key".into(),
            ],
        });
    }
    cases
}

#[derive(Debug)]
struct Outcome {
    code: Option<i32>,
    stderr: String,
    took: Duration,
    hung: bool,
}

fn invoke(args: &[String], out: Option<&Path>) -> Outcome {
    let bin = env!("CARGO_BIN_EXE_proppant");
    let mut cmd = Command::new(bin);
    match (args.first().map(String::as_str), out) {
        (Some("sweep"), Some(o)) => {
            cmd.args(args).arg("--out").arg(o);
        }
        (_, Some(o)) => {
            cmd.arg("run").args(args).arg("--out").arg(o).arg("--quiet");
        }
        (_, None) => {
            cmd.arg("check").args(args);
        }
    }
    let t = Instant::now();
    let mut child = cmd
        .stdin(Stdio::null())
        .stdout(Stdio::null())
        .stderr(Stdio::piped())
        .spawn()
        .unwrap();
    let mut err = child.stderr.take().unwrap();
    let reader = std::thread::spawn(move || {
        let mut s = String::new();
        let _ = std::io::Read::read_to_string(&mut err, &mut s);
        s
    });
    let mut hung = false;
    let status = loop {
        if let Some(s) = child.try_wait().unwrap() {
            break s;
        }
        if t.elapsed() > BOUND {
            hung = true;
            let _ = child.kill();
            break child.wait().unwrap();
        }
        std::thread::sleep(Duration::from_millis(5));
    };
    Outcome {
        code: status.code(),
        stderr: reader.join().unwrap(),
        took: t.elapsed(),
        hung,
    }
}

fn mass_error(out: &Path) -> Option<f64> {
    let text = std::fs::read_to_string(out.join("summary.json")).ok()?;
    let v: serde_json::Value = serde_json::from_str(&text).ok()?;
    v["mass_balance"]["relative_error"].as_f64()
}

fn steps(out: &Path) -> Option<u64> {
    let text = std::fs::read_to_string(out.join("summary.json")).ok()?;
    let v: serde_json::Value = serde_json::from_str(&text).ok()?;
    v["steps"].as_u64()
}

/// What is wrong with one case's outcomes (empty: nothing).
fn judge(case: &Case, dir: &Path, k: usize) -> (Vec<String>, [usize; 3]) {
    let mut bad = Vec::new();
    let mut counts = [0usize; 3]; // refused, completed, failed
    let check = case.check.as_ref().map(|a| invoke(a, None));
    let out = dir.join(format!("out{k}"));
    let run = case.run.as_ref().map(|a| invoke(a, Some(&out)));
    for (what, o) in [("check", &check), ("run", &run)] {
        let Some(o) = o else { continue };
        if o.hung {
            bad.push(format!("{what} ran over {BOUND:?}"));
            continue;
        }
        match o.code {
            Some(0) | Some(3) | Some(4) => {}
            Some(2) => {
                if !case.names.iter().any(|n| o.stderr.contains(n.as_str())) {
                    bad.push(format!(
                        "{what} refused without naming any of {:?}: {}",
                        case.names,
                        o.stderr.trim()
                    ));
                }
            }
            c => bad.push(format!(
                "{what} exited {c:?} after {:?}: {}",
                o.took,
                o.stderr.trim()
            )),
        }
        if o.stderr.contains("panicked") {
            bad.push(format!("{what} panicked: {}", o.stderr.trim()));
        }
    }
    if let (Some(c), Some(r)) = (&check, &run) {
        let (cc, rc) = (c.code, r.code);
        if cc == Some(0) && rc == Some(2) {
            bad.push(format!("check accepted, run refused: {}", r.stderr.trim()));
        }
        if cc == Some(2) && rc != Some(2) && !r.hung {
            bad.push(format!(
                "check refused ({}), run exited {rc:?}",
                c.stderr.trim()
            ));
        }
    }
    if let Some(r) = &run {
        match r.code {
            Some(0) => {
                counts[1] += 1;
                if case.run.as_ref().is_some_and(|a| a[0] != "sweep") {
                    match mass_error(&out) {
                        Some(e) if e.abs() <= 1e-9 => {}
                        e => bad.push(format!("exit 0 with mass error {e:?}")),
                    }
                }
            }
            Some(2) => counts[0] += 1,
            Some(3) => {
                counts[2] += 1;
                // A numerical failure before the run has taken a step comes from the input:
                // it names the key.
                if steps(&out).is_some_and(|n| n <= 1)
                    && !case.names.iter().any(|n| r.stderr.contains(n.as_str()))
                {
                    bad.push(format!(
                        "failed at step 0-1 without naming any of {:?}: {}",
                        case.names,
                        r.stderr.trim()
                    ));
                }
            }
            _ => counts[2] += 1,
        }
    }
    let _ = std::fs::remove_dir_all(&out);
    (bad, counts)
}

#[test]
fn hostile_input_never_panics_hangs_or_passes_silently() {
    let dir = std::env::temp_dir().join(format!("proppant-hostile-{}", std::process::id()));
    let _ = std::fs::remove_dir_all(&dir);
    std::fs::create_dir_all(&dir).unwrap();
    let all = corpus(&dir);
    let cases: Vec<(usize, &Case)> = all.iter().enumerate().collect();
    let next = AtomicUsize::new(0);
    let report = Mutex::new((Vec::new(), [0usize; 3], 0usize));
    let t = Instant::now();
    let jobs = std::thread::available_parallelism().map_or(1, |n| n.get());
    std::thread::scope(|s| {
        for _ in 0..jobs {
            s.spawn(|| {
                loop {
                    let i = next.fetch_add(1, Ordering::SeqCst);
                    let Some(&(k, case)) = cases.get(i) else {
                        break;
                    };
                    let (bad, c) = judge(case, &dir, k);
                    let mut r = report.lock().unwrap();
                    for b in bad {
                        r.0.push(format!("case {k} ({}): {b}", case.what));
                    }
                    for (t, n) in r.1.iter_mut().zip(c) {
                        *t += n;
                    }
                    r.2 += case.check.is_some() as usize + case.run.is_some() as usize;
                }
            });
        }
    });
    let (bad, [refused, completed, failed], invocations) = report.into_inner().unwrap();
    eprintln!(
        "{} of {} cases, {invocations} invocations in {:.0} s: run refused {refused}, completed {completed}, failed {failed}; {} defects",
        cases.len(),
        all.len(),
        t.elapsed().as_secs_f64(),
        bad.len()
    );
    let _ = std::fs::remove_dir_all(&dir);
    assert!(bad.is_empty(), "{}", bad.join("\n"));
    // The corpus reaches each branch (refusals, completed runs, numerical failures).
    assert!(
        refused > 0 && completed > 0,
        "{refused} refused, {completed} completed"
    );
}
