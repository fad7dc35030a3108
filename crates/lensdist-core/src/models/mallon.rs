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

use super::common::{check_params, numbered, poly_add, radial_fold_bound, scale, specs};
use crate::model::{Direction, Example, Layout, Model, ModelError, ParamSpec};
use crate::scalar::Real;

#[derive(Clone, Debug, PartialEq)]
pub struct Mallon<const EQ: usize> {
    direction: Direction,
    params: Vec<f64>,
}

const NAMES: [&str; 6] = ["", "", "mallon2", "mallon3", "mallon4", "mallon5"];
const COUNTS: [usize; 6] = [0, 0, 2, 2, 2, 6];

impl<const EQ: usize> Mallon<EQ> {
    fn names() -> Vec<String> {
        if EQ == 5 {
            numbered("a", 1, 6)
        } else {
            numbered("k", 1, 2)
        }
    }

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

    fn from_layout(direction: Direction, layout: &Layout, params: Vec<f64>) -> Result<Self, ModelError> {
        layout.check_keys(Self::NAME, Self::LAYOUT_KEYS)?;
        if layout.get("k") != COUNTS[EQ] {
            return Err(ModelError(format!(
                "{}: has exactly {} coefficients, got layout k={}",
                Self::NAME,
                COUNTS[EQ],
                layout.get("k")
            )));
        }
        check_params(Self::NAME, &Self::names(), &params)?;
        Ok(Mallon { direction, params })
    }

    fn layout_for_count(n: usize) -> Result<Layout, ModelError> {
        if n != COUNTS[EQ] {
            return Err(ModelError(format!(
                "{}: has exactly {} coefficients, got {n}",
                Self::NAME,
                COUNTS[EQ]
            )));
        }
        Ok(Layout::from_pairs(&[("k", n)]))
    }

    fn examples() -> Vec<Example> {
        // Fig. 1's set-up: points in [−0.5, 0.5]² (corner radius 0.707), a barrel level
        // k1 = −0.2, k2 = k1/2, each equation's own form (eq. 3's denominator vanishes
        // inside the frame from k1 ≈ −0.4 on).
        let p: Vec<f64> = match EQ {
            5 => vec![-0.2, -0.05, 0.02, 0.01, -0.18, -0.06],
            _ => vec![-0.2, -0.1],
        };
        vec![
            Example {
                label: "fig1-barrel",
                direction: Direction::Correction,
                layout: Layout::from_pairs(&[("k", p.len())]),
                params: p.clone(),
                radius: 0.71,
            },
            Example {
                label: "fig1-pincushion-as-distortion",
                direction: Direction::Distortion,
                layout: Layout::from_pairs(&[("k", p.len())]),
                params: p.iter().map(|v| -0.5 * v).collect(),
                radius: 0.71,
            },
        ]
    }

    fn direction(&self) -> Direction {
        self.direction
    }
    fn layout(&self) -> Layout {
        Layout::from_pairs(&[("k", COUNTS[EQ])])
    }
    fn param_specs(&self) -> Vec<ParamSpec> {
        let units = match EQ {
            5 => ["L^-2", "L^-4", "L^-6", "L^-8", "L^-2", "L^-4"]
                .map(String::from)
                .to_vec(),
            _ => ["L^-2", "L^-4"].map(String::from).to_vec(),
        };
        specs(Self::names(), units)
    }
    fn params(&self) -> &[f64] {
        &self.params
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
