//! What a tap outside the source reads: the [`Border`] rules and the fill value.

use super::Sample;

/// What a tap outside the source reads.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Border {
    Constant,
    Replicate,
    Reflect,
}

/// The source index of tap `i` (any integer) under `border`, `None` for the fill value.
#[inline(always)]
pub(super) fn border_index(i: i64, n: usize, border: Border) -> Option<usize> {
    let n = n as i64;
    if (0..n).contains(&i) {
        return Some(i as usize);
    }
    match border {
        Border::Constant => None,
        Border::Replicate => Some(i.clamp(0, n - 1) as usize),
        Border::Reflect => {
            let m = i.rem_euclid(2 * n);
            Some(if m >= n { 2 * n - 1 - m } else { m } as usize)
        }
    }
}

/// Writes the fill value to every channel of one pixel.
#[inline(always)]
pub(super) fn fill_pixel<T: Sample>(o: &mut [T], fill: f32) {
    let v = T::from_f32(fill);
    for s in o {
        *s = v;
    }
}
