//! The ParaView files: the binary `.vti` decodes to the run's own fields (SI arrays equal to the
//! dimensionless ones times the scales recorded in the file), and a `.pvd` series starts at
//! t = 0 with the clean fluid.

mod common;

use proppant::output::vtk::read_vti;
use proppant::run::{RunOptions, run_scene};

fn array<'a>(arrays: &'a [(String, usize, Vec<f64>)], name: &str) -> &'a [f64] {
    &arrays
        .iter()
        .find(|a| a.0 == name)
        .unwrap_or_else(|| panic!("no array {name}"))
        .2
}

/// The value of a one-tuple field-data array.
fn field(text: &str, name: &str) -> f64 {
    let key = format!("Name=\"{name}\" NumberOfTuples=\"1\" format=\"ascii\">");
    let i = text.find(&key).unwrap_or_else(|| panic!("no field {name}")) + key.len();
    text[i..].split('<').next().unwrap().parse().unwrap()
}

#[test]
fn vti_series_decodes_to_the_run_and_starts_at_t0() {
    let sc = common::paper_scene(
        "linear-sand-standard",
        &["grid.nx=30", "grid.ny=10", "output.vtk_every=50"],
    );
    let dir = std::env::temp_dir().join(format!("proppant-fields-{}", std::process::id()));
    let _ = std::fs::remove_dir_all(&dir);
    let summary = run_scene(
        &sc,
        &RunOptions {
            out: Some(dir.clone()),
            ..RunOptions::default()
        },
    )
    .unwrap();
    let pvd = std::fs::read_to_string(dir.join("fields.pvd")).unwrap();
    let frames: Vec<(f64, String)> = pvd
        .lines()
        .filter(|l| l.starts_with("<DataSet"))
        .map(|l| {
            let t = l
                .split("timestep=\"")
                .nth(1)
                .unwrap()
                .split('"')
                .next()
                .unwrap();
            let f = l
                .split("file=\"")
                .nth(1)
                .unwrap()
                .split('"')
                .next()
                .unwrap();
            (t.parse().unwrap(), f.to_string())
        })
        .collect();
    assert!(frames.len() >= 3, "{pvd}");
    assert_eq!(frames[0], (0.0, "fields_0000000.vti".to_string()));
    assert_eq!(frames.last().unwrap().1, "fields.vti");
    assert!(frames.windows(2).all(|w| w[0].0 < w[1].0), "{pvd}");
    let cells = 30 * 10;
    for (t, f) in &frames {
        let bytes = std::fs::read(dir.join(f)).unwrap();
        let arrays = read_vti(&bytes).unwrap();
        let head = String::from_utf8_lossy(&bytes[..2000.min(bytes.len())]).to_string();
        assert_eq!(field(&head, "TIME"), *t, "{f}");
        let (ps, w0, u) = (
            field(&head, "pressure_scale_Pa"),
            field(&head, "width_scale_m"),
            field(&head, "velocity_scale_m_s"),
        );
        assert_eq!((w0, u), (5e-3, 0.025));
        for (name, comps) in [("C", 1), ("p", 1), ("w", 1), ("B", 1), ("velocity", 3)] {
            assert_eq!(array(&arrays, name).len(), comps * cells, "{f} {name}");
        }
        // The SI arrays are the dimensionless ones times the scales, to the last bit.
        for (si, dl, s) in [
            ("p_Pa", "p", ps),
            ("aperture_m", "w", w0),
            ("velocity_m_s", "velocity", u),
        ] {
            let (a, b) = (array(&arrays, si), array(&arrays, dl));
            assert!(a.iter().zip(b).all(|(a, b)| *a == b * s), "{f} {si}");
        }
        let c = array(&arrays, "C");
        assert!(c.iter().all(|&c| (0.0..=0.65).contains(&c)), "{f}");
        if *t == 0.0 {
            // Clean fluid, and the pressure of the first solve: fluid moves downstream.
            assert!(c.iter().all(|&c| c == 0.0));
            let vx: Vec<f64> = array(&arrays, "velocity")
                .iter()
                .step_by(3)
                .copied()
                .collect();
            assert!(vx.iter().all(|&v| v > 0.0), "{f}");
        }
    }
    let last = read_vti(&std::fs::read(dir.join("fields.vti")).unwrap()).unwrap();
    let cmax = array(&last, "C").iter().cloned().fold(0.0, f64::max);
    assert_eq!(cmax, summary.concentration.max);
    let _ = std::fs::remove_dir_all(&dir);
}
