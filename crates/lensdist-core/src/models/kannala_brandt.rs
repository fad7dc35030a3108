//! The equidistant fisheye / Kannala–Brandt model (OpenCV `fisheye`, ROS `equidistant`,
//! Kalibr `equidistant`, COLMAP `OPENCV_FISHEYE`), in focal-normalized coordinates:
//!
//! ```text
//! θ = atan(r), r = |p|;   θ_d = θ (1 + k1 θ² + k2 θ⁴ + k3 θ⁶ + k4 θ⁸);   p' = p θ_d / r
//! ```
//!
//! Parameters k1..kn (usually four; layout `k = n`), dimensionless (θ is an angle). Ideal
//! points are pinhole-normalized, so θ < 90°; the model is scanned for folds up to
//! θ = 89.4° (r = 100), past which it is not meant to be used.

use super::common::{check_params, common_impl, numbered, root_bound, scale, single_group};
use crate::model::{Direction, Example, Layout, Model, ModelError, ParamSpec};
use crate::scalar::{poly1, Real};

#[derive(Clone, Debug, PartialEq)]
pub struct KannalaBrandt {
    direction: Direction,
    params: Vec<f64>,
}

/// Largest normalized radius scanned (θ = atan(100) = 89.43°).
const MAX_RADIUS: f64 = 100.0;

impl Model for KannalaBrandt {
    const NAME: &'static str = "kannala_brandt";
    const SUMMARY: &'static str = "equidistant fisheye / Kannala–Brandt: θ_d = θ (1 + k1 θ² + … ), θ = atan(r)";
    const LAYOUT_KEYS: &'static [&'static str] = &["k"];
    common_impl!(group "k", |n| numbered("k", 1, n), |n| vec!["1".to_string(); n]);

    fn from_layout(direction: Direction, layout: &Layout, params: Vec<f64>) -> Result<Self, ModelError> {
        let n = single_group(Self::NAME, layout, "k")?;
        check_params(Self::NAME, &numbered("k", 1, n), &params)?;
        Ok(KannalaBrandt { direction, params })
    }

    fn examples() -> Vec<Example> {
        let ex = Example::new::<Self>;
        vec![
            // A T265-class fisheye (OpenCV fisheye calibration of a ~165° lens).
            ex(
                "fisheye-165",
                Direction::Distortion,
                &[-0.0139, 0.0478, -0.0467, 0.0093],
                3.0,
            ),
            ex("equidistant-plain", Direction::Distortion, &[], 5.0),
            ex(
                "fisheye-as-correction",
                Direction::Correction,
                &[-0.0139, 0.0478, -0.0467, 0.0093],
                1.0,
            ),
        ]
    }

    #[inline(always)]
    fn map<T: Real>(&self, k: &[T], p: [T; 2]) -> [T; 2] {
        let r2 = p[0] * p[0] + p[1] * p[1];
        let r = r2.sqrt_or_zero();
        let ratio = if r.re() < 1e-8 {
            // θ / r = 1 − r²/3 + …, θ_d / θ = 1 + k1 θ² + …: both 1 + O(r²) at the centre.
            poly1(k, r2) * (T::cst(1.0) - r2 * (1.0 / 3.0))
        } else {
            let theta = r.atan();
            theta * poly1(k, theta * theta) / r
        };
        scale(p, ratio)
    }

    fn radially_symmetric(&self) -> bool {
        true
    }
    fn domain_scan_limit(&self) -> f64 {
        // dθ_d/dθ = 1 + 3 k1 θ² + 5 k2 θ⁴ + …: a fold needs a root θ² within Fujiwara's bound.
        let mut d = vec![1.0];
        d.extend(self.params.iter().enumerate().map(|(i, &k)| (2 * i + 3) as f64 * k));
        let theta = root_bound(&d).sqrt();
        if theta < MAX_RADIUS.atan() {
            theta.tan()
        } else {
            MAX_RADIUS
        }
    }
}
