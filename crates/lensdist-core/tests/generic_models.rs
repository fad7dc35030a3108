//! The shared suite: every registered model × each of its example parameter sets × points
//! at the centre, on the border of the invertible domain and at random.

use lensdist_core::{Direction, DynModel, InverseOptions, PointInfo, Status, REGISTRY};
use proptest::prelude::*;

/// Round trips must be exact to this, relative to max(1, radius) — the 1e-12 in
/// normalized units, scaled for models in mm whose radii reach ~20.
const ROUND_TRIP_TOL: f64 = 1e-12;
/// Central differences with a relative step h ≈ 1e-6 carry error ~h² (truncation) plus
/// ~eps/h (cancellation) ≈ 1e-10 of the Jacobian's scale.
const CENTRAL_DIFF_TOL: f64 = 1e-7;
/// Duals and an analytic override are the same derivative up to rounding order.
const DUAL_VS_ANALYTIC_TOL: f64 = 1e-13;
/// A registry-built model and one built directly run the same code: bit-identical.
const DISPATCH_TOL: f64 = 0.0;
/// Fraction of the domain radius used as "the border" (a point exactly on the fold has a
/// singular Jacobian and no well-conditioned inverse).
const BORDER: f64 = 0.999;

struct Case {
    label: String,
    model: Box<dyn DynModel>,
    radius: f64,
    domain: f64,
}

/// Built once: the domain scans are the expensive part, and the property tests ask for
/// the cases once per generated input.
fn cases() -> &'static [Case] {
    static CASES: std::sync::OnceLock<Vec<Case>> = std::sync::OnceLock::new();
    CASES.get_or_init(build_cases)
}

fn build_cases() -> Vec<Case> {
    let mut out = Vec::new();
    for entry in REGISTRY {
        for ex in (entry.examples)() {
            let model = (entry.build)(ex.direction, &ex.layout, ex.params.clone()).expect("example builds");
            let domain = model.invertible_radius();
            out.push(Case {
                label: format!("{}/{}", entry.name, ex.label),
                model,
                radius: ex.radius.min(BORDER * domain),
                domain,
            });
        }
    }
    assert!(!out.is_empty());
    out
}

fn direct1(m: &dyn DynModel, p: [f64; 2]) -> [f64; 2] {
    let mut o = [0.0; 2];
    m.direct(&p, &mut o, 1);
    o
}

fn inverse1(m: &dyn DynModel, q: [f64; 2], domain: f64) -> ([f64; 2], PointInfo) {
    let mut o = [0.0; 2];
    let mut info = [PointInfo::default()];
    let opts = InverseOptions {
        domain_radius: domain,
        ..Default::default()
    };
    m.inverse(&q, &mut o, &mut info, &opts, 1);
    (o, info[0])
}

fn dist(a: [f64; 2], b: [f64; 2]) -> f64 {
    (a[0] - b[0]).hypot(a[1] - b[1])
}

/// The fixed points every model is checked at: the centre, the border circle, a grid.
fn fixed_points(radius: f64) -> Vec<[f64; 2]> {
    let mut pts = vec![[0.0, 0.0]];
    for i in 0..64 {
        let t = i as f64 * std::f64::consts::TAU / 64.0;
        pts.push([radius * t.cos(), radius * t.sin()]);
    }
    for i in -5..=5 {
        for j in -5..=5 {
            let p = [radius * i as f64 / 7.1, radius * j as f64 / 7.1];
            pts.push(p);
        }
    }
    pts
}

fn check_round_trip(c: &Case, x: [f64; 2]) {
    let tol = ROUND_TRIP_TOL * c.radius.max(1.0);
    let y = direct1(&*c.model, x);
    let (back, info) = inverse1(&*c.model, y, c.domain);
    assert_eq!(
        info.status,
        Status::Converged,
        "{}: {:?} -> {:?}: {:?}",
        c.label,
        x,
        y,
        info
    );
    assert!(
        dist(back, x) <= tol,
        "{}: round trip of {:?} is off by {:e}",
        c.label,
        x,
        dist(back, x)
    );
    let again = direct1(&*c.model, back);
    assert!(dist(again, y) <= tol, "{}: residual {:e}", c.label, dist(again, y));
}

