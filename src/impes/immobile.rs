//! Immobile particles as a field of their own (docs/model.md "Immobile particles"): per cell, the
//! fraction phi of its volume that a pack at C_max fills, as a slab against one of the cell's
//! faces. A pack behind a bridge rests against the face that arrested it (west or east in a
//! channel flowing along x); a bed deposited by settling rests on the cell's floor (south). One
//! representation serves both.
//!
//! Its hydraulic effect is through the half-cell resistances of the two-point flux: a face's
//! transmissibility is its length over the sum of the resistances of the two half-cells it joins,
//! and a half-cell crossed by the slab (across the slab: the x-half-cells of a west or east pack,
//! the y-half-cells of a bed) holds the packed and the open parts in series,
//!
//! ```text
//! r = (a / M_pack + (1/2 - a) / M_open) h,   a = the slab's thickness inside the half-cell / h,
//! ```
//!
//! while along the slab (the y-half-cells of a west or east pack, the x-half-cells of a bed) the
//! two parts conduct in parallel, M = phi M_pack + (1 - phi) M_open, and r = h / (2 M). With
//! phi = 0 this is the harmonic mean of the cell mobilities; a wall of packs across the section
//! adds exactly its Darcy resistance, linear in its volume wherever its edges fall on the cells,
//! and a bed on the floor does not seal the flow over it.

use serde::{Deserialize, Serialize};

/// The face of its cell an immobile slab rests against.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Serialize, Deserialize)]
pub enum Side {
    /// Against the cell's west face (x = x_left).
    West,
    /// Against its east face: a pack behind a bridge on that face, with the flow along +x.
    #[default]
    East,
    /// On its floor (y = y_bottom): a bed deposited by settling.
    South,
    /// Against its top face.
    North,
}

/// The immobile particles of every cell.
#[derive(Debug, Clone, Default, PartialEq, Serialize, Deserialize)]
pub struct Immobile {
    /// phi: the fraction of the cell's volume the pack fills, in [0, 1]; the pack holds
    /// C_max phi of the cell's volume in particles.
    pub fraction: Vec<f64>,
    /// The face each cell's slab rests against (read where phi > 0).
    pub side: Vec<Side>,
}

/// The half-cell resistances of one cell, \[west, east, south, north\]: the face
/// transmissibility is the face's length over the sum of its two half-cells' (the width, and so
/// the mobility, is per unit length across the aperture).
pub type HalfResistances = [f64; 4];

impl Immobile {
    /// No immobile particles in `cells` cells.
    pub fn new(cells: usize) -> Self {
        Immobile {
            fraction: vec![0.0; cells],
            side: vec![Side::default(); cells],
        }
    }

    /// Cell k's half-cell resistances for the mesh spacings `dx`, `dy`, from the mobilities of
    /// its open part and of its pack.
    pub fn half_resistances(
        &self,
        k: usize,
        m_open: f64,
        m_pack: f64,
        (dx, dy): (f64, f64),
    ) -> HalfResistances {
        half_resistances(self.fraction[k], self.side[k], m_open, m_pack, (dx, dy))
    }

    /// The particle volume the packs hold, C_max sum_k phi_k w_k A (nondimensional, with the
    /// cell apertures `w` and the cell area `area`).
    pub fn particle_volume(&self, w: &[f64], area: f64, cmax: f64) -> f64 {
        self.fraction.iter().zip(w).map(|(p, w)| p * w).sum::<f64>() * area * cmax
    }
}

/// See [`Immobile::half_resistances`].
pub fn half_resistances(
    phi: f64,
    side: Side,
    m_open: f64,
    m_pack: f64,
    (dx, dy): (f64, f64),
) -> HalfResistances {
    let open = |h: f64| 0.5 * h / m_open;
    if phi <= 0.0 {
        return [open(dx), open(dx), open(dy), open(dy)];
    }
    let phi = phi.min(1.0);
    // Across the slab: the half-cell next to the slab's face holds min(phi, 1/2) of the cell's
    // thickness of pack, the other max(phi - 1/2, 0).
    let series = |a: f64, h: f64| (a / m_pack + (0.5 - a) / m_open) * h;
    let (near, far) = (phi.min(0.5), (phi - 0.5).max(0.0));
    // Along the slab: both parts side by side over the half-cell's length.
    let par = |h: f64| 0.5 * h / (phi * m_pack + (1.0 - phi) * m_open);
    match side {
        Side::West => [series(near, dx), series(far, dx), par(dy), par(dy)],
        Side::East => [series(far, dx), series(near, dx), par(dy), par(dy)],
        Side::South => [par(dx), par(dx), series(near, dy), series(far, dy)],
        Side::North => [par(dx), par(dx), series(far, dy), series(near, dy)],
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Without a pack the half-cells give the harmonic mean of the cell mobilities; a full cell
    /// conducts as its pack in every direction; across the slab the two half-cells sum to the
    /// series resistance of the whole cell, which is linear in phi.
    #[test]
    fn half_cells_reduce_to_the_known_limits() {
        let (mo, mp, h) = (2.0, 1e-3, (0.1, 0.05));
        let r0 = half_resistances(0.0, Side::East, mo, mp, h);
        let (ra, rb) = (r0[1], half_resistances(0.0, Side::West, 3.0, mp, h)[0]);
        let t = h.1 / (ra + rb);
        let harmonic = 2.0 * mo * 3.0 / (mo + 3.0) * h.1 / h.0;
        assert!((t - harmonic).abs() < 1e-15 * harmonic, "{t} {harmonic}");
        for side in [Side::West, Side::East, Side::South, Side::North] {
            let r = half_resistances(1.0, side, mo, mp, h);
            let full = [
                0.5 * h.0 / mp,
                0.5 * h.0 / mp,
                0.5 * h.1 / mp,
                0.5 * h.1 / mp,
            ];
            for (a, b) in r.iter().zip(full) {
                assert!((a - b).abs() < 1e-12 * b, "{side:?}: {r:?}");
            }
        }
        for phi in [0.1, 0.3, 0.5, 0.7, 0.9] {
            let r = half_resistances(phi, Side::East, mo, mp, h);
            let whole = (phi / mp + (1.0 - phi) / mo) * h.0;
            assert!((r[0] + r[1] - whole).abs() < 1e-12 * whole, "{phi}");
            let r = half_resistances(phi, Side::South, mo, mp, h);
            let whole = (phi / mp + (1.0 - phi) / mo) * h.1;
            assert!((r[2] + r[3] - whole).abs() < 1e-12 * whole, "{phi}");
            // Along a bed the two parts are in parallel.
            let m = phi * mp + (1.0 - phi) * mo;
            assert!((r[0] - 0.5 * h.0 / m).abs() < 1e-12 * r[0], "{phi}");
        }
    }
}
