//! Scene files: the paper scenes validate, the bad corpus is rejected naming the key, nothing
//! panics, overrides work, and the resolved scene round-trips.

mod common;

use std::path::Path;

use proppant::scene::Scene;

#[test]
fn all_paper_scenes_validate() {
    let dir = common::root().join("examples/scenes");
    let mut n = 0;
    for name in common::PAPER_SCENES {
        let path = dir.join(format!("{name}.toml"));
        let s = Scene::load(&path, &[]).unwrap_or_else(|e| panic!("{name}: {e}"));
        assert_eq!(s.name, name);
        assert_eq!((s.grid.nx, s.grid.ny), (301, 101));
        n += 1;
    }
    assert_eq!(n, 8);
}

#[test]
fn bad_scene_corpus_is_rejected_with_the_key() {
    let dir = common::tests_dir().join("bad_scenes");
    let mut files: Vec<_> = std::fs::read_dir(&dir)
        .unwrap()
        .map(|e| e.unwrap().path())
        .collect();
    files.sort();
    assert!(
        files.len() >= 20,
        "the corpus must have at least 20 bad scenes, has {}",
        files.len()
    );
    for f in files {
        let text = std::fs::read_to_string(&f).unwrap();
        let expect = text
            .lines()
            .next()
            .and_then(|l| l.strip_prefix("# expect: "))
            .unwrap_or_else(|| panic!("{}: first line must be `# expect: ...`", f.display()));
        let res = std::panic::catch_unwind(|| Scene::load(&f, &[]));
        let res = res.unwrap_or_else(|_| panic!("{} panicked", f.display()));
        let err = match res {
            Ok(_) => panic!("{} was accepted", f.display()),
            Err(e) => e.to_string(),
        };
        assert!(
            err.contains(expect),
            "{}: error `{err}` does not contain `{expect}`",
            f.display()
        );
    }
}

#[test]
fn unknown_name_lists_valid_names() {
    let err = Scene::from_str_with(
        &common::base_scene(),
        &["bridging.type=kinematc".into()],
        Path::new("."),
    )
    .unwrap_err()
    .to_string();
    for n in ["none", "kinematic", "concentration", "velocity_window"] {
        assert!(err.contains(n), "{err}");
    }
    assert!(err.contains("did you mean `kinematic`"), "{err}");
}

#[test]
fn set_overrides_values_and_switches_closures() {
    let text = common::base_scene();
    let s = common::scene(
        &text,
        &[
            "grid.nx=33",
            "bridging.type=velocity_window",
            "bridging.critical_speed=0.1",
            "injection.concentration=0.1",
        ],
    );
    assert_eq!(s.grid.nx, 33);
    assert_eq!(s.injection.concentration, 0.1);
    let t = s.resolved_toml().unwrap();
    assert!(t.contains("type = \"velocity_window\""), "{t}");
    assert!(t.contains("critical_speed = 0.1"), "{t}");
    // Switching the type drops the old closure's parameters.
    let s = common::scene(&t, &["bridging.type=kinematic", "bridging.factor=2.6"]);
    let t2 = s.resolved_toml().unwrap();
    assert!(
        t2.contains("factor = 2.6") && !t2.contains("critical_speed"),
        "{t2}"
    );
    // The inlet flux replaces the inlet velocity.
    let s = common::scene(&text, &["injection.flux=2e-3"]);
    assert_eq!((s.injection.flux, s.injection.velocity), (Some(2e-3), None));
    // A bad --set names its key.
    let e = Scene::from_str_with(&text, &["grid.nx".into()], Path::new("."))
        .unwrap_err()
        .to_string();
    assert!(e.contains("expected key.path=value"), "{e}");
    let e = Scene::from_str_with(&text, &["grid.nx=1".into()], Path::new("."))
        .unwrap_err()
        .to_string();
    assert!(e.contains("grid.nx"), "{e}");
}

