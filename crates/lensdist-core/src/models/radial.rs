//! The radial model with all powers of r (Grompone von Gioi et al., eq. 1):
//!
//! ```text
//! r' = r f(r),  f(r) = k0 + k1 r + k2 r² + … + kn rⁿ,  p' = p f(|p|)
//! ```
//!
//! Parameters `k0..kn` (layout `k = n + 1`); k_i in L^-i. k0 is a scale; odd powers make f
//! depend on |p| itself, not only on |p|². The centre of distortion is the origin: a
//! centre elsewhere is a change of coordinates (see `ld.model(..., center=)`).

use super::common::{
    check_params, common_impl, horner, inverse_powers, numbered, radial_fold_bound, radius, scale, single_group,
};
use crate::model::{Direction, Example, Layout, Model, ModelError, ParamSpec};
use crate::scalar::Real;

#[derive(Clone, Debug, PartialEq)]
pub struct Radial {
    direction: Direction,
    params: Vec<f64>,
}

/// Grompone von Gioi et al., Table 1, with r in units of 1000 px (k_i · 1000^i): the
/// distortions of an 1761 × 1174 image, whose corner lies at r ≈ 1.058.
pub(crate) const TABLE_1_R2: [f64; 3] = [1.0, 0.25e-4 * 1e3, -0.5e-7 * 1e6];
pub(crate) const TABLE_1_R4: [f64; 5] = [1.0, 0.25e-4 * 1e3, -0.5e-7 * 1e6, 1.0e-10 * 1e9, -1.5e-14 * 1e12];

impl Model for Radial {
    const NAME: &'static str = "radial";
    const SUMMARY: &'static str = "radial, all powers: r' = r (k0 + k1 r + k2 r² + …) (Grompone von Gioi et al. eq. 1)";
    const LAYOUT_KEYS: &'static [&'static str] = &["k"];
    const LANE_MAP: bool = true;
    common_impl!(group "k", |n| numbered("k", 0, n), inverse_powers);

    fn from_layout(direction: Direction, layout: &Layout, params: Vec<f64>) -> Result<Self, ModelError> {
        let n = single_group(Self::NAME, layout, "k")?;
        if n == 0 {
            return Err(ModelError("radial: needs at least k0".into()));
        }
        check_params(Self::NAME, &numbered("k", 0, n), &params)?;
        Ok(Radial { direction, params })
    }

    fn examples() -> Vec<Example> {
        let ex = Example::new::<Self>;
        vec![
            ex("grompone-r2", Direction::Distortion, &TABLE_1_R2, 1.06),
            ex("grompone-r4", Direction::Distortion, &TABLE_1_R4, 1.06),
            ex("grompone-r4-correction", Direction::Correction, &TABLE_1_R4, 1.06),
            // Barrel with a fold at r = 1/√1.2 ≈ 0.913, inside the radius.
            ex("barrel-folds", Direction::Distortion, &[1.0, 0.0, -0.4], 1.0),
        ]
    }

    #[inline(always)]
    fn map<T: Real>(&self, c: &[T], p: [T; 2]) -> [T; 2] {
        scale(p, horner(c, radius(p)))
    }

    fn radially_symmetric(&self) -> bool {
        true
    }
    fn domain_scan_limit(&self) -> f64 {
        radial_fold_bound(&self.params, &[1.0])
    }
}
