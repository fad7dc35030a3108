//! The bivariate polynomial model of any order n (Grompone von Gioi et al., eq. 4):
//!
//! ```text
//! x' = Σ a_t x^i y^j,  y' = Σ b_t x^i y^j   over the (n+1)(n+2)/2 monomials with i + j ≤ n
//! ```
//!
//! Monomials in eq. 4's order: by degree from n down to 0, and within a degree by the power
//! of x from high to low (x³, x²y, xy², y³, x², xy, y², x, y, 1 for n = 3). Parameters
//! `a1..aT, b1..bT` (layout `a = b = T`); a coefficient of x^i y^j is in L^(1-i-j).
//! Translation-invariant: a shift of the centre only changes the coefficients.

use super::common::{check_params, common_impl, nonlinear_reach, numbered, specs};
use crate::model::{Direction, Example, Layout, Model, ModelError, ParamSpec};
use crate::scalar::Real;

#[derive(Clone, Debug, PartialEq)]
pub struct Polynomial {
    direction: Direction,
    order: usize,
    params: Vec<f64>,
}

/// Highest order the model accepts: far past any use (Grompone von Gioi et al. stop at 15)
/// and still a small vector of powers.
pub const MAX_ORDER: usize = 40;

/// Monomials of a polynomial of order n.
pub fn n_terms(order: usize) -> usize {
    (order + 1) * (order + 2) / 2
}

/// The order whose term count is `t`, if any.
pub fn order_of(t: usize) -> Option<usize> {
    (0..=MAX_ORDER).find(|&n| n_terms(n) == t)
}

/// (i, j) of each monomial x^i y^j, in eq. 4's order.
pub fn exponents(order: usize) -> Vec<(usize, usize)> {
    let mut v = Vec::with_capacity(n_terms(order));
    for d in (0..=order).rev() {
        for i in (0..=d).rev() {
            v.push((i, d - i));
        }
    }
    v
}

/// The coefficients of Grompone von Gioi et al.'s Table 1 polynomials ("P3°", "P4°"),
/// with r in units of 1000 px: every coefficient of one degree shares the table's value,
/// the linear parts are [0.9, 0.1] and [0.1, 0.9] (our reading of its "…").
pub(crate) fn table_1(order: usize) -> Vec<f64> {
    // Per degree: P3 has −1e-8 (cubic), 2e-5 (quadratic); P4 adds 5e-12 (quartic).
    let per_degree = |d: usize| -> f64 {
        match d {
            4 => 5.0e-12 * 1e9,
            3 => -1.0e-8 * 1e6,
            2 => 2.0e-5 * 1e3,
            _ => 0.0,
        }
    };
    let mut a = Vec::new();
    let mut b = Vec::new();
    for (i, j) in exponents(order) {
        let d = i + j;
        let (va, vb) = match (i, j) {
            (1, 0) => (0.9, 0.1),
            (0, 1) => (0.1, 0.9),
            _ => (per_degree(d), per_degree(d)),
        };
        a.push(va);
        b.push(vb);
    }
    a.extend(b);
    a
}

/// x^i y^j for all i, j ≤ order.
#[inline(always)]
pub(crate) fn powers<T: Real>(v: T, order: usize) -> [T; MAX_ORDER + 1] {
    let mut p = [T::cst(1.0); MAX_ORDER + 1];
    for i in 1..=order {
        p[i] = p[i - 1] * v;
    }
    p
}

/// Σ c_t x^i y^j in eq. 4's order.
#[inline(always)]
pub(crate) fn eval<T: Real>(c: &[T], order: usize, px: &[T], py: &[T]) -> T {
    let mut acc = T::cst(0.0);
    let mut t = 0;
    for d in (0..=order).rev() {
        for i in (0..=d).rev() {
            acc = acc + c[t] * px[i] * py[d - i];
            t += 1;
        }
    }
    acc
}

/// Size of the terms of each degree: the largest coefficient of that degree in either
/// component times the number of its monomials.
pub(crate) fn degree_sizes(c: &[f64], order: usize, groups: usize) -> Vec<f64> {
    let t = n_terms(order);
    let mut sizes = vec![0.0; order + 1];
    for g in 0..groups {
        for (k, (i, j)) in exponents(order).into_iter().enumerate() {
            let d = i + j;
            sizes[d] = f64::max(sizes[d], c[g * t + k].abs() * (d + 1) as f64);
        }
    }
    sizes
}

