//! Mallon & Whelan's inverse (undistortion) approximations, eqs. 2–5, as correction
//! models p_u = p_d (1 − δ(r_d)), r_d = |p_d|:
//!
//! ```text
//! eq. 2  δ = k1 r² + k2 r⁴                                         (first Taylor term)
//! eq. 3  δ = (k1 r² + k2 r⁴ + k1² r⁴ + k2² r⁸ + 2 k1 k2 r⁶) / (1 + 4 k1 r² + 6 k2 r⁴)
//! eq. 4  δ = (k1 r² + k2 r⁴) / (1 + 4 k1 r² + 6 k2 r⁴)              (Heikkilä's)
//! eq. 5  δ = (a1 r² + a2 r⁴ + a3 r⁶ + a4 r⁸) / (1 + 4 a5 r² + 6 a6 r⁴) (theirs)
//! ```
//!
//! Eq. 3 is the paper's evaluation of its Taylor inverse of p_d = p_u (1 + k1 r² + k2 r⁴)
//! (eq. 1); eqs. 2 and 4 are re-estimated approximations of the same inverse, eq. 5 frees
//! the denominator and makes the numerator linear. A coefficient of r^(2i) is in L^-2i.

use super::common::{common_impl, poly_add, radial_fold_bound, scale};
use crate::model::{Direction, Example, Layout, Model, ModelError, ParamSpec};
use crate::scalar::Real;

#[derive(Clone, Debug, PartialEq)]
pub struct Mallon<const EQ: usize> {
    direction: Direction,
    params: Vec<f64>,
}

const NAMES: [&str; 6] = ["", "", "mallon2", "mallon3", "mallon4", "mallon5"];
/// Eqs. 2–4 re-estimate k1, k2; eq. 5 has its own a1..a6 (a coefficient of r^(2i) is in
/// L^-2i).
const K_NAMES: &[&str] = &["k1", "k2"];
const K_UNITS: &[&str] = &["L^-2", "L^-4"];
const A_NAMES: &[&str] = &["a1", "a2", "a3", "a4", "a5", "a6"];
const A_UNITS: &[&str] = &["L^-2", "L^-4", "L^-6", "L^-8", "L^-2", "L^-4"];

impl<const EQ: usize> Mallon<EQ> {
    const PARAM_NAMES: &'static [&'static str] = if EQ == 5 { A_NAMES } else { K_NAMES };
    const PARAM_UNITS: &'static [&'static str] = if EQ == 5 { A_UNITS } else { K_UNITS };

    /// δ's numerator and denominator in r², ascending.
    fn delta(&self) -> (Vec<f64>, Vec<f64>) {
        let c = &self.params;
        match EQ {
            2 => (vec![0.0, c[0], c[1]], vec![1.0]),
            3 => {
                let (k1, k2) = (c[0], c[1]);
                (
                    vec![0.0, k1, k2 + k1 * k1, 2.0 * k1 * k2, k2 * k2],
                    vec![1.0, 4.0 * k1, 6.0 * k2],
                )
            }
            4 => (vec![0.0, c[0], c[1]], vec![1.0, 4.0 * c[0], 6.0 * c[1]]),
            _ => (vec![0.0, c[0], c[1], c[2], c[3]], vec![1.0, 4.0 * c[4], 6.0 * c[5]]),
        }
    }
}

/// An ascending polynomial in r² as one in r.
fn in_r(c: &[f64]) -> Vec<f64> {
    let mut out = vec![0.0; 2 * c.len() - 1];
    for (i, &v) in c.iter().enumerate() {
        out[2 * i] = v;
    }
    out
}

impl<const EQ: usize> Model for Mallon<EQ> {
    const NAME: &'static str = NAMES[EQ];
    const SUMMARY: &'static str = "Mallon & Whelan's inverse approximation (eqs. 2–5): p_u = p_d (1 − δ(r_d))";
    const LAYOUT_KEYS: &'static [&'static str] = &["k"];
    const LANE_MAP: bool = true;
    const DEFAULT_DIRECTION: Direction = Direction::Correction;
    common_impl!(fixed "k");

    fn examples() -> Vec<Example> {
        // Fig. 1's set-up: points in [−0.5, 0.5]² (corner radius 0.707), a barrel level
        // k1 = −0.2, k2 = k1/2, each equation's own form (eq. 3's denominator vanishes
        // inside the frame from k1 ≈ −0.4 on).
        let p: Vec<f64> = match EQ {
            5 => vec![-0.2, -0.05, 0.02, 0.01, -0.18, -0.06],
            _ => vec![-0.2, -0.1],
        };
        let pincushion: Vec<f64> = p.iter().map(|v| -0.5 * v).collect();
        let ex = Example::new::<Self>;
        vec![
            ex("fig1-barrel", Direction::Correction, &p, 0.71),
            ex(
                "fig1-pincushion-as-distortion",
                Direction::Distortion,
                &pincushion,
                0.71,
            ),
        ]
    }

    #[inline(always)]
    fn map<T: Real>(&self, c: &[T], p: [T; 2]) -> [T; 2] {
        let s = p[0] * p[0] + p[1] * p[1];
        let one = T::cst(1.0);
        let delta = match EQ {
            2 => s * (c[0] + c[1] * s),
            3 => {
                let (k1, k2) = (c[0], c[1]);
                let num = s * (k1 + s * (k2 + k1 * k1 + s * (k1 * k2 * 2.0 + s * k2 * k2)));
                num / (one + s * (k1 * 4.0 + k2 * 6.0 * s))
            }
            4 => s * (c[0] + c[1] * s) / (one + s * (c[0] * 4.0 + c[1] * 6.0 * s)),
            _ => {
                let num = s * (c[0] + s * (c[1] + s * (c[2] + s * c[3])));
                num / (one + s * (c[4] * 4.0 + c[5] * 6.0 * s))
            }
        };
        scale(p, one - delta)
    }

    fn radially_symmetric(&self) -> bool {
        true
    }
    fn domain_scan_limit(&self) -> f64 {
        // f = 1 − N/D = (D − N)/D.
        let (n, d) = self.delta();
        radial_fold_bound(&in_r(&poly_add(&d, &n, -1.0)), &in_r(&d))
    }
}
