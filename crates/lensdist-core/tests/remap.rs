//! Resampling: each kernel reproduces what it must (samples at whole positions, linear
//! ramps for bilinear, quadratics for Keys' cubic), the border rules read the samples they
//! name, strides and threads change nothing, the vector blocks equal the scalar code bit
//! for bit on every sample type and channel count, and the fused path equals map + remap
//! bit for bit on every registered model.

use lensdist_core::affine::{Affine, AffinePair};
use lensdist_core::{
    remap, remap::MapSpec, Border, Buffers, Image, Interpolation, InverseOptions, MapKind, Resample, Sample, REGISTRY,
};

/// f32 arithmetic on values up to ~1e3 with up to 36 taps.
const F32_TOL: f32 = 2e-3;

const KINDS: [Interpolation; 5] = [
    Interpolation::Nearest,
    Interpolation::Bilinear,
    Interpolation::Bicubic { a: -0.5 },
    Interpolation::Bicubic { a: -0.75 },
    Interpolation::Lanczos3,
];

fn how(interpolation: Interpolation, border: Border) -> Resample {
    Resample {
        interpolation,
        border,
        fill: 7.0,
    }
}

/// A `w` × `h` float image of `f(x, y)` in `c` channels (channel k adds 100 k).
fn image(w: usize, h: usize, c: usize, f: impl Fn(f32, f32) -> f32) -> Vec<f32> {
    let mut v = Vec::with_capacity(w * h * c);
    for y in 0..h {
        for x in 0..w {
            for k in 0..c {
                v.push(f(x as f32, y as f32) + 100.0 * k as f32);
            }
        }
    }
    v
}

fn run(src: &Image<'_, f32>, map: &[f32], how: &Resample, threads: usize) -> Vec<f32> {
    let n = map.len() / 2;
    let mut out = vec![0.0f32; n * src.channels()];
    remap(src, map, n, 1, &mut out, how, threads);
    out
}

#[test]
fn whole_positions_give_the_samples() {
    let (w, h) = (9, 7);
    for c in [1, 3, 4, 5] {
        let data = image(w, h, c, |x, y| x + 10.0 * y);
        let src = Image::new(&data, w, h, c);
        let map: Vec<f32> = (0..h)
            .flat_map(|y| (0..w).flat_map(move |x| [x as f32, y as f32]))
            .collect();
        for k in KINDS {
            let out = run(&src, &map, &how(k, Border::Replicate), 1);
            for (a, b) in out.iter().zip(&data) {
                assert!((a - b).abs() <= F32_TOL, "{k:?} c={c}: {a} vs {b}");
            }
        }
    }
}

/// A kernel, an image and the function it samples.
type Case<'a> = (Interpolation, &'a Vec<f32>, &'a dyn Fn(f32, f32) -> f32);

#[test]
fn kernels_reproduce_low_order_polynomials_inside() {
    let (w, h) = (16, 16);
    let lin = |x: f32, y: f32| 3.0 * x - 2.0 * y + 5.0;
    let quad = |x: f32, y: f32| 0.5 * x * x - 0.25 * x * y + 0.75 * y * y;
    let pts: Vec<f32> = (0..50)
        .flat_map(|i| {
            let t = i as f32 / 50.0;
            [4.0 + 7.0 * t, 5.0 + 6.3 * (1.0 - t)]
        })
        .collect();
    let lin_img = image(w, h, 1, lin);
    let quad_img = image(w, h, 1, quad);
    let flat = |_: f32, _: f32| 42.0;
    let flat_img = image(w, h, 1, flat);
    let cases: [Case<'_>; 4] = [
        (Interpolation::Bilinear, &lin_img, &lin),
        // Keys: a = −0.5 is the one cubic convolution exact on quadratics.
        (Interpolation::Bicubic { a: -0.5 }, &quad_img, &quad),
        // Any other a is exact on constants only.
        (Interpolation::Bicubic { a: -0.75 }, &flat_img, &flat),
        (Interpolation::Lanczos3, &flat_img, &flat),
    ];
    for (k, data, f) in cases {
        let src = Image::new(data, w, h, 1);
        let out = run(&src, &pts, &how(k, Border::Constant), 1);
        for (p, v) in pts.chunks_exact(2).zip(&out) {
            let e = f(p[0], p[1]);
            assert!(
                (v - e).abs() <= F32_TOL * e.abs().max(1.0),
                "{k:?} at {p:?}: {v} vs {e}"
            );
        }
    }
    // The OpenCV cubic is not exact even on ramps: the reason Keys' a is the default.
    let src = Image::new(&lin_img, w, h, 1);
    let out = run(
        &src,
        &pts,
        &how(Interpolation::Bicubic { a: -0.75 }, Border::Constant),
        1,
    );
    let worst = pts
        .chunks_exact(2)
        .zip(&out)
        .map(|(p, v)| (v - lin(p[0], p[1])).abs())
        .fold(0.0, f32::max);
    assert!(worst > 0.01, "a = −0.75 reproduced a ramp to {worst}");
}