fn check_jacobians(c: &Case, x: [f64; 2]) {
    let m = &*c.model;
    let mut j = [0.0; 4];
    m.jacobian_point(&x, &mut j, 1);
    let mut jd = [0.0; 4];
    m.jacobian_point_dual(&x, &mut jd);
    let scale = j.iter().fold(1.0f64, |a, v| a.max(v.abs()));
    for k in 0..4 {
        assert!(
            (j[k] - jd[k]).abs() <= DUAL_VS_ANALYTIC_TOL * scale,
            "{}: J{k} {} vs dual {}",
            c.label,
            j[k],
            jd[k]
        );
    }
    // At the centre, models with odd powers of |p| (radial, Ma #1, …) are only C¹: the
    // central difference is off by O(h f'(0)) there, so it takes a smaller step.
    let h = if x == [0.0, 0.0] { 1e-8 } else { 1e-6 } * c.radius.max(1.0);
    for col in 0..2 {
        let mut a = x;
        let mut b = x;
        a[col] += h;
        b[col] -= h;
        let (fa, fb) = (direct1(m, a), direct1(m, b));
        for row in 0..2 {
            let fd = (fa[row] - fb[row]) / (2.0 * h);
            assert!(
                (fd - j[2 * row + col]).abs() <= CENTRAL_DIFF_TOL * scale,
                "{}: dF{row}/dx{col} {} vs central difference {}",
                c.label,
                j[2 * row + col],
                fd
            );
        }
    }
    // With respect to the parameters, against central differences of rebuilt models.
    let np = m.params().len();
    let mut jp = vec![0.0; 2 * np];
    m.jacobian_params(&x, &mut jp, 1);
    let entry = lensdist_core::registry::entry(m.name()).unwrap();
    for i in 0..np {
        let v = m.params()[i];
        let hp = 1e-6 * v.abs().max(1e-3);
        let shifted = |d: f64| {
            let mut p = m.params().to_vec();
            p[i] = v + d;
            (entry.build)(m.direction(), &m.layout(), p).unwrap()
        };
        let (fa, fb) = (direct1(&*shifted(hp), x), direct1(&*shifted(-hp), x));
        let pscale = jp.iter().fold(1.0f64, |a, v| a.max(v.abs()));
        for row in 0..2 {
            let fd = (fa[row] - fb[row]) / (2.0 * hp);
            assert!(
                (fd - jp[row * np + i]).abs() <= CENTRAL_DIFF_TOL * pscale,
                "{}: dF{row}/d{} {} vs central difference {}",
                c.label,
                m.param_specs()[i].name,
                jp[row * np + i],
                fd
            );
        }
    }
}

#[test]
fn round_trips_at_centre_border_and_grid() {
    for c in cases() {
        for x in fixed_points(c.radius) {
            check_round_trip(c, x);
        }
    }
}

#[test]
fn jacobians_match_duals_and_central_differences() {
    for c in cases() {
        for x in fixed_points(c.radius).into_iter().step_by(7) {
            check_jacobians(c, x);
        }
    }
}

#[test]
fn every_block_width_agrees_with_the_point_inverse() {
    // The batch kernel inverts blocks of points in lockstep at the width the CPU's vector
    // unit suits; each width must give every point the verdict of the one-point inverse
    // and the same preimage to round-off (a block keeps an unpolished last iterate).
    for c in cases() {
        let tol = ROUND_TRIP_TOL * c.radius.max(1.0);
        let mut pts: Vec<[f64; 2]> = fixed_points(c.radius).iter().map(|&x| direct1(&*c.model, x)).collect();
        // Targets past the fold and non-finite ones, inside blocks of good points.
        pts.insert(5, [f64::NAN, 0.0]);
        if c.domain.is_finite() {
            let far = direct1(&*c.model, [1.5 * c.domain, 0.0]);
            pts.insert(20, far);
        }
        let flat: Vec<f64> = pts.iter().flatten().copied().collect();
        let opts = InverseOptions {
            domain_radius: c.domain,
            ..Default::default()
        };
        for width in lensdist_core::batch::BLOCK_WIDTHS {
            let mut out = vec![0.0; flat.len()];
            let mut info = vec![PointInfo::default(); pts.len()];
            c.model.inverse_at_width(width, &flat, &mut out, &mut info, &opts);
            for (i, &q) in pts.iter().enumerate() {
                let (one, one_info) = inverse1(&*c.model, q, c.domain);
                let got = [out[2 * i], out[2 * i + 1]];
                assert_eq!(
                    info[i].status, one_info.status,
                    "{} width {width}: point {i} {q:?}",
                    c.label
                );
                if one_info.status == Status::Converged {
                    assert!(
                        dist(got, one) <= tol,
                        "{} width {width}: point {i} off by {:e}",
                        c.label,
                        dist(got, one)
                    );
                } else {
                    assert!(
                        got[0].is_nan() && got[1].is_nan(),
                        "{} width {width}: point {i}",
                        c.label
                    );
                }
            }
        }
    }
}

