//! Resampling an image through a map of source positions (`out[v][u] = src(map[v][u])`),
//! OpenCV's `remap` at full precision: positions are used as the float32 the map holds (no
//! 1/32-pixel fixed-point table) and the kernels are
//!
//! * nearest — the sample at the position rounded half to even (OpenCV's `cvRound`);
//! * bilinear — 2 × 2 taps;
//! * bicubic — 4 × 4 taps of Keys' cubic convolution with parameter `a`: −0.5 is Keys'
//!   own choice, third-order accurate on smooth images; OpenCV's `INTER_CUBIC` uses −0.75;
//! * Lanczos-3 — 6 × 6 taps of `sinc(t) sinc(t / 3)`, the weights normalized to sum 1.
//!
//! A tap outside the source takes the border rule: `Constant` (the fill value, blended
//! like any sample, as OpenCV's `BORDER_CONSTANT`), `Replicate` (the nearest edge sample)
//! or `Reflect` (`fedcba|abcdef|fedcba`, OpenCV's `BORDER_REFLECT`). A NaN position gives
//! the fill value whatever the border. Integer outputs are rounded half up and saturated.
//!
//! Output rows go to threads in chunks; [`remap_fused`] computes each chunk's positions
//! through a model ([`crate::maps`]) right before resampling it, so no map of the whole
//! image is ever in memory.

use crate::batch::{simd, with_threads, Frame, Simd};
use crate::maps::{map_rows, MapKind};
use crate::model::Model;
use rayon::prelude::*;
use std::marker::PhantomData;

/// Output pixels per parallel task (whole rows, at least one).
const CHUNK_PIXELS: usize = 16384;

/// Positions are clamped to ±this before their integer part is taken: far past any image
/// a sample is the border's either way, and the tap indices stay far from overflow.
const POSITION_LIMIT: f32 = 1.0e7;

/// A sample type of an image.
pub trait Sample: Copy + Send + Sync + 'static {
    /// Which of the three sample types this is (the vector kernels' gathers differ).
    const KIND: SampleKind;
    fn to_f32(self) -> f32;
    /// The nearest representable value (rounded half up, saturated for integers).
    fn from_f32(v: f32) -> Self;
    /// An integer already rounded and clamped to the type's range (integers only).
    fn from_clamped(v: i32) -> Self;
}

/// The sample types of [`Sample`].
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum SampleKind {
    U8,
    U16,
    F32,
}

impl Sample for u8 {
    const KIND: SampleKind = SampleKind::U8;
    #[inline(always)]
    fn to_f32(self) -> f32 {
        self as f32
    }
    #[inline(always)]
    fn from_f32(v: f32) -> Self {
        // `as` saturates (and sends NaN to 0), so only the half-up offset is needed.
        (v + 0.5) as u8
    }
    #[inline(always)]
    fn from_clamped(v: i32) -> Self {
        v as u8
    }
}

impl Sample for u16 {
    const KIND: SampleKind = SampleKind::U16;
    #[inline(always)]
    fn to_f32(self) -> f32 {
        self as f32
    }
    #[inline(always)]
    fn from_f32(v: f32) -> Self {
        (v + 0.5) as u16
    }
    #[inline(always)]
    fn from_clamped(v: i32) -> Self {
        v as u16
    }
}

impl Sample for f32 {
    const KIND: SampleKind = SampleKind::F32;
    #[inline(always)]
    fn to_f32(self) -> f32 {
        self
    }
    #[inline(always)]
    fn from_f32(v: f32) -> Self {
        v
    }
    #[inline(always)]
    fn from_clamped(v: i32) -> Self {
        v as f32
    }
}

/// A read-only view of an image of `height` rows, `width` columns and `channels` samples
/// per pixel, at any element strides (NumPy's layout, strides in elements).
#[derive(Clone, Copy)]
pub struct Image<'a, T> {
    ptr: *const T,
    width: usize,
    height: usize,
    channels: usize,
    /// Row, column and channel strides in elements.
    strides: [isize; 3],
    _life: PhantomData<&'a [T]>,
}

