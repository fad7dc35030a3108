//! Every registered model at the edges of float64 (issue #21, point 6): targets of 1e-200
//! and 1e200, and preimages within 1e-9 … 1e-13 of a fold or pole. CONVERGED must mean the
//! residual test passed on the returned point, and the residual reported must be that
//! point's; anything else is NaN with a flag.

use lensdist_core::batch::BLOCK_WIDTHS;
use lensdist_core::{Direction, DynModel, InverseOptions, Layout, PointInfo, Status, REGISTRY};

/// The core's acceptance: |f(x) − q| ≤ ACCEPT_TOL · (|q| + |x|) (invert.rs's
/// STALL_ACCEPT_TOL; far preimages are judged more strictly still).
const ACCEPT_TOL: f64 = 1e-11;
/// The reported residual and the one evaluated here come from two evaluations of f (the
/// batch's vector kernel, the scalar map), each within a few ulps of |q| + |x|.
const SAME_RESIDUAL_TOL: f64 = 1e-13;
/// A CONVERGED preimage of a target of 1e-200 is the point it came from to this (relative):
/// at that scale every model is its linear part.
const TINY_PREIMAGE_TOL: f64 = 1e-12;
/// Distances from the domain's boundary, relative to its radius, of the near-fold points.
const NEAR_FOLD: [f64; 4] = [1e-9, 1e-11, 1e-12, 1e-13];

fn models() -> Vec<(String, Box<dyn DynModel>)> {
    let mut out = Vec::new();
    for entry in REGISTRY {
        for ex in (entry.examples)() {
            let m = (entry.build)(ex.direction, &ex.layout, ex.params.clone()).expect("example builds");
            out.push((format!("{}/{}", entry.name, ex.label), m));
        }
    }
    out
}

fn norm(v: [f64; 2]) -> f64 {
    v[0].hypot(v[1])
}

fn direct1(m: &dyn DynModel, p: [f64; 2]) -> [f64; 2] {
    let mut o = [0.0; 2];
    m.direct(&p, &mut o, 1);
    o
}

/// Each target inverted alone and in a block of every width (the block kernels answer
/// most points themselves), with the model's own domain.
fn invert_all(m: &dyn DynModel, qs: &[[f64; 2]]) -> Vec<(String, [f64; 2], PointInfo)> {
    let opts = InverseOptions {
        domain_radius: m.invertible_radius(),
        ..Default::default()
    };
    let flat: Vec<f64> = qs.iter().flatten().copied().collect();
    let mut out = Vec::new();
    let mut x = vec![0.0; flat.len()];
    let mut info = vec![PointInfo::default(); qs.len()];
    m.inverse(&flat, &mut x, &mut info, &opts, 1);
    for i in 0..qs.len() {
        out.push(("serial".to_string(), [x[2 * i], x[2 * i + 1]], info[i]));
    }
    for width in BLOCK_WIDTHS {
        m.inverse_at_width(width, &flat, &mut x, &mut info, &opts);
        for i in 0..qs.len() {
            out.push((format!("width {width}"), [x[2 * i], x[2 * i + 1]], info[i]));
        }
    }
    out
}

/// The promise of a verdict: CONVERGED with a residual that passes on the returned point
/// and is the one reported, anything else NaN. Returns whether it converged.
fn check_honest(label: &str, m: &dyn DynModel, q: [f64; 2], path: &str, x: [f64; 2], info: PointInfo) -> bool {
    if info.status != Status::Converged {
        assert!(
            x[0].is_nan() && x[1].is_nan(),
            "{label} {path}: {q:?} flagged {info:?} but returned {x:?}"
        );
        return false;
    }
    let f = direct1(m, x);
    let true_residual = norm([f[0] - q[0], f[1] - q[1]]);
    let scale = norm(q) + norm(x);
    assert!(
        true_residual <= ACCEPT_TOL * scale,
        "{label} {path}: {q:?} CONVERGED at {x:?} with |f(x) − q| = {true_residual:e} (scale {scale:e})"
    );
    assert!(
        (info.residual - true_residual).abs() <= SAME_RESIDUAL_TOL * scale,
        "{label} {path}: {q:?} reports residual {:e}, the returned point has {true_residual:e}",
        info.residual
    );
    true
}

