//! Batch kernels over flat `[x0, y0, x1, y1, …]` buffers, split across a rayon pool.

use crate::affine::AffinePair;
use crate::invert::{invert_lanes, BlockInfo, InverseOptions, PointInfo};
use crate::model::{lift, param_jacobian_into, param_passes, Model, BLOCK, WIDE_BLOCK};
use crate::scalar::{Dual, Lanes};
use crate::simd::{dispatch, store_pairs};
#[cfg(target_arch = "x86_64")]
use crate::simd::{store_pairs_avx2, store_pairs_avx512};
use rayon::prelude::*;

// Kept here for one release (issue #22): their homes are `pool`, `affine` and `simd`.
// (Rust's `Frame` is renamed `affine::AffinePair`, with no alias: Python's `Frame` is an
// image frame.)
pub use crate::affine::Affine;
pub use crate::pool::{with_threads, MAX_THREADS};
pub use crate::simd::{simd, simd_cap, Simd, SIMD_NAMES};

/// Points per parallel task: large enough to amortize scheduling (~µs), small enough to
/// balance points of unequal cost (Newton near the fold iterates longer).
const CHUNK_POINTS: usize = 8192;

/// Whether a batch of `n` points is worth handing to a thread pool: one chunk runs on the
/// caller's thread, which saves the pool's wake-up (~µs) on small calls.
#[inline]
fn parallel(threads: usize, n: usize) -> bool {
    threads != 1 && n > CHUNK_POINTS
}

fn check_len(pts: &[f64], out: &[f64], per_point: usize) -> usize {
    assert!(pts.len().is_multiple_of(2), "point buffer length {} is odd", pts.len());
    let n = pts.len() / 2;
    assert_eq!(
        out.len(),
        n * per_point,
        "output buffer holds {} values, expected {}",
        out.len(),
        n * per_point
    );
    n
}

/// The direct map of every point.
pub fn direct<M: Model>(m: &M, pts: &[f64], out: &mut [f64], threads: usize) {
    direct_in(m, pts, out, &AffinePair::default(), threads)
}

/// The direct map of every point, between the coordinate changes of `affine`; NaN past
/// [`Model::domain_end`].
pub fn direct_in<M: Model>(m: &M, pts: &[f64], out: &mut [f64], affine: &AffinePair, threads: usize) {
    let n = check_len(pts, out, 2);
    let run = |src: &[f64], dst: &mut [f64]| direct_dispatch(m, src, dst, affine);
    if !parallel(threads, n) {
        return run(pts, out);
    }
    with_threads(threads, || {
        pts.par_chunks(2 * CHUNK_POINTS)
            .zip(out.par_chunks_mut(2 * CHUNK_POINTS))
            .for_each(|(s, d)| run(s, d))
    })
}

/// An overflow or a pole gives no point, like a NaN: one marker for "none".
#[inline(always)]
fn none_if_infinite(v: [f64; 2]) -> [f64; 2] {
    if v[0].is_finite() && v[1].is_finite() {
        v
    } else {
        [f64::NAN; 2]
    }
}

/// Points per block of the lane-wise direct map.
const DIRECT_LANES: usize = 8;

dispatch! {
    /// [`direct_serial`] compiled for [`simd`](crate::simd::simd)'s instruction set.
    fn direct_dispatch[M: Model](m: &M, src: &[f64], dst: &mut [f64], affine: &AffinePair) {
        avx512 => direct_serial(m, src, dst, affine),
        avx2 => direct_serial(m, src, dst, affine),
        baseline => direct_serial(m, src, dst, affine),
    }
}

