//! Error bars of Delta p from companion runs (docs/verification.md "Error bars"): the same scene
//! on the meshes coarser by 2 and by 4 (the mesh part) and on the same mesh with twice the step
//! (the time part).
//!
//! The mesh part is Richardson's: with Delta p = f1, f2, f4 on the run's mesh and the two
//! coarser ones, the observed order is p = log2((f4 - f2) / (f2 - f1)), and where it lies in
//! [0.5, 3] (the companions are in the asymptotic range of a scheme of order 1 or 2) the run's
//! error is |f1 - f2| / (2^p - 1). Otherwise the companions do not show convergence (they
//! oscillate, or the differences do not shrink as an order in that range says), and the bar is
//! the coarse difference |f1 - f2|, marked not converged: it is then no bound, since a trend that
//! only finer meshes show cannot be seen from coarser ones. The time part is |f1 - f_2dt|, the
//! distance to the run with twice the step (first order: the arrest and the packing switch
//! at a step, so the time error of Delta p is first order where they act; for a smooth run it
//! overestimates a second-order error by 3). The bar is the sum of the two parts.

use serde::{Deserialize, Serialize};

use crate::error::{Error, Result};
use crate::scene::Scene;

/// The orders within which a Richardson estimate is trusted.
pub const ORDER_RANGE: (f64, f64) = (0.5, 3.0);

/// Which companion a run is.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Companion {
    /// The mesh coarser by 2 in each direction.
    Half,
    /// The mesh coarser by 4.
    Quarter,
    /// The same mesh with twice the step (`numerics.stages` 2 s - 1).
    DoubleStep,
}

impl Companion {
    /// All three, in the order [`ErrorEstimate::from_companions`] takes them.
    pub const ALL: [Companion; 3] = [Companion::Half, Companion::Quarter, Companion::DoubleStep];

    /// A short name (for labels).
    pub fn name(self) -> &'static str {
        match self {
            Companion::Half => "mesh/2",
            Companion::Quarter => "mesh/4",
            Companion::DoubleStep => "2dt",
        }
    }
}

/// The overrides that make `scene` into each companion, in [`Companion::ALL`]'s order. Refused
/// when the mesh is too coarse to coarsen twice (fewer than 8 cells a side) or the step cannot
/// be doubled (more than half of [`crate::impes::MAX_STAGES`] stages).
pub fn companion_overrides(scene: &Scene) -> Result<Vec<Vec<String>>> {
    let (nx, ny) = (scene.grid.nx, scene.grid.ny);
    if nx < 8 || ny < 8 {
        return Err(Error::Scene(format!(
            "grid: an error estimate needs companions on meshes coarser by 2 and 4, so at least 8 cells a side; got {nx} x {ny}"
        )));
    }
    let stages = 2 * scene.numerics.stages - 1;
    if stages > crate::impes::MAX_STAGES {
        return Err(Error::Scene(format!(
            "numerics.stages: an error estimate needs a companion with twice the step, {stages} stages, more than {}; expected numerics.stages <= {}",
            crate::impes::MAX_STAGES,
            crate::impes::MAX_STAGES.div_ceil(2)
        )));
    }
    let grid = |f: usize| vec![format!("grid.nx={}", nx / f), format!("grid.ny={}", ny / f)];
    Ok(vec![
        grid(2),
        grid(4),
        vec![format!("numerics.stages={stages}")],
    ])
}

/// One companion run.
#[derive(Debug, Clone, Serialize, Deserialize)]
pub struct CompanionRun {
    /// Its mesh.
    pub grid: [usize; 2],
    /// Its Transport stages (twice the step: 2 s - 1).
    pub stages: usize,
    /// Its Delta p (dimensionless).
    pub pressure_drop: f64,
    /// Its wall time \[s\].
    pub wall_time_s: f64,
}

/// The mesh part of an error bar.
#[derive(Debug, Clone, Serialize, Deserialize)]
pub struct MeshPart {
    /// Estimated error (dimensionless Delta p).
    pub error: f64,
    /// Observed order p = log2((f4 - f2) / (f2 - f1)) (None where the differences change sign
    /// or vanish).
    pub order: Option<f64>,
    /// Whether the order lies in [`ORDER_RANGE`] (the estimate is Richardson's), or the
    /// companions agree with the run exactly.
    pub converged: bool,
    /// The companions coarser by 2 and by 4.
    pub companions: [CompanionRun; 2],
}

/// The time-step part of an error bar.
#[derive(Debug, Clone, Serialize, Deserialize)]
pub struct TimePart {
    /// Estimated error |f1 - f_2dt|.
    pub error: f64,
    /// The companion with twice the step.
    pub companion: CompanionRun,
}

