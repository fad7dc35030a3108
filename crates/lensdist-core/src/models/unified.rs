//! The unified omnidirectional model of Geyer & Daniilidis as calibrated by Mei & Rives
//! (ICRA 2007), with OpenCV's radial–tangential distortion: Kalibr's `omni` camera with
//! the `radtan` distortion ("omni-radtan"), OpenCV's `cv::omnidir`. In focal-normalized
//! coordinates p = (x, y) = (X/Z, Y/Z), i.e. the ray (x, y, 1):
//!
//! ```text
//! m  = p / (1 + ξ √(x² + y² + 1))                       (the ray on the unit sphere, shifted by ξ)
//! ρ² = |m|²;   R = 1 + k1 ρ² + k2 ρ⁴ + … + kn ρ²ⁿ
//! x' = m_x R + 2 p1 m_x m_y + p2 (ρ² + 2 m_x²)
//! y' = m_y R + p1 (ρ² + 2 m_y²) + 2 p2 m_x m_y
//! ```
//!
//! Kalibr's `OmniProjection::euclideanToKeypoint` projects (X, Y, Z) to
//! (X, Y) / (Z + ξ ‖(X, Y, Z)‖) and then applies `RadialTangentialDistortion::distort`
//! (k1, k2, p1, p2 exactly as OpenCV); with Z = 1 that is the formula above.
//!
//! Parameters `xi, k1..kn, p1, p2` (layout `k = n`, `p = 0` or `2`; ξ always first):
//! Kalibr's intrinsics `[xi fu fv pu pv]` followed by its `distortion_coeffs
//! [k1 k2 r1 r2]`. All dimensionless: ξ couples the coordinates to the ray's z = 1, so
//! the model is not scale-covariant and none of its parameters rescales with the unit.
//!
//! Kalibr accepts a ray while Z > −w ‖X‖ with w = ξ (ξ ≤ 1) or 1/ξ: with Z = 1 every ray
//! for ξ ≥ 0, and for ξ < 0 those with √(r² + 1) < 1/|ξ|, where 1 + ξ √(r² + 1) reaches
//! 0: the model ends there. m is radially monotonic (d|m|/dr ∝ 1 + ξ/√(r² + 1) > 0), so
//! folds come from the radial–tangential part alone and its bound in ρ carries over.

use super::common::{check_params, common_impl, numbered, root_bound, specs, FISHEYE_MAX_RADIUS};
use crate::model::{Direction, Example, Layout, Model, ModelError, ParamSpec};
use crate::scalar::{poly1, Real};

#[derive(Clone, Debug, PartialEq)]
pub struct Unified {
    direction: Direction,
    n_k: usize,
    n_p: usize,
    params: Vec<f64>,
}

/// Kalibr's wiki (`yaml-formats`, the camchain example), cam1: `omni` + `radtan`, 752×480,
/// fu ≈ 833.0 — `[xi, k1, k2, p1, p2]`.
const KALIBR_WIKI_CAM1: [f64; 5] = [0.80065662, -0.33518750, 0.13211436, 0.00055967, 0.00057686];
/// Kalibr's wiki (`yaml-formats`, chain.yaml), cam0: `omni` + `radtan`, 752×480, fu ≈ 770.8.
const KALIBR_WIKI_CHAIN_CAM0: [f64; 5] = [
    0.671111239995445,
    -0.3524047797899213,
    0.16207450943423096,
    0.00036919741711283124,
    0.000988523976270618,
];

impl Unified {
    fn names(n_k: usize, n_p: usize) -> Vec<String> {
        let mut v = vec!["xi".to_string()];
        v.extend(numbered("k", 1, n_k));
        v.extend(numbered("p", 1, n_p));
        v
    }

    /// The ideal radius r whose m has radius ρ (Kalibr's lifting to the sphere, its
    /// `keypointToEuclidean`): the ray (m, z) with z = 1 − ξ (ρ² + 1)/(ξ + √(1 + (1 − ξ²) ρ²));
    /// `None` where ρ is past the image of the half-space z > 0.
    fn radius_of(&self, rho: f64) -> Option<f64> {
        let xi = self.params[0];
        let disc = 1.0 + (1.0 - xi * xi) * rho * rho;
        if disc < 0.0 {
            return None;
        }
        let z = 1.0 - xi * (rho * rho + 1.0) / (xi + disc.sqrt());
        (z > 0.0).then(|| rho / z)
    }
}

