//! PNG pictures with plotters, using the DejaVu Sans font shipped in the crate (a bare machine
//! has no system fonts).

use std::path::Path;
use std::sync::Once;

use plotters::prelude::*;

use super::temp_path;
use crate::error::{Error, Result};

static FONT: Once = Once::new();

/// Registers the shipped font under "sans-serif" (once per process).
pub fn register_font() {
    FONT.call_once(|| {
        let _ = plotters::style::register_font(
            "sans-serif",
            FontStyle::Normal,
            include_bytes!("DejaVuSans.ttf"),
        );
    });
}

fn plot_err(path: &Path, e: impl std::fmt::Display) -> Error {
    Error::io(path, std::io::Error::other(e.to_string()))
}

/// The viridis colour map on [0, 1] (van der Walt and Smith, matplotlib 2.0): perceptually
/// uniform, and readable in greyscale and by colour-blind readers. Linear interpolation between
/// matplotlib's values at t = 0, 1/8, ..., 1.
pub fn viridis(t: f64) -> RGBColor {
    const STOPS: [[f64; 3]; 9] = [
        [68.0, 1.0, 84.0],
        [71.0, 44.0, 122.0],
        [59.0, 81.0, 139.0],
        [44.0, 113.0, 142.0],
        [33.0, 144.0, 141.0],
        [39.0, 173.0, 129.0],
        [92.0, 200.0, 99.0],
        [170.0, 220.0, 50.0],
        [253.0, 231.0, 37.0],
    ];
    let t = if t.is_finite() {
        t.clamp(0.0, 1.0)
    } else {
        0.0
    };
    let k = ((t * 8.0).floor() as usize).min(7);
    let f = t * 8.0 - k as f64;
    let mix = |c: usize| (STOPS[k][c] + f * (STOPS[k + 1][c] - STOPS[k][c])).round() as u8;
    RGBColor(mix(0), mix(1), mix(2))
}

/// A cell field on an nx x ny grid covering [0, lx] x [0, ly] (metres), as a map with a colour bar
/// on [vmin, vmax].
pub struct FieldMap<'a> {
    /// Title above the map.
    pub title: String,
    /// Values, row-major by y (`k = j * nx + i`).
    pub values: &'a [f64],
    /// Cells along x.
    pub nx: usize,
    /// Cells along y.
    pub ny: usize,
    /// Physical extent along x \[m\].
    pub lx: f64,
    /// Physical extent along y \[m\].
    pub ly: f64,
    /// Colour bar range.
    pub range: (f64, f64),
    /// Colour bar label.
    pub label: String,
    /// What is drawn over the field (nothing for a plain map).
    pub marks: Marks,
}

/// Marks over a field map, in metres: what a user looks for on a bridging map.
#[derive(Debug, Clone, Default)]
pub struct Marks {
    /// Arrested faces (B = 0), as line segments.
    pub arrested: Vec<((f64, f64), (f64, f64))>,
    /// Inlet segments on the boundary.
    pub inlets: Vec<((f64, f64), (f64, f64))>,
    /// Outlet segments on the boundary.
    pub outlets: Vec<((f64, f64), (f64, f64))>,
    /// Centres of the packed cells (C = C_max).
    pub packed: Vec<(f64, f64)>,
}

impl Marks {
    fn is_empty(&self) -> bool {
        self.arrested.is_empty()
            && self.inlets.is_empty()
            && self.outlets.is_empty()
            && self.packed.is_empty()
    }
}

/// The pixels of a map's plot area: `width` across unless the domain is taller than that allows,
/// so that a metre is as long across as up (down to a plot 120 pixels high, below which a long
/// slot is stretched upward to stay readable).
fn map_area(lx: f64, ly: f64) -> (u32, u32) {
    let (mut w, mut h) = (975.0, 975.0 * ly / lx);
    if h > 700.0 {
        (w, h) = (700.0 * lx / ly, 700.0);
    }
    (w.max(200.0) as u32, h.clamp(120.0, 700.0) as u32)
}

