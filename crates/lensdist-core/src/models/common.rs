//! What several model files share: the `Model` methods every model writes alike
//! ([`common_impl!`]), parameter checks with one wording for a wrong count
//! ([`count_error`]), polynomial helpers and the scan limit of a radial profile.

use crate::model::{Direction, Example, Layout, Model, ModelError, ParamSpec};
use crate::scalar::Real;

/// The `Model` methods every model writes alike, for a struct with the fields
/// `direction: Direction` and `params: Vec<f64>` (`direction` and `params` always):
///
/// * `common_impl!(fixed "k")`: a fixed set of parameters in the one layout group `"k"`,
///   named and given units by the struct's consts `PARAM_NAMES` and `PARAM_UNITS`; also
///   `from_layout`, `layout_for_count`, `layout` and `param_specs`.
/// * `common_impl!(group "k", names, units)`: one group of any length, `names(n)` and
///   `units(n)` the names and units of `n` parameters; also `layout_for_count`, `layout`
///   and `param_specs` (the model checks its own `from_layout`: each needs its own
///   minimum count and values).
/// * `common_impl!(layout |m| expr, specs |m| expr)`: any other layout, `layout` and
///   `param_specs` given as expressions of the model `m`.
macro_rules! common_impl {
    (fixed $key:literal) => {
        fn from_layout(direction: Direction, layout: &Layout, params: Vec<f64>) -> Result<Self, ModelError> {
            $crate::models::common::fixed_group(Self::NAME, layout, $key, Self::PARAM_NAMES.len())?;
            $crate::models::common::check_params(
                Self::NAME,
                &$crate::models::common::owned(Self::PARAM_NAMES),
                &params,
            )?;
            Ok(Self { direction, params })
        }
        fn layout_for_count(n: usize) -> Result<Layout, ModelError> {
            $crate::models::common::fixed_count(Self::NAME, $key, Self::PARAM_NAMES.len(), n)
        }
        $crate::models::common::common_impl!(
            layout | _m | Layout::from_pairs(&[($key, Self::PARAM_NAMES.len())]),
            specs
                | _m
                | $crate::models::common::specs(
                    $crate::models::common::owned(Self::PARAM_NAMES),
                    $crate::models::common::owned(Self::PARAM_UNITS),
                )
        );
    };
    (group $key:literal, $names:expr, $units:expr) => {
        fn layout_for_count(n: usize) -> Result<Layout, ModelError> {
            Ok(Layout::from_pairs(&[($key, n)]))
        }
        $crate::models::common::common_impl!(
            layout | m | Layout::from_pairs(&[($key, m.params.len())]),
            specs | m | $crate::models::common::specs(($names)(m.params.len()), ($units)(m.params.len()))
        );
    };
    (layout |$m:ident| $layout:expr, specs |$n:ident| $specs:expr) => {
        fn direction(&self) -> Direction {
            self.direction
        }
        fn params(&self) -> &[f64] {
            &self.params
        }
        fn layout(&self) -> Layout {
            let $m = self;
            $layout
        }
        fn param_specs(&self) -> Vec<ParamSpec> {
            let $n = self;
            $specs
        }
    };
}
pub(crate) use common_impl;

/// The one wording of a wrong parameter count: "eucm: expected 2 parameters, got 3".
pub(crate) fn count_error(model: &str, expected: usize, got: impl std::fmt::Display) -> ModelError {
    let s = if expected == 1 { "" } else { "s" };
    ModelError(format!("{model}: expected {expected} parameter{s}, got {got}"))
}

/// Owned copies of a model's parameter names or units.
pub(crate) fn owned(names: &[&str]) -> Vec<String> {
    names.iter().map(|s| s.to_string()).collect()
}

/// The units `L^-0, L^-1, …` of `n` coefficients of the powers r⁰, r¹, … of a length.
pub(crate) fn inverse_powers(n: usize) -> Vec<String> {
    (0..n).map(|i| format!("L^-{i}")).collect()
}

