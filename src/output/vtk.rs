//! ParaView output: VTK XML ImageData (`.vti`) with cell data in raw appended binary encoding,
//! and `.pvd` time series. docs/guide.md "Fields for ParaView and Python" lists the arrays.

use std::fmt::Write as _;
use std::path::Path;

use super::write_atomic;
use crate::error::Result;
use crate::impes::Simulation;

/// One cell array: its name, components, and values (component-interleaved).
struct Array {
    name: &'static str,
    components: usize,
    values: Vec<f64>,
}

/// The cell arrays of the current state, dimensionless and SI side by side: C, p and p_Pa, w
/// and aperture_m, B (the minimum over the cell's faces), and the fluid velocity (cell average
/// of the face velocities) dimensionless and in m/s.
fn arrays(sim: &Simulation<'_>) -> Vec<Array> {
    let g = &sim.grid;
    let (nx, ny) = (g.nx, g.ny);
    let sc = &sim.scales;
    let cells = g.cells();
    let b: Vec<f64> = (0..cells)
        .map(|k| {
            let (i, j) = (k % nx, k / nx);
            sim.bx()[g.xface(i, j)]
                .min(sim.bx()[g.xface(i + 1, j)])
                .min(sim.by()[g.yface(i, j)])
                .min(sim.by()[g.yface(i, j + 1)])
        })
        .collect();
    let mut velocity = Vec::with_capacity(3 * cells);
    for j in 0..ny {
        for i in 0..nx {
            let (u, v) = sim.cell_velocity(i, j);
            velocity.extend([u, v, 0.0]);
        }
    }
    let scaled = |v: &[f64], f: f64| v.iter().map(|x| x * f).collect::<Vec<_>>();
    vec![
        Array {
            name: "C",
            components: 1,
            // Mobile and immobile particles alike (docs/model.md "Immobile particles").
            values: sim.total_concentration().into_owned(),
        },
        Array {
            name: "p",
            components: 1,
            values: sim.state.p.clone(),
        },
        Array {
            name: "p_Pa",
            components: 1,
            values: scaled(&sim.state.p, sc.pressure),
        },
        Array {
            name: "w",
            components: 1,
            values: sim.channel.w.clone(),
        },
        Array {
            name: "aperture_m",
            components: 1,
            values: scaled(&sim.channel.w, sc.width_scale),
        },
        Array {
            name: "B",
            components: 1,
            values: b,
        },
        Array {
            name: "velocity_m_s",
            components: 3,
            values: scaled(&velocity, sc.velocity),
        },
        Array {
            name: "velocity",
            components: 3,
            values: velocity,
        },
    ]
}

