//! The coordinate changes around a batch: an [`Affine`] map before the model and one after
//! it ([`AffinePair`]), so that pixels ↔ normalized coordinates through a camera matrix
//! cost no extra pass over memory. (Python's `Frame` is something else: an image frame.)

use crate::scalar::Lanes;

/// A 2×3 affine map `[a, b, c, d, e, f]`: (x, y) ↦ (a x + b y + c, d x + e y + f).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Affine(pub [f64; 6]);

impl Affine {
    pub const IDENTITY: Affine = Affine([1.0, 0.0, 0.0, 0.0, 1.0, 0.0]);

    #[inline(always)]
    pub fn apply(&self, p: [f64; 2]) -> [f64; 2] {
        let a = &self.0;
        [a[0] * p[0] + a[1] * p[1] + a[2], a[3] * p[0] + a[4] * p[1] + a[5]]
    }

    /// [`Affine::apply`] on a block of points: the same products and sums, lane-wise, so
    /// the same bits as a point taken alone.
    #[inline(always)]
    pub fn apply_lanes<const W: usize>(&self, x: Lanes<W>, y: Lanes<W>) -> (Lanes<W>, Lanes<W>) {
        let c = &self.0;
        (x * c[0] + y * c[1] + c[2], x * c[3] + y * c[4] + c[5])
    }
}

impl Default for Affine {
    fn default() -> Self {
        Affine::IDENTITY
    }
}

/// The coordinate changes around a batch: `pre` before the model, `post` after it (the
/// identity both, by default).
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct AffinePair {
    pub pre: Affine,
    pub post: Affine,
}
