//! The Enhanced Unified Camera Model (Khomutenko, Garcia & Martinet, 2016), in
//! focal-normalized coordinates p = (x, y) = (X/Z, Y/Z), i.e. the ray (x, y, 1):
//!
//! ```text
//! d = √(β (x² + y²) + 1);   p' = p / (α d + 1 − α)
//! ```
//!
//! Parameters `alpha, beta` (layout `k = 2`), in the order of COLMAP's `EUCM` (`fx, fy,
//! cx, cy, alpha, beta`, `src/colmap/sensor/models.h`), Kalibr's `eucm` (intrinsics
//! `[alpha beta fu fv pu pv]`, `ExtendedUnifiedProjection.hpp`) and basalt's `eucm`. α is
//! dimensionless and β in L⁻²: coordinates λ times larger with β/λ² give the same lens
//! (d is unchanged), so the model rescales like a polynomial one.
//!
//! The 2D map is r ↦ r / D(r) with D = α d + 1 − α, and dr'/dr = (α/d + 1 − α)/D²: for
//! α ∈ [0, 1] and β ≥ 0 (every calibrated camera; COLMAP rejects others) it never folds
//! and never ends. Outside that range it folds at d = α/(α − 1), has a pole at
//! d = (α − 1)/α, and for β < 0 ends where β r² + 1 = 0; all three are closed forms.

use super::common::{basalt_examples, common_impl, scale};
use crate::model::{Direction, Example, Layout, Model, ModelError, ParamSpec};
use crate::scalar::Real;

#[derive(Clone, Debug, PartialEq)]
pub struct Eucm {
    direction: Direction,
    params: Vec<f64>,
}

/// basalt's EUCM calibrations (`data/tumvi_512_eucm_calib.json` and
/// `data/euroc_eucm_calib.json`, cam0): the TUM VI 512×512 fisheye (fx ≈ 191.1, a ~195°
/// lens) and the EuRoC MAV 752×480 camera (fx ≈ 460.8).
const TUMVI_512: [f64; 2] = [0.6291060881178562, 1.0418067381860868];
const EUROC: [f64; 2] = [0.5903365915227143, 1.127468196965374];

impl Eucm {
    const PARAM_NAMES: &'static [&'static str] = &["alpha", "beta"];
    const PARAM_UNITS: &'static [&'static str] = &["L^0", "L^-2"];

    /// The radius r > 0 at which d = √(β r² + 1) takes the value `d`, if any.
    fn radius_at(&self, d: f64) -> Option<f64> {
        let beta = self.params[1];
        let r2 = (d * d - 1.0) / beta;
        (d > 0.0 && r2 > 0.0 && r2.is_finite()).then(|| r2.sqrt())
    }
}

impl Model for Eucm {
    const NAME: &'static str = "eucm";
    const SUMMARY: &'static str =
        "Enhanced Unified Camera Model (COLMAP EUCM, Kalibr/basalt eucm): p / (α √(β r² + 1) + 1 − α)";
    const LAYOUT_KEYS: &'static [&'static str] = &["k"];
    const LANE_MAP: bool = true;
    common_impl!(fixed "k");

    fn examples() -> Vec<Example> {
        // The 752×480 EuRoC frame corner is at a distorted radius ≈ 0.97, ideal ≈ 1.2.
        basalt_examples::<Self>(TUMVI_512, EUROC, 1.3)
    }

    #[inline(always)]
    fn map<T: Real>(&self, c: &[T], p: [T; 2]) -> [T; 2] {
        let (alpha, beta) = (c[0], c[1]);
        let d = ((p[0] * p[0] + p[1] * p[1]) * beta + 1.0).sqrt();
        scale(p, (alpha * d - alpha + 1.0).recip())
    }

    fn radially_symmetric(&self) -> bool {
        true
    }

    fn domain_scan_limit(&self) -> f64 {
        // dr'/dr = 0 at d = α/(α − 1); twice that radius, so that the fold is inside the
        // scan (it scales with the unit: d is invariant, r ∝ 1/√β).
        let alpha = self.params[0];
        match self.radius_at(alpha / (alpha - 1.0)) {
            Some(r) => 2.0 * r,
            None => f64::INFINITY,
        }
    }

    fn domain_end(&self) -> f64 {
        let (alpha, beta) = (self.params[0], self.params[1]);
        // The pole D = 0 at d = (α − 1)/α, and the end of the square root for β < 0.
        let pole = self.radius_at((alpha - 1.0) / alpha).unwrap_or(f64::INFINITY);
        let root = if beta < 0.0 {
            (-1.0 / beta).sqrt()
        } else {
            f64::INFINITY
        };
        pole.min(root)
    }
}
