//! The vector instruction sets the kernels may use: the level enum, the CPU detection
//! (capped by `LENSDIST_SIMD`), [`dispatch!`](crate::simd::dispatch), which compiles one
//! kernel once per level inside a `target_feature` wrapper and picks the wrapper at run
//! time, and the stores that round a block of float64 lanes to interleaved float32 pairs.
//!
//! Every kernel that has per-level code goes through `dispatch!`, so the features each
//! level enables and the safety argument for calling its wrapper are written here once.

use crate::scalar::Lanes;
use std::sync::OnceLock;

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

/// The names `LENSDIST_SIMD` accepts, with the level each caps the kernels at. `scalar`
/// is the issue's name for the path without AVX (the x86-64 baseline, whose SSE2 the
/// compiler still uses; the same kernel as on any other architecture).
pub const SIMD_NAMES: [(&str, Simd); 5] = [
    ("scalar", Simd::Baseline),
    ("baseline", Simd::Baseline),
    ("sse2", Simd::Baseline),
    ("avx2", Simd::Avx2),
    ("avx512", Simd::Avx512),
];

/// The cap a value of `LENSDIST_SIMD` asks for: `Ok(None)` when unset or empty,
/// `Err(message)` for a name it does not know.
pub fn simd_cap(value: Option<&str>) -> Result<Option<Simd>, String> {
    match value {
        None | Some("") => Ok(None),
        Some(v) => SIMD_NAMES
            .iter()
            .find(|(name, _)| *name == v)
            .map(|&(_, level)| Some(level))
            .ok_or_else(|| {
                let names: Vec<&str> = SIMD_NAMES.iter().map(|(n, _)| *n).collect();
                format!(
                    "LENSDIST_SIMD={v:?} is not one of {}; using the widest instruction set this CPU has",
                    names.join(", ")
                )
            }),
    }
}