/// basalt's TUM VI 512 and EuRoC calibrations of a model of the unified-camera family
/// (EUCM, double sphere), as the shared suite runs them: the TUM VI fisheye (a ~195° lens)
/// to r = 5 — ideal points are pinhole-normalized (θ < 90°) and r = 5 is θ = 79° — the
/// EuRoC camera to just past its frame corner, `euroc_radius`, and the TUM VI parameters
/// as a correction model to r = 1.
pub(crate) fn basalt_examples<M: Model>(tumvi_512: [f64; 2], euroc: [f64; 2], euroc_radius: f64) -> Vec<Example> {
    let ex = Example::new::<M>;
    vec![
        ex("tumvi-512", Direction::Distortion, &tumvi_512, 5.0),
        ex("euroc", Direction::Distortion, &euroc, euroc_radius),
        ex("tumvi-512-as-correction", Direction::Correction, &tumvi_512, 1.0),
    ]
}

/// `c0 + c1 r + c2 r² + …` by Horner, in the parameters' scalar type.
#[inline(always)]
pub(crate) fn horner<T: Real>(c: &[T], r: T) -> T {
    let mut acc = T::cst(0.0);
    for &ci in c.iter().rev() {
        acc = acc * r + ci;
    }
    acc
}

/// `p · f`: the radial displacement of every radially symmetric model.
#[inline(always)]
pub(crate) fn scale<T: Real>(p: [T; 2], f: T) -> [T; 2] {
    [p[0] * f, p[1] * f]
}

/// |p| with a zero derivative at the centre (see [`Real::sqrt_or_zero`]).
#[inline(always)]
pub(crate) fn radius<T: Real>(p: [T; 2]) -> T {
    (p[0] * p[0] + p[1] * p[1]).sqrt_or_zero()
}

/// `prefix1..prefixN` (or from `first`).
pub(crate) fn numbered(prefix: &str, first: usize, n: usize) -> Vec<String> {
    (first..first + n).map(|i| format!("{prefix}{i}")).collect()
}

/// Checks the parameter count and finiteness; errors name the model and the parameter.
pub(crate) fn check_params(model: &str, names: &[String], params: &[f64]) -> Result<(), ModelError> {
    if params.len() != names.len() {
        let mut err = count_error(model, names.len(), params.len());
        if !names.is_empty() {
            err.0 += &format!(" (the parameters are {})", names.join(", "));
        }
        return Err(err);
    }
    if let Some(i) = params.iter().position(|v| !v.is_finite()) {
        return Err(ModelError(format!(
            "{model}: parameter {} is {}, not a finite number",
            names[i], params[i]
        )));
    }
    Ok(())
}

/// Specs from names and units.
pub(crate) fn specs(names: Vec<String>, units: Vec<String>) -> Vec<ParamSpec> {
    names
        .into_iter()
        .zip(units)
        .map(|(n, u)| ParamSpec::new(n, u))
        .collect()
}

/// The single group `key` of a layout, checked against the model's groups.
pub(crate) fn single_group(model: &str, layout: &Layout, key: &str) -> Result<usize, ModelError> {
    layout.check_keys(model, &[key])?;
    Ok(layout.get(key))
}

/// A bound on the moduli of the roots of `a[0] + a[1] s + …` (Fujiwara's,
/// 2·max |a_{n−i}/a_n|^{1/i} with the last term halved); 0 when constant.
///
/// Unlike Cauchy's 1 + max |a_i/a_n| it is homogeneous: substituting s → λs scales it by λ
/// exactly, so a model written in other units gets the same domain scan in those units.
pub(crate) fn root_bound(a: &[f64]) -> f64 {
    let Some(n) = a.iter().rposition(|&c| c != 0.0) else {
        return 0.0;
    };
    if n == 0 {
        return 0.0;
    }
    let lead = a[n].abs();
    let mut bound: f64 = 0.0;
    for i in 1..=n {
        let mut c = a[n - i].abs() / lead;
        if i == n {
            c *= 0.5;
        }
        bound = bound.max(c.powf(1.0 / i as f64));
    }
    2.0 * bound
}

pub(crate) fn poly_mul(a: &[f64], b: &[f64]) -> Vec<f64> {
    let mut out = vec![0.0; a.len() + b.len() - 1];
    for (i, x) in a.iter().enumerate() {
        for (j, y) in b.iter().enumerate() {
            out[i + j] += x * y;
        }
    }
    out
}

