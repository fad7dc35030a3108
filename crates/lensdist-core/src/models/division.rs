//! The division model (Grompone von Gioi et al., eq. 2):
//!
//! ```text
//! r' = r / (d0 + d1 r + d2 r² + … + dn rⁿ),  p' = p / D(|p|)
//! ```
//!
//! Parameters `d0..dn` (layout `d = n + 1`); d_i in L^-i. For the one-parameter form in
//! r² with a closed-form inverse, see `fitzgibbon`.

use super::common::{
    check_params, common_impl, horner, inverse_powers, numbered, radial_fold_bound, radius, scale, single_group,
};
use crate::model::{Direction, Example, Layout, Model, ModelError, ParamSpec};
use crate::scalar::Real;

#[derive(Clone, Debug, PartialEq)]
pub struct Division {
    direction: Direction,
    params: Vec<f64>,
}

/// Grompone von Gioi et al., Table 1, r in units of 1000 px.
pub(crate) const TABLE_1_D2: [f64; 3] = [1.0, -0.25e-4 * 1e3, 0.5e-7 * 1e6];
pub(crate) const TABLE_1_D4: [f64; 5] = [1.0, -0.25e-4 * 1e3, 0.5e-7 * 1e6, -1.0e-10 * 1e9, 1.5e-14 * 1e12];

impl Model for Division {
    const NAME: &'static str = "division";
    const SUMMARY: &'static str = "division: r' = r / (d0 + d1 r + d2 r² + …) (Grompone von Gioi et al. eq. 2)";
    const LAYOUT_KEYS: &'static [&'static str] = &["d"];
    const LANE_MAP: bool = true;
    common_impl!(group "d", |n| numbered("d", 0, n), inverse_powers);

    fn from_layout(direction: Direction, layout: &Layout, params: Vec<f64>) -> Result<Self, ModelError> {
        let n = single_group(Self::NAME, layout, "d")?;
        if n == 0 {
            return Err(ModelError("division: needs at least d0".into()));
        }
        check_params(Self::NAME, &numbered("d", 0, n), &params)?;
        if params[0] == 0.0 {
            return Err(ModelError(
                "division: d0 must not be 0 (the map is singular at the centre)".into(),
            ));
        }
        Ok(Division { direction, params })
    }

    fn examples() -> Vec<Example> {
        let ex = Example::new::<Self>;
        vec![
            ex("grompone-d2", Direction::Distortion, &TABLE_1_D2, 1.06),
            ex("grompone-d4", Direction::Distortion, &TABLE_1_D4, 1.06),
            ex("grompone-d2-correction", Direction::Correction, &TABLE_1_D2, 1.06),
            // Strong barrel as a division: r/(1 + 0.5 r²) folds at r = √2.
            ex("barrel-folds", Direction::Distortion, &[1.0, 0.0, 0.5], 1.6),
        ]
    }

    #[inline(always)]
    fn map<T: Real>(&self, c: &[T], p: [T; 2]) -> [T; 2] {
        scale(p, horner(c, radius(p)).recip())
    }

    fn radially_symmetric(&self) -> bool {
        true
    }
    fn domain_scan_limit(&self) -> f64 {
        radial_fold_bound(&[1.0], &self.params)
    }
}
