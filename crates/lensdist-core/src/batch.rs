//! Batch kernels over flat `[x0, y0, x1, y1, …]` buffers, split across a rayon pool.

use crate::invert::{invert_block, invert_point, InverseOptions, PointInfo};
use crate::model::{lift, param_jacobian, Model, BLOCK, WIDE_BLOCK};
use rayon::prelude::*;
use std::collections::HashMap;
use std::sync::{Arc, Mutex, OnceLock};

/// Points per parallel task: large enough to amortize scheduling (~µs), small enough to
/// balance points of unequal cost (Newton near the fold iterates longer).
const CHUNK_POINTS: usize = 8192;

/// Runs `f` on `threads` threads (0 = all cores). Pools are built once per size and kept,
/// since building one costs more than undistorting thousands of points.
pub fn with_threads<R: Send>(threads: usize, f: impl FnOnce() -> R + Send) -> R {
    if threads == 1 {
        return f();
    }
    static POOLS: OnceLock<Mutex<HashMap<usize, Arc<rayon::ThreadPool>>>> = OnceLock::new();
    let pool = {
        let mut pools = POOLS
            .get_or_init(Default::default)
            .lock()
            .unwrap_or_else(|e| e.into_inner());
        pools
            .entry(threads)
            .or_insert_with(|| {
                Arc::new(
                    rayon::ThreadPoolBuilder::new()
                        .num_threads(threads)
                        .build()
                        .expect("a rayon thread pool (the OS refused to start threads)"),
                )
            })
            .clone()
    };
    pool.install(f)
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

/// A 2×3 affine map `[a, b, c, d, e, f]`: (x, y) ↦ (a x + b y + c, d x + e y + f). Batch
/// kernels take one before and one after the model so that pixels ↔ normalized
/// coordinates through a camera matrix cost no extra pass over memory.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Affine(pub [f64; 6]);

impl Affine {
    pub const IDENTITY: Affine = Affine([1.0, 0.0, 0.0, 0.0, 1.0, 0.0]);

    #[inline(always)]
    pub fn apply(&self, p: [f64; 2]) -> [f64; 2] {
        let a = &self.0;
        [a[0] * p[0] + a[1] * p[1] + a[2], a[3] * p[0] + a[4] * p[1] + a[5]]
    }
}

impl Default for Affine {
    fn default() -> Self {
        Affine::IDENTITY
    }
}

/// The coordinate changes around a batch: `pre` before the model, `post` after it.
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct Frame {
    pub pre: Affine,
    pub post: Affine,
}

/// The direct map of every point.
pub fn direct<M: Model>(m: &M, pts: &[f64], out: &mut [f64], threads: usize) {
    direct_in(m, pts, out, &Frame::default(), threads)
}

/// The direct map of every point, between the coordinate changes of `frame`.
pub fn direct_in<M: Model>(m: &M, pts: &[f64], out: &mut [f64], frame: &Frame, threads: usize) {
    check_len(pts, out, 2);
    let run = |src: &[f64], dst: &mut [f64]| {
        for (p, o) in src.chunks_exact(2).zip(dst.chunks_exact_mut(2)) {
            let v = frame.post.apply(m.apply(frame.pre.apply([p[0], p[1]])));
            o[0] = v[0];
            o[1] = v[1];
        }
    };
    if threads == 1 {
        return run(pts, out);
    }
    with_threads(threads, || {
        pts.par_chunks(2 * CHUNK_POINTS)
            .zip(out.par_chunks_mut(2 * CHUNK_POINTS))
            .for_each(|(s, d)| run(s, d))
    })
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
    inverse_in(m, pts, out, info, opts, &Frame::default(), threads)
}

/// The inverse of every point, between the coordinate changes of `frame`.
pub fn inverse_in<M: Model>(
    m: &M,
    pts: &[f64],
    out: &mut [f64],
    info: &mut [PointInfo],
    opts: &InverseOptions,
    frame: &Frame,
    threads: usize,
) {
    let n = check_len(pts, out, 2);
    assert_eq!(info.len(), n, "info buffer holds {} entries, expected {n}", info.len());
    let run = |src: &[f64], dst: &mut [f64], inf: &mut [PointInfo]| inverse_dispatch(m, src, dst, inf, opts, frame);
    if threads == 1 {
        return run(pts, out, info);
    }
    with_threads(threads, || {
        pts.par_chunks(2 * CHUNK_POINTS)
            .zip(out.par_chunks_mut(2 * CHUNK_POINTS))
            .zip(info.par_chunks_mut(CHUNK_POINTS))
            .for_each(|((s, d), i)| run(s, d, i))
    })
}

/// The vector instruction sets the block kernels may use, widest first.
#[derive(Clone, Copy, Debug, PartialEq, Eq, PartialOrd, Ord)]
pub enum Simd {
    /// The x86-64 baseline (or any other architecture): 8 lanes.
    Baseline,
    /// AVX2 + FMA: 8 lanes.
    Avx2,
    /// AVX-512 (F, DQ, VL) + FMA: 16 lanes.
    Avx512,
}

/// The instruction set the block kernels use: the widest the CPU has, capped by the
/// environment variable `LENSDIST_SIMD` (`baseline`, `avx2` or `avx512`; read once) so that
/// benchmarks can measure what a machine with a narrower vector unit would get.
pub fn simd() -> Simd {
    static LEVEL: OnceLock<Simd> = OnceLock::new();
    *LEVEL.get_or_init(|| {
        let cap = match std::env::var("LENSDIST_SIMD").as_deref() {
            Ok("baseline") | Ok("sse2") => Simd::Baseline,
            Ok("avx2") => Simd::Avx2,
            _ => Simd::Avx512,
        };
        detected_simd().min(cap)
    })
}

fn detected_simd() -> Simd {
    #[cfg(target_arch = "x86_64")]
    {
        use std::arch::is_x86_feature_detected as has;
        if has!("avx512f") && has!("avx512dq") && has!("avx512vl") && has!("fma") {
            return Simd::Avx512;
        }
        if has!("avx2") && has!("fma") {
            return Simd::Avx2;
        }
    }
    Simd::Baseline
}

/// Runs [`inverse_serial`] compiled for [`simd`]'s instruction set. The block width
/// follows the registers: with AVX-512's 32 registers a block of 16 points keeps its
/// lanes in registers (about 1.2× faster than 8 lanes on AVX2 here, where 16 lanes spill
/// and are slower); AVX2 + FMA is about 1.5× faster than the SSE2 baseline.
fn inverse_dispatch<M: Model>(
    m: &M,
    src: &[f64],
    dst: &mut [f64],
    inf: &mut [PointInfo],
    opts: &InverseOptions,
    frame: &Frame,
) {
    match simd() {
        // SAFETY: `simd` returns a level only where the CPU has its features.
        #[cfg(target_arch = "x86_64")]
        Simd::Avx512 => unsafe { inverse_serial_avx512(m, src, dst, inf, opts, frame) },
        // SAFETY: as above.
        #[cfg(target_arch = "x86_64")]
        Simd::Avx2 => unsafe { inverse_serial_avx2(m, src, dst, inf, opts, frame) },
        _ => inverse_serial::<M, BLOCK>(m, src, dst, inf, opts, frame),
    }
}

#[cfg(target_arch = "x86_64")]
#[target_feature(enable = "avx512f,avx512dq,avx512vl,avx2,fma")]
unsafe fn inverse_serial_avx512<M: Model>(
    m: &M,
    src: &[f64],
    dst: &mut [f64],
    inf: &mut [PointInfo],
    opts: &InverseOptions,
    frame: &Frame,
) {
    inverse_serial::<M, WIDE_BLOCK>(m, src, dst, inf, opts, frame)
}

#[cfg(target_arch = "x86_64")]
#[target_feature(enable = "avx2,fma")]
unsafe fn inverse_serial_avx2<M: Model>(
    m: &M,
    src: &[f64],
    dst: &mut [f64],
    inf: &mut [PointInfo],
    opts: &InverseOptions,
    frame: &Frame,
) {
    inverse_serial::<M, BLOCK>(m, src, dst, inf, opts, frame)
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
    let frame = Frame::default();
    match width {
        BLOCK => inverse_serial::<M, BLOCK>(m, pts, out, info, opts, &frame),
        WIDE_BLOCK => inverse_serial::<M, WIDE_BLOCK>(m, pts, out, info, opts, &frame),
        _ => panic!("block width {width} is not one of {BLOCK_WIDTHS:?}"),
    }
}

/// One thread's share of [`inverse_in`]: blocks of `B` points, then the remainder.
#[inline(always)]
fn inverse_serial<M: Model, const B: usize>(
    m: &M,
    src: &[f64],
    dst: &mut [f64],
    inf: &mut [PointInfo],
    opts: &InverseOptions,
    frame: &Frame,
) {
    let dp = lift::<2>(m.params());
    let blocks = src.len() / (2 * B);
    let (src_b, src_r) = src.split_at(blocks * 2 * B);
    let (dst_b, dst_r) = dst.split_at_mut(blocks * 2 * B);
    let (inf_b, inf_r) = inf.split_at_mut(blocks * B);
    let mut q = [[0.0; 2]; B];
    let mut x = [[0.0; 2]; B];
    for ((s, d), i) in src_b
        .chunks_exact(2 * B)
        .zip(dst_b.chunks_exact_mut(2 * B))
        .zip(inf_b.chunks_exact_mut(B))
    {
        for l in 0..B {
            q[l] = frame.pre.apply([s[2 * l], s[2 * l + 1]]);
        }
        let i: &mut [PointInfo; B] = i.try_into().expect("chunk of B");
        invert_block(m, &dp, &q, opts, &mut x, i);
        for l in 0..B {
            let o = frame.post.apply(x[l]);
            d[2 * l] = o[0];
            d[2 * l + 1] = o[1];
        }
    }
    for ((p, o), i) in src_r
        .chunks_exact(2)
        .zip(dst_r.chunks_exact_mut(2))
        .zip(inf_r.iter_mut())
    {
        let (x, pi) = invert_point(m, &dp, frame.pre.apply([p[0], p[1]]), opts);
        let x = frame.post.apply(x);
        o[0] = x[0];
        o[1] = x[1];
        *i = pi;
    }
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
                for (p, o) in s.chunks_exact(2).zip(d.chunks_exact_mut(2 * np)) {
                    o.copy_from_slice(&param_jacobian(m, [p[0], p[1]]));
                }
            })
    })
}