pub(crate) fn poly_deriv(a: &[f64]) -> Vec<f64> {
    if a.len() <= 1 {
        return vec![0.0];
    }
    a.iter().enumerate().skip(1).map(|(i, c)| i as f64 * c).collect()
}

pub(crate) fn poly_add(a: &[f64], b: &[f64], scale_b: f64) -> Vec<f64> {
    let mut out = vec![0.0; a.len().max(b.len())];
    for (i, x) in a.iter().enumerate() {
        out[i] += x;
    }
    for (i, y) in b.iter().enumerate() {
        out[i] += scale_b * y;
    }
    out
}

/// A radius past every fold and pole of g(r) = r N(r) / D(r) (N, D ascending in r): the
/// larger of Fujiwara's bounds on the roots of the numerator of g′, (N + r N′) D − r N D′,
/// and on those of D, doubled so that a fold at the bound itself is inside the scan.
/// Rigorous, since a fold needs g′ = 0 and a pole needs D = 0.
pub(crate) fn radial_fold_bound(num: &[f64], den: &[f64]) -> f64 {
    let rn = poly_mul(&[0.0, 1.0], num);
    let dg = poly_add(&poly_mul(&poly_deriv(&rn), den), &poly_mul(&rn, &poly_deriv(den)), -1.0);
    2.0 * root_bound(&dg).max(root_bound(den))
}

/// Ten times the radius at which the strongest term of degree d ≥ 2 (coefficient size
/// `sizes[d]`) reaches the size of the linear part `linear`: past it the map is dominated
/// by its nonlinear terms and is not used as a lens model. A heuristic, as for Brown's
/// non-radial terms; the fold scan within it is exact.
pub(crate) fn nonlinear_reach(linear: f64, sizes: &[f64]) -> f64 {
    let mut reach = f64::INFINITY;
    for (d, &a) in sizes.iter().enumerate().skip(2) {
        if a > 0.0 {
            reach = reach.min((linear / a).powf(1.0 / (d - 1) as f64));
        }
    }
    10.0 * reach
}

/// Checks the one group `key` of a model with a fixed set of `n` parameters.
pub(crate) fn fixed_group(model: &str, layout: &Layout, key: &str, n: usize) -> Result<(), ModelError> {
    layout.check_keys(model, &[key])?;
    if layout.get(key) != n {
        return Err(count_error(model, n, format!("layout {key}={}", layout.get(key))));
    }
    Ok(())
}

/// The layout of a model with a fixed set of `n` parameters in group `key`, from a count.
pub(crate) fn fixed_count(model: &str, key: &str, n: usize, got: usize) -> Result<Layout, ModelError> {
    if got != n {
        return Err(count_error(model, n, got));
    }
    Ok(Layout::from_pairs(&[(key, n)]))
}

/// The largest pinhole-normalized radius a fisheye model is scanned to: θ = atan(100) =
/// 89.43°. Ideal points are pinhole-normalized, so θ < 90° always; past this the model is
/// not meant to be used (the same cap as Kannala–Brandt's).
pub(crate) const FISHEYE_MAX_RADIUS: f64 = 100.0;

/// The pinhole radius tan θ of an angle bound θ, capped at [`FISHEYE_MAX_RADIUS`]; `inf`
/// for θ = 0 (no term that could fold).
pub(crate) fn fisheye_scan_radius(theta: f64) -> f64 {
    if theta == 0.0 {
        f64::INFINITY
    } else if theta < FISHEYE_MAX_RADIUS.atan() {
        theta.tan()
    } else {
        FISHEYE_MAX_RADIUS
    }
}

/// θ / r with θ = atan(r), as a function of r²: the equidistant projection's factor
/// (COLMAP's `FisheyeFromNormal`), by its series 1 − r²/3 below r = 1e-8 so that it and
/// its derivatives stay finite at the centre.
#[inline(always)]
pub(crate) fn atan_ratio<T: Real>(r2: T) -> T {
    if r2.re() < 1e-16 {
        // atan(r)/r = 1 − r²/3 + r⁴/5 − …; the r⁴ term is below 1e-32 here.
        T::cst(1.0) - r2 * (1.0 / 3.0)
    } else {
        let r = r2.sqrt();
        r.atan() / r
    }
}
