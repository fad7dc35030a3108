//! Eight output pixels at a time with AVX2: positions, weights and accumulation in
//! vector registers, the taps read by gathers. A block goes to the scalar code (edges,
//! replicated or reflected borders) unless each of its pixels has all its taps inside the
//! image or — with a constant border — none of them (or no finite position), which give
//! the fill value. For images stored row-major with interleaved channels; computes exactly
//! what the scalar kernels compute, operation for operation.
//!
//! No closures in here: a closure does not inherit its function's `#[target_feature]`s,
//! and where LLVM does not inline it (it did not in the Python extension's build) every
//! intrinsic inside becomes a function call — measured 2.6× slower.

use super::weights::lanczos3;
use super::{resample_rows_any, Border, Image, Interpolation, Resample, Sample, SampleKind, POSITION_LIMIT};
use std::arch::x86_64::*;

pub const LANES: usize = 8;

/// Whether `src` is laid out for the gathers: channels interleaved (stride 1), pixels
/// `channels` apart, rows at least a row apart, every offset an i32, at least two rows.
pub fn fits<T: Sample>(src: &Image<'_, T>) -> bool {
    let [s0, s1, s2] = src.strides;
    let c = src.channels as isize;
    let (w, h) = (src.width as isize, src.height as isize);
    // One channel: its stride is never used (NumPy gives a new axis stride 0).
    (s2 == 1 || c == 1)
        && s1 == c
        && s0 >= w * c
        && h >= 3
        && w >= 2
        && h.checked_mul(s0).is_some_and(|n| n < i32::MAX as isize / 2)
}

/// One chunk with the `N`-tap kernel on `C` channels: blocks of eight, the scalar code
/// for the blocks [`block`] declines and for the last few pixels. Returns the number of
/// positions that are not finite.
///
/// # Safety
/// AVX2 and FMA must be available and `fits(src)` must hold.
#[target_feature(enable = "avx2,fma")]
pub unsafe fn rows<T: Sample, const C: usize, const N: usize>(
    src: &Image<'_, T>,
    map: &[f32],
    dst: &mut [T],
    how: &Resample,
) -> usize {
    let mut invalid = 0;
    for (m, d) in map.chunks(2 * LANES).zip(dst.chunks_mut(LANES * C)) {
        // SAFETY: the caller's contract; `m` and `d` are whole blocks when full.
        let done = if m.len() == 2 * LANES {
            unsafe { block::<T, C, N>(src, m, d, how) }
        } else {
            None
        };
        invalid += match done {
            Some(n) => n as usize,
            None => resample_rows_any(src, m, d, how),
        };
    }
    invalid
}