#[test]
fn borders_read_what_they_name() {
    let (w, h) = (4, 3);
    let data = image(w, h, 1, |x, y| 1.0 + x + 10.0 * y);
    let src = Image::new(&data, w, h, 1);
    let at = |x: f32, y: f32, b: Border| run(&src, &[x, y], &how(Interpolation::Nearest, b), 1)[0];
    assert_eq!(at(-1.0, 0.0, Border::Constant), 7.0);
    assert_eq!(at(-1.0, 0.0, Border::Replicate), 1.0);
    // fedcba|abcdef: −1 → 0, −2 → 1, 4 → 3, 5 → 2.
    assert_eq!(at(-2.0, 0.0, Border::Reflect), 2.0);
    assert_eq!(at(5.0, 0.0, Border::Reflect), 3.0);
    assert_eq!(at(0.0, -1.0, Border::Reflect), 1.0);
    assert_eq!(at(f32::NAN, 0.0, Border::Replicate), 7.0);
    assert_eq!(at(1e30, 1.0, Border::Replicate), 14.0);
    // Ties round to even, as OpenCV's cvRound.
    assert_eq!(at(1.5, 0.0, Border::Constant), 3.0);
    assert_eq!(at(2.5, 0.0, Border::Constant), 3.0);
    // Bilinear at the half-pixel past the edge blends the fill value half and half.
    let b = run(&src, &[-0.5, 0.0], &how(Interpolation::Bilinear, Border::Constant), 1)[0];
    assert!((b - 4.0).abs() < F32_TOL, "{b}");
}

#[test]
fn integer_samples_round_and_saturate() {
    let data: Vec<u8> = vec![0, 255, 255, 0, 0, 255, 255, 0];
    let src = Image::new(&data, 8, 1, 1);
    let mut out = [0u8; 3];
    let h = how(Interpolation::Bicubic { a: -0.5 }, Border::Replicate);
    remap(&src, &[0.5, 0.0, 1.5, 0.0, 3.5, 0.0], 3, 1, &mut out, &h, 1);
    // Keys' weights at t = ½ are (−1, 9, 9, −1)/16: 127.5 rounds half up, 286.9 saturates
    // to 255, −31.9 to 0.
    assert_eq!(out, [128, 255, 0]);
    let mut o16 = [0u16; 1];
    let d16: Vec<u16> = vec![10, 11];
    remap(
        &Image::new(&d16, 2, 1, 1),
        &[0.5, 0.0],
        1,
        1,
        &mut o16,
        &how(Interpolation::Bilinear, Border::Replicate),
        1,
    );
    assert_eq!(o16[0], 11);
}