/// Writes `map` as a PNG (atomically).
pub fn write_field_map(map: &FieldMap<'_>, path: &Path) -> Result<()> {
    write_field_maps(&[map], path)
}

/// Writes `maps` one above the other in one PNG (atomically), each with its own title, marks and
/// colour bar (`proppant compare`).
pub fn write_field_maps(maps: &[&FieldMap<'_>], path: &Path) -> Result<()> {
    register_font();
    let tmp = temp_path(path);
    // Each panel: its plot area, plus the caption (about 35 px), the axis label areas (40 below,
    // 55 left), the margins (10 each side), the legend line of the marks and the colour bar
    // (150).
    let sizes: Vec<(u32, u32, u32)> = maps
        .iter()
        .map(|m| {
            let (area_w, area_h) = map_area(m.lx, m.ly);
            let legend_h = if m.marks.is_empty() { 0 } else { 30 };
            (
                area_w + 55 + 20 + 150,
                area_h + 40 + 20 + 35 + legend_h,
                legend_h,
            )
        })
        .collect();
    let w_px = sizes.iter().map(|s| s.0).max().unwrap_or(400);
    let h_px = sizes.iter().map(|s| s.1).sum::<u32>().max(1);
    {
        let root = BitMapBackend::new(&tmp, (w_px, h_px)).into_drawing_area();
        root.fill(&WHITE).map_err(|e| plot_err(path, e))?;
        let mut rest = root;
        for (map, &(p_w, p_h, legend_h)) in maps.iter().zip(&sizes) {
            let (panel, below) = rest.split_vertically(p_h);
            rest = below;
            let (panel, _) = panel.split_horizontally(p_w);
            let (panel, legend) = panel.split_vertically(p_h - legend_h);
            let (main, bar) = panel.split_horizontally(p_w - 150);
            let mut chart = ChartBuilder::on(&main)
                .caption(&map.title, ("sans-serif", 20))
                .margin(10)
                .x_label_area_size(40)
                .y_label_area_size(55)
                .build_cartesian_2d(0.0..map.lx, 0.0..map.ly)
                .map_err(|e| plot_err(path, e))?;
            chart
                .configure_mesh()
                .disable_mesh()
                .x_desc("x [m]")
                .y_desc("y [m]")
                .label_style(("sans-serif", 14))
                .draw()
                .map_err(|e| plot_err(path, e))?;
            let (dx, dy) = (map.lx / map.nx as f64, map.ly / map.ny as f64);
            let (lo, hi) = map.range;
            let span = if hi > lo { hi - lo } else { 1.0 };
            chart
                .draw_series((0..map.ny).flat_map(|j| {
                    (0..map.nx).map(move |i| {
                        let v = map.values[j * map.nx + i];
                        let c = viridis((v - lo) / span);
                        Rectangle::new(
                            [
                                (i as f64 * dx, j as f64 * dy),
                                ((i + 1) as f64 * dx, (j + 1) as f64 * dy),
                            ],
                            c.filled(),
                        )
                    })
                }))
                .map_err(|e| plot_err(path, e))?;
            let m = &map.marks;
            let red = RGBColor(220, 20, 60);
            let (green, orange) = (RGBColor(0, 170, 0), RGBColor(255, 140, 0));
            chart
                .draw_series(m.packed.iter().map(|&p| Circle::new(p, 1, WHITE.filled())))
                .map_err(|e| plot_err(path, e))?;
            chart
                .draw_series(
                    m.arrested
                        .iter()
                        .map(|&(a, b)| PathElement::new(vec![a, b], red.stroke_width(1))),
                )
                .map_err(|e| plot_err(path, e))?;
            for (segs, colour) in [(&m.inlets, green), (&m.outlets, orange)] {
                chart
                    .draw_series(
                        segs.iter()
                            .map(|&(a, b)| PathElement::new(vec![a, b], colour.stroke_width(6))),
                    )
                    .map_err(|e| plot_err(path, e))?;
            }
            if !m.is_empty() {
                let style = ("sans-serif", 15).into_font();
                let items = [
                    (green, "inlets"),
                    (orange, "outlets"),
                    (red, "arrested faces (B = 0)"),
                    (WHITE, "packed cells (C = C_max): white dots"),
                ];
                let mut x = 70;
                for (colour, text) in items {
                    legend
                        .draw(&Rectangle::new([(x, 8), (x + 24, 16)], colour.filled()))
                        .map_err(|e| plot_err(path, e))?;
                    legend
                        .draw(&Rectangle::new(
                            [(x, 8), (x + 24, 16)],
                            BLACK.stroke_width(1),
                        ))
                        .map_err(|e| plot_err(path, e))?;
                    legend
                        .draw(&Text::new(text, (x + 30, 4), style.clone()))
                        .map_err(|e| plot_err(path, e))?;
                    x += 40 + 9 * text.len() as i32;
                }
            }
            let mut cb = ChartBuilder::on(&bar)
                .margin_top(40)
                .margin_bottom(50)
                .margin_right(70)
                .y_label_area_size(0)
                .right_y_label_area_size(60)
                .build_cartesian_2d(0.0..1.0, lo..lo + span)
                .map_err(|e| plot_err(path, e))?;
            cb.configure_mesh()
                .disable_mesh()
                .disable_x_axis()
                .y_desc(map.label.as_str())
                .label_style(("sans-serif", 14))
                .draw()
                .map_err(|e| plot_err(path, e))?;
            let nb = 200;
            cb.draw_series((0..nb).map(|k| {
                let (a, b) = (
                    lo + span * k as f64 / nb as f64,
                    lo + span * (k + 1) as f64 / nb as f64,
                );
                Rectangle::new(
                    [(0.0, a), (1.0, b)],
                    viridis((k as f64 + 0.5) / nb as f64).filled(),
                )
            }))
            .map_err(|e| plot_err(path, e))?;
        }
        rest.present().map_err(|e| plot_err(path, e))?;
    }
    std::fs::rename(&tmp, path).map_err(|e| Error::io(path, e))
}

/// One curve of a line plot.
pub struct Series {
    /// Legend name.
    pub name: String,
    /// Points (x, y).
    pub points: Vec<(f64, f64)>,
    /// A label beside each point (its setting, say), or none.
    pub labels: Vec<String>,
}

/// Ticks of a log axis over [a, b] (0 < a < b): 1, 2 and 5 times the powers of ten inside, or
/// 1 to 9 times them where that leaves fewer than three.
fn log_ticks(a: f64, b: f64) -> Vec<f64> {
    let (lo, hi) = (a.log10().floor() as i32, b.log10().ceil() as i32);
    // Parsed from "me k", the f64 nearest the decimal, so the label prints as "5e-6", not as
    // the product 5 * 10^-6 = 4.9999999999999996e-6.
    let pick = |ms: &[u32]| -> Vec<f64> {
        (lo..=hi)
            .flat_map(|k| {
                ms.iter()
                    .filter_map(move |m| format!("{m}e{k}").parse().ok())
            })
            .filter(|v| (a..=b).contains(v))
            .collect()
    };
    let t = pick(&[1, 2, 5]);
    if t.len() >= 3 {
        t
    } else {
        pick(&[1, 2, 3, 4, 5, 6, 7, 8, 9])
    }
}

/// A line plot with optional log axes, written atomically.
pub fn write_line_plot(
    title: &str,
    xlabel: &str,
    ylabel: &str,
    series: &[Series],
    log: (bool, bool),
    path: &Path,
) -> Result<()> {
    register_font();
    let tmp = temp_path(path);
    let pts = series
        .iter()
        .flat_map(|s| s.points.iter())
        .filter(|(x, y)| {
            x.is_finite() && y.is_finite() && (!log.0 || *x > 0.0) && (!log.1 || *y > 0.0)
        });
    let (mut x0, mut x1, mut y0, mut y1) = (
        f64::INFINITY,
        f64::NEG_INFINITY,
        f64::INFINITY,
        f64::NEG_INFINITY,
    );
    for &(x, y) in pts {
        x0 = x0.min(x);
        x1 = x1.max(x);
        y0 = y0.min(y);
        y1 = y1.max(y);
    }
    if !x0.is_finite() {
        (x0, x1, y0, y1) = (1.0, 10.0, 1.0, 10.0);
    }
    let pad = |a: f64, b: f64, lg: bool| {
        if lg {
            (a / 1.5, b * 1.5)
        } else {
            let d = if b > a {
                0.05 * (b - a)
            } else {
                0.5 * a.abs().max(1.0)
            };
            (a - d, b + d)
        }
    };
    let (x0, x1) = pad(x0, x1, log.0);
    let (y0, y1) = pad(y0, y1, log.1);
    // Headroom above the data for the legend (about 20 px a row of the 540 px plot area), so
    // that it never covers a point.
    let room = (0.04 * series.len() as f64 + 0.03).min(0.6);
    let y1 = if log.1 {
        y0 * (y1 / y0).powf(1.0 / (1.0 - room))
    } else {
        y0 + (y1 - y0) / (1.0 - room)
    };
    {
        let root = BitMapBackend::new(&tmp, (900, 600)).into_drawing_area();
        root.fill(&WHITE).map_err(|e| plot_err(path, e))?;
        macro_rules! draw {
            ($xr:expr, $yr:expr) => {{
                let mut chart = ChartBuilder::on(&root)
                    .caption(title, ("sans-serif", 20))
                    .margin(15)
                    .x_label_area_size(45)
                    .y_label_area_size(70)
                    .build_cartesian_2d($xr, $yr)
                    .map_err(|e| plot_err(path, e))?;
                chart
                    .configure_mesh()
                    .x_desc(xlabel)
                    .y_desc(ylabel)
                    .label_style(("sans-serif", 14))
                    .draw()
                    .map_err(|e| plot_err(path, e))?;
                for (k, s) in series.iter().enumerate() {
                    let color = Palette99::pick(k).to_rgba();
                    let pts: Vec<(f64, f64)> = s
                        .points
                        .iter()
                        .copied()
                        .filter(|(x, y)| x.is_finite() && y.is_finite())
                        .collect();
                    chart
                        .draw_series(LineSeries::new(pts.clone(), color.stroke_width(2)))
                        .map_err(|e| plot_err(path, e))?
                        .label(s.name.as_str())
                        .legend(move |(x, y)| {
                            PathElement::new(vec![(x, y), (x + 20, y)], color.stroke_width(2))
                        });
                    // Markers where the points are few enough to tell apart (a time series
                    // of thousands of rows is a line).
                    let markers = if pts.len() <= 60 { &pts[..] } else { &[][..] };
                    chart
                        .draw_series(markers.iter().map(|&p| Circle::new(p, 4, color.filled())))
                        .map_err(|e| plot_err(path, e))?;
                    chart
                        .draw_series(
                            s.points
                                .iter()
                                .zip(&s.labels)
                                .filter(|((x, y), _)| x.is_finite() && y.is_finite())
                                .map(|(&p, l)| {
                                    EmptyElement::at(p)
                                        + Text::new(l.clone(), (7, -14), ("sans-serif", 13))
                                }),
                        )
                        .map_err(|e| plot_err(path, e))?;
                }
                chart
                    .configure_series_labels()
                    .position(SeriesLabelPosition::UpperRight)
                    .background_style(WHITE.mix(0.8))
                    .border_style(BLACK)
                    .label_font(("sans-serif", 14))
                    .draw()
                    .map_err(|e| plot_err(path, e))?;
            }};
        }
        // Plotters' own log key points labelled only 1 and 2 on an axis spanning less than a
        // decade (the study plots' errors from 0.2 to 1.5): ticks at 1, 2 and 5 per decade.
        let (lx, ly) = (
            || (x0..x1).log_scale().with_key_points(log_ticks(x0, x1)),
            || (y0..y1).log_scale().with_key_points(log_ticks(y0, y1)),
        );
        match log {
            (true, true) => draw!(lx(), ly()),
            (true, false) => draw!(lx(), y0..y1),
            (false, true) => draw!(x0..x1, ly()),
            (false, false) => draw!(x0..x1, y0..y1),
        }
        root.present().map_err(|e| plot_err(path, e))?;
    }
    std::fs::rename(&tmp, path).map_err(|e| Error::io(path, e))
}

/// The domain of bridge existence in the (W/d, V) plane, as the paper's Figs 7 and 14 describe:
/// the region 0 < V < V_up in yellow, the push-through curve V_cr in red and the crushing curve
/// V_fr (where it governs) in blue; a linear and a logarithmic velocity axis side by side.
pub fn write_domain_plot(
    title: &str,
    pts: &[crate::mechanics::DomainPoint],
    path: &Path,
) -> Result<()> {
    register_font();
    let tmp = temp_path(path);
    let yellow = RGBColor(250, 215, 60);
    {
        let root = BitMapBackend::new(&tmp, (1400, 560)).into_drawing_area();
        root.fill(&WHITE).map_err(|e| plot_err(path, e))?;
        let root = root
            .titled(title, ("sans-serif", 20))
            .map_err(|e| plot_err(path, e))?;
        let (left, right) = root.split_horizontally(700);
        let (x0, x1) = (
            pts.first().map_or(1.0, |p| p.w_over_d),
            pts.last().map_or(3.0, |p| p.w_over_d),
        );
        let vmax = pts
            .iter()
            .map(|p| p.v_up.max(p.v_cr))
            .fold(0.0, f64::max)
            .max(1e-30);
        // The linear panel shows the region itself (V_cr above it is cut off); the log panel all.
        let vmax_lin = pts.iter().map(|p| p.v_up).fold(0.0, f64::max).max(1e-30) * 1.3;
        let vmin_pos = pts
            .iter()
            .map(|p| p.v_up)
            .filter(|v| *v > 0.0)
            .fold(f64::INFINITY, f64::min)
            .min(vmax * 1e-6);
        macro_rules! panel {
            ($area:expr, $yr:expr, $floor:expr, $ymax:expr, $fmt:expr) => {{
                let mut chart = ChartBuilder::on(&$area)
                    .margin(15)
                    .x_label_area_size(45)
                    .y_label_area_size(75)
                    .build_cartesian_2d(x0..x1, $yr)
                    .map_err(|e| plot_err(path, e))?;
                chart
                    .configure_mesh()
                    .x_desc("W/d")
                    .y_desc("V [m/s]")
                    .y_label_formatter(&$fmt)
                    .label_style(("sans-serif", 14))
                    .draw()
                    .map_err(|e| plot_err(path, e))?;
                let floor = $floor;
                let mut poly: Vec<(f64, f64)> = pts
                    .iter()
                    .map(|p| (p.w_over_d, p.v_up.max(floor)))
                    .collect();
                poly.push((x1, floor));
                poly.push((x0, floor));
                chart
                    .draw_series(std::iter::once(Polygon::new(poly, yellow.filled())))
                    .map_err(|e| plot_err(path, e))?
                    .label("bridge exists")
                    .legend(move |(x, y)| {
                        Rectangle::new([(x, y - 5), (x + 20, y + 5)], yellow.filled())
                    });
                chart
                    .draw_series(LineSeries::new(
                        pts.iter()
                            .filter(|p| p.v_cr <= $ymax)
                            .map(|p| (p.w_over_d, p.v_cr.max(floor))),
                        RED.stroke_width(2),
                    ))
                    .map_err(|e| plot_err(path, e))?
                    .label("push-through V_cr")
                    .legend(|(x, y)| {
                        PathElement::new(vec![(x, y), (x + 20, y)], RED.stroke_width(2))
                    });
                let fr: Vec<(f64, f64)> = pts
                    .iter()
                    .filter_map(|p| p.v_fr.map(|v| (p.w_over_d, v.max(floor))))
                    .collect();
                if !fr.is_empty() {
                    chart
                        .draw_series(LineSeries::new(fr, BLUE.stroke_width(2)))
                        .map_err(|e| plot_err(path, e))?
                        .label("crushing V_fr")
                        .legend(|(x, y)| {
                            PathElement::new(vec![(x, y), (x + 20, y)], BLUE.stroke_width(2))
                        });
                }
                chart
                    .configure_series_labels()
                    .position(SeriesLabelPosition::UpperRight)
                    .background_style(WHITE.mix(0.8))
                    .border_style(BLACK)
                    .label_font(("sans-serif", 14))
                    .draw()
                    .map_err(|e| plot_err(path, e))?;
            }};
        }
        panel!(left, 0.0..vmax_lin, 0.0, vmax_lin, |v: &f64| format!(
            "{v:.3e}"
        ));
        panel!(
            right,
            (vmin_pos..vmax * 2.0).log_scale(),
            vmin_pos,
            vmax * 2.0,
            |v: &f64| format!("{v:.0e}")
        );
        root.present().map_err(|e| plot_err(path, e))?;
    }
    std::fs::rename(&tmp, path).map_err(|e| Error::io(path, e))
}

/// The label of a horizontal bar chart's row: the rows are the segments of the discrete axis
/// 0..=n - 1, so that each label sits at the middle of its bar (on a plain integer axis it sat on
/// the edge between two bars).
fn row_label(labels: &[String], k: &SegmentValue<usize>) -> String {
    match k {
        SegmentValue::CenterOf(k) | SegmentValue::Exact(k) => labels.get(*k).cloned(),
        SegmentValue::Last => None,
    }
    .unwrap_or_default()
}

/// The frame of a horizontal bar chart on `root`: caption, x range `xr` (linear or log: a
/// macro, since the two are different coordinate types), one row per label on a segmented y axis
/// ([`row_label`]), the mesh drawn. Evaluates to the chart; returns the error from the function.
macro_rules! bar_frame {
    ($root:expr, $title:expr, $xlabel:expr, $xr:expr, $labels:expr, $path:expr) => {{
        let labels: &[String] = $labels;
        let n = labels.len().max(1);
        let mut chart = ChartBuilder::on($root)
            .caption($title, ("sans-serif", 18))
            .margin(15)
            .x_label_area_size(40)
            .y_label_area_size(230)
            .build_cartesian_2d($xr, (0..n - 1).into_segmented())
            .map_err(|e| plot_err($path, e))?;
        chart
            .configure_mesh()
            .x_desc($xlabel)
            .y_labels(n)
            .y_label_formatter(&|k| row_label(labels, k))
            .label_style(("sans-serif", 13))
            .draw()
            .map_err(|e| plot_err($path, e))?;
        chart
    }};
}

/// Row k's bar from x = lo to hi, a few pixels narrower than its segment.
fn bar(lo: f64, hi: f64, k: usize, style: ShapeStyle) -> Rectangle<(f64, SegmentValue<usize>)> {
    let mut r = Rectangle::new(
        [
            (lo, SegmentValue::Exact(k)),
            (hi, SegmentValue::Exact(k + 1)),
        ],
        style,
    );
    r.set_margin(3, 3, 0, 0);
    r
}

/// A horizontal bar chart (one bar per label), written atomically.
pub fn write_bar_chart(
    title: &str,
    xlabel: &str,
    bars: &[(String, f64)],
    log: bool,
    path: &Path,
) -> Result<()> {
    register_font();
    let tmp = temp_path(path);
    let n = bars.len().max(1);
    let vmax = bars
        .iter()
        .map(|b| b.1)
        .filter(|v| v.is_finite())
        .fold(0.0, f64::max)
        .max(1e-12);
    let vmin = bars
        .iter()
        .map(|b| b.1)
        .filter(|v| v.is_finite() && *v > 0.0)
        .fold(f64::INFINITY, f64::min)
        .min(vmax)
        / 2.0;
    {
        let root = BitMapBackend::new(&tmp, (1000, (120 + 26 * n) as u32)).into_drawing_area();
        root.fill(&WHITE).map_err(|e| plot_err(path, e))?;
        let labels: Vec<String> = bars.iter().map(|b| b.0.clone()).collect();
        macro_rules! draw {
            ($xr:expr, $lo:expr) => {{
                let mut chart = bar_frame!(&root, title, xlabel, $xr, &labels, path);
                chart
                    .draw_series(
                        bars.iter()
                            .enumerate()
                            .filter(|(_, b)| b.1.is_finite())
                            .map(|(k, b)| bar($lo, b.1.max($lo), k, Palette99::pick(k).filled())),
                    )
                    .map_err(|e| plot_err(path, e))?;
            }};
        }
        if log {
            draw!((vmin..vmax * 1.5).log_scale(), vmin);
        } else {
            draw!(0.0..vmax * 1.05, 0.0);
        }
        root.present().map_err(|e| plot_err(path, e))?;
    }
    std::fs::rename(&tmp, path).map_err(|e| Error::io(path, e))
}

/// A horizontal stacked bar chart: one bar per row, its segments the row's values in the order
/// of `series` (drawn from 0, one colour per series, with a legend), written atomically.
/// Negative or non-finite values draw nothing.
pub fn write_stacked_bars(
    title: &str,
    xlabel: &str,
    series: &[&str],
    rows: &[(String, Vec<f64>)],
    path: &Path,
) -> Result<()> {
    register_font();
    let tmp = temp_path(path);
    let n = rows.len().max(1);
    let seg = |v: f64| if v.is_finite() { v.max(0.0) } else { 0.0 };
    let vmax = rows
        .iter()
        .map(|r| r.1.iter().map(|v| seg(*v)).sum::<f64>())
        .fold(0.0, f64::max)
        .max(1e-12);
    {
        let root = BitMapBackend::new(&tmp, (1000, (150 + 30 * n) as u32)).into_drawing_area();
        root.fill(&WHITE).map_err(|e| plot_err(path, e))?;
        let labels: Vec<String> = rows.iter().map(|r| r.0.clone()).collect();
        let mut chart = bar_frame!(&root, title, xlabel, 0.0..vmax * 1.3, &labels, path);
        for (s, name) in series.iter().enumerate() {
            let colour = Palette99::pick(s).to_rgba();
            chart
                .draw_series(rows.iter().enumerate().map(|(k, r)| {
                    let lo: f64 = r.1.iter().take(s).map(|v| seg(*v)).sum();
                    let hi = lo + r.1.get(s).map_or(0.0, |v| seg(*v));
                    bar(lo, hi, k, colour.filled())
                }))
                .map_err(|e| plot_err(path, e))?
                .label(*name)
                .legend(move |(x, y)| {
                    Rectangle::new([(x, y - 5), (x + 12, y + 5)], colour.filled())
                });
        }
        chart
            .configure_series_labels()
            .position(SeriesLabelPosition::LowerRight)
            .background_style(WHITE.mix(0.85))
            .border_style(BLACK)
            .label_font(("sans-serif", 13))
            .draw()
            .map_err(|e| plot_err(path, e))?;
        root.present().map_err(|e| plot_err(path, e))?;
    }
    std::fs::rename(&tmp, path).map_err(|e| Error::io(path, e))
}

#[cfg(test)]
mod tests {
    use super::log_ticks;

    /// 1-2-5 per decade inside the range, 1 to 9 where that gives fewer than three, each the f64
    /// nearest its decimal (so it prints as one).
    #[test]
    fn log_ticks_are_round_decimals_inside_the_range() {
        assert_eq!(log_ticks(0.13, 2.3), [0.2, 0.5, 1.0, 2.0]);
        assert_eq!(log_ticks(1.5, 4.5), [2.0, 3.0, 4.0]);
        let t = log_ticks(4e-6, 6.1e-6);
        assert_eq!(t, [4e-6, 5e-6, 6e-6]);
        assert_eq!(format!("{}", t[1]), "0.000005");
        assert_eq!(log_ticks(3e-3, 2e1).len(), 12);
    }
}
