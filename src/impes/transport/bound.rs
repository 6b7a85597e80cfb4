//! The transport's time-step bound and the rows' ranges it is taken over (the module docs of
//! [`super`] derive it).

use crate::grid::Grid;
use crate::scene::Limiter;

/// Per row, the half-open range of columns whose cells can hold particles at the start of some
/// Euler stage of the next step (empty: (0, 0)). A stage moves particles only into the face
/// neighbours of cells with C != 0 (a clear cell's face values are 0, see
/// [`Transport::fluxes`]) and, while injecting, into column 0; so after `d` = s - 1 stages they
/// lie within d rows and d columns of the start's row ranges with C != 0, or within d columns of
/// the inlet. Outside, no cell loses particles in any stage, so the positivity bound is not
/// needed there: clear fluid, however fast, does not limit the step. `extent` is a workspace.
pub(crate) fn bound_reach(
    c: &[f64],
    g: &Grid,
    d: usize,
    inlet: bool,
    extent: &mut Vec<(usize, usize)>,
    reach: &mut Vec<(usize, usize)>,
) {
    let (nx, ny) = (g.nx, g.ny);
    extent.clear();
    extent.extend(c.chunks_exact(nx).map(nonzero_range));
    reach.clear();
    reach.extend((0..ny).map(|j| {
        let (mut lo, mut hi) = rows_hull(extent, j.saturating_sub(d), j + d, nx);
        if lo < hi {
            (lo, hi) = (lo.saturating_sub(d), (hi + d).min(nx));
        }
        if inlet {
            (lo, hi) = (0, hi.max(d.min(nx)));
        }
        if lo < hi { (lo, hi) } else { (0, 0) }
    }));
}

/// The Euler stage's time-step bound (module docs): min over the cells in `reach` of
/// A w_k / (a sum_f B_f (|q_f| + settling)) over the faces through which k loses particles,
/// with a = `limiter.face_factor()`; +inf when no cell in reach loses anything. `settle`:
/// v_St w_f dx per y-face, if settling. With `sources` (leak-off, moving walls) the flux is not
/// divergence-free: fluid leaves a cell without its particles, so the faces through which it
/// gains count too (sum_f B_f |q_f|), which bounds how much the inflow concentrates a cell in
/// one step (a cell that leaks off all its inflow has no outflow face and would otherwise allow
/// any step).
#[allow(clippy::too_many_arguments)]
pub(crate) fn step_bound(
    g: &Grid,
    qx: &[f64],
    qy: &[f64],
    bx: &[f64],
    by: &[f64],
    settle: Option<&[f64]>,
    w: &[f64],
    reach: &[(usize, usize)],
    limiter: Limiter,
    sources: bool,
) -> f64 {
    let (nx, ny) = (g.nx, g.ny);
    // A w_k / (a sum_f B_f |q_f|) over the faces through which k loses particles (inflow
    // faces carry C_f >= 0 and do not count); a cell that loses nothing gives +inf. The sums
    // go to a segment buffer (element-wise, vectorised) and the minimum runs in four lanes:
    // a single running min would chain every cell's division (latency-bound).
    const SEG: usize = 256;
    let mut buf = [0.0f64; SEG];
    let mut lanes = [f64::INFINITY; 4];
    let (a, factor) = (g.area(), limiter.face_factor());
    for (j, &(rlo, rhi)) in reach.iter().enumerate() {
        let (x0, y0, y1) = (j * (nx + 1), j * nx, (j + 1) * nx);
        // Settling (coef > 0 downward) leaves through the bottom face, or the top one for
        // buoyant particles; walls carry no flux.
        let (sb, st) = match settle {
            Some(v) => (
                (j > 0).then(|| &v[y0..y0 + nx]),
                (j + 1 < ny).then(|| &v[y1..y1 + nx]),
            ),
            None => (None, None),
        };
        for lo in (rlo..rhi).step_by(SEG) {
            let hi = (lo + SEG).min(rhi);
            let s = &mut buf[..hi - lo];
            let (qw, qe) = (&qx[x0 + lo..x0 + hi], &qx[x0 + lo + 1..x0 + hi + 1]);
            let (bw, be) = (&bx[x0 + lo..x0 + hi], &bx[x0 + lo + 1..x0 + hi + 1]);
            for ((s, (qw, qe)), (bw, be)) in
                s.iter_mut().zip(qw.iter().zip(qe)).zip(bw.iter().zip(be))
            {
                *s = if sources {
                    bw * qw.abs() + be * qe.abs()
                } else {
                    bw * (-qw).max(0.0) + be * qe.max(0.0)
                };
            }
            let (qb, bb) = (&qy[y0 + lo..y0 + hi], &by[y0 + lo..y0 + hi]);
            let (qt, bt) = (&qy[y1 + lo..y1 + hi], &by[y1 + lo..y1 + hi]);
            for ((s, (qb, qt)), (bb, bt)) in
                s.iter_mut().zip(qb.iter().zip(qt)).zip(bb.iter().zip(bt))
            {
                *s += if sources {
                    bb * qb.abs() + bt * qt.abs()
                } else {
                    bb * (-qb).max(0.0) + bt * qt.max(0.0)
                };
            }
            if let Some(c) = sb {
                for ((s, b), c) in s.iter_mut().zip(bb).zip(&c[lo..hi]) {
                    *s += b * c.max(0.0);
                }
            }
            if let Some(c) = st {
                for ((s, b), c) in s.iter_mut().zip(bt).zip(&c[lo..hi]) {
                    *s += b * (-c).max(0.0);
                }
            }
            let w = &w[y0 + lo..y0 + hi];
            let (sc, wc) = (s.chunks_exact(4), w.chunks_exact(4));
            let (st4, wt4) = (sc.remainder(), wc.remainder());
            for (s4, w4) in sc.zip(wc) {
                for l in 0..4 {
                    let v = a * w4[l] / (factor * s4[l]);
                    if v < lanes[l] {
                        lanes[l] = v;
                    }
                }
            }
            for (s, w) in st4.iter().zip(wt4) {
                let v = a * w / (factor * s);
                if v < lanes[0] {
                    lanes[0] = v;
                }
            }
        }
    }
    lanes
        .iter()
        .fold(f64::INFINITY, |m, &v| if v < m { v } else { m })
}

