//! The inverse of a radial polynomial as a power series (Drap & Lefèvre 2016).
//!
//! A radial map r' = r P(r²), P(s) = 1 + k1 s + k2 s² + …, has the inverse
//! r = r' Q(r'²), Q(u) = 1 + b1 u + b2 u² + …. With s = r² and u = r'², u = s P(s)², so
//! s = u φ(s) for φ = P⁻², and Q(u) = 1 / P(s). Lagrange's inversion theorem then gives
//! each coefficient in closed form:
//!
//! ```text
//! b_n = [sⁿ] P(s)^-(2n+1) / (2n + 1)
//! ```
//!
//! which is the paper's Proposition 1 (eq. 9) in one line, for any number of input
//! coefficients. With k1 alone it is (−k1)ⁿ C(3n, n) / (2n + 1), the Fuss–Catalan numbers.

/// b1..b_order of the inverse series of r' = r (1 + k1 r² + k2 r⁴ + …).
///
/// Each b_n is the n-th coefficient of P^-(2n+1), found with J. C. P. Miller's recurrence
/// for a power of a series (P(0) = 1): with A = P^α, A_0 = 1 and
/// m A_m = Σ_{j=1..m} ((α + 1) j − m) k_j A_{m−j}. That costs O(n · len(k)) per
/// coefficient, O(order² · len(k)) in all, and uses only the k's: no table of
/// p(j, k) (Algorithm B1) is needed.
pub fn inverse_series(k: &[f64], order: usize) -> Vec<f64> {
    let mut b = Vec::with_capacity(order);
    let mut a = vec![0.0; order + 1];
    for n in 1..=order {
        let alpha = -((2 * n + 1) as f64);
        a[0] = 1.0;
        for m in 1..=n {
            let mut acc = 0.0;
            for (j, &kj) in k.iter().enumerate().take(m) {
                let j = j + 1;
                acc += ((alpha + 1.0) * j as f64 - m as f64) * kj * a[m - j];
            }
            a[m] = acc / m as f64;
        }
        b.push(a[n] / (2 * n + 1) as f64);
    }
    b
}

/// The radial factor 1 + c1 s + c2 s² + … at s.
pub fn radial_factor(c: &[f64], s: f64) -> f64 {
    c.iter().rev().fold(0.0, |acc, &ci| acc * s + ci) * s + 1.0
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn first_coefficients_are_eqs_10_to_13() {
        let (k1, k2, k3, k4) = (0.3, -0.2, 0.05, 0.01);
        let b = inverse_series(&[k1, k2, k3, k4], 4);
        let want = [
            -k1,
            3.0 * k1 * k1 - k2,
            8.0 * k1 * k2 - 12.0 * k1 * k1 * k1 - k3,
            55.0 * k1.powi(4) + 10.0 * k1 * k3 - 55.0 * k1 * k1 * k2 + 5.0 * k2 * k2 - k4,
        ];
        for (g, w) in b.iter().zip(want) {
            assert!((g - w).abs() <= 1e-15, "{g} vs {w}");
        }
    }
}