/// One thread's share of [`direct_in`]. Models whose formula is branch-free
/// ([`Model::LANE_MAP`]) run it on blocks of [`DIRECT_LANES`] points, the remainder padded
/// into a block, so every point takes the same arithmetic wherever it stands.
#[inline(always)]
fn direct_serial<M: Model>(m: &M, src: &[f64], dst: &mut [f64], affine: &AffinePair) {
    let end = m.domain_end();
    let end2 = end * end;
    if !M::LANE_MAP {
        for (p, o) in src.chunks_exact(2).zip(dst.chunks_exact_mut(2)) {
            let x = affine.pre.apply([p[0], p[1]]);
            let v = if x[0] * x[0] + x[1] * x[1] > end2 {
                [f64::NAN; 2]
            } else {
                none_if_infinite(affine.post.apply(m.apply(x)))
            };
            o[0] = v[0];
            o[1] = v[1];
        }
        return;
    }
    const W: usize = DIRECT_LANES;
    let lp: Vec<Lanes<W>> = m.params().iter().map(|&v| Lanes([v; W])).collect();
    let full = src.len() / (2 * W) * (2 * W);
    let (src_b, src_r) = src.split_at(full);
    let (dst_b, dst_r) = dst.split_at_mut(full);
    for (s, d) in src_b.chunks_exact(2 * W).zip(dst_b.chunks_exact_mut(2 * W)) {
        let (s, d) = (s.try_into().expect("a block"), d.try_into().expect("a block"));
        direct_block(m, &lp, s, d, affine, end2);
    }
    let rest = src_r.len() / 2;
    if rest > 0 {
        // Padding repeats the last point, so the padded lanes are valid inputs too.
        let mut s = [0.0; 2 * W];
        for l in 0..W {
            let i = l.min(rest - 1);
            s[2 * l] = src_r[2 * i];
            s[2 * l + 1] = src_r[2 * i + 1];
        }
        let mut d = [0.0; 2 * W];
        direct_block(m, &lp, &s, &mut d, affine, end2);
        dst_r.copy_from_slice(&d[..2 * rest]);
    }
}

dispatch! {
    /// One row of an image map through the direct formula, fused: the pixels (i, `y`) for
    /// i < `out.len() / 2` go through the same blocks as [`direct_in`] (the same arithmetic,
    /// so the same results) and are written as float32 `(x, y)`, with no float64 buffer in
    /// between. Returns how many are NaN. Only for models with [`Model::LANE_MAP`].
    pub(crate) fn direct_row_f32[M: Model](m: &M, y: f64, affine: &AffinePair, out: &mut [f32]) -> usize {
        avx512 => direct_row_serial::<M, { 2 * DIRECT_LANES }>(m, y, affine, out, |o, x, y| {
            // SAFETY: the features are enabled for this function.
            unsafe { store_pairs_avx512(o, x, y) }
        }),
        avx2 => direct_row_serial::<M, DIRECT_LANES>(m, y, affine, out, |o, x, y| {
            // SAFETY: the features are enabled for this function.
            unsafe { store_pairs_avx2(o, x, y) }
        }),
        baseline => direct_row_serial::<M, DIRECT_LANES>(m, y, affine, out, store_pairs),
    }
}

#[inline(always)]
fn direct_row_serial<M: Model, const W: usize>(
    m: &M,
    y: f64,
    affine: &AffinePair,
    out: &mut [f32],
    store: impl Fn(&mut [f32], Lanes<W>, Lanes<W>) -> usize,
) -> usize {
    let end = m.domain_end();
    let end2 = end * end;
    let lp: Vec<Lanes<W>> = m.params().iter().map(|&v| Lanes([v; W])).collect();
    let yl = Lanes([y; W]);
    let offsets = Lanes(std::array::from_fn(|l| l as f64));
    let mut invalid = 0;
    let n = out.len() / 2;
    let mut blocks = out.chunks_exact_mut(2 * W);
    for (b, o) in (&mut blocks).enumerate() {
        let (ox, oy) = direct_lanes(m, &lp, offsets + (b * W) as f64, yl, affine, end2);
        invalid += store(o, ox, oy);
    }
    let o = blocks.into_remainder();
    let len = o.len() / 2;
    if len > 0 {
        // A short last block repeats its last pixel, as the batch kernels pad.
        let first = n - len;
        let xl = Lanes(std::array::from_fn(|l| (first + l.min(len - 1)) as f64));
        let (ox, oy) = direct_lanes(m, &lp, xl, yl, affine, end2);
        for l in 0..len {
            o[2 * l] = ox.0[l] as f32;
            o[2 * l + 1] = oy.0[l] as f32;
            invalid += ox.0[l].is_nan() as usize;
        }
    }
    invalid
}