/// `--set` reaches into arrays by index, `key[i]`: a perforation's rate, an outlet's pressure, a
/// schedule's row, what a sweep axis can then vary too; an index out of range, a bad index, an
/// index into a table and an unknown key inside an element are refused naming the path.
#[test]
fn set_reaches_array_entries_by_index() {
    let path = common::root().join("examples/scenes/field-perforations.toml");
    let set = |sets: &[&str]| {
        // Its settling law is a plugin's (the application links it).
        let sets: Vec<String> = ["settling.type=none"]
            .iter()
            .chain(sets)
            .map(|s| s.to_string())
            .collect();
        Scene::load(&path, &sets).map_err(|e| e.to_string())
    };
    let s = set(&[
        "injection.inlets[1].rate=1e-3",
        "injection.inlets[2].from=14.0",
        "outlets[0].pressure=25.0",
    ])
    .unwrap();
    assert_eq!(s.injection.inlets[1].rate, Some(1e-3));
    assert_eq!(s.injection.inlets[2].from, 14.0);
    assert_eq!(s.injection.inlets[0].rate, Some(6.667e-4));
    assert_eq!(s.outlets[0].pressure, 25.0);
    let s = set(&[
        "injection.inlets[0].schedule=[[0.0, 1e-4, 0.0], [60.0, 2e-4, 0.05]]",
        "injection.inlets[0].rate=\"\"",
    ]);
    // A rate given as a string is refused by validation, naming the key.
    let e = s.unwrap_err();
    assert!(e.contains("injection.inlets[0].rate"), "{e}");
    for (bad, want) in [
        (
            "injection.inlets[3].rate=1e-4",
            "has 3 entries; index 3 is out of range",
        ),
        ("injection.inlets[one].rate=1e-4", "expected key[index]"),
        ("channel[0].length=1", "`channel` is not an array"),
        (
            "injection.inlets[0].speed=1",
            "injection.inlets[0].speed`: unknown key",
        ),
    ] {
        let e = set(&[bad]).unwrap_err();
        assert!(e.contains(want), "{bad}: {e}");
    }
}

#[test]
fn resolved_scene_round_trips_with_every_default() {
    let s = common::scene(&common::base_scene(), &[]);
    let t = s.resolved_toml().unwrap();
    for key in [
        "[fluid]",
        "viscosity = 0.003",
        "[bridging]",
        "type = \"kinematic\"",
        "[rheology]",
        "exponent = 1.89",
        "[packing]",
        "type = \"kozeny_carman\"",
        "[linear_solver]",
        "cfl = 0.9",
        "limiter = \"mc\"",
    ] {
        assert!(t.contains(key), "resolved scene lacks `{key}`:\n{t}");
    }
    let again = common::scene(&t, &[]).resolved_toml().unwrap();
    assert_eq!(t, again);
}

#[test]
fn table_width_matches_linear_channel() {
    use proppant::closures::width::{Linear, WidthContext, WidthField};
    let s = Scene::load(&common::tests_dir().join("scenes/table.toml"), &[]).unwrap();
    let ctx = WidthContext {
        length: 100.0,
        height: 20.0,
        width_scale: 5e-3,
    };
    let x = [0.0, 0.25, 0.5, 0.9, 1.0];
    let y = [0.0, 0.1, 0.05, 0.2, 0.13];
    let (mut a, mut b) = ([0.0; 5], [0.0; 5]);
    s.channel.width.evaluate(&ctx, &x, &y, 0.0, &mut a);
    Linear { outlet_ratio: 0.3 }.evaluate(&ctx, &x, &y, 0.0, &mut b);
    // Bilinear interpolation of a linear function is exact up to round-off.
    for (p, q) in a.iter().zip(&b) {
        assert!((p - q).abs() < 1e-12, "{a:?} vs {b:?}");
    }
}

#[test]
fn table_parser_rejects_bad_files() {
    use proppant::closures::width::Table;
    assert!(Table::parse("a,b,c\n").unwrap_err().contains("header"));
    assert!(
        Table::parse("x,y,w\n0,0,1\n1,0,1\n0,1,1\n")
            .unwrap_err()
            .contains("tensor grid")
    );
    assert!(
        Table::parse("x,y,w\n0,0,1\n1,0,-1\n0,1,1\n1,1,1\n")
            .unwrap_err()
            .contains("> 0")
    );
    assert!(
        Table::parse("x,y,w\n0,0,1\n1,0,zz\n0,1,1\n1,1,1\n")
            .unwrap_err()
            .contains("not a finite number")
    );
}