/// Writes the current state's cell fields to `path` (atomically). Coordinates are in metres;
/// the field data holds the time \[s\] and the scales that turn the dimensionless arrays into SI.
pub fn write_vti(sim: &Simulation<'_>, path: &Path) -> Result<()> {
    let g = &sim.grid;
    let (nx, ny) = (g.nx, g.ny);
    let sc = &sim.scales;
    let arrays = arrays(sim);
    let mut head = String::new();
    let _ = writeln!(head, "<?xml version=\"1.0\"?>");
    let _ = writeln!(
        head,
        "<VTKFile type=\"ImageData\" version=\"1.0\" byte_order=\"LittleEndian\" header_type=\"UInt64\">"
    );
    let _ = writeln!(
        head,
        "<ImageData WholeExtent=\"0 {nx} 0 {ny} 0 0\" Origin=\"0 0 0\" Spacing=\"{:e} {:e} 1\">",
        g.dx * sc.length,
        g.dy * sc.length
    );
    let _ = writeln!(head, "<FieldData>");
    for (name, v) in [
        ("TIME", sim.state.time * sc.time),
        ("length_scale_m", sc.length),
        ("width_scale_m", sc.width_scale),
        ("velocity_scale_m_s", sc.velocity),
        ("time_scale_s", sc.time),
        ("pressure_scale_Pa", sc.pressure),
    ] {
        let _ = writeln!(
            head,
            "<DataArray type=\"Float64\" Name=\"{name}\" NumberOfTuples=\"1\" format=\"ascii\">{v:e}</DataArray>"
        );
    }
    let _ = writeln!(head, "</FieldData>");
    let _ = writeln!(
        head,
        "<Piece Extent=\"0 {nx} 0 {ny} 0 0\"><CellData Scalars=\"C\" Vectors=\"velocity_m_s\">"
    );
    let mut offset = 0usize;
    for a in &arrays {
        let _ = writeln!(
            head,
            "<DataArray type=\"Float64\" Name=\"{}\" NumberOfComponents=\"{}\" format=\"appended\" offset=\"{offset}\"/>",
            a.name, a.components
        );
        offset += 8 + 8 * a.values.len();
    }
    let _ = writeln!(head, "</CellData></Piece></ImageData>");
    let _ = write!(head, "<AppendedData encoding=\"raw\">\n_");
    let mut bytes = head.into_bytes();
    bytes.reserve(offset + 32);
    for a in &arrays {
        bytes.extend_from_slice(&(8 * a.values.len() as u64).to_le_bytes());
        for v in &a.values {
            bytes.extend_from_slice(&v.to_le_bytes());
        }
    }
    bytes.extend_from_slice(b"\n</AppendedData>\n</VTKFile>\n");
    write_atomic(path, &bytes)
}

/// A `.pvd` collection of (time \[s\], file name) pairs.
pub fn write_pvd(entries: &[(f64, String)], path: &Path) -> Result<()> {
    let mut s = String::from(
        "<?xml version=\"1.0\"?>\n<VTKFile type=\"Collection\" version=\"1.0\">\n<Collection>\n",
    );
    for (t, f) in entries {
        let _ = writeln!(s, "<DataSet timestep=\"{t:e}\" file=\"{f}\"/>");
    }
    s.push_str("</Collection>\n</VTKFile>\n");
    write_atomic(path, s.as_bytes())
}

/// Reads the cell arrays of a `.vti` file written by [`write_vti`]: (name, components, values).
/// For tests and scripts; not a general VTK reader.
pub fn read_vti(bytes: &[u8]) -> std::result::Result<Vec<(String, usize, Vec<f64>)>, String> {
    let marker = b"<AppendedData encoding=\"raw\">\n_";
    let start = bytes
        .windows(marker.len())
        .position(|w| w == marker)
        .ok_or("no raw AppendedData section")?
        + marker.len();
    let head = std::str::from_utf8(&bytes[..start]).map_err(|e| e.to_string())?;
    let attr = |tag: &str, key: &str| -> Option<String> {
        let k = format!("{key}=\"");
        let i = tag.find(&k)? + k.len();
        Some(tag[i..].split('"').next()?.to_string())
    };
    let mut out = Vec::new();
    for tag in head
        .split('<')
        .filter(|t| t.contains("format=\"appended\""))
    {
        let name = attr(tag, "Name").ok_or("an array without a Name")?;
        let comps: usize = attr(tag, "NumberOfComponents")
            .and_then(|v| v.parse().ok())
            .unwrap_or(1);
        let off: usize = attr(tag, "offset")
            .and_then(|v| v.parse().ok())
            .ok_or("an array without an offset")?;
        let at = start + off;
        let len = bytes
            .get(at..at + 8)
            .map(|b| u64::from_le_bytes(b.try_into().unwrap_or_default()) as usize)
            .ok_or("truncated file")?;
        let data = bytes.get(at + 8..at + 8 + len).ok_or("truncated file")?;
        let values = data
            .chunks_exact(8)
            .map(|b| f64::from_le_bytes(b.try_into().unwrap_or_default()))
            .collect();
        out.push((name, comps, values));
    }
    Ok(out)
}