/// The direct map of [`DIRECT_LANES`] interleaved points, all in lane arithmetic: the
/// loads, the coordinate changes, the formula and the checks vectorize (fixed-size blocks,
/// so no index is bounds-checked).
#[inline(always)]
fn direct_block<M: Model>(
    m: &M,
    lp: &[Lanes<DIRECT_LANES>],
    s: &[f64; 2 * DIRECT_LANES],
    d: &mut [f64; 2 * DIRECT_LANES],
    affine: &AffinePair,
    end2: f64,
) {
    const W: usize = DIRECT_LANES;
    let (mut x, mut y) = (Lanes([0.0; W]), Lanes([0.0; W]));
    for l in 0..W {
        x.0[l] = s[2 * l];
        y.0[l] = s[2 * l + 1];
    }
    let (ox, oy) = direct_lanes(m, lp, x, y, affine, end2);
    for l in 0..W {
        d[2 * l] = ox.0[l];
        d[2 * l + 1] = oy.0[l];
    }
}

/// The direct map of one block of points given as lanes, NaN in both coordinates where
/// there is none: the arithmetic every direct kernel shares.
#[inline(always)]
fn direct_lanes<M: Model, const W: usize>(
    m: &M,
    lp: &[Lanes<W>],
    x: Lanes<W>,
    y: Lanes<W>,
    affine: &AffinePair,
    end2: f64,
) -> (Lanes<W>, Lanes<W>) {
    let (x, y) = affine.pre.apply_lanes(x, y);
    let [fx, fy] = m.map(lp, [x, y]);
    let (ox, oy) = affine.post.apply_lanes(fx, fy);
    // An overflow or a pole gives no point: t is 0 where both coordinates are finite and
    // NaN otherwise, so adding it marks the point without a per-lane select (a zero's sign
    // is the one thing it changes: −0 + 0 = +0).
    #[allow(clippy::eq_op)]
    let t = (ox - ox) + (oy - oy);
    let (mut ox, mut oy) = (ox + t, oy + t);
    if end2.is_finite() {
        // Past where the model ends there is no point either.
        let r2 = x * x + y * y;
        for l in 0..W {
            if r2.0[l] > end2 {
                ox.0[l] = f64::NAN;
                oy.0[l] = f64::NAN;
            }
        }
    }
    (ox, oy)
}

/// Where a batch inverse writes its per-point verdicts. The kernels hand each block's
/// verdicts over while they are still in registers, so [`InfoOut::Arrays`] costs no record
/// in memory and no second pass, and [`InfoOut::Skip`] no write at all.
#[derive(Debug)]
pub enum InfoOut<'a> {
    /// No verdicts wanted.
    Skip,
    /// One record per point.
    Records(&'a mut [PointInfo]),
    /// One array per field (NumPy's layout): `status` holds [`Status`](crate::Status) as `u8`.
    Arrays {
        status: &'a mut [u8],
        iterations: &'a mut [u32],
        residual: &'a mut [f64],
    },
}

impl<'a> InfoOut<'a> {
    /// Whether it keeps any verdicts.
    #[inline(always)]
    fn wanted(&self) -> bool {
        !matches!(self, InfoOut::Skip)
    }

    /// The points it holds verdicts for (`None`: it keeps none, any number fits).
    fn len(&self) -> Option<usize> {
        match self {
            InfoOut::Skip => None,
            InfoOut::Records(r) => Some(r.len()),
            InfoOut::Arrays { status, .. } => Some(status.len()),
        }
    }

    fn check(&self, n: usize) {
        if let InfoOut::Arrays {
            status,
            iterations,
            residual,
        } = self
        {
            assert!(
                iterations.len() == status.len() && residual.len() == status.len(),
                "info arrays hold {}, {} and {} entries, expected one length",
                status.len(),
                iterations.len(),
                residual.len()
            );
        }
        if let Some(len) = self.len() {
            assert_eq!(len, n, "info buffer holds {len} entries, expected {n}");
        }
    }