/// The `N`-tap kernel on eight pixels: the number of them without a finite position,
/// or `None` (nothing written) where the scalar code must take the block.
///
/// # Safety
/// AVX2 and FMA must be available, `fits(src)` must hold, `map` holds 16 values and
/// `dst` `8·C`.
#[target_feature(enable = "avx2,fma")]
unsafe fn block<T: Sample, const C: usize, const N: usize>(
    src: &Image<'_, T>,
    map: &[f32],
    dst: &mut [T],
    how: &Resample,
) -> Option<u32> {
    debug_assert!(map.len() == 2 * LANES && dst.len() == LANES * C);
    let back = (N / 2 - 1) as f32;
    let size = std::mem::size_of::<T>();
    // One row's N·C taps are contiguous: `words` 32-bit words of them, read as pairs
    // (64-bit gathers: half the loads of 32-bit ones) once there are two or more.
    let words = (N * C * size).div_ceil(4);
    // 8- and 16-bit rows end mid-word: their last gather reads up to 7 bytes past the
    // last tap, so the inside test keeps one row under it. Float rows end on a pair.
    let slack = if T::KIND == SampleKind::F32 { 0.0 } else { 1.0 };
    // SAFETY (whole body): loads stay inside `map` and stores inside `dst` (lengths
    // above); gathers read the taps of pixels that the inside test keeps within the
    // image (the others read at offset 0), plus at most 7 bytes, which stay inside the
    // row below (a row holds at least the N·C ≥ 5 tap bytes that make a pair read).
    unsafe {
        let m0 = _mm256_loadu_ps(map.as_ptr());
        let m1 = _mm256_loadu_ps(map.as_ptr().add(LANES));
        let (x, y) = deinterleave(m0, m1);
        // Not finite: |v| < ∞ is false for ±∞ and (unordered) NaN.
        let abs = _mm256_castsi256_ps(_mm256_set1_epi32(0x7FFF_FFFF));
        let inf = _mm256_set1_ps(f32::INFINITY);
        let finite = _mm256_and_ps(
            _mm256_cmp_ps::<_CMP_LT_OQ>(_mm256_and_ps(x, abs), inf),
            _mm256_cmp_ps::<_CMP_LT_OQ>(_mm256_and_ps(y, abs), inf),
        );
        let lim = _mm256_set1_ps(POSITION_LIMIT);
        // max(NaN, −lim) is −lim: a NaN lane lands far outside, a finite one stays.
        let x = _mm256_min_ps(_mm256_max_ps(x, _mm256_sub_ps(_mm256_setzero_ps(), lim)), lim);
        let y = _mm256_min_ps(_mm256_max_ps(y, _mm256_sub_ps(_mm256_setzero_ps(), lim)), lim);
        let fx = _mm256_floor_ps(x);
        let fy = _mm256_floor_ps(y);
        let (w, h) = (src.width as f32, src.height as f32);
        // Inside: first tap ≥ 0, last tap ≤ w − 1 (≤ h − 1 − slack for y).
        let n = N as f32;
        let inside = _mm256_and_ps(
            finite,
            _mm256_and_ps(
                within(fx, back, w - (n - back)),
                within(fy, back, h - (n - back) - slack),
            ),
        );
        // Out: no finite position, or (constant border) no tap in a column or row of
        // the image — the scalar code's fill-value cases.
        let out = if how.border == Border::Constant {
            let some = _mm256_and_ps(
                within(fx, back + 1.0 - n, w - 1.0 + back),
                within(fy, back + 1.0 - n, h - 1.0 + back),
            );
            _mm256_andnot_ps(_mm256_and_ps(finite, some), _mm256_castsi256_ps(_mm256_set1_epi32(-1)))
        } else {
            _mm256_andnot_ps(finite, _mm256_castsi256_ps(_mm256_set1_epi32(-1)))
        };
        let out_bits = _mm256_movemask_ps(out);
        if (_mm256_movemask_ps(inside) | out_bits) != 0xFF {
            return None;
        }
        let not_finite = (!_mm256_movemask_ps(finite) & 0xFF).count_ones();
        let fill = T::from_f32(how.fill).to_f32();
        if out_bits == 0xFF {
            let v = T::from_f32(fill);
            for s in dst.iter_mut() {
                *s = v;
            }
            return Some(not_finite);
        }
        let tx = _mm256_sub_ps(x, fx);
        let ty = _mm256_sub_ps(y, fy);
        let wx = weights::<N>(tx, how.interpolation);
        let wy = weights::<N>(ty, how.interpolation);
        let s0 = src.strides[0] as i32;
        let ix = _mm256_sub_epi32(_mm256_cvttps_epi32(fx), _mm256_set1_epi32(back as i32));
        let iy = _mm256_sub_epi32(_mm256_cvttps_epi32(fy), _mm256_set1_epi32(back as i32));
        let base = _mm256_add_epi32(
            _mm256_mullo_epi32(iy, _mm256_set1_epi32(s0)),
            _mm256_mullo_epi32(ix, _mm256_set1_epi32(C as i32)),
        );
        // Out pixels read the image's first taps (their result is replaced by `fill`).
        let base = _mm256_andnot_si256(_mm256_castps_si256(out), base);
        // Per channel, the same operations in the same order as the scalar kernel.
        let mut acc = [_mm256_setzero_ps(); C];
        for j in 0..N {
            let row = _mm256_add_epi32(base, _mm256_set1_epi32(j as i32 * s0));
            // Word q of every pixel's row of taps (offsets are in samples).
            let mut word = [_mm256_setzero_si256(); 24];
            if words == 1 {
                word[0] = gather32::<T>(src.ptr, row);
            } else {
                for p in 0..words.div_ceil(2) {
                    let off = _mm256_add_epi32(row, _mm256_set1_epi32((8 * p / size) as i32));
                    let lo = gather64::<T>(src.ptr, _mm256_castsi256_si128(off));
                    let hi = gather64::<T>(src.ptr, _mm256_extracti128_si256::<1>(off));
                    let (even, odd) = deinterleave(_mm256_castsi256_ps(lo), _mm256_castsi256_ps(hi));
                    word[2 * p] = _mm256_castps_si256(even);
                    word[2 * p + 1] = _mm256_castps_si256(odd);
                }
            }
            let mut r = [_mm256_setzero_ps(); C];
            for i in 0..N {
                for k in 0..C {
                    let b = i * C + k;
                    let v = match T::KIND {
                        SampleKind::F32 => _mm256_castsi256_ps(word[b]),
                        // Take each sample out of its word by shift and mask.
                        SampleKind::U8 | SampleKind::U16 => {
                            let (per, bits, mask) = if T::KIND == SampleKind::U8 {
                                (4, 8, 0xFF)
                            } else {
                                (2, 16, 0xFFFF)
                            };
                            let sh = _mm_cvtsi32_si128(((b % per) * bits) as i32);
                            let v = _mm256_and_si256(_mm256_srl_epi32(word[b / per], sh), _mm256_set1_epi32(mask));
                            _mm256_cvtepi32_ps(v)
                        }
                    };
                    r[k] = _mm256_fmadd_ps(wx[i], v, r[k]);
                }
            }
            for k in 0..C {
                acc[k] = _mm256_fmadd_ps(wy[j], r[k], acc[k]);
            }
        }
        // `fill` is a value of the type, so rounding it below gives it back.
        if out_bits != 0 {
            for a in &mut acc {
                *a = _mm256_blendv_ps(*a, _mm256_set1_ps(fill), out);
            }
        }
        store::<T, C>(&acc, dst);
        Some(not_finite)
    }
}