/// The defects a new user met: type errors name the key in a user's words, whole floats are
/// whole numbers, the order of `--set` does not matter, a table in millimetres or covering half
/// the channel is refused with its numbers, a file that never ends is read only to its limit,
/// scales that are not finite or a velocity scale 1e6 times off are refused.
/// A pump schedule on every inlet segment gives the slurry's concentration, so
/// `injection.concentration` may be left out (it was required and then ignored); a schedule stage
/// that starts after the run's end is named in a warning (an 1,800 s schedule with
/// `injection.duration = 900` was cut at 900 s without a word).
#[test]
fn a_pump_schedule_needs_no_injection_concentration_and_is_not_cut_silently() {
    let text = |duration: f64| {
        format!(
            "[channel]\nlength = 60.0\nheight = 15.0\nwidth_scale = 5e-3\n\
             [channel.width]\ntype = \"elliptic\"\n[particles]\ndensity = 2600.0\n\
             [injection]\nduration = {duration}\n\
             [[injection.inlets]]\nedge = \"left\"\nfrom = 5.0\nto = 10.0\n\
             schedule = [[0.0, 2e-3, 0.0], [600.0, 2e-3, 0.05], [1200.0, 2e-3, 0.1]]\n\
             [[outlets]]\nedge = \"right\"\nfrom = 0.0\nto = 15.0\n\
             [grid]\nnx = 60\nny = 15\n"
        )
    };
    let s = common::scene(&text(1800.0), &[]);
    assert_eq!(s.injection.concentration, 0.0);
    assert!(s.warnings.is_empty(), "{:?}", s.warnings);
    let s = common::scene(&text(900.0), &[]);
    assert!(
        s.warnings
            .iter()
            .any(|w| w.contains("injection.inlets[0].schedule")
                && w.contains("t = 1200 s")
                && w.contains("never pumped")),
        "{:?}",
        s.warnings
    );
    // A constant rate still needs it (or its own `concentration`).
    let e = Scene::from_str_with(
        &text(900.0).replace(
            "schedule = [[0.0, 2e-3, 0.0], [600.0, 2e-3, 0.05], [1200.0, 2e-3, 0.1]]",
            "rate = 2e-3",
        ),
        &[],
        Path::new("."),
    )
    .unwrap_err()
    .to_string();
    assert!(e.contains("injection.concentration"), "{e}");
}

/// Values that pass their ranges but describe no fracture are warned about, naming the key:
/// 3 m particles in a 5 mm fracture, a 4 m aperture in a 20 m high fracture; the paper's scene
/// has no warning.
#[test]
fn implausible_sizes_are_warned_about() {
    let base = common::base_scene();
    let s = common::scene(&base, &[]);
    assert!(s.warnings.is_empty(), "{:?}", s.warnings);
    let s = common::scene(&base, &["particles.diameter=3.0"]);
    assert!(
        s.warnings
            .iter()
            .any(|w| w.starts_with("particles.diameter = 3 m")),
        "{:?}",
        s.warnings
    );
    let s = common::scene(&base, &["channel.width_scale=40.0"]);
    assert!(
        s.warnings
            .iter()
            .any(|w| w.starts_with("channel.width_scale = 40 m")),
        "{:?}",
        s.warnings
    );
}

