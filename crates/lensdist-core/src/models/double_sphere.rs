//! The Double Sphere camera model (Usenko, Demmel & Cremers, 3DV 2018), in
//! focal-normalized coordinates p = (x, y) = (X/Z, Y/Z), i.e. the ray (x, y, 1):
//!
//! ```text
//! d1 = √(x² + y² + 1);   k = ξ d1 + 1;   d2 = √(x² + y² + k²)
//! p' = p / (α d2 + (1 − α) k)
//! ```
//!
//! Parameters `xi, alpha` (layout `k = 2`), in the order of Kalibr's `ds` (intrinsics
//! `[xi alpha fu fv pu pv]`; `DoubleSphereProjection.hpp` names them xi1, xi2) and
//! basalt's `ds`. Both are dimensionless and the model is not scale-covariant (the 1 of
//! the ray's z ties it to focal-normalized coordinates), so its units are "1".
//!
//! The paper's projection is valid for z > −w2 d1 with w1 = α/(1 − α) (α ≤ ½) or
//! (1 − α)/α (α > ½) and w2 = (w1 + ξ)/√(2 w1 ξ + ξ² + 1) (eq. 43). Every ray here has
//! z = 1, so that holds everywhere when w2 ≥ 0 (every calibrated camera: ξ ≈ −0.2,
//! α ≈ 0.6) and up to d1 = 1/|w2| otherwise: there the model ends. Ideal points are
//! pinhole-normalized (θ < 90°), so folds are scanned for up to θ = 89.4° (r = 100).

use super::common::{basalt_examples, common_impl, scale, FISHEYE_MAX_RADIUS};
use crate::model::{Direction, Example, Layout, Model, ModelError, ParamSpec};
use crate::scalar::Real;

#[derive(Clone, Debug, PartialEq)]
pub struct DoubleSphere {
    direction: Direction,
    params: Vec<f64>,
}

/// basalt's double sphere calibrations (cam0 of `data/tumvi_512_ds_calib.json` and
/// `data/euroc_ds_calib.json`): the TUM VI 512×512 fisheye (fx ≈ 158.3, the paper's
/// dataset) and the EuRoC MAV 752×480 camera (fx ≈ 349.8).
const TUMVI_512: [f64; 2] = [-0.17213086034353243, 0.5931177593944744];
const EUROC: [f64; 2] = [-0.2409573942178872, 0.566996899163044];

impl DoubleSphere {
    const PARAM_NAMES: &'static [&'static str] = &["xi", "alpha"];
    const PARAM_UNITS: &'static [&'static str] = &["1", "1"];
}

impl Model for DoubleSphere {
    const NAME: &'static str = "double_sphere";
    const SUMMARY: &'static str =
        "Double Sphere (Kalibr/basalt ds): p / (α d2 + (1 − α)(ξ d1 + 1)), d1 = √(r² + 1), d2 = √(r² + (ξ d1 + 1)²)";
    const LAYOUT_KEYS: &'static [&'static str] = &["k"];
    const LANE_MAP: bool = true;
    common_impl!(fixed "k");

    fn examples() -> Vec<Example> {
        // The 752×480 EuRoC frame corner is at a distorted radius ≈ 1.3.
        basalt_examples::<Self>(TUMVI_512, EUROC, 2.0)
    }

    #[inline(always)]
    fn map<T: Real>(&self, c: &[T], p: [T; 2]) -> [T; 2] {
        let (xi, alpha) = (c[0], c[1]);
        let r2 = p[0] * p[0] + p[1] * p[1];
        let d1 = (r2 + 1.0).sqrt();
        let k = xi * d1 + 1.0;
        let d2 = (r2 + k * k).sqrt();
        scale(p, (alpha * d2 + (T::cst(1.0) - alpha) * k).recip())
    }

    fn radially_symmetric(&self) -> bool {
        true
    }

    fn domain_scan_limit(&self) -> f64 {
        FISHEYE_MAX_RADIUS.min(self.domain_end())
    }

    fn domain_end(&self) -> f64 {
        let (xi, alpha) = (self.params[0], self.params[1]);
        let w1 = if alpha <= 0.5 {
            alpha / (1.0 - alpha)
        } else {
            (1.0 - alpha) / alpha
        };
        let w2 = (w1 + xi) / (2.0 * w1 * xi + xi * xi + 1.0).sqrt();
        if w2 >= 0.0 {
            f64::INFINITY
        } else {
            // 1 > |w2| d1 = |w2| √(r² + 1)
            (1.0 / (w2 * w2) - 1.0).max(0.0).sqrt()
        }
    }
}
