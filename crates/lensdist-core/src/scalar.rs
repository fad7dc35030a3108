//! The scalar types a model is written over: `f64` for evaluation, and forward-mode
//! dual numbers for exact first derivatives without a second copy of the model.

use std::ops::{Add, Div, Mul, Neg, Sub};

/// What a model formula may use. Every model is generic over `T: Real`, so the one
/// definition serves plain evaluation (`f64`) and differentiation (`Dual<N>`).
pub trait Real:
    Copy
    + Send
    + Sync
    + std::fmt::Debug
    + Add<Output = Self>
    + Sub<Output = Self>
    + Mul<Output = Self>
    + Div<Output = Self>
    + Neg<Output = Self>
    + Add<f64, Output = Self>
    + Sub<f64, Output = Self>
    + Mul<f64, Output = Self>
    + Div<f64, Output = Self>
{
    /// A constant (zero derivative).
    fn cst(v: f64) -> Self;
    /// The value, derivatives dropped.
    fn re(self) -> f64;
    fn sqrt(self) -> Self;
    fn sin(self) -> Self;
    fn cos(self) -> Self;
    fn atan(self) -> Self;
    fn recip(self) -> Self {
        Self::cst(1.0) / self
    }
    fn tan(self) -> Self {
        self.sin() / self.cos()
    }
    /// √self, but 0 with zero derivative at 0: a radius |p| = √(x² + y²) whose derivative
    /// 1/(2√0) would otherwise turn the Jacobian at the centre into NaN. Maps written as
    /// p·f(|p|) are differentiable there all the same (∂(x f)/∂x = f(0)).
    fn sqrt_or_zero(self) -> Self {
        if self.re() == 0.0 {
            Self::cst(0.0)
        } else {
            self.sqrt()
        }
    }
}

impl Real for f64 {
    #[inline(always)]
    fn cst(v: f64) -> Self {
        v
    }
    #[inline(always)]
    fn re(self) -> f64 {
        self
    }
    #[inline(always)]
    fn sqrt(self) -> Self {
        f64::sqrt(self)
    }
    #[inline(always)]
    fn sin(self) -> Self {
        f64::sin(self)
    }
    #[inline(always)]
    fn cos(self) -> Self {
        f64::cos(self)
    }
    #[inline(always)]
    fn atan(self) -> Self {
        f64::atan(self)
    }
    #[inline(always)]
    fn recip(self) -> Self {
        1.0 / self
    }
}

/// A forward-mode dual number carrying `N` directional derivatives.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Dual<const N: usize> {
    pub re: f64,
    pub eps: [f64; N],
}

impl<const N: usize> Dual<N> {
    /// The `i`-th independent variable with value `v`.
    #[inline(always)]
    pub fn var(v: f64, i: usize) -> Self {
        let mut eps = [0.0; N];
        eps[i] = 1.0;
        Dual { re: v, eps }
    }

    /// Applies a scalar function with value `f` and derivative `df` at `self.re`.
    #[inline(always)]
    fn chain(self, f: f64, df: f64) -> Self {
        let mut eps = self.eps;
        for e in eps.iter_mut() {
            *e *= df;
        }
        Dual { re: f, eps }
    }
}

impl<const N: usize> Add for Dual<N> {
    type Output = Self;
    #[inline(always)]
    fn add(self, o: Self) -> Self {
        let mut eps = self.eps;
        for (e, b) in eps.iter_mut().zip(o.eps) {
            *e += b;
        }
        Dual {
            re: self.re + o.re,
            eps,
        }
    }
}

impl<const N: usize> Sub for Dual<N> {
    type Output = Self;
    #[inline(always)]
    fn sub(self, o: Self) -> Self {
        let mut eps = self.eps;
        for (e, b) in eps.iter_mut().zip(o.eps) {
            *e -= b;
        }
        Dual {
            re: self.re - o.re,
            eps,
        }
    }
}

impl<const N: usize> Mul for Dual<N> {
    type Output = Self;
    #[inline(always)]
    fn mul(self, o: Self) -> Self {
        let mut eps = [0.0; N];
        for i in 0..N {
            eps[i] = self.eps[i] * o.re + self.re * o.eps[i];
        }
        Dual {
            re: self.re * o.re,
            eps,
        }
    }
}

impl<const N: usize> Div for Dual<N> {
    type Output = Self;
    #[inline(always)]
    fn div(self, o: Self) -> Self {
        let inv = 1.0 / o.re;
        let q = self.re * inv;
        let mut eps = [0.0; N];
        for i in 0..N {
            eps[i] = (self.eps[i] - q * o.eps[i]) * inv;
        }
        Dual { re: q, eps }
    }
}

impl<const N: usize> Neg for Dual<N> {
    type Output = Self;
    #[inline(always)]
    fn neg(self) -> Self {
        let mut eps = self.eps;
        for e in eps.iter_mut() {
            *e = -*e;
        }
        Dual { re: -self.re, eps }
    }
}

impl<const N: usize> Add<f64> for Dual<N> {
    type Output = Self;
    #[inline(always)]
    fn add(self, o: f64) -> Self {
        Dual {
            re: self.re + o,
            eps: self.eps,
        }
    }
}

impl<const N: usize> Sub<f64> for Dual<N> {
    type Output = Self;
    #[inline(always)]
    fn sub(self, o: f64) -> Self {
        Dual {
            re: self.re - o,
            eps: self.eps,
        }
    }
}

impl<const N: usize> Mul<f64> for Dual<N> {
    type Output = Self;
    #[inline(always)]
    fn mul(self, o: f64) -> Self {
        self.chain(self.re * o, o)
    }
}