impl Model for Polynomial {
    const NAME: &'static str = "polynomial";
    const SUMMARY: &'static str = "bivariate polynomial of any order in x, y (Grompone von Gioi et al. eq. 4)";
    const LAYOUT_KEYS: &'static [&'static str] = &["a", "b"];
    const LANE_MAP: bool = true;
    common_impl!(
        layout | m | Layout::from_pairs(&[("a", n_terms(m.order)), ("b", n_terms(m.order))]),
        specs | m | specs(Self::names(m.order), m.units())
    );

    fn from_layout(direction: Direction, layout: &Layout, params: Vec<f64>) -> Result<Self, ModelError> {
        layout.check_keys(Self::NAME, Self::LAYOUT_KEYS)?;
        let (na, nb) = (layout.get("a"), layout.get("b"));
        let order = order_of(na).filter(|_| na == nb).ok_or_else(|| {
            ModelError(format!(
                "polynomial: a and b must both hold (n+1)(n+2)/2 coefficients for an order n ≤ {MAX_ORDER}, got a={na}, b={nb}"
            ))
        })?;
        check_params(Self::NAME, &Self::names(order), &params)?;
        Ok(Polynomial {
            direction,
            order,
            params,
        })
    }

    fn layout_for_count(n: usize) -> Result<Layout, ModelError> {
        match order_of(n / 2).filter(|_| n.is_multiple_of(2)) {
            Some(o) => Ok(Layout::from_pairs(&[("a", n_terms(o)), ("b", n_terms(o))])),
            None => Err(ModelError(format!(
                "polynomial: {n} parameters is not 2·(n+1)(n+2)/2 for any order n"
            ))),
        }
    }

    fn examples() -> Vec<Example> {
        let ex = Example::new::<Self>;
        vec![
            ex("grompone-p3", Direction::Distortion, &table_1(3), 1.06),
            ex("grompone-p4", Direction::Distortion, &table_1(4), 1.06),
            ex("grompone-p4-correction", Direction::Correction, &table_1(4), 1.06),
            // A mild order-6 field with every monomial present.
            ex("dense-order-6", Direction::Distortion, &dense(6), 1.0),
        ]
    }

    #[inline(always)]
    fn map<T: Real>(&self, c: &[T], p: [T; 2]) -> [T; 2] {
        let (px, py) = (powers(p[0], self.order), powers(p[1], self.order));
        let t = n_terms(self.order);
        [eval(&c[..t], self.order, &px, &py), eval(&c[t..], self.order, &px, &py)]
    }

    fn radially_symmetric(&self) -> bool {
        false
    }
    fn domain_scan_limit(&self) -> f64 {
        let sizes = degree_sizes(&self.params, self.order, 2);
        let linear = sizes.get(1).copied().unwrap_or(0.0);
        if linear == 0.0 {
            return 0.0;
        }
        nonlinear_reach(linear, &sizes)
    }
}

impl Polynomial {
    fn names(order: usize) -> Vec<String> {
        let t = n_terms(order);
        [numbered("a", 1, t), numbered("b", 1, t)].concat()
    }

    /// A coefficient of x^i y^j is in L^(1-i-j), in both components.
    fn units(&self) -> Vec<String> {
        let units: Vec<String> = exponents(self.order)
            .into_iter()
            .map(|(i, j)| format!("L^{}", 1 - (i + j) as i64))
            .collect();
        [units.clone(), units].concat()
    }
}

/// Identity plus small terms of every degree, alternating in sign.
fn dense(order: usize) -> Vec<f64> {
    let mut a = Vec::new();
    let mut b = Vec::new();
    for (k, (i, j)) in exponents(order).into_iter().enumerate() {
        let d = i + j;
        let small = 0.01 * if k % 2 == 0 { 1.0 } else { -1.0 } / (d as f64 + 1.0);
        let (va, vb) = match (i, j) {
            (1, 0) => (1.0, 0.02),
            (0, 1) => (-0.01, 1.0),
            (0, 0) => (0.001, -0.002),
            _ => (small, -0.5 * small),
        };
        a.push(va);
        b.push(vb);
    }
    a.extend(b);
    a
}