/// (a0 b0 a1 b1 … a3 b3 | a4 b4 … a7 b7) and the next eight pairs → (a0 … a7), (b0 … b7).
#[inline(always)]
unsafe fn deinterleave(m0: __m256, m1: __m256) -> (__m256, __m256) {
    // SAFETY: register shuffles.
    unsafe {
        // a0 a1 a4 a5 | a2 a3 a6 a7, then the middle 64-bit halves swapped.
        let even = _mm256_shuffle_ps::<0b10_00_10_00>(m0, m1);
        let odd = _mm256_shuffle_ps::<0b11_01_11_01>(m0, m1);
        let even = _mm256_castpd_ps(_mm256_permute4x64_pd::<0b11_01_10_00>(_mm256_castps_pd(even)));
        let odd = _mm256_castpd_ps(_mm256_permute4x64_pd::<0b11_01_10_00>(_mm256_castps_pd(odd)));
        (even, odd)
    }
}

/// Lanes of `f` in `[lo, hi]` (all bits set), NaN lanes not.
#[inline(always)]
unsafe fn within(f: __m256, lo: f32, hi: f32) -> __m256 {
    // SAFETY: register arithmetic.
    unsafe {
        _mm256_and_ps(
            _mm256_cmp_ps::<_CMP_GE_OQ>(f, _mm256_set1_ps(lo)),
            _mm256_cmp_ps::<_CMP_LE_OQ>(f, _mm256_set1_ps(hi)),
        )
    }
}

/// The 32-bit words at `off` samples from `ptr`, one per lane.
#[inline(always)]
unsafe fn gather32<T: Sample>(ptr: *const T, off: __m256i) -> __m256i {
    // SAFETY: the caller keeps every word readable.
    unsafe {
        match T::KIND {
            SampleKind::U8 => _mm256_i32gather_epi32::<1>(ptr as *const i32, off),
            SampleKind::U16 => _mm256_i32gather_epi32::<2>(ptr as *const i32, off),
            SampleKind::F32 => _mm256_i32gather_epi32::<4>(ptr as *const i32, off),
        }
    }
}

