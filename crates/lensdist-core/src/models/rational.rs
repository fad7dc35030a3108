//! The rational function model of any order n (Grompone von Gioi et al., eq. 5):
//!
//! ```text
//! x' = A(x, y) / C(x, y),  y' = B(x, y) / C(x, y)
//! ```
//!
//! A, B, C bivariate polynomials of order n in the polynomial model's monomial order.
//! Parameters `a1..aT, b1..bT, c1..cT` (layout `a = b = c = T`). The three share one
//! overall scale, which a fit removes by fixing C's constant term to 1 (the last c).

use super::common::{check_params, common_impl, nonlinear_reach, numbered, specs};
use super::polynomial::{eval, exponents, n_terms, order_of, powers, MAX_ORDER};
use crate::model::{Direction, Example, Layout, Model, ModelError, ParamSpec};
use crate::scalar::Real;

#[derive(Clone, Debug, PartialEq)]
pub struct Rational {
    direction: Direction,
    order: usize,
    params: Vec<f64>,
}

/// Grompone von Gioi et al., Table 1 ("Ra 2°"), r in units of 1000 px.
fn table_1() -> Vec<f64> {
    let s2 = 1e3; // quadratic coefficients scale by 1000, constants by 1/1000, in A and B
    let a = [1.0e-5 * s2, 2.0e-5 * s2, 3.0e-5 * s2, 0.9, 0.1, 0.0];
    let b = [3.0e-5 * s2, 2.0e-5 * s2, 1.0e-5 * s2, 0.1, 0.9, 0.0];
    // C is dimensionless: its quadratic terms scale by 1000², linear by 1000.
    let c = [
        1.0e-8 * 1e6,
        1.0e-8 * 1e6,
        1.0e-8 * 1e6,
        1.0e-4 * 1e3,
        1.0e-4 * 1e3,
        1.0,
    ];
    [a.to_vec(), b.to_vec(), c.to_vec()].concat()
}

impl Model for Rational {
    const NAME: &'static str = "rational";
    const SUMMARY: &'static str =
        "rational function: ratios of bivariate polynomials of any order (Grompone von Gioi et al. eq. 5)";
    const LAYOUT_KEYS: &'static [&'static str] = &["a", "b", "c"];
    const LANE_MAP: bool = true;
    common_impl!(
        layout | m | {
            let t = n_terms(m.order);
            Layout::from_pairs(&[("a", t), ("b", t), ("c", t)])
        },
        specs | m | specs(Self::names(m.order), m.units())
    );

    fn from_layout(direction: Direction, layout: &Layout, params: Vec<f64>) -> Result<Self, ModelError> {
        layout.check_keys(Self::NAME, Self::LAYOUT_KEYS)?;
        let (na, nb, nc) = (layout.get("a"), layout.get("b"), layout.get("c"));
        let order = order_of(na).filter(|_| na == nb && nb == nc).ok_or_else(|| {
            ModelError(format!(
                "rational: a, b and c must each hold (n+1)(n+2)/2 coefficients for an order n ≤ {MAX_ORDER}, got a={na}, b={nb}, c={nc}"
            ))
        })?;
        check_params(Self::NAME, &Self::names(order), &params)?;
        Ok(Rational {
            direction,
            order,
            params,
        })
    }

    fn layout_for_count(n: usize) -> Result<Layout, ModelError> {
        match order_of(n / 3).filter(|_| n.is_multiple_of(3)) {
            Some(o) => {
                let t = n_terms(o);
                Ok(Layout::from_pairs(&[("a", t), ("b", t), ("c", t)]))
            }
            None => Err(ModelError(format!(
                "rational: {n} parameters is not 3·(n+1)(n+2)/2 for any order n"
            ))),
        }
    }

    fn examples() -> Vec<Example> {
        let ex = Example::new::<Self>;
        vec![
            ex("grompone-ra2", Direction::Distortion, &table_1(), 1.06),
            ex("grompone-ra2-correction", Direction::Correction, &table_1(), 1.06),
        ]
    }

    #[inline(always)]
    fn map<T: Real>(&self, c: &[T], p: [T; 2]) -> [T; 2] {
        let (px, py) = (powers(p[0], self.order), powers(p[1], self.order));
        let t = n_terms(self.order);
        let inv = eval(&c[2 * t..], self.order, &px, &py).recip();
        [
            eval(&c[..t], self.order, &px, &py) * inv,
            eval(&c[t..2 * t], self.order, &px, &py) * inv,
        ]
    }

    fn radially_symmetric(&self) -> bool {
        false
    }
    fn domain_scan_limit(&self) -> f64 {
        // The numerators' reach, and where C's non-constant terms reach its constant one
        // (a pole ends the domain as a fold does, and the scan finds it).
        let t = n_terms(self.order);
        let num = super::polynomial::degree_sizes(&self.params[..2 * t], self.order, 2);
        let den = super::polynomial::degree_sizes(&self.params[2 * t..], self.order, 1);
        let reach_num = if num.len() > 1 && num[1] > 0.0 {
            nonlinear_reach(num[1], &num)
        } else {
            0.0
        };
        let c0 = den[0];
        let mut reach_den = f64::INFINITY;
        for (d, &s) in den.iter().enumerate().skip(1) {
            if s > 0.0 && c0 > 0.0 {
                reach_den = reach_den.min(10.0 * (c0 / s).powf(1.0 / d as f64));
            }
        }
        reach_num.min(reach_den).max(0.0)
    }
}

impl Rational {
    fn names(order: usize) -> Vec<String> {
        let t = n_terms(order);
        [numbered("a", 1, t), numbered("b", 1, t), numbered("c", 1, t)].concat()
    }

    /// A numerator coefficient of x^i y^j is in L^(1-i-j), a denominator one in L^(-i-j).
    fn units(&self) -> Vec<String> {
        let e = exponents(self.order);
        let num: Vec<String> = e.iter().map(|(i, j)| format!("L^{}", 1 - (i + j) as i64)).collect();
        let den: Vec<String> = e.iter().map(|(i, j)| format!("L^{}", -((i + j) as i64))).collect();
        [num.clone(), num, den].concat()
    }
}