    /// The first `mid` points' verdicts and the rest's.
    pub fn split_at(self, mid: usize) -> (InfoOut<'a>, InfoOut<'a>) {
        match self {
            InfoOut::Skip => (InfoOut::Skip, InfoOut::Skip),
            InfoOut::Records(r) => {
                let (a, b) = r.split_at_mut(mid);
                (InfoOut::Records(a), InfoOut::Records(b))
            }
            InfoOut::Arrays {
                status,
                iterations,
                residual,
            } => {
                let (s0, s1) = status.split_at_mut(mid);
                let (i0, i1) = iterations.split_at_mut(mid);
                let (r0, r1) = residual.split_at_mut(mid);
                (
                    InfoOut::Arrays {
                        status: s0,
                        iterations: i0,
                        residual: r0,
                    },
                    InfoOut::Arrays {
                        status: s1,
                        iterations: i1,
                        residual: r1,
                    },
                )
            }
        }
    }

    /// Consecutive parts of `size` points (the last one shorter) covering `n` points.
    fn chunks(self, n: usize, size: usize) -> Vec<InfoOut<'a>> {
        let mut parts = Vec::with_capacity(n.div_ceil(size));
        let mut rest = self;
        let mut left = n;
        while left > size {
            let (a, b) = rest.split_at(size);
            parts.push(a);
            rest = b;
            left -= size;
        }
        parts.push(rest);
        parts
    }

    /// Writes the verdicts of the block's first `len` lanes, the points from `at` on.
    #[inline(always)]
    fn put<const B: usize>(&mut self, at: usize, info: &BlockInfo<B>, len: usize) {
        match self {
            InfoOut::Skip => {}
            InfoOut::Records(r) => {
                for (l, o) in r[at..at + len].iter_mut().enumerate() {
                    *o = info.get(l);
                }
            }
            InfoOut::Arrays {
                status,
                iterations,
                residual,
            } => {
                let end = at + len;
                for (o, s) in status[at..end].iter_mut().zip(&info.status) {
                    *o = *s as u8;
                }
                iterations[at..end].copy_from_slice(&info.iterations[..len]);
                residual[at..end].copy_from_slice(&info.residual[..len]);
            }
        }
    }
}

/// The inverse of the direct map of every point, with its verdict in `info`.
pub fn inverse<M: Model>(
    m: &M,
    pts: &[f64],
    out: &mut [f64],
    info: &mut [PointInfo],
    opts: &InverseOptions,
    threads: usize,
) {
    inverse_in(
        m,
        pts,
        out,
        InfoOut::Records(info),
        opts,
        &AffinePair::default(),
        threads,
    )
}

/// The inverse of every point, between the coordinate changes of `affine`, with the
/// verdicts written to `info`.
pub fn inverse_in<M: Model>(
    m: &M,
    pts: &[f64],
    out: &mut [f64],
    info: InfoOut<'_>,
    opts: &InverseOptions,
    affine: &AffinePair,
    threads: usize,
) {
    let n = check_len(pts, out, 2);
    info.check(n);
    let run = |src: &[f64], dst: &mut [f64], inf: InfoOut<'_>| inverse_dispatch(m, src, dst, inf, opts, affine);
    if !parallel(threads, n) {
        return run(pts, out, info);
    }
    let parts = info.chunks(n, CHUNK_POINTS);
    with_threads(threads, || {
        pts.par_chunks(2 * CHUNK_POINTS)
            .zip(out.par_chunks_mut(2 * CHUNK_POINTS))
            .zip(parts)
            .for_each(|((s, d), i)| run(s, d, i))
    })
}

dispatch! {
    /// Runs [`inverse_serial`] compiled for [`simd`]'s instruction set. The block width
    /// follows the registers: with AVX-512's 32 registers a block of 16 points keeps its
    /// lanes in registers (about 1.2× faster than 8 lanes on AVX2 here, where 16 lanes spill
    /// and are slower); AVX2 + FMA is about 1.5× faster than the SSE2 baseline.
    fn inverse_dispatch[M: Model](
        m: &M,
        src: &[f64],
        dst: &mut [f64],
        inf: InfoOut<'_>,
        opts: &InverseOptions,
        affine: &AffinePair,
    ) {
        avx512 => inverse_serial::<M, WIDE_BLOCK>(m, src, dst, inf, opts, affine),
        avx2 => inverse_serial::<M, BLOCK>(m, src, dst, inf, opts, affine),
        baseline => inverse_serial::<M, BLOCK>(m, src, dst, inf, opts, affine),
    }
}

/// Block widths the batch inverse may pick (see [`simd`]), whichever CPU runs it.
pub const BLOCK_WIDTHS: [usize; 2] = [BLOCK, WIDE_BLOCK];