#[test]
fn tiny_targets_are_inverted_exactly_by_every_model() {
    for (label, m) in models() {
        let xs: Vec<[f64; 2]> = (0..24)
            .map(|i| {
                let t = i as f64 * std::f64::consts::TAU / 24.0;
                [1e-200 * t.cos(), 1e-200 * t.sin()]
            })
            .collect();
        let qs: Vec<[f64; 2]> = xs.iter().map(|&x| direct1(&*m, x)).collect();
        for (k, (path, x, info)) in invert_all(&*m, &qs).into_iter().enumerate() {
            let i = k % qs.len();
            let converged = check_honest(&label, &*m, qs[i], &path, x, info);
            // Far inside every domain: never a flag. Where the model fixes the centre (all
            // but a polynomial with a constant term, whose targets are that constant) it
            // is its linear part there: the answer is the point itself, never the centre.
            assert!(
                converged,
                "{label} {path}: tiny target {:?} not inverted: {info:?}",
                qs[i]
            );
            if norm(qs[i]) > 1e-150 {
                continue;
            }
            let err = norm([x[0] - xs[i][0], x[1] - xs[i][1]]);
            assert!(
                err <= TINY_PREIMAGE_TOL * norm(xs[i]),
                "{label} {path}: {:?} -> {x:?}, expected {:?}",
                qs[i],
                xs[i]
            );
        }
    }
}

#[test]
fn huge_targets_are_exact_or_flagged() {
    for (label, m) in models() {
        let mut qs = Vec::new();
        for s in [1e10, 1e100, 1.4e154, 1e200, 1e300] {
            for i in 0..8 {
                let t = i as f64 * std::f64::consts::FRAC_PI_4 + 0.1;
                qs.push([s * t.cos(), s * t.sin()]);
            }
        }
        for (k, (path, x, info)) in invert_all(&*m, &qs).into_iter().enumerate() {
            check_honest(&label, &*m, qs[k % qs.len()], &path, x, info);
        }
    }
}

#[test]
fn points_next_to_a_fold_or_pole_are_exact_or_flagged() {
    let mut checked = 0;
    for (label, m) in models() {
        let r = m.invertible_radius();
        if !r.is_finite() {
            continue;
        }
        let mut qs = Vec::new();
        for d in NEAR_FOLD {
            for i in 0..16 {
                let t = i as f64 * std::f64::consts::FRAC_PI_8 + 0.05;
                let x = [r * (1.0 - d) * t.cos(), r * (1.0 - d) * t.sin()];
                let q = direct1(&*m, x);
                if q[0].is_finite() && q[1].is_finite() {
                    qs.push(q);
                }
            }
        }
        for (k, (path, x, info)) in invert_all(&*m, &qs).into_iter().enumerate() {
            check_honest(&label, &*m, qs[k % qs.len()], &path, x, info);
        }
        checked += 1;
    }
    assert!(checked > 5, "only {checked} examples have a fold or pole");
}

fn fitzgibbon(lambda: f64) -> Box<dyn DynModel> {
    lensdist_core::build(
        "fitzgibbon",
        Direction::Correction,
        &Layout::from_pairs(&[("lambda", 1)]),
        vec![lambda],
    )
    .unwrap()
}

#[test]
fn fitzgibbon_with_a_pole_never_answers_the_centre_for_a_huge_target() {
    // λ < 0: p_u = p_d / (1 + λ r_d²) has a pole at r_d = 1/√−λ, and a target of any
    // size has its preimage just inside it. Up to ~1e5 the closed form meets the
    // tolerance; past it, f cannot be evaluated that close to the pole in float64, and the
    // answer is a flag — never (0, 0) CONVERGED, which |q|² overflowing used to give.
    let m = fitzgibbon(-0.2);
    let pole = 1.0 / 0.2f64.sqrt();
    let mut qs = Vec::new();
    for s in [10.0, 1e3, 1e10, 1e100, 1.4e154, 1e200, 1e307] {
        qs.push([s * 0.6, s * 0.8]);
    }
    for (k, (path, x, info)) in invert_all(&*m, &qs).into_iter().enumerate() {
        let q = qs[k % qs.len()];
        if check_honest("fitzgibbon λ=-0.2", &*m, q, &path, x, info) {
            // |x| = 2|q| / (1 + √(1 + 0.8 |q|²)), inside the pole.
            let expect = 2.0 * norm(q) / (1.0 + (1.0 + 0.8 * norm(q) * norm(q)).sqrt());
            assert!((norm(x) - expect).abs() <= 1e-12 * expect, "{path}: {q:?} -> {x:?}");
            assert!(norm(x) < pole && norm(x) > 0.0, "{path}: {q:?} -> {x:?}");
        }
        if norm(q) <= 1e3 {
            assert_eq!(info.status, Status::Converged, "{path}: {q:?}");
        }
    }
}