// SAFETY: an `Image` is a shared borrow of `T`s; sharing it is sharing `&[T]`.
unsafe impl<T: Sync> Send for Image<'_, T> {}
// SAFETY: as above.
unsafe impl<T: Sync> Sync for Image<'_, T> {}

impl<'a, T: Sample> Image<'a, T> {
    /// A contiguous image: row-major, channels interleaved.
    pub fn new(data: &'a [T], width: usize, height: usize, channels: usize) -> Self {
        let n = width.checked_mul(height).and_then(|n| n.checked_mul(channels));
        assert_eq!(
            Some(data.len()),
            n,
            "image buffer holds {} samples, expected {width} × {height} × {channels}",
            data.len()
        );
        assert!(channels > 0, "an image has at least one channel");
        let strides = [(width * channels) as isize, channels as isize, 1];
        Image {
            ptr: data.as_ptr(),
            width,
            height,
            channels,
            strides,
            _life: PhantomData,
        }
    }

    /// A view at `ptr` with the given strides in elements.
    ///
    /// # Safety
    /// For every `y < height`, `x < width`, `c < channels`, `ptr + y·s0 + x·s1 + c·s2` must
    /// point to an initialized `T` that stays valid and unmodified for `'a`.
    pub unsafe fn from_raw(ptr: *const T, width: usize, height: usize, channels: usize, strides: [isize; 3]) -> Self {
        assert!(channels > 0, "an image has at least one channel");
        Image {
            ptr,
            width,
            height,
            channels,
            strides,
            _life: PhantomData,
        }
    }

    pub fn width(&self) -> usize {
        self.width
    }
    pub fn height(&self) -> usize {
        self.height
    }
    pub fn channels(&self) -> usize {
        self.channels
    }

    /// The sample at `(x, y, c)`; the caller keeps the indices in range.
    #[inline(always)]
    unsafe fn at(&self, x: usize, y: usize, c: usize) -> f32 {
        let s = &self.strides;
        let off = y as isize * s[0] + x as isize * s[1] + c as isize * s[2];
        // SAFETY: in range by the caller, valid by `from_raw`'s contract.
        unsafe { *self.ptr.offset(off) }.to_f32()
    }
}

/// The resampling kernel.
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum Interpolation {
    Nearest,
    Bilinear,
    /// Keys' cubic convolution with parameter `a` (−0.5 Keys, −0.75 OpenCV).
    Bicubic {
        a: f32,
    },
    Lanczos3,
}

/// What a tap outside the source reads.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Border {
    Constant,
    Replicate,
    Reflect,
}

/// How to resample: kernel, border rule and the fill value (for every channel).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Resample {
    pub interpolation: Interpolation,
    pub border: Border,
    pub fill: f32,
}

/// Resamples `src` through `map` (interleaved float32 `(x, y)`, `width` × `height`) into
/// `dst` (row-major, `src.channels()` interleaved samples per pixel) on `threads` threads
/// (0 = all cores). Returns the number of NaN positions (pixels set to the fill value).
pub fn remap<T: Sample>(
    src: &Image<'_, T>,
    map: &[f32],
    width: usize,
    height: usize,
    dst: &mut [T],
    how: &Resample,
    threads: usize,
) -> usize {
    let c = src.channels;
    check_sizes(map.len(), 2, width, height, "map");
    check_sizes(dst.len(), c, width, height, "output");
    if width == 0 || height == 0 {
        return 0;
    }
    let rows = (CHUNK_PIXELS / width).max(1);
    let run = |i: usize, d: &mut [T]| {
        let first = i * rows;
        let n = d.len() / c;
        resample_rows(src, &map[2 * first * width..2 * (first * width + n)], d, how)
    };
    if threads == 1 || height <= rows {
        return dst
            .chunks_mut(c * width * rows)
            .enumerate()
            .map(|(i, d)| run(i, d))
            .sum();
    }
    with_threads(threads, || {
        dst.par_chunks_mut(c * width * rows)
            .enumerate()
            .map(|(i, d)| run(i, d))
            .sum()
    })
}