/// [`inverse`] on one thread with a given block width and no CPU dispatch: lets the test
/// suite check on any machine every width that some machine's dispatch picks.
pub fn inverse_at_width<M: Model>(
    m: &M,
    width: usize,
    pts: &[f64],
    out: &mut [f64],
    info: &mut [PointInfo],
    opts: &InverseOptions,
) {
    let n = check_len(pts, out, 2);
    assert_eq!(info.len(), n, "info buffer holds {} entries, expected {n}", info.len());
    let affine = AffinePair::default();
    let info = InfoOut::Records(info);
    match width {
        BLOCK => inverse_serial::<M, BLOCK>(m, pts, out, info, opts, &affine),
        WIDE_BLOCK => inverse_serial::<M, WIDE_BLOCK>(m, pts, out, info, opts, &affine),
        _ => panic!("block width {width} is not one of {BLOCK_WIDTHS:?}"),
    }
}

/// One block of [`inverse_in`] between the coordinate changes of `affine`, in lane
/// arithmetic: the same products and sums as `Affine::apply`, so the same bits as a point
/// taken alone. (A function, not a closure: a closure does not inherit the caller's
/// `target_feature`s and was compiled for the baseline, 2× slower.)
#[inline(always)]
fn inverse_block_in<M: Model, const B: usize>(
    m: &M,
    dp: &[Dual<2>],
    sx: Lanes<B>,
    sy: Lanes<B>,
    opts: &InverseOptions,
    affine: &AffinePair,
    info: Option<&mut BlockInfo<B>>,
) -> (Lanes<B>, Lanes<B>) {
    let (qx, qy) = affine.pre.apply_lanes(sx, sy);
    let (x, y) = invert_lanes(m, dp, qx, qy, opts, info);
    affine.post.apply_lanes(x, y)
}

/// One thread's share of [`inverse_in`]: blocks of `B` points, then the remainder.
#[inline(always)]
fn inverse_serial<M: Model, const B: usize>(
    m: &M,
    src: &[f64],
    dst: &mut [f64],
    mut inf: InfoOut<'_>,
    opts: &InverseOptions,
    affine: &AffinePair,
) {
    let dp = lift::<2>(m.params());
    let blocks = src.len() / (2 * B);
    let (src_b, src_r) = src.split_at(blocks * 2 * B);
    let (dst_b, dst_r) = dst.split_at_mut(blocks * 2 * B);
    let mut info = BlockInfo::<B>::default();
    for (k, (s, d)) in src_b.chunks_exact(2 * B).zip(dst_b.chunks_exact_mut(2 * B)).enumerate() {
        let sx = Lanes(std::array::from_fn(|l| s[2 * l]));
        let sy = Lanes(std::array::from_fn(|l| s[2 * l + 1]));
        let (ox, oy) = inverse_block_in(m, &dp, sx, sy, opts, affine, inf.wanted().then_some(&mut info));
        for l in 0..B {
            d[2 * l] = ox.0[l];
            d[2 * l + 1] = oy.0[l];
        }
        inf.put(k * B, &info, B);
    }
    // The remainder goes through the same block kernel, padded with copies of its last
    // point, so a point's result does not depend on where it stands in the batch.
    let rest = src_r.len() / 2;
    if rest > 0 {
        let sx = Lanes(std::array::from_fn(|l| src_r[2 * l.min(rest - 1)]));
        let sy = Lanes(std::array::from_fn(|l| src_r[2 * l.min(rest - 1) + 1]));
        let (ox, oy) = inverse_block_in(m, &dp, sx, sy, opts, affine, inf.wanted().then_some(&mut info));
        for l in 0..rest {
            dst_r[2 * l] = ox.0[l];
            dst_r[2 * l + 1] = oy.0[l];
        }
        inf.put(blocks * B, &info, rest);
    }
}