#[test]
fn ma_closed_forms_invert_tiny_targets() {
    for id in 1..=9 {
        let name = format!("ma{id}");
        let entry = lensdist_core::registry::entry(&name).unwrap();
        for ex in (entry.examples)() {
            let m = (entry.build)(ex.direction, &ex.layout, ex.params.clone()).unwrap();
            for q in [[1e-200, 0.0], [6e-201, -8e-201], [0.0, 3e-300], [1e-320, 0.0]] {
                let (path, x, info) = invert_all(&*m, &[q]).remove(0);
                assert!(check_honest(&name, &*m, q, &path, x, info), "{name}: {q:?}: {info:?}");
                let err = norm([x[0] - q[0], x[1] - q[1]]);
                // (Subnormal targets carry fewer digits: 1e-320 is exact to ~1e-4.)
                let tol = if norm(q) < f64::MIN_POSITIVE {
                    1e-3
                } else {
                    TINY_PREIMAGE_TOL
                };
                assert!(err <= tol * norm(q), "{name}: {q:?} -> {x:?}");
            }
        }
    }
}

#[test]
fn the_domain_scan_survives_an_overflowing_determinant() {
    // k2 = 4e-292 makes the scan limit ~1e145, where r⁴ overflows: the first sample's
    // determinant is inf. The map is invertible wherever float64 can evaluate it.
    let m = lensdist_core::build(
        "brown",
        Direction::Distortion,
        &Layout::from_pairs(&[("k", 2)]),
        vec![0.25, 4e-292],
    )
    .unwrap();
    let r = m.invertible_radius();
    assert!(r > 1e70, "invertible radius {r:e}");
    // Its determinant 3 k1² r⁴ (1 + …) overflows at r ≈ 2.4e77: that is where it ends.
    assert!(r < 1e78, "invertible radius {r:e}");
    // (Newton from the target takes ~log(|q| / |x|) / log(3/2) steps on this cubic: out to
    // 1e4 they fit in the 100 allowed.)
    let xs: Vec<[f64; 2]> = [0.3, 1.0, 1e3, 1e4].iter().map(|&s| [s * 0.6, -s * 0.8]).collect();
    let qs: Vec<[f64; 2]> = xs.iter().map(|&x| direct1(&*m, x)).collect();
    for (k, (path, x, info)) in invert_all(&*m, &qs).into_iter().enumerate() {
        let i = k % qs.len();
        assert!(
            check_honest("brown k=[0.25, 4e-292]", &*m, qs[i], &path, x, info),
            "{path}: {info:?}"
        );
        assert!(
            norm([x[0] - xs[i][0], x[1] - xs[i][1]]) <= 1e-12 * norm(xs[i]),
            "{path}: {x:?}"
        );
    }
}

#[test]
fn simd_names_parse_and_unknown_ones_are_reported() {
    use lensdist_core::simd::{simd_cap, Simd};
    assert_eq!(simd_cap(None), Ok(None));
    assert_eq!(simd_cap(Some("")), Ok(None));
    assert_eq!(simd_cap(Some("scalar")), Ok(Some(Simd::Baseline)));
    assert_eq!(simd_cap(Some("baseline")), Ok(Some(Simd::Baseline)));
    assert_eq!(simd_cap(Some("sse2")), Ok(Some(Simd::Baseline)));
    assert_eq!(simd_cap(Some("avx2")), Ok(Some(Simd::Avx2)));
    assert_eq!(simd_cap(Some("avx512")), Ok(Some(Simd::Avx512)));
    let err = simd_cap(Some("AVX2")).unwrap_err();
    assert!(
        err.contains("\"AVX2\"") && err.contains("scalar, baseline, sse2, avx2, avx512"),
        "{err}"
    );
}