#[test]
fn registry_dispatch_equals_direct_call() {
    use lensdist_core::models::brown::Brown;
    use lensdist_core::Model;
    let d = [-0.266373, -0.038589, 0.001783, -0.000281, 0.238392];
    let direct = Brown::from_opencv(Direction::Distortion, &d).unwrap();
    let via = lensdist_core::build(
        "brown",
        Direction::Distortion,
        &direct.layout(),
        direct.params().to_vec(),
    )
    .unwrap();
    for x in fixed_points(0.8) {
        let a = direct.apply(x);
        let b = direct1(&*via, x);
        assert!(dist(a, b) <= DISPATCH_TOL, "{:?}: {:?} vs {:?}", x, a, b);
    }
}

#[test]
fn points_past_the_fold_are_flagged_or_land_inside() {
    let mut folded = 0;
    for c in cases() {
        if !c.domain.is_finite() {
            continue;
        }
        folded += 1;
        for i in 0..200 {
            let t = i as f64 * 0.0314159;
            let r = c.domain * (1.01 + i as f64 * 0.005);
            let x = [r * t.cos(), r * t.sin()];
            let y = direct1(&*c.model, x);
            if y[0].is_nan() {
                // Past where the model ends (FOV's pole) the direct map has no value.
                continue;
            }
            let (back, info) = inverse1(&*c.model, y, c.domain);
            match info.status {
                Status::Converged => {
                    // The only acceptable answer is the preimage inside the domain.
                    assert!(
                        back[0].hypot(back[1]) <= c.domain,
                        "{}: returned a point past the fold",
                        c.label
                    );
                    assert!(dist(direct1(&*c.model, back), y) <= 1e-10 * r.max(1.0), "{}", c.label);
                }
                Status::OutsideDomain | Status::NotConverged => {
                    assert!(back[0].is_nan() && back[1].is_nan(), "{}: flagged but not NaN", c.label)
                }
                Status::NonFinite => panic!("{}: finite input reported non-finite", c.label),
            }
        }
    }
    assert!(folded > 0, "no example exercises a fold");
}

#[test]
fn radial_fold_matches_the_closed_form() {
    // g(r) = r (1 + k1 r²) folds at 1 + 3 k1 r² = 0.
    let k1: f64 = -0.3;
    let m = lensdist_core::build(
        "brown",
        Direction::Distortion,
        &lensdist_core::Layout::from_pairs(&[("k", 1)]),
        vec![k1],
    )
    .unwrap();
    let expect = (-1.0 / (3.0 * k1)).sqrt();
    assert!(
        (m.invertible_radius() - expect).abs() < 1e-12 * expect,
        "{} vs {}",
        m.invertible_radius(),
        expect
    );
    // Beyond the image of the domain, g(R) = 2R/3, there is no preimage at all.
    let g_max = expect * (1.0 + k1 * expect * expect);
    let (back, info) = inverse1(&*m, [g_max * 1.01, 0.0], m.invertible_radius());
    assert_eq!(info.status, Status::OutsideDomain);
    assert!(back[0].is_nan());
}

#[test]
fn non_finite_input_gives_nan_and_a_flag() {
    for c in cases() {
        for q in [[f64::NAN, 0.1], [0.1, f64::INFINITY], [f64::NEG_INFINITY, f64::NAN]] {
            let (back, info) = inverse1(&*c.model, q, c.domain);
            assert_eq!(info.status, Status::NonFinite);
            assert!(back[0].is_nan() && back[1].is_nan());
            let f = direct1(&*c.model, q);
            assert!(f[0].is_nan() || f[1].is_nan() || f[0].is_infinite() || f[1].is_infinite());
        }
    }
}

proptest! {
    #![proptest_config(ProptestConfig::with_cases(64))]
    #[test]
    fn random_points_round_trip(u in 0.0f64..1.0, t in 0.0f64..std::f64::consts::TAU) {
        for c in cases() {
            let r = c.radius * u.sqrt();
            check_round_trip(c, [r * t.cos(), r * t.sin()]);
        }
    }
}
