//! COLMAP's `RAD_TAN_THIN_PRISM_FISHEYE`, Project Aria's `FisheyeRadTanThinPrism`
//! ("Fisheye624"), in focal-normalized coordinates p = (x, y) = (X/Z, Y/Z):
//!
//! ```text
//! θ = atan(r), r = |p|;   (u, v) = (θ / r) · p;   θ² = u² + v²
//! (x_r, y_r) = (1 + k0 θ² + k1 θ⁴ + k2 θ⁶ + k3 θ⁸ + k4 θ¹⁰ + k5 θ¹²) · (u, v);   ρ² = x_r² + y_r²
//! x' = x_r + 2 p1 x_r y_r + p0 (ρ² + 2 x_r²) + s0 ρ² + s1 ρ⁴
//! y' = y_r + 2 p0 x_r y_r + p1 (ρ² + 2 y_r²) + s2 ρ² + s3 ρ⁴
//! ```
//!
//! Parameters in COLMAP's order after fx, fy, cx, cy: `k0..k5, p0, p1, s0..s3` (layout
//! `k = 12`), all dimensionless (the radial ones multiply powers of θ; the tangential
//! and prism ones act on θ_d, an angle too). Unlike OpenCV's p1, p2, **p0 goes with
//! ρ² + 2x²** and p1 with ρ² + 2y², and the tangential and prism terms act on the
//! radially distorted point. Checked against COLMAP's `src/colmap/sensor/models.h`
//! (`RadTanThinPrismFisheyeModel::Distortion` after `FisheyeFromNormal`; its comment
//! cites Project Aria's camera intrinsic model page); written here from the formula.
//! Scanned for folds up to θ = 89.4° (r = 100), like Kannala–Brandt.

use super::common::{atan_ratio, common_impl, fisheye_scan_radius, root_bound};
use crate::model::{Direction, Example, Layout, Model, ModelError, ParamSpec};
use crate::scalar::Real;

#[derive(Clone, Debug, PartialEq)]
pub struct RadTanThinPrismFisheye {
    direction: Direction,
    params: Vec<f64>,
}

impl RadTanThinPrismFisheye {
    const PARAM_NAMES: &'static [&'static str] =
        &["k0", "k1", "k2", "k3", "k4", "k5", "p0", "p1", "s0", "s1", "s2", "s3"];
    const PARAM_UNITS: &'static [&'static str] = &["1"; 12];
}

/// Illustrative coefficients for a ~150° fisheye (radial terms of 1e-3..1e-1 alternating
/// in sign, tangential and prism terms of 1e-5..1e-3): **not** one published calibration —
/// none was at hand; a real Aria or COLMAP calibration should replace them.
const ARIA_LIKE: [f64; 12] = [
    -0.0257, 0.0978, -0.0689, 0.0109, 0.0037, -0.0012, -4.4e-4, 2.6e-5, -5.6e-4, -1.3e-4, 3.1e-4, -4.2e-5,
];

impl Model for RadTanThinPrismFisheye {
    const NAME: &'static str = "rad_tan_thin_prism_fisheye";
    const SUMMARY: &'static str =
        "COLMAP RAD_TAN_THIN_PRISM_FISHEYE / Aria Fisheye624: θ = atan(r), radial k0..k5 in θ², then tangential p0 p1 and thin prism s0..s3 on θ_d";
    const LAYOUT_KEYS: &'static [&'static str] = &["k"];
    common_impl!(fixed "k");

    fn examples() -> Vec<Example> {
        let ex = Example::new::<Self>;
        let mut radial_only = ARIA_LIKE;
        radial_only[6..].fill(0.0);
        vec![
            // A 150° lens: its frame corner is at θ ≈ 75°, r ≈ 3.7.
            ex("aria-like", Direction::Distortion, &ARIA_LIKE, 3.7),
            ex("aria-like-radial-only", Direction::Distortion, &radial_only, 3.7),
            ex("aria-like-as-correction", Direction::Correction, &ARIA_LIKE, 1.0),
        ]
    }

    #[inline(always)]
    fn map<T: Real>(&self, c: &[T], p: [T; 2]) -> [T; 2] {
        let f = atan_ratio(p[0] * p[0] + p[1] * p[1]);
        let (u, v) = (p[0] * f, p[1] * f);
        let t2 = u * u + v * v;
        let mut radial = T::cst(0.0);
        for &k in c[..6].iter().rev() {
            radial = (radial + k) * t2;
        }
        let radial = radial + 1.0;
        let (x, y) = (u * radial, v * radial);
        let (p0, p1, s0, s1, s2, s3) = (c[6], c[7], c[8], c[9], c[10], c[11]);
        let (x2, y2, xy) = (x * x, y * y, x * y);
        let rho2 = x2 + y2;
        let rho4 = rho2 * rho2;
        [
            x + xy * p1 * 2.0 + (rho2 + x2 * 2.0) * p0 + rho2 * s0 + rho4 * s1,
            y + xy * p0 * 2.0 + (rho2 + y2 * 2.0) * p1 + rho2 * s2 + rho4 * s3,
        ]
    }

    fn radially_symmetric(&self) -> bool {
        self.params[6..].iter().all(|&v| v == 0.0)
    }

    fn domain_scan_limit(&self) -> f64 {
        let c = &self.params;
        // dθ_d/dθ = 1 + 3 k0 θ² + 5 k1 θ⁴ + … + 13 k5 θ¹²: a radial fold needs a root θ²
        // within Fujiwara's bound (θ ↦ r is monotonic, so folds in θ are folds in r).
        let mut d = vec![1.0];
        d.extend(c[..6].iter().enumerate().map(|(i, &k)| (2 * i + 3) as f64 * k));
        let mut theta = root_bound(&d).sqrt();
        // The tangential and prism terms, of size |c| θ_d^(e+1) against θ_d, matter from
        // θ_d ≈ |c|^(-1/e) on: ten times past that, as for Brown's (a heuristic; the scan
        // inside is exact). θ_d and θ agree to the radial distortion's size.
        for (&s, e) in c[6..].iter().zip([1.0, 1.0, 1.0, 3.0, 1.0, 3.0]) {
            if s != 0.0 {
                theta = theta.max(10.0 * s.abs().powf(-1.0 / e));
            }
        }
        // Twice the bound: a one-term model folds exactly at it.
        fisheye_scan_radius(2.0 * theta)
    }
}
