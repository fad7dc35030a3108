//! The radial models #0–#9 of Ma, Chen & Moore (Table II), each with its closed-form
//! undistortion (Sec. II-B) — quadratic and cubic roots — except #0, which has none.
//!
//! ```text
//! p' = p f(r), r = |p|
//! #0 1 + k1 r² + k2 r⁴     #1 1 + k r             #2 1 + k r²
//! #3 1 + k1 r + k2 r²       #4 1 / (1 + k r)       #5 1 / (1 + k r²)
//! #6 (1 + k1 r) / (1 + k2 r²)                      #7 1 / (1 + k1 r + k2 r²)
//! #8 (1 + k1 r) / (1 + k2 r + k3 r²)               #9 (1 + k1 r²) / (1 + k2 r + k3 r²)
//! ```
//!
//! A coefficient of r^i is in L^-i. The undistortion solves r' = r f(r) for r: a
//! polynomial of degree ≤ 3 in r. Of its roots the paper keeps the real ones of the right
//! sign and, of those, the one closest to the distorted value; we do the same on the
//! radius (r ≥ 0, closest to r'), which is the paper's per-axis rule with the axes'
//! cases merged. A root past the model's fold is still rejected by the engine's domain
//! check (NaN and a flag), as every inverse is.

use super::common::{common_impl, radial_fold_bound, radius, scale};
use super::roots::real_roots_cubic;
use crate::model::{Direction, Example, Layout, Model, ModelError, ParamSpec};
use crate::scalar::Real;

#[derive(Clone, Debug, PartialEq)]
pub struct Ma<const ID: usize> {
    direction: Direction,
    params: Vec<f64>,
}

const NAMES: [&str; 10] = ["ma0", "ma1", "ma2", "ma3", "ma4", "ma5", "ma6", "ma7", "ma8", "ma9"];
/// The units of each model's coefficients (a coefficient of r^i is in L^-i); their
/// number is the model's parameter count.
const UNITS: [&[&str]; 10] = [
    &["L^-2", "L^-4"],
    &["L^-1"],
    &["L^-2"],
    &["L^-1", "L^-2"],
    &["L^-1"],
    &["L^-2"],
    &["L^-1", "L^-2"],
    &["L^-1", "L^-2"],
    &["L^-1", "L^-1", "L^-2"],
    &["L^-2", "L^-1", "L^-2"],
];
/// k1, k2, k3: the names of the first one to three coefficients.
const K: &[&str] = &["k1", "k2", "k3"];

/// Ma, Chen & Moore, Table III (the Microsoft images, focal-normalized units): each
/// model's final k, which the examples use.
const TABLE_III: [&[f64]; 10] = [
    &[-0.2286, 0.1905],
    &[-0.0984],
    &[-0.1984],
    &[-0.0215, -0.1566],
    &[0.1031],
    &[0.2050],
    &[-0.0174, 0.1702],
    &[0.0170, 0.1725],
    &[1.6457, 1.6115, 0.4054],
    &[1.2790, -0.0119, 1.5478],
];

impl<const ID: usize> Ma<ID> {
    const PARAM_NAMES: &'static [&'static str] = K.split_at(UNITS[ID].len()).0;
    const PARAM_UNITS: &'static [&'static str] = UNITS[ID];

    /// Numerator and denominator of f in r, ascending.
    fn profile(&self) -> (Vec<f64>, Vec<f64>) {
        let k = &self.params;
        match ID {
            0 => (vec![1.0, 0.0, k[0], 0.0, k[1]], vec![1.0]),
            1 => (vec![1.0, k[0]], vec![1.0]),
            2 => (vec![1.0, 0.0, k[0]], vec![1.0]),
            3 => (vec![1.0, k[0], k[1]], vec![1.0]),
            4 => (vec![1.0], vec![1.0, k[0]]),
            5 => (vec![1.0], vec![1.0, 0.0, k[0]]),
            6 => (vec![1.0, k[0]], vec![1.0, 0.0, k[1]]),
            7 => (vec![1.0], vec![1.0, k[0], k[1]]),
            8 => (vec![1.0, k[0]], vec![1.0, k[1], k[2]]),
            _ => (vec![1.0, 0.0, k[0]], vec![1.0, k[1], k[2]]),
        }
    }

    /// The radius r ≥ 0 with r N(r) / D(r) = rd closest to rd: r N(r) − rd D(r) = 0.
    fn undistort_radius(&self, rd: f64) -> f64 {
        let (num, den) = self.profile();
        let mut c = [0.0; 4]; // ascending: c0 + c1 r + c2 r² + c3 r³
        for (i, &v) in num.iter().enumerate() {
            c[i + 1] += v;
        }
        for (i, &v) in den.iter().enumerate() {
            c[i] -= rd * v;
        }
        real_roots_cubic(c[3], c[2], c[1], c[0])
            .into_iter()
            .filter(|r| *r >= 0.0 && r.is_finite())
            .min_by(|a, b| (a - rd).abs().total_cmp(&(b - rd).abs()))
            .unwrap_or(f64::NAN)
    }
}

impl<const ID: usize> Model for Ma<ID> {
    const NAME: &'static str = NAMES[ID];
    const SUMMARY: &'static str = "Ma, Chen & Moore's radial model (Table II), closed-form undistortion but for #0";
    const LAYOUT_KEYS: &'static [&'static str] = &["k"];
    const LANE_MAP: bool = true;
    common_impl!(fixed "k");

    fn examples() -> Vec<Example> {
        let ex = Example::new::<Self>;
        vec![
            ex("table-iii-microsoft", Direction::Distortion, TABLE_III[ID], 0.5),
            ex("table-iii-as-correction", Direction::Correction, TABLE_III[ID], 0.5),
        ]
    }

    #[inline(always)]
    fn map<T: Real>(&self, k: &[T], p: [T; 2]) -> [T; 2] {
        let r = radius(p);
        let r2 = p[0] * p[0] + p[1] * p[1];
        let one = T::cst(1.0);
        let f = match ID {
            0 => one + k[0] * r2 + k[1] * r2 * r2,
            1 => one + k[0] * r,
            2 => one + k[0] * r2,
            3 => one + k[0] * r + k[1] * r2,
            4 => (one + k[0] * r).recip(),
            5 => (one + k[0] * r2).recip(),
            6 => (one + k[0] * r) / (one + k[1] * r2),
            7 => (one + k[0] * r + k[1] * r2).recip(),
            8 => (one + k[0] * r) / (one + k[1] * r + k[2] * r2),
            _ => (one + k[0] * r2) / (one + k[1] * r + k[2] * r2),
        };
        scale(p, f)
    }

    fn radially_symmetric(&self) -> bool {
        true
    }
    fn domain_scan_limit(&self) -> f64 {
        let (n, d) = self.profile();
        radial_fold_bound(&n, &d)
    }

    fn has_closed_form_inverse(&self) -> bool {
        ID != 0
    }
    fn closed_form_inverse(&self, q: [f64; 2]) -> Option<[f64; 2]> {
        if ID == 0 {
            return None;
        }
        // Scale-safe: |q| = 1e-200 squares to 0 and would answer the centre.
        let rd = crate::invert::norm(q);
        if rd == 0.0 {
            return Some([0.0, 0.0]);
        }
        let r = self.undistort_radius(rd);
        // (r / rd first: q · r overflows for |q| ~ 1e200.)
        let f = r / rd;
        Some([q[0] * f, q[1] * f])
    }
}
