//! Fitzgibbon's one-parameter division model, with its closed-form inverse:
//!
//! ```text
//! p_u = p_d / (1 + λ r_d²)                   (the direct map: a correction model)
//! p_d = p_u · 2 / (1 + √(1 − 4 λ r_u²))       (its inverse; none where 4 λ r_u² > 1)
//! ```
//!
//! λ in L^-2. The inverse is the root of λ r_u r_d² − r_d + r_u = 0 that tends to r_u as
//! λ → 0, written without cancellation; it exists up to the fold r_d = 1/√λ (λ > 0).

use super::common::{common_impl, radial_fold_bound, scale};
use crate::model::{Direction, Example, Layout, Model, ModelError, ParamSpec};
use crate::scalar::Real;

#[derive(Clone, Debug, PartialEq)]
pub struct Fitzgibbon {
    direction: Direction,
    params: Vec<f64>,
}

impl Fitzgibbon {
    const PARAM_NAMES: &'static [&'static str] = &["lambda"];
    const PARAM_UNITS: &'static [&'static str] = &["L^-2"];
}

impl Model for Fitzgibbon {
    const NAME: &'static str = "fitzgibbon";
    const SUMMARY: &'static str = "Fitzgibbon's division model p_u = p_d / (1 + λ r_d²), closed-form inverse";
    const LAYOUT_KEYS: &'static [&'static str] = &["lambda"];
    const LANE_MAP: bool = true;
    const DEFAULT_DIRECTION: Direction = Direction::Correction;
    common_impl!(fixed "lambda");

    fn examples() -> Vec<Example> {
        let ex = Example::new::<Self>;
        vec![
            // Barrel correction (λ < 0 pushes distorted points outwards).
            ex("barrel", Direction::Correction, &[-0.2], 1.2),
            // λ > 0 folds at r = 1/√λ ≈ 0.707, inside the radius.
            ex("folds", Direction::Correction, &[2.0], 1.0),
            ex("as-distortion", Direction::Distortion, &[0.15], 1.0),
        ]
    }

    #[inline(always)]
    fn map<T: Real>(&self, c: &[T], p: [T; 2]) -> [T; 2] {
        let s = p[0] * p[0] + p[1] * p[1];
        scale(p, (c[0] * s + 1.0).recip())
    }

    fn radially_symmetric(&self) -> bool {
        true
    }
    fn domain_scan_limit(&self) -> f64 {
        radial_fold_bound(&[1.0], &[1.0, 0.0, self.params[0]])
    }

    fn has_closed_form_inverse(&self) -> bool {
        true
    }
    fn closed_form_inverse(&self, q: [f64; 2]) -> Option<[f64; 2]> {
        let lambda = self.params[0];
        let qn = crate::invert::norm(q);
        // Past |q| = 1 the factor is written as 2u / (u + √(u² − 4λ)) with u = 1/|q|, the
        // same number, so that |q|² never overflows: with λ < 0 a target of 1e200 has its
        // preimage next to the pole at 1/√−λ, not at the centre.
        let f = if qn <= 1.0 {
            let disc = 1.0 - 4.0 * lambda * qn * qn;
            if disc < 0.0 {
                return Some([f64::NAN, f64::NAN]);
            }
            2.0 / (1.0 + disc.sqrt())
        } else {
            let u = 1.0 / qn;
            let disc = u * u - 4.0 * lambda;
            if disc < 0.0 {
                return Some([f64::NAN, f64::NAN]);
            }
            2.0 * u / (u + disc.sqrt())
        };
        Some([q[0] * f, q[1] * f])
    }
}