/// [`remap`] with the map computed chunk by chunk: output pixel `(u, v)` reads `src` at the
/// model's map of `(u, v)` between the coordinate changes of `frame` (what
/// [`crate::maps::map_image`] would hold there). Returns the number of pixels with no
/// source position (NaN in the map), which get the fill value.
#[allow(clippy::too_many_arguments)]
pub fn remap_fused<M: Model, T: Sample>(
    m: &M,
    kind: &MapKind,
    frame: &Frame,
    src: &Image<'_, T>,
    width: usize,
    height: usize,
    dst: &mut [T],
    how: &Resample,
    threads: usize,
) -> usize {
    let c = src.channels;
    check_sizes(dst.len(), c, width, height, "output");
    if width == 0 || height == 0 {
        return 0;
    }
    let rows = (CHUNK_PIXELS / width).max(1);
    let run = |buf: &mut Vec<f32>, i: usize, d: &mut [T]| {
        let n = d.len() / c;
        buf.resize(2 * n, 0.0);
        let invalid = map_rows(m, width, i * rows, kind, frame, buf);
        resample_rows(src, buf, d, how);
        invalid
    };
    if threads == 1 || height <= rows {
        let mut buf = Vec::new();
        return dst
            .chunks_mut(c * width * rows)
            .enumerate()
            .map(|(i, d)| run(&mut buf, i, d))
            .sum();
    }
    with_threads(threads, || {
        dst.par_chunks_mut(c * width * rows)
            .enumerate()
            .map_init(Vec::new, |buf, (i, d)| run(buf, i, d))
            .sum()
    })
}

fn check_sizes(len: usize, per_pixel: usize, width: usize, height: usize, what: &str) {
    let n = width.checked_mul(height).and_then(|n| n.checked_mul(per_pixel));
    assert_eq!(
        Some(len),
        n,
        "{what} buffer holds {len} values, expected {width} × {height} × {per_pixel}"
    );
}

/// One chunk: `map` holds its positions, `dst` its pixels. Returns its NaN positions.
fn resample_rows<T: Sample>(src: &Image<'_, T>, map: &[f32], dst: &mut [T], how: &Resample) -> usize {
    match simd() {
        // SAFETY: `simd` names a level only where the CPU has its features.
        #[cfg(target_arch = "x86_64")]
        Simd::Avx512 | Simd::Avx2 => unsafe { resample_rows_avx2(src, map, dst, how) },
        _ => resample_rows_any(src, map, dst, how),
    }
}

/// The same code compiled with AVX2 and FMA, which also gives the rounding instructions
/// (SSE4.1) that `floor` and `round_ties_even` need to avoid a library call per pixel.
#[cfg(target_arch = "x86_64")]
#[target_feature(enable = "avx2,fma")]
unsafe fn resample_rows_avx2<T: Sample>(src: &Image<'_, T>, map: &[f32], dst: &mut [T], how: &Resample) -> usize {
    let taps = match how.interpolation {
        Interpolation::Nearest => 0,
        Interpolation::Bilinear => 2,
        Interpolation::Bicubic { .. } => 4,
        Interpolation::Lanczos3 => 6,
    };
    if taps == 0 || !(1..=4).contains(&src.channels) || !lanes::fits(src) {
        return resample_rows_any(src, map, dst, how);
    }
    // SAFETY (each arm): AVX2 and FMA are enabled here; `fits` checked the layout.
    // The kernel and channel count are chosen once per chunk, not per block.
    unsafe {
        match (src.channels, taps) {
            (1, 2) => lanes::rows::<T, 1, 2>(src, map, dst, how),
            (2, 2) => lanes::rows::<T, 2, 2>(src, map, dst, how),
            (3, 2) => lanes::rows::<T, 3, 2>(src, map, dst, how),
            (4, 2) => lanes::rows::<T, 4, 2>(src, map, dst, how),
            (1, 4) => lanes::rows::<T, 1, 4>(src, map, dst, how),
            (2, 4) => lanes::rows::<T, 2, 4>(src, map, dst, how),
            (3, 4) => lanes::rows::<T, 3, 4>(src, map, dst, how),
            (4, 4) => lanes::rows::<T, 4, 4>(src, map, dst, how),
            (1, _) => lanes::rows::<T, 1, 6>(src, map, dst, how),
            (2, _) => lanes::rows::<T, 2, 6>(src, map, dst, how),
            (3, _) => lanes::rows::<T, 3, 6>(src, map, dst, how),
            _ => lanes::rows::<T, 4, 6>(src, map, dst, how),
        }
    }
}

