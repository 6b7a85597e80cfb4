//! How often the bridging mobility B changes on a face, and how often a change undoes that face's
//! previous one (a reversal). A criterion that switches on the flow can chatter: arresting
//! particles at a face changes the flow there (the velocity window: the face speed), which can
//! release them again the next step, so B flips back and forth at the time step and the run's
//! Delta p depends on the step (elliptic-neutral-dynamic at 150 x 50, Delta p
//! 567 / 571 / 559 / 505 at Courant 0.9 / 0.225 / 0.1125 / 0.028). The counts cost one compare
//! pass over the faces per evaluation and no copy: only changed faces are rewritten.

use serde::{Deserialize, Serialize};

/// B changes over a run, from the second evaluation of the criterion on (the first sets B from
/// its initial 1 everywhere).
#[derive(Debug, Clone, Default, Serialize, Deserialize)]
pub struct BridgingChanges {
    /// B at the last evaluation (empty before the first).
    prev: Vec<f64>,
    /// Per face, the sign of its last change (0: none yet).
    dir: Vec<i8>,
    /// Per face, its reversals.
    reversals_at: Vec<u32>,
    /// Changes of B on any face.
    pub changes: u64,
    /// Changes whose sign is opposite to the face's previous change.
    pub reversals: u64,
}

/// The `bridging_changes` block of `summary.json`.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize)]
pub struct ChangeReport {
    /// Changes of B on any face after the first evaluation.
    pub changes: u64,
    /// Changes that undid the face's previous change.
    pub reversals: u64,
    /// Faces with at least one reversal.
    pub reversing_faces: usize,
    /// The most reversals on one face.
    pub max_face_reversals: u32,
}

impl ChangeReport {
    /// Whether some face reversed [`CHATTER_REVERSALS`] times or more: the run chattered at the
    /// time step (what `run` and the paper table say of it).
    pub fn chattered(&self) -> bool {
        self.max_face_reversals >= CHATTER_REVERSALS
    }
}

/// Reversals on one face from which a run is said to chatter: a criterion that only closes
/// faces never reverses one, and a face that did so 10 times is oscillating, not released once.
pub const CHATTER_REVERSALS: u32 = 10;

impl BridgingChanges {
    /// Compares the criterion's new output `b` with the last one and counts.
    pub fn record(&mut self, b: &[f64]) {
        if self.prev.len() != b.len() {
            self.prev = b.to_vec();
            self.dir = vec![0; b.len()];
            self.reversals_at = vec![0; b.len()];
            return;
        }
        // Blocks of 64 faces tested by or-ing the bits' xor: one vectorised pass where nothing
        // changed (most faces, most steps), cheaper than a lane-wise `!=` with a test per 8
        // faces. Bits differ where values are equal only for -0 / +0, which
        // the per-face test below skips.
        const L: usize = 64;
        let mut count = 0u64;
        let chunks = b.chunks(L).zip(self.prev.chunks_mut(L)).enumerate();
        for (c, (new, old)) in chunks {
            let bits = new
                .iter()
                .zip(old.iter())
                .fold(0u64, |a, (n, o)| a | (n.to_bits() ^ o.to_bits()));
            if bits == 0 {
                continue;
            }
            for (l, (n, o)) in new.iter().zip(old.iter_mut()).enumerate() {
                if *n == *o {
                    continue;
                }
                let k = c * L + l;
                let d: i8 = if *n > *o { 1 } else { -1 };
                if self.dir[k] == -d {
                    self.reversals += 1;
                    self.reversals_at[k] += 1;
                }
                self.dir[k] = d;
                *o = *n;
                count += 1;
            }
        }
        self.changes += count;
    }

    /// The totals and the per-face extremes.
    pub fn report(&self) -> ChangeReport {
        ChangeReport {
            changes: self.changes,
            reversals: self.reversals,
            reversing_faces: self.reversals_at.iter().filter(|r| **r > 0).count(),
            max_face_reversals: self.reversals_at.iter().copied().max().unwrap_or(0),
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn counts_changes_and_reversals_per_face() {
        let mut c = BridgingChanges::default();
        // 150 faces: the block boundaries (64, 128) and the short last block are crossed.
        let mut b = vec![1.0; 150];
        c.record(&b);
        assert_eq!(
            c.report(),
            ChangeReport {
                changes: 0,
                reversals: 0,
                reversing_faces: 0,
                max_face_reversals: 0
            }
        );
        // Face 63 closes, opens, closes (two reversals); face 140 closes once; face 64 goes 1
        // -> 0.5 -> 0 (two changes the same way: no reversal).
        let steps: [&[(usize, f64)]; 3] = [
            &[(63, 0.0), (140, 0.0), (64, 0.5)],
            &[(63, 1.0), (64, 0.0)],
            &[(63, 0.0)],
        ];
        let mut lasts = Vec::new();
        for s in steps {
            for (k, v) in s {
                b[*k] = *v;
            }
            let before = c.changes;
            c.record(&b);
            lasts.push(c.changes - before);
        }
        assert_eq!(lasts, [3, 2, 1]);
        assert_eq!(
            c.report(),
            ChangeReport {
                changes: 6,
                reversals: 2,
                reversing_faces: 1,
                max_face_reversals: 2
            }
        );
        // An evaluation that changes nothing counts nothing; -0 for 0 is no change.
        c.record(&b);
        assert_eq!(c.changes, 6);
        b[63] = -0.0;
        c.record(&b);
        assert_eq!(c.changes, 6);
    }
}