#[test]
fn strides_and_threads_change_nothing() {
    let (w, h, c) = (37, 29, 3);
    let data = image(w, h, c, |x, y| (0.3 * x).sin() * 50.0 + (0.2 * y).cos() * 30.0);
    let contiguous = Image::new(&data, w, h, c);
    // The same image stored planar (channel-first) and read through strides.
    let mut planar = vec![0.0f32; data.len()];
    for y in 0..h {
        for x in 0..w {
            for k in 0..c {
                planar[k * w * h + y * w + x] = data[(y * w + x) * c + k];
            }
        }
    }
    // SAFETY: every index of a w × h × c planar buffer is in range.
    let strided = unsafe { Image::from_raw(planar.as_ptr(), w, h, c, [w as isize, 1, (w * h) as isize]) };
    let (ow, oh) = (41, 33);
    let map: Vec<f32> = (0..oh)
        .flat_map(|v| (0..ow).flat_map(move |u| [u as f32 * 0.93 - 1.7, v as f32 * 0.91 - 1.3]))
        .collect();
    for k in KINDS {
        for b in [Border::Constant, Border::Replicate, Border::Reflect] {
            let hw = how(k, b);
            let mut one = vec![0.0f32; ow * oh * c];
            let mut two = one.clone();
            let mut three = one.clone();
            remap(&contiguous, &map, ow, oh, &mut one, &hw, 1);
            remap(&contiguous, &map, ow, oh, &mut two, &hw, 2);
            remap(&strided, &map, ow, oh, &mut three, &hw, 1);
            assert!(
                one.iter().zip(&two).all(|(a, b)| a.to_bits() == b.to_bits()),
                "{k:?} {b:?} threads"
            );
            assert!(
                one.iter().zip(&three).all(|(a, b)| a.to_bits() == b.to_bits()),
                "{k:?} {b:?} strides"
            );
        }
    }
}

/// A map of `blocks` runs of eight positions (the vector kernel's block) on a `w` × `h`
/// source, cycling through what a block can hold: all taps inside, all outside (each
/// side), inside and outside mixed lane by lane, NaN and ±∞ among inside lanes, the last
/// rows and columns, and positions anywhere; then three more (a partial block).
fn block_map(w: usize, h: usize, blocks: usize) -> Vec<f32> {
    let (wf, hf) = (w as f32, h as f32);
    let mut seed = 0x2545_f491_u32;
    let mut unit = move || {
        seed ^= seed << 13;
        seed ^= seed >> 17;
        seed ^= seed << 5;
        seed as f32 / u32::MAX as f32
    };
    let mut map = Vec::new();
    for b in 0..blocks {
        for lane in 0..8 {
            let (ux, uy) = (unit(), unit());
            let inside = (3.0 + ux * (wf - 7.0), 3.0 + uy * (hf - 7.0));
            let anywhere = (-9.0 + ux * (wf + 18.0), -9.0 + uy * (hf + 18.0));
            let outside = match (b + lane) % 4 {
                0 => (-4.0 - 5.0 * ux, inside.1),
                1 => (wf + 3.0 + 5.0 * ux, inside.1),
                2 => (inside.0, -4.0 - 5.0 * uy),
                _ => (inside.0, hf + 3.0 + 5.0 * uy),
            };
            let p = match b % 8 {
                0 => inside,
                1 => outside,
                2 if lane % 3 == 0 => outside,
                3 if lane == 5 => (f32::NAN, inside.1),
                3 if lane == 2 => (inside.0, f32::INFINITY),
                3 if lane == 6 => (f32::NEG_INFINITY, f32::NAN),
                4 => (wf - 1.0 - 3.0 * ux, hf - 1.0 - 3.0 * uy),
                5 => (3.0 * ux - 1.0, 3.0 * uy - 1.0),
                6 => anywhere,
                _ => inside,
            };
            map.extend([p.0, p.1]);
        }
    }
    for _ in 0..3 {
        map.extend([unit() * wf, unit() * hf]);
    }
    map
}