/// Eight output pixels at a time with AVX2: positions, weights and accumulation in
/// vector registers, the taps read by gathers. A block goes to the scalar code (edges,
/// replicated or reflected borders) unless each of its pixels has all its taps inside the
/// image or — with a constant border — none of them (or no finite position), which give
/// the fill value. For images stored row-major with interleaved channels; computes exactly
/// what the scalar kernels compute, operation for operation.
///
/// No closures in here: a closure does not inherit its function's `#[target_feature]`s,
/// and where LLVM does not inline it (it did not in the Python extension's build) every
/// intrinsic inside becomes a function call — measured 2.6× slower.
#[cfg(target_arch = "x86_64")]
mod lanes {
    use super::{
        lanczos3, resample_rows_any, Border, Image, Interpolation, Resample, Sample, SampleKind, POSITION_LIMIT,
    };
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
                    0, 4, 8, 1, 5, 9, 2, 6, 10, 3, 7, 11, -1, -1, -1, -1, 0, 4, 8, 1, 5, 9, 2, 6, 10, 3, 7, 11, -1, -1,
                    -1, -1,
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
}

#[inline(always)]
fn resample_rows_any<T: Sample>(src: &Image<'_, T>, map: &[f32], dst: &mut [T], how: &Resample) -> usize {
    match src.channels {
        1 => by_kernel::<T, 1>(src, map, dst, how),
        2 => by_kernel::<T, 2>(src, map, dst, how),
        3 => by_kernel::<T, 3>(src, map, dst, how),
        4 => by_kernel::<T, 4>(src, map, dst, how),
        _ => by_kernel::<T, 0>(src, map, dst, how),
    }
}

/// `C` is the channel count when it is 1 to 4 (unrolled loops) and 0 for any other.
#[inline(always)]
fn by_kernel<T: Sample, const C: usize>(src: &Image<'_, T>, map: &[f32], dst: &mut [T], how: &Resample) -> usize {
    match how.interpolation {
        Interpolation::Nearest => nearest::<T, C>(src, map, dst, how),
        Interpolation::Bilinear => taps::<T, C, 2>(src, map, dst, how, |t| [1.0 - t, t]),
        Interpolation::Bicubic { a } => taps::<T, C, 4>(src, map, dst, how, |t| keys(t, a)),
        Interpolation::Lanczos3 => taps::<T, C, 6>(src, map, dst, how, lanczos3),
    }
}

/// Keys' cubic weights of the taps at −1, 0, 1, 2 from the integer part, for fraction `t`.
#[inline(always)]
fn keys(t: f32, a: f32) -> [f32; 4] {
    // Fused multiply-adds in the order of the vector kernel, so both give the same bits.
    let near = |d: f32| ((a + 2.0).mul_add(d, -(a + 3.0)) * d).mul_add(d, 1.0);
    let far = |d: f32| a.mul_add(d, -(5.0 * a)).mul_add(d, 8.0 * a).mul_add(d, -(4.0 * a));
    let w0 = far(t + 1.0);
    let w1 = near(t);
    let w2 = near(1.0 - t);
    [w0, w1, w2, 1.0 - w0 - w1 - w2]
}

