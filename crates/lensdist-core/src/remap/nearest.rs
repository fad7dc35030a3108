//! The nearest-sample kernel: the sample at the position rounded half to even (OpenCV's
//! `cvRound`), through the border rule.

use super::border::{border_index, fill_pixel};
use super::{channels, Image, Resample, Sample, POSITION_LIMIT};

#[inline(always)]
pub(super) fn nearest<T: Sample, const C: usize>(
    src: &Image<'_, T>,
    map: &[f32],
    dst: &mut [T],
    how: &Resample,
) -> usize {
    let c = channels::<C>(src.channels);
    let (w, h) = (src.width, src.height);
    let mut invalid = 0;
    for (p, o) in map.chunks_exact(2).zip(dst.chunks_exact_mut(c)) {
        let (x, y) = (p[0], p[1]);
        if !(x.is_finite() && y.is_finite()) {
            invalid += 1;
            fill_pixel(o, how.fill);
            continue;
        }
        let ix = x.clamp(-POSITION_LIMIT, POSITION_LIMIT).round_ties_even() as i64;
        let iy = y.clamp(-POSITION_LIMIT, POSITION_LIMIT).round_ties_even() as i64;
        match (border_index(ix, w, how.border), border_index(iy, h, how.border)) {
            (Some(sx), Some(sy)) => {
                let [s0, s1, s2] = src.strides;
                for (k, s) in o.iter_mut().enumerate() {
                    // SAFETY: `border_index` returns indices inside the image.
                    *s = unsafe { *src.ptr.offset(sy as isize * s0 + sx as isize * s1 + k as isize * s2) };
                }
            }
            _ => fill_pixel(o, how.fill),
        }
    }
    invalid
}