/// The half-open range of a row's cells with C != 0 ((0, 0) if none). Blocks of eight cells at
/// a time (a branch-free test of a fixed-size block, which vectorises), then the cell within the
/// block: the scan from the end crosses the clear fluid ahead of the front, and one
/// compare-and-branch per cell cost a fifth of the flux computation.
pub(super) fn nonzero_range(row: &[f64]) -> (usize, usize) {
    const B: usize = 8;
    let nz = |v: &f64| *v != 0.0;
    let any = |b: &[f64]| {
        let b: &[f64; B] = b.try_into().expect("a block of B");
        b.iter().fold(false, |a, v| a | nz(v))
    };
    let (n, tail) = (row.len(), row.len() % B);
    let first = match row.chunks_exact(B).position(any) {
        Some(k) => k * B + row[k * B..(k + 1) * B].iter().position(nz).unwrap_or(0),
        None => match row[n - tail..].iter().position(nz) {
            Some(i) => n - tail + i,
            None => return (0, 0),
        },
    };
    // rchunks_exact: block r covers [n - (r + 1) B, n - r B); the first `tail` cells are left.
    let last = match row.rchunks_exact(B).position(any) {
        Some(r) => {
            let lo = n - (r + 1) * B;
            lo + row[lo..lo + B].iter().rposition(nz).unwrap_or(0)
        }
        None => row[..tail].iter().rposition(nz).unwrap_or(first),
    };
    (first, last + 1)
}

/// The hull of the non-empty ranges of rows j0..=j1 (rows past the last ignored); (nx, 0) if
/// all are empty.
pub(super) fn rows_hull(
    extent: &[(usize, usize)],
    j0: usize,
    j1: usize,
    nx: usize,
) -> (usize, usize) {
    extent[j0..=j1.min(extent.len() - 1)]
        .iter()
        .filter(|e| e.0 < e.1)
        .fold((nx, 0), |h, e| (h.0.min(e.0), h.1.max(e.1)))
}