impl Model for Unified {
    const NAME: &'static str = "unified";
    const SUMMARY: &'static str =
        "unified omnidirectional (Mei; Kalibr omni-radtan): m = p / (1 + ξ √(r² + 1)), then OpenCV's radial k and tangential p1 p2 on m";
    const LAYOUT_KEYS: &'static [&'static str] = &["k", "p"];
    const LANE_MAP: bool = true;
    common_impl!(
        layout | m | Layout::from_pairs(&[("k", m.n_k), ("p", m.n_p)]),
        specs | m | specs(Self::names(m.n_k, m.n_p), vec!["1".to_string(); m.params.len()])
    );

    fn from_layout(direction: Direction, layout: &Layout, params: Vec<f64>) -> Result<Self, ModelError> {
        layout.check_keys(Self::NAME, Self::LAYOUT_KEYS)?;
        let (n_k, n_p) = (layout.get("k"), layout.get("p"));
        if ![0, 2].contains(&n_p) {
            return Err(ModelError(format!(
                "unified: p must have 0 or 2 values (p1, p2), got {n_p}"
            )));
        }
        check_params(Self::NAME, &Self::names(n_k, n_p), &params)?;
        Ok(Unified {
            direction,
            n_k,
            n_p,
            params,
        })
    }

    fn layout_for_count(n: usize) -> Result<Layout, ModelError> {
        match n {
            1 => Ok(Layout::from_pairs(&[("k", 0), ("p", 0)])),
            n if n >= 3 => Ok(Layout::from_pairs(&[("k", n - 3), ("p", 2)])),
            _ => Err(ModelError(format!(
                "unified: {n} parameters are ξ alone (1) or ξ, k1..kn, p1, p2 (3 or more); give the layout for others"
            ))),
        }
    }

    fn examples() -> Vec<Example> {
        let ex = Example::new::<Self>;
        vec![
            // Their 752×480 frame corners are at ideal radii ≈ 1.4.
            ex("kalibr-wiki-cam1", Direction::Distortion, &KALIBR_WIKI_CAM1, 1.5),
            ex(
                "kalibr-wiki-chain-cam0",
                Direction::Distortion,
                &KALIBR_WIKI_CHAIN_CAM0,
                1.5,
            ),
            ex(
                "kalibr-wiki-cam1-as-correction",
                Direction::Correction,
                &KALIBR_WIKI_CAM1,
                0.5,
            ),
            ex("mei-xi-only", Direction::Distortion, &[0.9], 5.0),
        ]
    }

    #[inline(always)]
    fn map<T: Real>(&self, c: &[T], pt: [T; 2]) -> [T; 2] {
        let xi = c[0];
        let (k, p) = c[1..].split_at(self.n_k);
        let r2 = pt[0] * pt[0] + pt[1] * pt[1];
        let f = (xi * (r2 + 1.0).sqrt() + 1.0).recip();
        let (mx, my) = (pt[0] * f, pt[1] * f);
        let rho2 = mx * mx + my * my;
        let radial = poly1(k, rho2);
        let (mut x, mut y) = (mx * radial, my * radial);
        if let [p1, p2] = *p {
            let mxy2 = mx * my * 2.0;
            x = x + p1 * mxy2 + p2 * (rho2 + mx * mx * 2.0);
            y = y + p1 * (rho2 + my * my * 2.0) + p2 * mxy2;
        }
        [x, y]
    }

    fn radially_symmetric(&self) -> bool {
        self.params[1 + self.n_k..].iter().all(|&v| v == 0.0)
    }

    fn domain_scan_limit(&self) -> f64 {
        let (k, p) = self.params[1..].split_at(self.n_k);
        // In ρ = |m|: the radial fold of ρ R(ρ²) is a root in s = ρ² of
        // 1 + 3 k1 s + 5 k2 s² + … (Fujiwara's bound); the tangential terms, of size
        // |p| ρ² against ρ, matter from ρ ≈ 1/|p| on (ten times past it, as for Brown's).
        let mut d = vec![1.0];
        d.extend(k.iter().enumerate().map(|(i, &v)| (2 * i + 3) as f64 * v));
        let mut rho = root_bound(&d).sqrt();
        for &v in p {
            if v != 0.0 {
                rho = rho.max(10.0 / v.abs());
            }
        }
        if rho == 0.0 {
            // m alone never folds.
            return f64::INFINITY;
        }
        // Twice the bound (a one-term model folds exactly at it), as an ideal radius.
        self.radius_of(2.0 * rho)
            .map_or(FISHEYE_MAX_RADIUS, |r| r.min(FISHEYE_MAX_RADIUS))
    }

    fn domain_end(&self) -> f64 {
        let xi = self.params[0];
        if xi < 0.0 {
            // 1 + ξ √(r² + 1) = 0
            (1.0 / (xi * xi) - 1.0).max(0.0).sqrt()
        } else {
            f64::INFINITY
        }
    }
}