/// The vector blocks (taken for contiguous interleaved images) against the scalar code
/// (taken for the same image with a padded pixel stride): the same bits and NaN counts.
fn vector_equals_scalar<T: Sample + PartialEq + std::fmt::Debug>(value: impl Fn(usize) -> T, fill: f32) {
    let (w, h) = (23, 17);
    let map = block_map(w, h, 64);
    let n = map.len() / 2;
    for c in 1..=4 {
        let data: Vec<T> = (0..w * h * c).map(&value).collect();
        let contiguous = Image::new(&data, w, h, c);
        let mut padded = Vec::with_capacity(w * h * (c + 1));
        for px in data.chunks(c) {
            padded.extend_from_slice(px);
            padded.push(value(0));
        }
        // SAFETY: every index of a w × h image of c + 1 samples per pixel is in range.
        let strided =
            unsafe { Image::from_raw(padded.as_ptr(), w, h, c, [(w * (c + 1)) as isize, (c + 1) as isize, 1]) };
        for k in KINDS {
            for b in [Border::Constant, Border::Replicate, Border::Reflect] {
                let hw = Resample {
                    interpolation: k,
                    border: b,
                    fill,
                };
                let mut one = vec![value(0); n * c];
                let mut two = one.clone();
                let n1 = remap(&contiguous, &map, n, 1, &mut one, &hw, 1);
                let n2 = remap(&strided, &map, n, 1, &mut two, &hw, 1);
                assert_eq!(n1, n2, "{k:?} {b:?} c={c}");
                assert_eq!(n1, 64 / 8 * 3, "{k:?} {b:?} c={c}: NaN and ±∞ positions");
                for (i, (a, s)) in one.iter().zip(&two).enumerate() {
                    assert!(
                        a.to_f32().to_bits() == s.to_f32().to_bits(),
                        "{k:?} {b:?} c={c} pixel {}: {a:?} vs {s:?}",
                        i / c
                    );
                }
            }
        }
    }
}

#[test]
fn vector_blocks_equal_the_scalar_code() {
    // Samples over the whole range of each type (saturation on both sides), fills that
    // round (u8, u16) or are kept as given (f32).
    vector_equals_scalar(|i| (i * 97 % 256) as u8, 200.4);
    vector_equals_scalar(|i| (i * 40503 % 65536) as u16, 1234.6);
    vector_equals_scalar(|i| ((i * 37 % 101) as f32 - 50.0) * 0.37, -3.25);
}

#[test]
fn fused_equals_map_then_remap_for_every_model() {
    let (w, h) = (48usize, 36usize);
    let fr = AffinePair {
        pre: Affine([1.0 / 40.0, 0.0, -23.5 / 40.0, 0.0, 1.0 / 40.0, -17.5 / 40.0]),
        post: Affine([40.0, 0.0, 23.5, 0.0, 40.0, 17.5]),
    };
    let data: Vec<u8> = (0..w * h * 3).map(|i| (i * 37 % 251) as u8).collect();
    let src = Image::new(&data, w, h, 3);
    let hw = how(Interpolation::Bicubic { a: -0.5 }, Border::Constant);
    for entry in REGISTRY {
        for ex in (entry.examples)() {
            let m = (entry.build)(ex.direction, &ex.layout, ex.params.clone()).expect("an example builds");
            let opts = InverseOptions {
                max_iterations: 100,
                domain_radius: m.invertible_radius(),
            };
            for kind in [MapKind::Direct, MapKind::Inverse(opts)] {
                let mut map = vec![0.0f32; 2 * w * h];
                let n_map = m.map_image(w, h, &kind, &fr, &mut map, 1);
                let mut want = vec![0u8; w * h * 3];
                let n_nan = remap(&src, &map, w, h, &mut want, &hw, 1);
                assert_eq!(n_map, n_nan, "{} {}", entry.name, ex.label);
                for threads in [1, 2] {
                    let mut got = vec![0u8; w * h * 3];
                    let spec = MapSpec {
                        kind,
                        affine: fr,
                        width: w,
                        height: h,
                    };
                    let n = m.remap_fused(&spec, Buffers::U8(src, &mut got), &hw, threads);
                    let label = format!("{} {} {kind:?} threads={threads}", entry.name, ex.label);
                    assert_eq!(n, n_map, "{label}");
                    assert!(got == want, "{label}: fused differs from map + remap");
                }
            }
        }
    }
}
