//! The tap weights of the separable kernels beyond bilinear's `[1 − t, t]`: Keys' cubic
//! convolution and Lanczos-3, shared by the scalar kernel ([`super::taps`]) and the AVX2
//! one ([`super::gather`]).

/// Keys' cubic weights of the taps at −1, 0, 1, 2 from the integer part, for fraction `t`.
#[inline(always)]
pub(super) fn keys(t: f32, a: f32) -> [f32; 4] {
    // Fused multiply-adds in the order of the vector kernel, so both give the same bits.
    let near = |d: f32| ((a + 2.0).mul_add(d, -(a + 3.0)) * d).mul_add(d, 1.0);
    let far = |d: f32| a.mul_add(d, -(5.0 * a)).mul_add(d, 8.0 * a).mul_add(d, -(4.0 * a));
    let w0 = far(t + 1.0);
    let w1 = near(t);
    let w2 = near(1.0 - t);
    [w0, w1, w2, 1.0 - w0 - w1 - w2]
}

/// Lanczos-3 weights of the taps at −2 … 3 from the integer part, for fraction `t`,
/// normalized to sum 1. With d = i − 2 − t, sin(πd) = ∓ sin(πt) and sin(πd/3) comes from
/// one sine and cosine of πt/3 by the angle-sum rule: three transcendentals per axis.
#[inline(always)]
pub(super) fn lanczos3(t: f32) -> [f32; 6] {
    if t == 0.0 {
        return [0.0, 0.0, 1.0, 0.0, 0.0, 0.0];
    }
    use std::f32::consts::PI;
    // sin and cos of π(i − 2)/3 for i = 0 … 5.
    const S: [f32; 6] = [-0.866_025_4, -0.866_025_4, 0.0, 0.866_025_4, 0.866_025_4, 0.0];
    const K: [f32; 6] = [-0.5, 0.5, 1.0, 0.5, -0.5, -1.0];
    let spt = (PI * t).sin();
    let (sb, cb) = (PI * t / 3.0).sin_cos();
    let mut w = [0.0f32; 6];
    let mut sum = 0.0;
    for i in 0..6 {
        let d = i as f32 - 2.0 - t;
        // sin(π(i − 2) − πt) = −(−1)^i sin(πt)
        let s1 = if i % 2 == 0 { -spt } else { spt };
        let s3 = S[i] * cb - K[i] * sb;
        w[i] = 3.0 * s1 * s3 / (PI * PI * d * d);
        sum += w[i];
    }
    for v in &mut w {
        *v /= sum;
    }
    w
}
