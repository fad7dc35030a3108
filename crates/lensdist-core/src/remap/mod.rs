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
//!
//! One file per kernel: `nearest.rs`; `taps.rs`, the separable N-tap kernel that bilinear,
//! bicubic and Lanczos-3 share, with their weights in `weights.rs`; `gather.rs`, the AVX2
//! form of `taps.rs` (picked by [`crate::simd::dispatch`]); `border.rs`, the border rules;
//! `image.rs`, the sample types and the strided source view. This file holds the entry
//! points and the per-chunk choice of kernel.

mod border;
#[cfg(target_arch = "x86_64")]
mod gather;
mod image;
mod nearest;
mod taps;
mod weights;

pub use border::Border;
pub use image::{Image, Sample, SampleKind};

use crate::affine::AffinePair;
use crate::maps::{map_rows, MapKind};
use crate::model::Model;
use crate::pool::with_threads;
use crate::simd::dispatch;
use nearest::nearest;
use rayon::prelude::*;
use taps::taps;
use weights::{keys, lanczos3};

/// Output pixels per parallel task (whole rows, at least one).
const CHUNK_PIXELS: usize = 16384;

/// Positions are clamped to ±this before their integer part is taken: far past any image
/// a sample is the border's either way, and the tap indices stay far from overflow.
const POSITION_LIMIT: f32 = 1.0e7;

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

/// The map a fused remap computes chunk by chunk: the model's map `kind` of every pixel of
/// a `width` × `height` output, between the coordinate changes `affine` (what
/// [`crate::maps::map_image`] would hold).
#[derive(Clone, Copy, Debug)]
pub struct MapSpec {
    pub kind: MapKind,
    pub affine: AffinePair,
    pub width: usize,
    pub height: usize,
}

/// [`remap`] with the map computed chunk by chunk: output pixel `(u, v)` reads `src` at
/// `map`'s position of `(u, v)`. Returns the number of pixels with no source position
/// (NaN in the map), which get the fill value.
pub fn remap_fused<M: Model, T: Sample>(
    m: &M,
    map: &MapSpec,
    src: &Image<'_, T>,
    dst: &mut [T],
    how: &Resample,
    threads: usize,
) -> usize {
    let MapSpec {
        kind,
        affine,
        width,
        height,
    } = map;
    let (width, height) = (*width, *height);
    let c = src.channels;
    check_sizes(dst.len(), c, width, height, "output");
    if width == 0 || height == 0 {
        return 0;
    }
    let rows = (CHUNK_PIXELS / width).max(1);
    let run = |buf: &mut Vec<f32>, i: usize, d: &mut [T]| {
        let n = d.len() / c;
        buf.resize(2 * n, 0.0);
        let invalid = map_rows(m, width, i * rows, kind, affine, buf);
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

dispatch! {
    /// One chunk: `map` holds its positions, `dst` its pixels. Returns its NaN positions.
    /// AVX-512 runs the AVX2 kernel (its gathers are written for eight lanes).
    fn resample_rows[T: Sample](src: &Image<'_, T>, map: &[f32], dst: &mut [T], how: &Resample) -> usize {
        // SAFETY: the wrapper enables AVX2 and FMA.
        avx2 => unsafe { gather::chunk(src, map, dst, how) },
        baseline => resample_rows_any(src, map, dst, how),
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

#[inline(always)]
fn channels<const C: usize>(src_channels: usize) -> usize {
    if C == 0 {
        src_channels
    } else {
        C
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
pub fn remap_fused_any<M: Model>(m: &M, map: &MapSpec, bufs: Buffers<'_>, how: &Resample, threads: usize) -> usize {
    match bufs {
        Buffers::U8(s, d) => remap_fused(m, map, &s, d, how, threads),
        Buffers::U16(s, d) => remap_fused(m, map, &s, d, how, threads),
        Buffers::F32(s, d) => remap_fused(m, map, &s, d, how, threads),
    }
}