impl<const N: usize> Div<f64> for Dual<N> {
    type Output = Self;
    #[inline(always)]
    fn div(self, o: f64) -> Self {
        let inv = 1.0 / o;
        self.chain(self.re * inv, inv)
    }
}

impl<const N: usize> Real for Dual<N> {
    #[inline(always)]
    fn cst(v: f64) -> Self {
        Dual { re: v, eps: [0.0; N] }
    }
    #[inline(always)]
    fn re(self) -> f64 {
        self.re
    }
    #[inline(always)]
    fn sqrt(self) -> Self {
        let s = self.re.sqrt();
        self.chain(s, 0.5 / s)
    }
    #[inline(always)]
    fn sin(self) -> Self {
        self.chain(self.re.sin(), self.re.cos())
    }
    #[inline(always)]
    fn cos(self) -> Self {
        self.chain(self.re.cos(), -self.re.sin())
    }
    #[inline(always)]
    fn atan(self) -> Self {
        self.chain(self.re.atan(), 1.0 / (1.0 + self.re * self.re))
    }
}

/// `L` independent values processed in lockstep: a model formula instantiated at
/// `Lanes<L>` evaluates L points at once, which the compiler turns into SIMD.
/// `re()` is the first lane.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Lanes<const L: usize>(pub [f64; L]);

macro_rules! lanes_binop {
    ($tr:ident, $f:ident, $op:tt) => {
        #[allow(clippy::assign_op_pattern)]
        impl<const L: usize> $tr for Lanes<L> {
            type Output = Self;
            #[inline(always)]
            fn $f(self, o: Self) -> Self {
                let mut v = self.0;
                for i in 0..L {
                    v[i] = v[i] $op o.0[i];
                }
                Lanes(v)
            }
        }
        #[allow(clippy::assign_op_pattern)]
        impl<const L: usize> $tr<f64> for Lanes<L> {
            type Output = Self;
            #[inline(always)]
            fn $f(self, o: f64) -> Self {
                let mut v = self.0;
                for x in v.iter_mut() {
                    *x = *x $op o;
                }
                Lanes(v)
            }
        }
    };
}
lanes_binop!(Add, add, +);
lanes_binop!(Sub, sub, -);
lanes_binop!(Mul, mul, *);
lanes_binop!(Div, div, /);

impl<const L: usize> Neg for Lanes<L> {
    type Output = Self;
    #[inline(always)]
    fn neg(self) -> Self {
        let mut v = self.0;
        for x in v.iter_mut() {
            *x = -*x;
        }
        Lanes(v)
    }
}

impl<const L: usize> Lanes<L> {
    #[inline(always)]
    fn each(self, f: impl Fn(f64) -> f64) -> Self {
        let mut v = self.0;
        for x in v.iter_mut() {
            *x = f(*x);
        }
        Lanes(v)
    }
}

impl<const L: usize> Real for Lanes<L> {
    #[inline(always)]
    fn cst(v: f64) -> Self {
        Lanes([v; L])
    }
    #[inline(always)]
    fn re(self) -> f64 {
        self.0[0]
    }
    #[inline(always)]
    fn sqrt(self) -> Self {
        self.each(f64::sqrt)
    }
    #[inline(always)]
    fn sin(self) -> Self {
        self.each(f64::sin)
    }
    #[inline(always)]
    fn cos(self) -> Self {
        self.each(f64::cos)
    }
    #[inline(always)]
    fn atan(self) -> Self {
        self.each(f64::atan)
    }
    #[inline(always)]
    fn sqrt_or_zero(self) -> Self {
        // Lanes carry no derivatives: a plain per-lane root.
        self.each(f64::sqrt)
    }
}

/// Evaluates `a0 + a1 s + a2 s² + …` (Horner), with `a0` given separately so that the
/// usual `1 + k1 r² + …` needs no allocation.
#[inline(always)]
pub fn poly1<T: Real>(coeffs: &[T], s: T) -> T {
    let mut acc = T::cst(0.0);
    for &c in coeffs.iter().rev() {
        acc = acc * s + c;
    }
    acc * s + 1.0
}

/// `1 + c1 s + c2 s² + …` with f64 coefficients at any scalar `s`, and its derivative in s.
#[inline(always)]
pub fn poly1_with_derivative<T: Real>(c: &[f64], s: T) -> (T, T) {
    let mut v = T::cst(0.0);
    let mut dv = T::cst(0.0);
    for &ci in c.iter().rev() {
        dv = dv * s + v;
        v = v * s + ci;
    }
    (v * s + 1.0, dv * s + v)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn dual_rules_match_calculus() {
        let x = Dual::<1>::var(0.7, 0);
        let f = (x * x * 3.0 + x.sin()) / (x.cos() + 2.0) - x.sqrt().atan();
        let v = 0.7f64;
        let g = |v: f64| (3.0 * v * v + v.sin()) / (v.cos() + 2.0) - v.sqrt().atan();
        // Central difference with h = 1e-5 has error O(h²) ≈ 1e-10 for this smooth function.
        const CENTRAL_DIFF_TOL: f64 = 1e-8;
        let h = 1e-5;
        let fd = (g(v + h) - g(v - h)) / (2.0 * h);
        assert!((f.re - g(v)).abs() < 1e-15);
        assert!((f.eps[0] - fd).abs() < CENTRAL_DIFF_TOL, "{} vs {}", f.eps[0], fd);
    }

    #[test]
    fn poly1_is_one_plus_series() {
        let c = [2.0, -3.0, 0.5];
        let s = 1.5f64;
        let expect = 1.0 + 2.0 * s - 3.0 * s * s + 0.5 * s * s * s;
        assert!((poly1(&c, s) - expect).abs() < 1e-14);
        assert_eq!(poly1::<f64>(&[], s), 1.0);
    }
}