/// The 64-bit words at four offsets of `off` samples from `ptr`.
#[inline(always)]
unsafe fn gather64<T: Sample>(ptr: *const T, off: __m128i) -> __m256i {
    // SAFETY: the caller keeps every word readable.
    unsafe {
        match T::KIND {
            SampleKind::U8 => _mm256_i32gather_epi64::<1>(ptr as *const i64, off),
            SampleKind::U16 => _mm256_i32gather_epi64::<2>(ptr as *const i64, off),
            SampleKind::F32 => _mm256_i32gather_epi64::<4>(ptr as *const i64, off),
        }
    }
}

/// Writes the eight pixels of `acc` (channel k of pixel p in lane p of `acc[k]`),
/// rounded as `Sample::from_f32` rounds.
#[inline(always)]
unsafe fn store<T: Sample, const C: usize>(acc: &[__m256; C], dst: &mut [T]) {
    // SAFETY: register arithmetic; stores inside `dst`, which holds 8·C samples.
    unsafe {
        if T::KIND == SampleKind::F32 {
            let mut out = [[0.0f32; LANES]; C];
            for k in 0..C {
                _mm256_storeu_ps(out[k].as_mut_ptr(), acc[k]);
            }
            for p in 0..LANES {
                for k in 0..C {
                    *dst.get_unchecked_mut(p * C + k) = T::from_f32(out[k][p]);
                }
            }
            return;
        }
        // `from_f32` lane-wise: half up, truncate, clamp (the sums are far inside
        // the i32 range: at most 1.6 times the largest sample).
        let top = if T::KIND == SampleKind::U8 { 255 } else { 65535 };
        let mut q = [_mm256_setzero_si256(); C];
        for k in 0..C {
            let v = _mm256_cvttps_epi32(_mm256_add_ps(acc[k], _mm256_set1_ps(0.5)));
            q[k] = _mm256_min_epi32(_mm256_max_epi32(v, _mm256_setzero_si256()), _mm256_set1_epi32(top));
        }
        if T::KIND == SampleKind::U8 && C == 3 {
            // Bytes c0 p0‥3, c1 p0‥3, c2 p0‥3, 0 ×4 per 128-bit half (the packs do not
            // saturate: the values are in 0‥255), then interleaved to p0 c0 c1 c2 p1 ….
            let c01 = _mm256_packus_epi32(q[0], q[1]);
            let c2 = _mm256_packus_epi32(q[2], _mm256_setzero_si256());
            let planar = _mm256_packus_epi16(c01, c2);
            let order = _mm256_setr_epi8(
                0, 4, 8, 1, 5, 9, 2, 6, 10, 3, 7, 11, -1, -1, -1, -1, 0, 4, 8, 1, 5, 9, 2, 6, 10, 3, 7, 11, -1, -1, -1,
                -1,
            );
            let px = _mm256_shuffle_epi8(planar, order);
            let p = dst.as_mut_ptr() as *mut u8;
            // Pixels 0‥3 (12 bytes and 4 that pixel 4 overwrites), then 4‥7 as 8 + 4.
            _mm_storeu_si128(p as *mut __m128i, _mm256_castsi256_si128(px));
            let hi = _mm256_extracti128_si256::<1>(px);
            _mm_storel_epi64(p.add(12) as *mut __m128i, hi);
            _mm_storeu_si32(p.add(20), _mm_srli_si128::<8>(hi));
            return;
        }
        let mut out = [[0i32; LANES]; C];
        for k in 0..C {
            _mm256_storeu_si256(out[k].as_mut_ptr() as *mut __m256i, q[k]);
        }
        for p in 0..LANES {
            for k in 0..C {
                *dst.get_unchecked_mut(p * C + k) = T::from_clamped(out[k][p]);
            }
        }
    }
}

/// Keys' weight of a tap at distance `d` < 1, `((a + 2) d − (a + 3)) d² + 1`.
#[inline(always)]
unsafe fn keys_near(a2: __m256, a3: __m256, d: __m256) -> __m256 {
    // SAFETY: register arithmetic.
    unsafe { _mm256_fmadd_ps(_mm256_mul_ps(_mm256_fmsub_ps(a2, d, a3), d), d, _mm256_set1_ps(1.0)) }
}

