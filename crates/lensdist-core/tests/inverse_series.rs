//! The inverse series against the paper's own recurrence (Proposition 1, eq. 9) and the
//! Fuss–Catalan numbers of the one-coefficient case.

// The recurrences index several series in lockstep, as the paper writes them.
#![allow(clippy::needless_range_loop)]

use lensdist_core::series::{inverse_series, radial_factor};
use proptest::prelude::*;

/// Relative agreement of two evaluations of the same real number by different sums of
/// O(order²) terms: a few hundred ulps.
const SUM_ROUNDOFF_REL: f64 = 1e-12;

/// Coefficients of the product of two series, truncated to `n + 1` terms.
fn mul(a: &[f64], b: &[f64], n: usize) -> Vec<f64> {
    let mut c = vec![0.0; n + 1];
    for (i, &ai) in a.iter().enumerate().take(n + 1) {
        for (j, &bj) in b.iter().enumerate().take(n + 1 - i) {
            c[i + j] += ai * bj;
        }
    }
    c
}

/// Proposition 1 (eq. 9) as the paper states it, generalized to any number of
/// coefficients: q(n) are the coefficients of 1/P and p(j, 2k) those of P^(2k), and
/// b_n = q(n) − Σ_{k=1}^{n−1} b_k p(n − k, 2k).
fn proposition_1(k: &[f64], order: usize) -> Vec<f64> {
    let mut p = vec![1.0];
    p.extend_from_slice(k);
    let mut q = vec![0.0; order + 1];
    q[0] = 1.0;
    for n in 1..=order {
        q[n] = -(1..=n.min(k.len())).map(|j| k[j - 1] * q[n - j]).sum::<f64>();
    }
    let mut powers = vec![vec![1.0]]; // P^(2k) for k = 0, 1, …
    let p2 = mul(&p, &p, order);
    for kk in 1..order {
        let next = mul(&powers[kk - 1], &p2, order);
        powers.push(next);
    }
    let mut b = vec![1.0];
    for n in 1..=order {
        let mut v = q[n];
        for kk in 1..n {
            v -= b[kk] * powers[kk].get(n - kk).copied().unwrap_or(0.0);
        }
        b.push(v);
    }
    b[1..].to_vec()
}

fn binomial(n: u64, k: u64) -> f64 {
    (0..k).fold(1.0, |acc, i| acc * (n - i) as f64 / (i + 1) as f64)
}

#[test]
fn fuss_catalan_numbers_for_k1_alone() {
    // |b_n| = C(3n, n) / (2n + 1): 1, 3, 12, 55, 273, 1428, 7752, 43263, 246675 (Appendix C's
    // leading terms).
    let b = inverse_series(&[1.0], 9);
    let want = [1.0, 3.0, 12.0, 55.0, 273.0, 1428.0, 7752.0, 43263.0, 246675.0];
    for (n, (g, w)) in b.iter().zip(want).enumerate() {
        assert_eq!(g.abs(), w, "b{}", n + 1);
        assert_eq!(g.signum(), if n % 2 == 0 { -1.0 } else { 1.0 });
    }
}

proptest! {
    #[test]
    fn fuss_catalan_for_any_k1(k1 in -2.0f64..2.0, n in 1usize..40) {
        let b = inverse_series(&[k1], n);
        let want = (-k1).powi(n as i32) * binomial(3 * n as u64, n as u64) / (2 * n + 1) as f64;
        prop_assert!((b[n - 1] - want).abs() <= SUM_ROUNDOFF_REL * want.abs().max(f64::MIN_POSITIVE));
    }

    #[test]
    fn equals_proposition_1(k in prop::collection::vec(-0.5f64..0.5, 1..7), order in 1usize..25) {
        let ours = inverse_series(&k, order);
        let paper = proposition_1(&k, order);
        // Both sums cancel; compare against the size of the terms they add, |k|ⁿ·(27/4)ⁿ.
        let scale = k.iter().fold(0.0f64, |m, v| m.max(v.abs())).max(1e-3);
        for (n, (a, b)) in ours.iter().zip(&paper).enumerate() {
            let size = (scale * 27.0).powi(n as i32 + 1);
            prop_assert!((a - b).abs() <= SUM_ROUNDOFF_REL * size, "b{}: {a} vs {b}", n + 1);
        }
    }

    #[test]
    fn series_inverts_the_map_inside_its_disk(k1 in -0.2f64..0.2, k2 in -0.05f64..0.05, t in 0.0f64..1.0) {
        // Well inside the disk of convergence (|u| ≲ 0.2 of its radius²), 60 terms reach round-off: the
        // composition Q(r'²) P(r²) = 1 (eq. 8) holds pointwise.
        let k = [k1, k2];
        let b = inverse_series(&k, 60);
        let r = 0.4 * t;
        let rp = r * radial_factor(&k, r * r);
        let back = rp * radial_factor(&b, rp * rp);
        prop_assert!((back - r).abs() <= 1e-13, "{back} vs {r}");
    }
}
