//! COLMAP's `THIN_PRISM_FISHEYE` (Weng et al. 1992's thin prism on the equidistant
//! fisheye), in focal-normalized coordinates p = (x, y) = (X/Z, Y/Z):
//!
//! ```text
//! θ = atan(r), r = |p|;   (u, v) = (θ / r) · p;   ρ² = u² + v² (= θ²)
//! R  = 1 + k1 ρ² + k2 ρ⁴ + k3 ρ⁶ + k4 ρ⁸
//! x' = u R + 2 p1 u v + p2 (ρ² + 2u²) + sx1 ρ²
//! y' = v R + 2 p2 u v + p1 (ρ² + 2v²) + sy1 ρ²
//! ```
//!
//! Parameters in COLMAP's order after fx, fy, cx, cy: `k1, k2, p1, p2, k3, k4, sx1, sy1`
//! (layout `k = 8`), all dimensionless: they multiply powers of the angle θ, not of a
//! length, so they do not rescale with the unit. Checked against COLMAP's
//! `src/colmap/sensor/models.h` (`ThinPrismFisheyeCameraModel::Distortion` after
//! `FisheyeFromNormal`); written here from the formula, not from that code.
//!
//! Without p and s it is Kannala–Brandt with four terms (COLMAP's `OPENCV_FISHEYE`).
//! Scanned for folds up to θ = 89.4° (r = 100), like Kannala–Brandt.

use super::common::{atan_ratio, common_impl, fisheye_scan_radius, root_bound};
use crate::model::{Direction, Example, Layout, Model, ModelError, ParamSpec};
use crate::scalar::Real;

#[derive(Clone, Debug, PartialEq)]
pub struct ThinPrismFisheye {
    direction: Direction,
    params: Vec<f64>,
}

impl ThinPrismFisheye {
    const PARAM_NAMES: &'static [&'static str] = &["k1", "k2", "p1", "p2", "k3", "k4", "sx1", "sy1"];
    const PARAM_UNITS: &'static [&'static str] = &["1"; 8];
}

/// A real Kannala–Brandt calibration for the radial part: an Intel RealSense T265
/// fisheye's k1..k4 (basalt `data/t265_kb4_calib.json`, cam0, 848×800, fx ≈ 286.6),
/// which is exactly `THIN_PRISM_FISHEYE`'s k1, k2, k3, k4.
const T265_K: [f64; 4] = [
    -0.006762412326815424,
    0.045170283325720008,
    -0.043515167278210638,
    0.008374959821591333,
];

impl Model for ThinPrismFisheye {
    const NAME: &'static str = "thin_prism_fisheye";
    const SUMMARY: &'static str =
        "COLMAP THIN_PRISM_FISHEYE: equidistant θ = atan(r), radial k1..k4 in θ², tangential p1 p2, thin prism sx1 sy1";
    const LAYOUT_KEYS: &'static [&'static str] = &["k"];
    common_impl!(fixed "k");

    fn examples() -> Vec<Example> {
        let ex = Example::new::<Self>;
        let [k1, k2, k3, k4] = T265_K;
        vec![
            // The T265's radial part with tangential and prism terms of the size COLMAP
            // fits to such lenses (1e-4..1e-3; illustrative values, not one calibration).
            // The lens sees past θ = 90° (its frame corner is at θ_d ≈ 2 rad); ideal points
            // are pinhole-normalized, so θ < 90°: r = 5 is θ = 79°.
            ex(
                "t265-radial-with-prism",
                Direction::Distortion,
                &[k1, k2, 4.0e-4, -2.5e-4, k3, k4, 6.0e-4, -3.0e-4],
                5.0,
            ),
            // The radial part alone: Kannala–Brandt through COLMAP's parameter order.
            ex(
                "t265-radial-only",
                Direction::Distortion,
                &[k1, k2, 0.0, 0.0, k3, k4, 0.0, 0.0],
                5.0,
            ),
            ex(
                "t265-as-correction",
                Direction::Correction,
                &[k1, k2, 4.0e-4, -2.5e-4, k3, k4, 6.0e-4, -3.0e-4],
                1.0,
            ),
        ]
    }

    #[inline(always)]
    fn map<T: Real>(&self, c: &[T], p: [T; 2]) -> [T; 2] {
        let (k1, k2, p1, p2, k3, k4, sx1, sy1) = (c[0], c[1], c[2], c[3], c[4], c[5], c[6], c[7]);
        let f = atan_ratio(p[0] * p[0] + p[1] * p[1]);
        let (u, v) = (p[0] * f, p[1] * f);
        let (u2, v2, uv) = (u * u, v * v, u * v);
        let rho2 = u2 + v2;
        let radial = T::cst(1.0) + rho2 * (k1 + rho2 * (k2 + rho2 * (k3 + rho2 * k4)));
        [
            u * radial + uv * p1 * 2.0 + (rho2 + u2 * 2.0) * p2 + rho2 * sx1,
            v * radial + uv * p2 * 2.0 + (rho2 + v2 * 2.0) * p1 + rho2 * sy1,
        ]
    }

    fn radially_symmetric(&self) -> bool {
        [2, 3, 6, 7].iter().all(|&i| self.params[i] == 0.0)
    }

    fn domain_scan_limit(&self) -> f64 {
        let c = &self.params;
        // dθ_d/dθ of the radial part, 1 + 3 k1 θ² + 5 k2 θ⁴ + 7 k3 θ⁶ + 9 k4 θ⁸: a radial
        // fold needs a root θ² within Fujiwara's bound (θ ↦ r is monotonic, so folds in θ
        // are folds in r).
        let mut theta = root_bound(&[1.0, 3.0 * c[0], 5.0 * c[1], 7.0 * c[4], 9.0 * c[5]]).sqrt();
        // The tangential and prism terms, of size |c| θ² against θ, matter from θ ≈ 1/|c|
        // on: ten times past that, as for Brown's (a heuristic; the scan inside is exact).
        for &s in &[c[2], c[3], c[6], c[7]] {
            if s != 0.0 {
                theta = theta.max(10.0 / s.abs());
            }
        }
        // Twice the bound: a one-term model folds exactly at it.
        fisheye_scan_radius(2.0 * theta)
    }
}