dispatch! {
    /// One row of an image map through the exact inverse, fused: the pixels (i, `y`) for
    /// i < `out.len() / 2` go through the same blocks as [`inverse_in`] (the same arithmetic
    /// and the same padding of a short last block, so the same results) and are written as
    /// float32 `(x, y)`, with no float64 buffers in between. Returns how many are NaN.
    pub(crate) fn inverse_row_f32[M: Model](m: &M, y: f64, opts: &InverseOptions, affine: &AffinePair, out: &mut [f32]) -> usize {
        avx512 => inverse_row_serial::<M, WIDE_BLOCK>(m, y, opts, affine, out, |o, x, y| {
            // SAFETY: the features are enabled for this function.
            unsafe { store_pairs_avx512(o, x, y) }
        }),
        avx2 => inverse_row_serial::<M, BLOCK>(m, y, opts, affine, out, |o, x, y| {
            // SAFETY: the features are enabled for this function.
            unsafe { store_pairs_avx2(o, x, y) }
        }),
        baseline => inverse_row_serial::<M, BLOCK>(m, y, opts, affine, out, store_pairs),
    }
}

#[inline(always)]
fn inverse_row_serial<M: Model, const B: usize>(
    m: &M,
    y: f64,
    opts: &InverseOptions,
    affine: &AffinePair,
    out: &mut [f32],
    store: impl Fn(&mut [f32], Lanes<B>, Lanes<B>) -> usize,
) -> usize {
    // The row walk repeats `direct_row_serial`'s rather than sharing a walker that takes
    // the block as a closure: a closure does not inherit the caller's `target_feature`s,
    // and the Newton block compiled that way ran 2× slower (see `inverse_block_in`).
    let dp = lift::<2>(m.params());
    let yl = Lanes([y; B]);
    let offsets = Lanes(std::array::from_fn(|l| l as f64));
    let n = out.len() / 2;
    let mut invalid = 0;
    let mut blocks = out.chunks_exact_mut(2 * B);
    for (b, o) in (&mut blocks).enumerate() {
        // (Integers below 2⁵³: the sum is the exact pixel index.)
        let xl = offsets + (b * B) as f64;
        let (ox, oy) = inverse_block_in(m, &dp, xl, yl, opts, affine, None);
        invalid += store(o, ox, oy);
    }
    let o = blocks.into_remainder();
    let len = o.len() / 2;
    if len > 0 {
        // A short last block repeats its last pixel, as `inverse_serial` pads.
        let first = n - len;
        let xl = Lanes(std::array::from_fn(|l| (first + l.min(len - 1)) as f64));
        let (ox, oy) = inverse_block_in(m, &dp, xl, yl, opts, affine, None);
        for l in 0..len {
            o[2 * l] = ox.0[l] as f32;
            o[2 * l + 1] = oy.0[l] as f32;
            invalid += (ox.0[l].is_nan() | oy.0[l].is_nan()) as usize;
        }
    }
    invalid
}

/// The 2×2 point Jacobian of the direct map, row-major, for every point.
pub fn jacobian_point<M: Model>(m: &M, pts: &[f64], out: &mut [f64], threads: usize) {
    check_len(pts, out, 4);
    let run = |src: &[f64], dst: &mut [f64]| {
        let dp = lift::<2>(m.params());
        for (p, o) in src.chunks_exact(2).zip(dst.chunks_exact_mut(4)) {
            let (_, j) = m.map_with_jacobian(&dp, [p[0], p[1]]);
            o.copy_from_slice(&[j[0][0], j[0][1], j[1][0], j[1][1]]);
        }
    };
    if !parallel(threads, pts.len() / 2) {
        return run(pts, out);
    }
    with_threads(threads, || {
        pts.par_chunks(2 * CHUNK_POINTS)
            .zip(out.par_chunks_mut(4 * CHUNK_POINTS))
            .for_each(|(s, d)| run(s, d))
    })
}

/// The 2×P parameter Jacobian of the direct map, row-major, for every point.
pub fn jacobian_params<M: Model>(m: &M, pts: &[f64], out: &mut [f64], threads: usize) {
    let np = m.params().len();
    check_len(pts, out, 2 * np);
    if np == 0 {
        return;
    }
    with_threads(threads, || {
        pts.par_chunks(2 * CHUNK_POINTS)
            .zip(out.par_chunks_mut(2 * np * CHUNK_POINTS))
            .for_each(|(s, d)| {
                let passes = param_passes(m);
                for (p, o) in s.chunks_exact(2).zip(d.chunks_exact_mut(2 * np)) {
                    param_jacobian_into(m, &passes, [p[0], p[1]], o);
                }
            })
    })
}