/// An error bar of Delta p from three companions (`run --estimate-error`, `proppant paper`).
#[derive(Debug, Clone, Serialize, Deserialize)]
pub struct ErrorEstimate {
    /// Estimated absolute error of Delta p (dimensionless): the mesh part plus the time part.
    pub pressure_drop: f64,
    /// The same relative to |Delta p|.
    pub relative: f64,
    /// How the mesh part was obtained, in words.
    pub method: String,
    /// Whether the mesh part is a Richardson estimate (false: a coarse difference, no bound).
    pub converged: bool,
    /// The mesh part.
    pub mesh: MeshPart,
    /// The time-step part.
    pub time: TimePart,
}

impl ErrorEstimate {
    /// The bar of a run with Delta p `dp` from its companions in [`Companion::ALL`]'s order.
    pub fn from_companions(dp: f64, c: [CompanionRun; 3]) -> ErrorEstimate {
        let [half, quarter, doubled] = c;
        let (f1, f2, f4) = (dp, half.pressure_drop, quarter.pressure_drop);
        let (d12, d24) = (f1 - f2, f2 - f4);
        let order = (d12 != 0.0 && d24 / d12 > 0.0).then(|| (d24 / d12).log2());
        let in_range = order.is_some_and(|p| (ORDER_RANGE.0..=ORDER_RANGE.1).contains(&p));
        let (error, converged, method) = if d12 == 0.0 && d24 == 0.0 {
            (0.0, true, "the companions agree with the run".to_string())
        } else if in_range {
            let p = order.unwrap_or(1.0);
            (
                d12.abs() / (2f64.powf(p) - 1.0),
                true,
                format!("Richardson, observed order {p:.2}"),
            )
        } else {
            let why = match order {
                Some(p) => format!("observed order {p:.2} outside [0.5, 3]"),
                None => "the differences change sign".to_string(),
            };
            (
                d12.abs(),
                false,
                format!("coarse difference ({why}): not converged"),
            )
        };
        let time = (f1 - doubled.pressure_drop).abs();
        let total = error + time;
        ErrorEstimate {
            pressure_drop: total,
            relative: total / dp.abs().max(1e-300),
            method,
            converged,
            mesh: MeshPart {
                error,
                order,
                converged,
                companions: [half, quarter],
            },
            time: TimePart {
                error: time,
                companion: doubled,
            },
        }
    }

    /// The companions' Delta p with `digits` decimals: "75 x 25: 124.12, 37 x 12: 97.35" and
    /// the doubled step's.
    pub fn companions_text(&self, digits: usize) -> (String, String) {
        let [h, q] = &self.mesh.companions;
        (
            format!(
                "{} x {}: {:.digits$}, {} x {}: {:.digits$}",
                h.grid[0], h.grid[1], h.pressure_drop, q.grid[0], q.grid[1], q.pressure_drop
            ),
            format!("{:.digits$}", self.time.companion.pressure_drop),
        )
    }

    /// `dp +- error` with the error's two significant digits (and "n.c." when not converged).
    pub fn format(&self, dp: f64) -> String {
        let e = self.pressure_drop;
        let digits = if e > 0.0 {
            (1 - e.log10().floor() as i32).clamp(0, 6) as usize
        } else {
            2
        };
        let nc = if self.converged { "" } else { " (n.c.)" };
        format!("{dp:.digits$} ± {e:.digits$}{nc}")
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn run(nx: usize, dp: f64) -> CompanionRun {
        CompanionRun {
            grid: [nx, nx / 3],
            stages: 2,
            pressure_drop: dp,
            wall_time_s: 0.0,
        }
    }

    /// A second-order sequence f(h) = 10 + h^2 with h = 1, 2, 4 and no time error: the order is
    /// 2 and the error exactly f1 - 10.
    #[test]
    fn richardson_recovers_a_power_law() {
        let e =
            ErrorEstimate::from_companions(11.0, [run(100, 14.0), run(50, 26.0), run(100, 11.0)]);
        assert!((e.mesh.order.unwrap() - 2.0).abs() < 1e-12);
        assert!((e.pressure_drop - 1.0).abs() < 1e-12);
        assert!(e.converged);
        assert_eq!(e.format(11.0), "11.0 ± 1.0");
    }

    /// Oscillating companions and an order above 3 are not converged: the bar is the coarse
    /// difference, plus the time part.
    #[test]
    fn outside_the_range_is_a_difference() {
        let e =
            ErrorEstimate::from_companions(10.0, [run(100, 12.0), run(50, 9.0), run(100, 10.5)]);
        assert_eq!(e.mesh.order, None);
        assert!(!e.converged);
        assert_eq!(e.pressure_drop, 2.5);
        let e =
            ErrorEstimate::from_companions(10.0, [run(100, 10.1), run(50, 12.0), run(100, 10.0)]);
        assert!(e.mesh.order.unwrap() > 3.0 && !e.converged);
        assert!((e.pressure_drop - 0.1).abs() < 1e-12);
        assert!(e.format(10.0).ends_with("(n.c.)"));
    }
}
