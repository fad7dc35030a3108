//! The separable `N`-tap kernels — bilinear (2 × 2), Keys' bicubic (4 × 4), Lanczos-3
//! (6 × 6) — in portable code: the reference the AVX2 kernel ([`super::gather`]) matches
//! operation for operation, and the path for the pixels it declines.

use super::border::{border_index, fill_pixel};
use super::{channels, Image, Resample, Sample, POSITION_LIMIT};

/// The separable `N`-tap kernels: weights `weights(t)` of the taps at `⌊x⌋ − (N/2 − 1)`
/// onward, for `t = x − ⌊x⌋`.
#[inline(always)]
pub(super) fn taps<T: Sample, const C: usize, const N: usize>(
    src: &Image<'_, T>,
    map: &[f32],
    dst: &mut [T],
    how: &Resample,
    weights: impl Fn(f32) -> [f32; N],
) -> usize {
    let c = channels::<C>(src.channels);
    let (w, h) = (src.width, src.height);
    let back = (N / 2 - 1) as i64;
    let mut invalid = 0;
    for (p, o) in map.chunks_exact(2).zip(dst.chunks_exact_mut(c)) {
        let (x, y) = (p[0], p[1]);
        if !(x.is_finite() && y.is_finite()) {
            invalid += 1;
            fill_pixel(o, how.fill);
            continue;
        }
        let x = x.clamp(-POSITION_LIMIT, POSITION_LIMIT);
        let y = y.clamp(-POSITION_LIMIT, POSITION_LIMIT);
        let (fx, fy) = (x.floor(), y.floor());
        let wx = weights(x - fx);
        let wy = weights(y - fy);
        let x0 = fx as i64 - back;
        let y0 = fy as i64 - back;
        let inside = x0 >= 0 && y0 >= 0 && x0 + N as i64 <= w as i64 && y0 + N as i64 <= h as i64;
        if inside {
            let [s0, s1, s2] = src.strides;
            // SAFETY: the N × N taps lie inside the image (`inside`).
            let base = unsafe { src.ptr.offset(y0 as isize * s0 + x0 as isize * s1) };
            for (k, out) in o.iter_mut().enumerate() {
                let mut a = 0.0f32;
                for j in 0..N {
                    let mut r = 0.0f32;
                    for i in 0..N {
                        let off = j as isize * s0 + i as isize * s1 + k as isize * s2;
                        // SAFETY: as above.
                        r = wx[i].mul_add(unsafe { *base.offset(off) }.to_f32(), r);
                    }
                    a = wy[j].mul_add(r, a);
                }
                *out = T::from_f32(a);
            }
            continue;
        }
        edge_pixel(src, x0, y0, &wx, &wy, how, o);
    }
    invalid
}

/// A pixel whose `N` × `N` taps from `(x0, y0)` reach past the edge: each tap through the
/// border rule, in the same order of operations as inside.
#[inline(never)]
fn edge_pixel<T: Sample, const N: usize>(
    src: &Image<'_, T>,
    x0: i64,
    y0: i64,
    wx: &[f32; N],
    wy: &[f32; N],
    how: &Resample,
    o: &mut [T],
) {
    let xs: [Option<usize>; N] = std::array::from_fn(|i| border_index(x0 + i as i64, src.width, how.border));
    let ys: [Option<usize>; N] = std::array::from_fn(|j| border_index(y0 + j as i64, src.height, how.border));
    if xs.iter().all(Option::is_none) || ys.iter().all(Option::is_none) {
        fill_pixel(o, how.fill);
        return;
    }
    for (k, out) in o.iter_mut().enumerate() {
        let mut a = 0.0f32;
        for j in 0..N {
            let mut r = 0.0f32;
            for i in 0..N {
                let s = match (xs[i], ys[j]) {
                    // SAFETY: `border_index` returns indices inside the image.
                    (Some(sx), Some(sy)) => unsafe { src.at(sx, sy, k) },
                    _ => how.fill,
                };
                r = wx[i].mul_add(s, r);
            }
            a = wy[j].mul_add(r, a);
        }
        *out = T::from_f32(a);
    }
}