/// The kernel's `N` weights of eight fractions `t`.
#[inline(always)]
unsafe fn weights<const N: usize>(t: __m256, kernel: Interpolation) -> [__m256; N] {
    // SAFETY: register arithmetic and a store to a local array.
    unsafe {
        let one = _mm256_set1_ps(1.0);
        let mut w = [_mm256_setzero_ps(); N];
        match kernel {
            Interpolation::Bicubic { a } if N == 4 => {
                // The same polynomials as `keys`, lane-wise.
                let a = _mm256_set1_ps(a);
                let a2 = _mm256_add_ps(a, _mm256_set1_ps(2.0));
                let a3 = _mm256_add_ps(a, _mm256_set1_ps(3.0));
                let d = _mm256_add_ps(t, one);
                let p = _mm256_fmsub_ps(a, d, _mm256_mul_ps(_mm256_set1_ps(5.0), a));
                let p = _mm256_fmadd_ps(p, d, _mm256_mul_ps(_mm256_set1_ps(8.0), a));
                w[0] = _mm256_fmsub_ps(p, d, _mm256_mul_ps(_mm256_set1_ps(4.0), a));
                w[1] = keys_near(a2, a3, t);
                w[2] = keys_near(a2, a3, _mm256_sub_ps(one, t));
                w[3] = _mm256_sub_ps(_mm256_sub_ps(_mm256_sub_ps(one, w[0]), w[1]), w[2]);
            }
            Interpolation::Lanczos3 if N == 6 => {
                let mut ts = [0.0f32; LANES];
                _mm256_storeu_ps(ts.as_mut_ptr(), t);
                let mut ws = [[0.0f32; LANES]; N];
                for (p, &tp) in ts.iter().enumerate() {
                    for (i, v) in lanczos3(tp).into_iter().enumerate() {
                        ws[i][p] = v;
                    }
                }
                for i in 0..N {
                    w[i] = _mm256_loadu_ps(ws[i].as_ptr());
                }
            }
            _ => {
                w[0] = _mm256_sub_ps(one, t);
                w[1] = t;
            }
        }
        w
    }
}

/// One chunk through [`rows`] with the kernel and channel count picked once (not per
/// block), or through the portable code where the gathers do not apply. Inlined into the
/// AVX2 wrapper of `super::resample_rows`, so the portable code is compiled with AVX2 and
/// FMA too, which give it the rounding instructions (SSE4.1) that `floor` and
/// `round_ties_even` need to avoid a library call per pixel.
///
/// # Safety
/// AVX2 and FMA must be available.
#[inline(always)]
pub unsafe fn chunk<T: Sample>(src: &Image<'_, T>, map: &[f32], dst: &mut [T], how: &Resample) -> usize {
    let taps = match how.interpolation {
        Interpolation::Nearest => 0,
        Interpolation::Bilinear => 2,
        Interpolation::Bicubic { .. } => 4,
        Interpolation::Lanczos3 => 6,
    };
    if taps == 0 || !(1..=4).contains(&src.channels) || !fits(src) {
        return resample_rows_any(src, map, dst, how);
    }
    // SAFETY (each arm): AVX2 and FMA are available (the caller's contract); `fits` checked the layout.
    // The kernel and channel count are chosen once per chunk, not per block.
    unsafe {
        match (src.channels, taps) {
            (1, 2) => rows::<T, 1, 2>(src, map, dst, how),
            (2, 2) => rows::<T, 2, 2>(src, map, dst, how),
            (3, 2) => rows::<T, 3, 2>(src, map, dst, how),
            (4, 2) => rows::<T, 4, 2>(src, map, dst, how),
            (1, 4) => rows::<T, 1, 4>(src, map, dst, how),
            (2, 4) => rows::<T, 2, 4>(src, map, dst, how),
            (3, 4) => rows::<T, 3, 4>(src, map, dst, how),
            (4, 4) => rows::<T, 4, 4>(src, map, dst, how),
            (1, _) => rows::<T, 1, 6>(src, map, dst, how),
            (2, _) => rows::<T, 2, 6>(src, map, dst, how),
            (3, _) => rows::<T, 3, 6>(src, map, dst, how),
            _ => rows::<T, 4, 6>(src, map, dst, how),
        }
    }
}
