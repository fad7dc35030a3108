//! Real roots of polynomials of degree ≤ 3, for the closed-form inverses.

/// Real roots of a x³ + b x² + c x + d = 0 (lower degrees when leading coefficients
/// vanish), each polished by two Newton steps on the original cubic.
pub fn real_roots_cubic(a: f64, b: f64, c: f64, d: f64) -> Vec<f64> {
    let scale = a.abs().max(b.abs()).max(c.abs()).max(d.abs());
    if scale == 0.0 {
        return vec![];
    }
    let tiny = 1e-300;
    let roots = if a.abs() <= 1e-15 * scale {
        real_roots_quadratic(b, c, d)
    } else {
        // Depressed cubic t³ + p t + q with x = t − b/(3a).
        let (b, c, d) = (b / a, c / a, d / a);
        let p = c - b * b / 3.0;
        let q = 2.0 * b * b * b / 27.0 - b * c / 3.0 + d;
        let shift = -b / 3.0;
        let disc = (q / 2.0).powi(2) + (p / 3.0).powi(3);
        if disc > 0.0 {
            // One real root (Cardano, with the cancellation-free sign choice).
            let s = disc.sqrt();
            let u = (-q / 2.0 - q.signum() * s).cbrt();
            let v = if u.abs() > tiny { -p / (3.0 * u) } else { 0.0 };
            vec![u + v + shift]
        } else {
            // Three real roots (trigonometric form); p ≤ 0 here.
            let m = 2.0 * (-p / 3.0).max(0.0).sqrt();
            if m == 0.0 {
                vec![shift]
            } else {
                let arg = (3.0 * q / (p * m)).clamp(-1.0, 1.0);
                let theta = arg.acos() / 3.0;
                (0..3)
                    .map(|k| m * (theta - 2.0 * std::f64::consts::PI * k as f64 / 3.0).cos() + shift)
                    .collect()
            }
        }
    };
    roots
        .into_iter()
        .map(|mut x| {
            for _ in 0..2 {
                let f = ((a * x + b) * x + c) * x + d;
                let df = (3.0 * a * x + 2.0 * b) * x + c;
                if df != 0.0 {
                    let nx = x - f / df;
                    if nx.is_finite() {
                        x = nx;
                    }
                }
            }
            x
        })
        .collect()
}

/// Real roots of a x² + b x + c = 0, cancellation-free.
pub fn real_roots_quadratic(a: f64, b: f64, c: f64) -> Vec<f64> {
    let scale = a.abs().max(b.abs()).max(c.abs());
    if scale == 0.0 {
        return vec![];
    }
    if a.abs() <= 1e-15 * scale {
        return if b != 0.0 { vec![-c / b] } else { vec![] };
    }
    let disc = b * b - 4.0 * a * c;
    if disc < 0.0 {
        return vec![];
    }
    let q = -0.5 * (b + b.signum() * disc.sqrt());
    let mut v = vec![q / a];
    if q != 0.0 {
        v.push(c / q);
    } else {
        v.push(0.0);
    }
    v
}

#[cfg(test)]
mod tests {
    use super::*;

    fn sorted(mut v: Vec<f64>) -> Vec<f64> {
        v.sort_by(f64::total_cmp);
        v
    }

    #[test]
    fn cubic_and_quadratic_roots() {
        let r = sorted(real_roots_cubic(2.0, -12.0, 22.0, -12.0)); // 2(x−1)(x−2)(x−3)
        for (g, w) in r.iter().zip([1.0, 2.0, 3.0]) {
            assert!((g - w).abs() < 1e-14, "{r:?}");
        }
        let r = real_roots_cubic(1.0, 0.0, 1.0, -2.0); // (x−1)(x² + x + 2)
        assert_eq!(r.len(), 1);
        assert!((r[0] - 1.0).abs() < 1e-15);
        let r = sorted(real_roots_quadratic(1e-20, 1.0, -1.0)); // linear in practice
        assert!((r[0] - 1.0).abs() < 1e-15);
        let r = sorted(real_roots_quadratic(1.0, -1e8, 1.0)); // 1e-8 and 1e8, no cancellation
        assert!((r[0] - 1e-8).abs() < 1e-22 && (r[1] - 1e8).abs() < 1e-6);
    }
}
