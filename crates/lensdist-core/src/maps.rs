//! Image maps: for every pixel of a W × H image, where it comes from (or goes to) through a
//! model, written as interleaved float32 `(x, y)` — OpenCV's `remap` layout — without a
//! float64 grid of the whole image in memory.
//!
//! Each task generates its rows' pixel coordinates (x = column, y = row, OpenCV's pixel
//! convention), runs them through the batch kernels of [`crate::batch`] (the direct formula
//! or the exact inverse) between the coordinate changes of an [`AffinePair`], and rounds the
//! results to float32. The kernels give a point the same result wherever it stands in a
//! batch, so a map equals the point API at every pixel and does not depend on `threads`.

use crate::affine::AffinePair;
use crate::batch;
use crate::invert::InverseOptions;
use crate::model::Model;
use crate::pool::with_threads;
use rayon::prelude::*;

/// Pixels per parallel task (whole rows, at least one): as [`batch`]'s point chunks.
const CHUNK_PIXELS: usize = 8192;

/// Which map of the model a pixel goes through.
#[derive(Clone, Copy, Debug)]
pub enum MapKind {
    /// The model's own formula.
    Direct,
    /// Its exact inverse (Newton in the invertible domain); NaN where there is none.
    Inverse(InverseOptions),
}

/// Fills `out` (`height` rows of `width` interleaved float32 `(x, y)`, row-major) with the
/// map of every pixel `(column, row)` between the coordinate changes of `affine`, on
/// `threads` threads (0 = all cores). Returns the number of pixels with no value (NaN in
/// either coordinate: past the model's domain, past the fold, or no converged inverse).
pub fn map_image<M: Model>(
    m: &M,
    width: usize,
    height: usize,
    kind: &MapKind,
    affine: &AffinePair,
    out: &mut [f32],
    threads: usize,
) -> usize {
    let n = width.checked_mul(height).and_then(|n| n.checked_mul(2));
    assert_eq!(
        Some(out.len()),
        n,
        "map buffer holds {} values, expected 2 × {width} × {height}",
        out.len()
    );
    if width == 0 || height == 0 {
        return 0;
    }
    let rows = (CHUNK_PIXELS / width).max(1);
    let run = |first_row: usize, dst: &mut [f32]| map_rows(m, width, first_row, kind, affine, dst);
    if threads == 1 || height <= rows {
        return out
            .chunks_mut(2 * width * rows)
            .enumerate()
            .map(|(i, d)| run(i * rows, d))
            .sum();
    }
    with_threads(threads, || {
        out.par_chunks_mut(2 * width * rows)
            .enumerate()
            .map(|(i, d)| run(i * rows, d))
            .sum()
    })
}

/// One task's rows, from `first_row` on: `dst` holds whole rows.
pub(crate) fn map_rows<M: Model>(
    m: &M,
    width: usize,
    first_row: usize,
    kind: &MapKind,
    affine: &AffinePair,
    dst: &mut [f32],
) -> usize {
    let rows = dst.len() / (2 * width);
    if let MapKind::Inverse(opts) = kind {
        return dst
            .chunks_exact_mut(2 * width)
            .enumerate()
            .map(|(r, d)| batch::inverse_row_f32(m, (first_row + r) as f64, opts, affine, d))
            .sum();
    }
    if M::LANE_MAP {
        return dst
            .chunks_exact_mut(2 * width)
            .enumerate()
            .map(|(r, d)| batch::direct_row_f32(m, (first_row + r) as f64, affine, d))
            .sum();
    }
    let mut src = vec![0.0f64; 2 * width];
    let mut res = vec![0.0f64; 2 * width];
    for (c, x) in src.chunks_exact_mut(2).enumerate() {
        x[0] = c as f64;
    }
    let mut invalid = 0;
    for (r, d) in dst.chunks_exact_mut(2 * width).enumerate().take(rows) {
        let y = (first_row + r) as f64;
        for p in src.chunks_exact_mut(2) {
            p[1] = y;
        }
        batch::direct_in(m, &src, &mut res, affine, 1);
        // Two plain passes (convert, then count) vectorize; one with a branchy count did not.
        for (o, v) in d.iter_mut().zip(&res) {
            *o = *v as f32;
        }
        invalid += d.chunks_exact(2).filter(|p| p[0].is_nan() | p[1].is_nan()).count();
    }
    invalid
}