/// Lanczos-3 weights of the taps at −2 … 3 from the integer part, for fraction `t`,
/// normalized to sum 1. With d = i − 2 − t, sin(πd) = ∓ sin(πt) and sin(πd/3) comes from
/// one sine and cosine of πt/3 by the angle-sum rule: three transcendentals per axis.
#[inline(always)]
fn lanczos3(t: f32) -> [f32; 6] {
    if t == 0.0 {
        return [0.0, 0.0, 1.0, 0.0, 0.0, 0.0];
    }
    use std::f32::consts::PI;
    // sin and cos of π(i − 2)/3 for i = 0 … 5.
    const S: [f32; 6] = [-0.866_025_4, -0.866_025_4, 0.0, 0.866_025_4, 0.866_025_4, 0.0];
    const K: [f32; 6] = [-0.5, 0.5, 1.0, 0.5, -0.5, -1.0];
    let spt = (PI * t).sin();
    let (sb, cb) = (PI * t / 3.0).sin_cos();
    let mut w = [0.0f32; 6];
    let mut sum = 0.0;
    for i in 0..6 {
        let d = i as f32 - 2.0 - t;
        // sin(π(i − 2) − πt) = −(−1)^i sin(πt)
        let s1 = if i % 2 == 0 { -spt } else { spt };
        let s3 = S[i] * cb - K[i] * sb;
        w[i] = 3.0 * s1 * s3 / (PI * PI * d * d);
        sum += w[i];
    }
    for v in &mut w {
        *v /= sum;
    }
    w
}

/// The source index of tap `i` (any integer) under `border`, `None` for the fill value.
#[inline(always)]
fn border_index(i: i64, n: usize, border: Border) -> Option<usize> {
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
fn fill_pixel<T: Sample>(o: &mut [T], fill: f32) {
    let v = T::from_f32(fill);
    for s in o {
        *s = v;
    }
}

#[inline(always)]
fn channels<const C: usize>(src_channels: usize) -> usize {
    if C == 0 {
        src_channels
    } else {
        C
    }
}

#[inline(always)]
fn nearest<T: Sample, const C: usize>(src: &Image<'_, T>, map: &[f32], dst: &mut [T], how: &Resample) -> usize {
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

/// The separable `N`-tap kernels: weights `weights(t)` of the taps at `⌊x⌋ − (N/2 − 1)`
/// onward, for `t = x − ⌊x⌋`.
#[inline(always)]
fn taps<T: Sample, const C: usize, const N: usize>(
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
#[allow(clippy::too_many_arguments)]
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

/// A source image and its output buffer of one sample type: how [`remap_fused`] crosses
/// the object-safe [`crate::DynModel`].
pub enum Buffers<'a> {
    U8(Image<'a, u8>, &'a mut [u8]),
    U16(Image<'a, u16>, &'a mut [u16]),
    F32(Image<'a, f32>, &'a mut [f32]),
}

/// [`remap_fused`] for whichever sample type `bufs` holds.
#[allow(clippy::too_many_arguments)]
pub fn remap_fused_any<M: Model>(
    m: &M,
    kind: &MapKind,
    frame: &Frame,
    bufs: Buffers<'_>,
    width: usize,
    height: usize,
    how: &Resample,
    threads: usize,
) -> usize {
    match bufs {
        Buffers::U8(s, d) => remap_fused(m, kind, frame, &s, width, height, d, how, threads),
        Buffers::U16(s, d) => remap_fused(m, kind, frame, &s, width, height, d, how, threads),
        Buffers::F32(s, d) => remap_fused(m, kind, frame, &s, width, height, d, how, threads),
    }
}
