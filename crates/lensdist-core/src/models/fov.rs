//! The field-of-view model with extra terms (Grompone von Gioi et al., eq. 3 and Table 1):
//!
//! ```text
//! r' = r f(r),  f(r) = k0 + tan(ω r) / (2 r tan(ω/2)) + k2 r² + k3 r³ + … + kn rⁿ
//! ```
//!
//! Parameters `k0, ω, k2..kn` (layout `k = n + 1`: ω takes the place of k1); ω in radians
//! (the view angle at r = 1, so the model is tied to its unit), k_i in L^-i. The FOV term tends to ω / (2 tan(ω/2)) ≈ 1 at the centre.
//!
//! **Decision.** Eq. 3 alone is f = tan(ω r)/(2 r tan(ω/2)); Table 1's "FOV 3°" lists k0 =
//! 1, ω, k2, k3 and maps the undistorted radius 501.4 px to 1050 px. Only f = k0 + FOV term
//! + k2 r² + k3 r³ reproduces that (501.4 × 2.094 = 1050), so the terms add.

use super::common::{check_params, common_impl, horner, numbered, radius, scale, single_group};
use crate::model::{Direction, Example, Layout, Model, ModelError, ParamSpec};
use crate::scalar::Real;

#[derive(Clone, Debug, PartialEq)]
pub struct Fov {
    direction: Direction,
    params: Vec<f64>,
}

/// Below this |ω r| the FOV term is evaluated by its series (error < 1e-25).
const SERIES_BELOW: f64 = 1e-4;

/// Grompone von Gioi et al., Table 1 ("FOV 3°"), r in units of 1000 px.
pub(crate) const TABLE_1_F3: [f64; 4] = [1.0, 1.0e-3 * 1e3, -2.0e-7 * 1e6, 4.0e-10 * 1e9];

/// tan(t) / (2 tan(ω/2)) / r with t = ω r, finite at r = 0.
#[inline(always)]
fn fov_term<T: Real>(omega: T, r: T) -> T {
    let t = omega * r;
    let half = (omega * 0.5).tan() * 2.0;
    let ratio = if t.re().abs() < SERIES_BELOW {
        // tan(t)/r = ω (1 + t²/3 + 2t⁴/15 + …)
        let t2 = t * t;
        omega * (t2 * (t2 * (2.0 / 15.0) + 1.0 / 3.0) + 1.0)
    } else {
        t.tan() / r
    };
    ratio / half
}

impl Model for Fov {
    const NAME: &'static str = "fov";
    const SUMMARY: &'static str =
        "field of view + extra terms: r' = r (k0 + tan(ω r)/(2 r tan(ω/2)) + k2 r² + …) (Grompone von Gioi et al. eq. 3)";
    const LAYOUT_KEYS: &'static [&'static str] = &["k"];
    common_impl!(group "k", Self::names, Self::units);

    fn from_layout(direction: Direction, layout: &Layout, params: Vec<f64>) -> Result<Self, ModelError> {
        let n = single_group(Self::NAME, layout, "k")?;
        if n < 2 {
            return Err(ModelError("fov: needs at least k0 and ω".into()));
        }
        check_params(Self::NAME, &Self::names(n), &params)?;
        if params[1] == 0.0 {
            return Err(ModelError("fov: ω must not be 0".into()));
        }
        Ok(Fov { direction, params })
    }

    fn examples() -> Vec<Example> {
        let ex = Example::new::<Self>;
        vec![
            // Table 1 maps 0.5014 to the corner radius 1.05.
            ex("grompone-f3", Direction::Distortion, &TABLE_1_F3, 0.6),
            ex("grompone-f3-correction", Direction::Correction, &TABLE_1_F3, 0.6),
            // Close to the classic one-parameter FOV (k0 = 0) as a correction.
            ex("near-classic-omega", Direction::Correction, &[0.1, 0.9], 1.0),
        ]
    }

    #[inline(always)]
    fn map<T: Real>(&self, c: &[T], p: [T; 2]) -> [T; 2] {
        let r = radius(p);
        // k2 r² + … + kn rⁿ = r² · (k2 + k3 r + …)
        let extra = if c.len() > 2 {
            horner(&c[2..], r) * r * r
        } else {
            T::cst(0.0)
        };
        scale(p, c[0] + fov_term(c[1], r) + extra)
    }

    fn radially_symmetric(&self) -> bool {
        true
    }
    fn domain_scan_limit(&self) -> f64 {
        self.domain_end()
    }
    fn domain_end(&self) -> f64 {
        // tan(ω r) has its first pole at ω r = π/2: the model ends there (past it the
        // formula repeats itself on the next branch of tan).
        std::f64::consts::FRAC_PI_2 / self.params[1].abs()
    }
}

impl Fov {
    fn names(n: usize) -> Vec<String> {
        let mut v = vec!["k0".to_string(), "omega".to_string()];
        v.extend(numbered("k", 2, n.saturating_sub(2)));
        v
    }

    fn units(n: usize) -> Vec<String> {
        // ω is the view angle at the unit radius (tan(ω/2) fixes that radius), not a
        // length to the −1: the model does not rescale with the unit, and saying "rad"
        // makes `rescaled` refuse instead of returning a different lens.
        (0..n)
            .map(|i| if i == 1 { "rad".to_string() } else { format!("L^-{i}") })
            .collect()
    }
}