#[test]
fn what_a_new_user_met_is_refused_or_fixed() {
    let base = common::base_scene();
    let err = |sets: &[&str]| {
        let sets: Vec<String> = sets.iter().map(|s| s.to_string()).collect();
        Scene::from_str_with(&base, &sets, Path::new("."))
            .unwrap_err()
            .to_string()
    };
    assert!(err(&["grid.nx=40.5"]).contains("grid.nx: expected a whole number >= 2, got 40.5"));
    assert!(err(&["grid"]).contains("expected key.path=value"));
    let ok = common::scene(&base, &["grid.nx=1e3", "grid.ny=2.0"]);
    assert_eq!((ok.grid.nx, ok.grid.ny), (1000, 2));
    let s = common::scene(
        &base,
        &["bridging.factor=2.6", "bridging.type=concentration"],
    );
    let t = toml::Value::Table(proppant::registry::to_table(&s.bridging).unwrap());
    assert_eq!(t["factor"].as_float(), Some(2.6));
    assert!(
        err(&["bridging.upper=3", "bridging.type=kinematic"])
            .contains("`bridging.upper`: unknown key")
    );
    assert!(
        err(&["numerics.velocity_scale=1e300"])
            .contains("numerics.velocity_scale: expected a speed within a factor of 1e6")
    );
    let dir = common::tests_dir().join("scenes");
    for (file, want) in [
        ("width_mm.csv", "are 300-1000 times channel.width_scale"),
        ("width_half.csv", "covers x in [0, 50] m"),
    ] {
        let text = std::fs::read_to_string(dir.join("table.toml"))
            .unwrap()
            .replace("width.csv", file);
        let e = Scene::from_str_with(&text, &[], &dir)
            .unwrap_err()
            .to_string();
        assert!(e.contains(want), "{file}: {e}");
    }
    // Only regular files are read: a device or a FIFO (which blocked `check` and `run` until a
    // writer came) is refused at once, and content that cannot be a scene is a scene error
    // (exit 2), like the rest of bad input.
    let e = Scene::load(Path::new("/dev/zero"), &[]).unwrap_err();
    assert!(e.to_string().contains("not a regular file"), "{e}");
    let tmp = std::env::temp_dir().join(format!("proppant-files-{}", std::process::id()));
    std::fs::create_dir_all(&tmp).unwrap();
    let fifo = tmp.join("scene.fifo");
    let made = std::process::Command::new("mkfifo")
        .arg(&fifo)
        .status()
        .unwrap();
    assert!(made.success());
    let e = Scene::load(&fifo, &[]).unwrap_err();
    assert!(e.to_string().contains("not a regular file"), "{e}");
    let big = tmp.join("big.toml");
    std::fs::write(&big, vec![b'#'; 16_000_001]).unwrap();
    let e = Scene::load(&big, &[]).unwrap_err();
    assert!(
        matches!(e, proppant::error::Error::Scene(_))
            && e.to_string().contains("larger than 16 MB"),
        "{e:?}"
    );
    let binary = tmp.join("binary.toml");
    std::fs::write(&binary, [0xff, 0xfe, 0x00, 0x80]).unwrap();
    let e = Scene::load(&binary, &[]).unwrap_err();
    assert!(
        matches!(e, proppant::error::Error::Scene(_)) && e.to_string().contains("not UTF-8"),
        "{e:?}"
    );
    let _ = std::fs::remove_dir_all(&tmp);
    let viscous = common::scene(&base, &["fluid.viscosity=1e308"]);
    let e = proppant::impes::Simulation::new(&viscous)
        .err()
        .unwrap()
        .to_string();
    assert!(e.contains("fluid.viscosity"), "{e}");
}

/// The time series has a row at least every `output.timeseries_every` seconds (default: a
/// twentieth of the run) whatever the step: a 600 s pad of clear fluid, which the transport's
/// bound does not limit, was one 600 s step, so timeseries.csv and bank.png started at 600 s.
#[test]
fn rows_come_at_least_every_timeseries_every_seconds() {
    let text = "[channel]\nlength = 60.0\nheight = 15.0\nwidth_scale = 5e-3\n\
                [channel.width]\ntype = \"elliptic\"\n[particles]\ndensity = 2600.0\n\
                [injection]\nduration = 1800.0\n\
                [[injection.inlets]]\nedge = \"left\"\nfrom = 5.0\nto = 10.0\n\
                schedule = [[0.0, 2e-3, 0.0], [600.0, 2e-3, 0.05]]\n\
                [[outlets]]\nedge = \"right\"\nfrom = 0.0\nto = 15.0\n\
                [grid]\nnx = 30\nny = 10\n[output]\npng = false\n";
    for (sets, every) in [(&[][..], 90.0), (&["output.timeseries_every=40"][..], 40.0)] {
        let sc = common::scene(text, sets);
        let out =
            std::env::temp_dir().join(format!("proppant-rows-{}-{}", std::process::id(), every));
        let _ = std::fs::remove_dir_all(&out);
        let opts = proppant::run::RunOptions {
            out: Some(out.clone()),
            ..Default::default()
        };
        proppant::run::run_scene(&sc, &opts).unwrap();
        let csv = std::fs::read_to_string(out.join("timeseries.csv")).unwrap();
        let t: Vec<f64> = csv
            .lines()
            .skip(1)
            .map(|l| l.split(',').next().unwrap().parse().unwrap())
            .collect();
        let longest = t.windows(2).map(|w| w[1] - w[0]).fold(0.0, f64::max);
        assert!(
            longest <= every * (1.0 + 1e-9),
            "{every}: a row gap of {longest} s"
        );
        // The pad itself has rows (every `every` seconds from 0 to 600 s).
        let in_pad = t.iter().filter(|&&x| x > 0.0 && x <= 600.0 + 1e-9).count();
        assert!(
            in_pad as f64 >= (600.0 / every).floor(),
            "{every}: {in_pad} rows in the pad"
        );
        let _ = std::fs::remove_dir_all(&out);
    }
}