/// The instruction set the block kernels use: the widest the CPU has, capped by the
/// environment variable `LENSDIST_SIMD` (see [`SIMD_NAMES`]; read once) so that the tests
/// and benchmarks can run every narrower path a machine has. A cap above the CPU's level
/// gives the CPU's level; a name it does not know is reported once on stderr (a typo must
/// not silently run the path it was meant to avoid) and caps nothing.
pub fn simd() -> Simd {
    static LEVEL: OnceLock<Simd> = OnceLock::new();
    *LEVEL.get_or_init(|| {
        let value = std::env::var("LENSDIST_SIMD").ok();
        let cap = simd_cap(value.as_deref()).unwrap_or_else(|msg| {
            eprintln!("lensdist: warning: {msg}");
            None
        });
        detected_simd().min(cap.unwrap_or(Simd::Avx512))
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

/// A function whose body is compiled once per [`Simd`] level and picked by [`simd`]:
///
/// ```ignore
/// dispatch! {
///     /// Docs of the function.
///     pub(crate) fn name[M: Model](m: &M, out: &mut [f32]) -> usize {
///         avx512 => body_16_lanes(m, out),   // optional: without it AVX-512 runs `avx2`
///         avx2 => body_8_lanes(m, out),
///         baseline => body_portable(m, out),
///     }
/// }
/// ```
///
/// The `avx512` and `avx2` bodies go into `unsafe fn`s with `#[target_feature]`s (inner
/// items named `avx512` and `avx2`, so a body may call the other wrapper); the call is
/// sound because `simd` names a level only where the CPU has its features. The bodies
/// must call functions, not closures that do the work: a closure does not inherit the
/// wrapper's features (measured 2× slower where LLVM did not inline it).
macro_rules! dispatch {
    // The AVX2 wrapper and the match; `$wide` holds the AVX-512 arm where there is one.
    (@pick [$($g:ident : $bound:path),*] ($($arg:ident : $ty:ty),*) $(-> $ret:ty)?, $avx2:expr, $base:expr, { $($wide:tt)* }) => {{
        #[cfg(target_arch = "x86_64")]
        #[target_feature(enable = "avx2,fma")]
        unsafe fn avx2<$($g: $bound),*>($($arg: $ty),*) $(-> $ret)? {
            $avx2
        }
        match $crate::simd::simd() {
            $($wide)*
            // SAFETY: as above (an AVX-512 CPU has AVX2 and FMA too). AVX-512 takes this
            // arm only where the function has no AVX-512 body.
            #[cfg(target_arch = "x86_64")]
            #[allow(unreachable_patterns)]
            $crate::simd::Simd::Avx512 | $crate::simd::Simd::Avx2 => unsafe { avx2::<$($g),*>($($arg),*) },
            _ => $base,
        }
    }};
    (
        $(#[$meta:meta])*
        $vis:vis fn $name:ident [$($g:ident : $bound:path),* $(,)?] ($($arg:ident : $ty:ty),* $(,)?) $(-> $ret:ty)? {
            avx512 => $wide:expr,
            avx2 => $avx2:expr,
            baseline => $base:expr $(,)?
        }
    ) => {
        $(#[$meta])*
        $vis fn $name<$($g: $bound),*>($($arg: $ty),*) $(-> $ret)? {
            #[cfg(target_arch = "x86_64")]
            #[target_feature(enable = "avx512f,avx512dq,avx512vl,avx2,fma")]
            unsafe fn avx512<$($g: $bound),*>($($arg: $ty),*) $(-> $ret)? {
                $wide
            }
            $crate::simd::dispatch!(@pick [$($g : $bound),*] ($($arg : $ty),*) $(-> $ret)?, $avx2, $base, {
                // SAFETY: `simd` returns a level only where the CPU has its features.
                #[cfg(target_arch = "x86_64")]
                $crate::simd::Simd::Avx512 => unsafe { avx512::<$($g),*>($($arg),*) },
            })
        }
    };
    (
        $(#[$meta:meta])*
        $vis:vis fn $name:ident [$($g:ident : $bound:path),* $(,)?] ($($arg:ident : $ty:ty),* $(,)?) $(-> $ret:ty)? {
            avx2 => $avx2:expr,
            baseline => $base:expr $(,)?
        }
    ) => {
        $(#[$meta])*
        $vis fn $name<$($g: $bound),*>($($arg: $ty),*) $(-> $ret)? {
            $crate::simd::dispatch!(@pick [$($g : $bound),*] ($($arg : $ty),*) $(-> $ret)?, $avx2, $base, {})
        }
    };
}
pub(crate) use dispatch;

/// Rounds a block's x and y lanes to float32 and writes them interleaved, `o[2l] = x[l]`,
/// `o[2l + 1] = y[l]`; returns how many x lanes are NaN (the kernels mark a missing point
/// NaN in both coordinates). The same rounding as `as f32`, in four vector instructions.
#[cfg(target_arch = "x86_64")]
#[target_feature(enable = "avx2,fma")]
#[inline]
pub(crate) unsafe fn store_pairs_avx2(o: &mut [f32], x: Lanes<8>, y: Lanes<8>) -> usize {
    use std::arch::x86_64::*;
    debug_assert_eq!(o.len(), 16);
    let p = x.0.as_ptr();
    let q = y.0.as_ptr();
    // SAFETY: the lanes hold 8 values each and `o` 16 (checked by the callers' chunking).
    unsafe {
        let x0 = _mm256_cvtpd_ps(_mm256_loadu_pd(p));
        let x1 = _mm256_cvtpd_ps(_mm256_loadu_pd(p.add(4)));
        let y0 = _mm256_cvtpd_ps(_mm256_loadu_pd(q));
        let y1 = _mm256_cvtpd_ps(_mm256_loadu_pd(q.add(4)));
        let d = o.as_mut_ptr();
        _mm_storeu_ps(d, _mm_unpacklo_ps(x0, y0));
        _mm_storeu_ps(d.add(4), _mm_unpackhi_ps(x0, y0));
        _mm_storeu_ps(d.add(8), _mm_unpacklo_ps(x1, y1));
        _mm_storeu_ps(d.add(12), _mm_unpackhi_ps(x1, y1));
        let nan = _mm_movemask_ps(_mm_cmpunord_ps(x0, x0)) | (_mm_movemask_ps(_mm_cmpunord_ps(x1, x1)) << 4);
        nan.count_ones() as usize
    }
}

/// [`store_pairs_avx2`] for sixteen lanes with AVX-512: the same rounding, the pairs
/// interleaved by one permutation per eight.
#[cfg(target_arch = "x86_64")]
#[target_feature(enable = "avx512f,avx512dq,avx512vl,avx2,fma")]
#[inline]
pub(crate) unsafe fn store_pairs_avx512(o: &mut [f32], x: Lanes<16>, y: Lanes<16>) -> usize {
    use std::arch::x86_64::*;
    debug_assert_eq!(o.len(), 32);
    let (p, q, d) = (x.0.as_ptr(), y.0.as_ptr(), o.as_mut_ptr());
    // x0 y0 x1 y1 … from (x0 … x7 | y0 … y7).
    let pairs = _mm512_setr_epi32(0, 8, 1, 9, 2, 10, 3, 11, 4, 12, 5, 13, 6, 14, 7, 15);
    let mut nan = 0;
    // SAFETY: the lanes hold 16 values each and `o` 32 (checked by the callers' chunking).
    unsafe {
        for h in 0..2 {
            let xd = _mm512_loadu_pd(p.add(8 * h));
            let xy = _mm512_insertf32x8::<1>(
                _mm512_castps256_ps512(_mm512_cvtpd_ps(xd)),
                _mm512_cvtpd_ps(_mm512_loadu_pd(q.add(8 * h))),
            );
            _mm512_storeu_ps(d.add(16 * h), _mm512_permutexvar_ps(pairs, xy));
            nan += _mm512_cmp_pd_mask::<_CMP_UNORD_Q>(xd, xd).count_ones() as usize;
        }
    }
    nan
}

/// [`store_pairs_avx2`] in portable code, for any block width.
#[inline(always)]
pub(crate) fn store_pairs<const W: usize>(o: &mut [f32], ox: Lanes<W>, oy: Lanes<W>) -> usize {
    let (fx, fy) = (ox.0.map(|v| v as f32), oy.0.map(|v| v as f32));
    for l in 0..W {
        o[2 * l] = fx[l];
        o[2 * l + 1] = fy[l];
    }
    fx.iter().filter(|v| v.is_nan()).count()
}
