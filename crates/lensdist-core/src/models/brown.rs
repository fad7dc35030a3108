//! The Brown–Conrady family, in OpenCV's term order.
//!
//! With r² = x² + y² and the parameter vector laid out as
//! `k1..kn, d1..dm, p1, p2[, p3, p4], s1..s4, τx, τy` (each group optional):
//!
//! ```text
//! R(r²)  = (1 + k1 r² + … + kn r²ⁿ) / (1 + d1 r² + … + dm r²ᵐ)
//! M(r²)  = 1 + p3 r² + p4 r⁴                           (Metashape's multiplier; 1 without p3, p4)
//! x'' = x R + M (2 p1 x y + p2 (r² + 2x²)) + s1 r² + s2 r⁴
//! y'' = y R + M (p1 (r² + 2y²) + 2 p2 x y) + s3 r² + s4 r⁴
//! (x', y') = tilt(τx, τy) applied to (x'', y'')          (OpenCV's 14-coefficient model)
//! ```
//!
//! OpenCV's k4, k5, k6 are d1, d2, d3 here: the numerator may have any number of terms,
//! so the denominator's terms get their own names. Units, with L the unit of the
//! coordinates: k_i and d_i in L^-2i, p1 p2 s1 s3 in L^-1, p3 in L^-2, p4 in L^-4,
//! s2 s4 in L^-3, τ in radians.

use super::common::{common_impl, count_error, poly_add, poly_deriv, poly_mul, root_bound, specs};
use crate::model::{
    newton_from_jacobian, residual_from_value, Direction, Example, LaneJac, Layout, Model, ModelError, NewtonLanes,
    ParamSpec,
};
use crate::scalar::{poly1, poly1_with_derivative, Dual, Lanes, Real};

#[derive(Clone, Debug, PartialEq)]
pub struct Brown {
    direction: Direction,
    n_k: usize,
    n_d: usize,
    n_p: usize,
    n_s: usize,
    tilt: bool,
    params: Vec<f64>,
}

/// The group sizes and their layout keys, in parameter order.
const KEYS: [&str; 5] = ["k", "d", "p", "s", "tilt"];

impl Brown {
    /// Builds the model; `n_p` is 0, 2 or 4, `n_s` 0 or 4.
    pub fn new(
        direction: Direction,
        n_k: usize,
        n_d: usize,
        n_p: usize,
        n_s: usize,
        tilt: bool,
        params: Vec<f64>,
    ) -> Result<Self, ModelError> {
        if ![0, 2, 4].contains(&n_p) {
            return Err(ModelError(format!(
                "brown: p must have 0, 2 (p1, p2) or 4 (p1..p4) values, got {n_p}"
            )));
        }
        if ![0, 4].contains(&n_s) {
            return Err(ModelError(format!(
                "brown: s must have 0 or 4 values (s1..s4), got {n_s}"
            )));
        }
        let expect = n_k + n_d + n_p + n_s + if tilt { 2 } else { 0 };
        if params.len() != expect {
            let mut err = count_error("brown", expect, params.len());
            err.0 += &format!(
                " (the layout k={n_k}, d={n_d}, p={n_p}, s={n_s}, tilt={})",
                if tilt { 2 } else { 0 }
            );
            return Err(err);
        }
        if let Some(i) = params.iter().position(|v| !v.is_finite()) {
            let name = Self::names(n_k, n_d, n_p, n_s, tilt)[i].clone();
            return Err(ModelError(format!(
                "brown: parameter {name} is {}, not a finite number",
                params[i]
            )));
        }
        Ok(Brown {
            direction,
            n_k,
            n_d,
            n_p,
            n_s,
            tilt,
            params,
        })
    }

    /// OpenCV's 4, 5, 8, 12 or 14 coefficients `k1 k2 p1 p2 [k3 [k4 k5 k6 [s1..s4 [τx τy]]]]`.
    pub fn from_opencv(direction: Direction, c: &[f64]) -> Result<Self, ModelError> {
        if ![4, 5, 8, 12, 14].contains(&c.len()) {
            return Err(ModelError(format!(
                "OpenCV distortion vectors have 4, 5, 8, 12 or 14 coefficients, got {}",
                c.len()
            )));
        }
        let n_k = if c.len() >= 5 { 3 } else { 2 };
        let n_d = if c.len() >= 8 { 3 } else { 0 };
        let n_s = if c.len() >= 12 { 4 } else { 0 };
        let tilt = c.len() == 14;
        let mut params = vec![c[0], c[1]];
        if n_k == 3 {
            params.push(c[4]);
        }
        if n_d > 0 {
            params.extend_from_slice(&c[5..8]);
        }
        params.extend_from_slice(&c[2..4]);
        if n_s > 0 {
            params.extend_from_slice(&c[8..12]);
        }
        if tilt {
            params.extend_from_slice(&c[12..14]);
        }
        Brown::new(direction, n_k, n_d, 2, n_s, tilt, params)
    }

    fn names(n_k: usize, n_d: usize, n_p: usize, n_s: usize, tilt: bool) -> Vec<String> {
        let mut v: Vec<String> = (1..=n_k).map(|i| format!("k{i}")).collect();
        v.extend((1..=n_d).map(|i| format!("d{i}")));
        v.extend((1..=n_p).map(|i| format!("p{i}")));
        v.extend((1..=n_s).map(|i| format!("s{i}")));
        if tilt {
            v.push("tx".into());
            v.push("ty".into());
        }
        v
    }

    fn from_layout_checked(direction: Direction, layout: &Layout, params: Vec<f64>) -> Result<Self, ModelError> {
        layout.check_keys("brown", &KEYS)?;
        let tilt = match layout.get("tilt") {
            0 => false,
            2 => true,
            n => {
                return Err(ModelError(format!(
                    "brown: tilt must have 0 or 2 values (tx, ty), got {n}"
                )))
            }
        };
        Brown::new(
            direction,
            layout.get("k"),
            layout.get("d"),
            layout.get("p"),
            layout.get("s"),
            tilt,
            params,
        )
    }

    /// The layout's groups, in `KEYS` order.
    fn groups(&self) -> Layout {
        Layout::from_pairs(&[
            ("k", self.n_k),
            ("d", self.n_d),
            ("p", self.n_p),
            ("s", self.n_s),
            ("tilt", if self.tilt { 2 } else { 0 }),
        ])
    }

    /// The unit of each parameter, in parameter order (see the module docs).
    fn units(&self) -> Vec<String> {
        let mut units: Vec<String> = (1..=self.n_k).map(|i| format!("L^-{}", 2 * i)).collect();
        units.extend((1..=self.n_d).map(|i| format!("L^-{}", 2 * i)));
        units.extend(
            ["L^-1", "L^-1", "L^-2", "L^-4"][..self.n_p]
                .iter()
                .map(|s| s.to_string()),
        );
        units.extend(
            ["L^-1", "L^-3", "L^-1", "L^-3"][..self.n_s]
                .iter()
                .map(|s| s.to_string()),
        );
        if self.tilt {
            units.extend(["rad".to_string(), "rad".to_string()]);
        }
        units
    }

    fn split<'a, T>(&self, c: &'a [T]) -> [&'a [T]; 5] {
        let (k, rest) = c.split_at(self.n_k);
        let (d, rest) = rest.split_at(self.n_d);
        let (p, rest) = rest.split_at(self.n_p);
        let (s, t) = rest.split_at(self.n_s);
        [k, d, p, s, t]
    }

    /// Whether the analytic Jacobian covers this layout (k, d, p1 p2: the common cameras,
    /// and the hot path of undistortion); the others use dual numbers.
    #[inline(always)]
    fn analytic_jacobian(&self) -> bool {
        !self.tilt && self.n_s == 0 && self.n_p != 4
    }

    /// The map and its analytic point Jacobian for the k / d / p1 p2 layouts, written over
    /// `T` so that one formula serves one point (`f64`) and a block of points (`Lanes`).
    #[inline(always)]
    fn jacobian_kdp<T: Real>(&self, x: T, y: T) -> ([T; 2], [[T; 2]; 2]) {
        let [k, d, p, ..] = self.split(&self.params);
        let r2 = x * x + y * y;
        let (num, dnum) = poly1_with_derivative(k, r2);
        let (radial, drad) = if d.is_empty() {
            (num, dnum)
        } else {
            let (den, dden) = poly1_with_derivative(d, r2);
            let inv = den.recip();
            (num * inv, (dnum - num * inv * dden) * inv)
        };
        // ∂(x R)/∂x = R + x · R'(r²) · 2x
        let g = drad * 2.0;
        let gxy = g * x * y;
        let (tx, ty) = self.decentering(x, y, r2);
        let f = [x * radial + tx, y * radial + ty];
        let mut j = [[radial + g * x * x, gxy], [gxy, radial + g * y * y]];
        if let [p1, p2] = *p {
            let cross = x * (2.0 * p1) + y * (2.0 * p2);
            j[0][0] = j[0][0] + y * (2.0 * p1) + x * (6.0 * p2);
            j[0][1] = j[0][1] + cross;
            j[1][0] = j[1][0] + cross;
            j[1][1] = j[1][1] + y * (6.0 * p1) + x * (2.0 * p2);
        }
        (f, j)
    }

    /// OpenCV's decentering term (p1, p2) at (x, y) with r² = x² + y²; zero without p.
    #[inline(always)]
    fn decentering<T: Real>(&self, x: T, y: T, r2: T) -> (T, T) {
        let [_, _, p, ..] = self.split(&self.params);
        match *p {
            [p1, p2] => {
                let xy = x * y;
                (
                    xy * (2.0 * p1) + (r2 + x * x * 2.0) * p2,
                    (r2 + y * y * 2.0) * p1 + xy * (2.0 * p2),
                )
            }
            _ => (T::cst(0.0), T::cst(0.0)),
        }
    }

    /// The radial factor R(r²) of a block of points.
    #[inline(always)]
    fn radial_lanes<const B: usize>(&self, x: Lanes<B>, y: Lanes<B>) -> Lanes<B> {
        let [k, d, ..] = self.split(&self.params);
        let r2 = x * x + y * y;
        let mut f = poly1_with_derivative(k, r2).0;
        if !d.is_empty() {
            f = f / poly1_with_derivative(d, r2).0;
        }
        f
    }

    /// q / R(|q|²) per lane, for layouts without the analytic map.
    fn safe_start_lanes<const B: usize>(&self, x: Lanes<B>, y: Lanes<B>, r: Lanes<B>) -> (Lanes<B>, Lanes<B>) {
        let (mut sx, mut sy) = (x, y);
        for l in 0..B {
            let rl = r.0[l];
            let inv = if rl > 0.1 && rl.is_finite() { 1.0 / rl } else { 1.0 };
            sx.0[l] *= inv;
            sy.0[l] *= inv;
        }
        (sx, sy)
    }

    /// The radial factor R(r²) in f64.
    fn radial_factor(&self, r2: f64) -> f64 {
        let [k, d, ..] = self.split(&self.params);
        let num = poly1(k, r2);
        if d.is_empty() {
            num
        } else {
            num / poly1(d, r2)
        }
    }
}

impl Model for Brown {
    const NAME: &'static str = "brown";
    const SUMMARY: &'static str = "Brown–Conrady: radial polynomial (k), OpenCV's rational denominator (d), decentering (p1, p2 and Metashape's p3, p4), thin prism (s1..s4), tilt (tx, ty)";
    const LAYOUT_KEYS: &'static [&'static str] = &KEYS;
    const LANE_MAP: bool = true;

    fn from_layout(direction: Direction, layout: &Layout, params: Vec<f64>) -> Result<Self, ModelError> {
        Brown::from_layout_checked(direction, layout, params)
    }

    common_impl!(
        layout | m | m.groups(),
        specs | m | specs(Self::names(m.n_k, m.n_d, m.n_p, m.n_s, m.tilt), m.units())
    );

    fn examples() -> Vec<Example> {
        examples()
    }

    #[inline(always)]
    fn map<T: Real>(&self, c: &[T], pt: [T; 2]) -> [T; 2] {
        let [k, d, p, s, t] = self.split(c);
        let [x, y] = pt;
        let r2 = x * x + y * y;
        let mut radial = poly1(k, r2);
        if !d.is_empty() {
            radial = radial / poly1(d, r2);
        }
        let mut xd = x * radial;
        let mut yd = y * radial;
        if !p.is_empty() {
            let xy2 = x * y * 2.0;
            let mut dx = p[0] * xy2 + p[1] * (r2 + x * x * 2.0);
            let mut dy = p[0] * (r2 + y * y * 2.0) + p[1] * xy2;
            if p.len() == 4 {
                let m = poly1(&p[2..4], r2);
                dx = dx * m;
                dy = dy * m;
            }
            xd = xd + dx;
            yd = yd + dy;
        }
        if !s.is_empty() {
            let r4 = r2 * r2;
            xd = xd + s[0] * r2 + s[1] * r4;
            yd = yd + s[2] * r2 + s[3] * r4;
        }
        if !t.is_empty() {
            // OpenCV's tilt: projZ(R) · R with R = Rot_y(τy) · Rot_x(τx), multiplied out:
            // [[cx, 0, 0], [-sx sy, cy, 0], [sy, -cy sx, cy cx]] acting on (x'', y'', 1).
            let (sx, cx) = (t[0].sin(), t[0].cos());
            let (sy, cy) = (t[1].sin(), t[1].cos());
            let u = cx * xd;
            let v = cy * yd - sx * sy * xd;
            let w = sy * xd - cy * sx * yd + cy * cx;
            xd = u / w;
            yd = v / w;
        }
        [xd, yd]
    }

    fn radially_symmetric(&self) -> bool {
        let [_, _, p, s, t] = self.split(&self.params);
        p.iter().chain(s).chain(t).all(|&v| v == 0.0)
    }

    fn domain_scan_limit(&self) -> f64 {
        let [k, d, p, s, t] = self.split(&self.params);
        // The radial fold is a root in s = r² of d/dr [r N(r²)/D(r²)]'s numerator,
        // h(s) = N D + 2 s (N' D − N D'); Fujiwara's bound on it (and on D's poles) is rigorous.
        let n: Vec<f64> = std::iter::once(1.0).chain(k.iter().copied()).collect();
        let dd: Vec<f64> = std::iter::once(1.0).chain(d.iter().copied()).collect();
        let nd = poly_mul(&n, &dd);
        let cross = poly_add(&poly_mul(&poly_deriv(&n), &dd), &poly_mul(&n, &poly_deriv(&dd)), -1.0);
        let mut s_cross = vec![0.0];
        s_cross.extend(cross);
        let h = poly_add(&nd, &s_cross, 2.0);
        let mut limit = root_bound(&h).max(root_bound(&dd)).sqrt();
        // The non-radial terms have no such bound; a term of size c·r^e matters from
        // r ≈ |c|^(-1/e) on, so scanning ten times past the largest such radius is ample.
        let mut scale = |c: f64, e: f64| {
            if c != 0.0 {
                limit = limit.max(10.0 * c.abs().powf(-1.0 / e));
            }
        };
        let pe = [1.0, 1.0, 2.0, 4.0];
        for (i, &c) in p.iter().enumerate() {
            scale(c, pe[i]);
        }
        let se = [1.0, 3.0, 1.0, 3.0];
        for (i, &c) in s.iter().enumerate() {
            scale(c, se[i]);
        }
        for &c in t {
            scale(c.sin(), 1.0);
        }
        // Twice the bound: at the bound itself the determinant may be a rounding error
        // away from zero (a one-term model folds exactly there).
        if limit == 0.0 {
            f64::INFINITY
        } else {
            2.0 * limit
        }
    }

    fn domain_scan_start(&self) -> f64 {
        let [k, d, p, s, t] = self.split(&self.params);
        // Each term c·r^e bends the map from r ≈ |c|^(-1/e) on; the smallest such radius
        // is where a fold may first appear, whatever the largest (the limit) is.
        let mut start = self.domain_scan_limit();
        let mut term = |c: f64, e: f64| {
            if c != 0.0 && c.is_finite() {
                start = start.min(c.abs().powf(-1.0 / e));
            }
        };
        for (i, &c) in k.iter().chain(d).enumerate() {
            let i = if i < k.len() { i } else { i - k.len() };
            term(c, 2.0 * (i + 1) as f64);
        }
        for (&c, e) in p.iter().zip([1.0, 1.0, 2.0, 4.0]) {
            term(c, e);
        }
        for (&c, e) in s.iter().zip([1.0, 3.0, 1.0, 3.0]) {
            term(c, e);
        }
        for &c in t {
            term(c.sin(), 1.0);
        }
        start
    }

    #[inline(always)]
    fn map_with_jacobian(&self, dual_params: &[Dual<2>], pt: [f64; 2]) -> ([f64; 2], [[f64; 2]; 2]) {
        if !self.analytic_jacobian() {
            return crate::model::dual_jacobian(self, dual_params, pt);
        }
        let (f, j) = self.jacobian_kdp(pt[0], pt[1]);
        (f, j)
    }

    #[inline(always)]
    fn map_with_jacobian_lanes<const B: usize>(&self, dual_params: &[Dual<2>], x: Lanes<B>, y: Lanes<B>) -> LaneJac<B> {
        if !self.analytic_jacobian() {
            return crate::model::lanes_by_point(x, y, |p| crate::model::dual_jacobian(self, dual_params, p));
        }
        self.jacobian_kdp(x, y)
    }

    #[inline(always)]
    fn residual_lanes<const B: usize>(
        &self,
        dual_params: &[Dual<2>],
        x: Lanes<B>,
        y: Lanes<B>,
        qx: Lanes<B>,
        qy: Lanes<B>,
    ) -> (Lanes<B>, Lanes<B>) {
        if !self.analytic_jacobian() {
            let (f, _) = self.map_with_jacobian_lanes(dual_params, x, y);
            return residual_from_value(f, qx, qy);
        }
        // The value alone, scaled by the denominator as in `newton_lanes`: D (f − q) =
        // x N + D (T − q), no division.
        let [k, d, ..] = self.split(&self.params);
        let r2 = x * x + y * y;
        let num = poly1_with_derivative(k, r2).0;
        let den = if d.is_empty() {
            Lanes([1.0; B])
        } else {
            poly1_with_derivative(d, r2).0
        };
        let (tx, ty) = self.decentering(x, y, r2);
        let rx = x * num + den * (tx - qx);
        let ry = y * num + den * (ty - qy);
        (rx * rx + ry * ry, den * den)
    }

    #[inline(always)]
    fn newton_lanes<const B: usize>(
        &self,
        dual_params: &[Dual<2>],
        x: Lanes<B>,
        y: Lanes<B>,
        qx: Lanes<B>,
        qy: Lanes<B>,
    ) -> NewtonLanes<B> {
        if !self.analytic_jacobian() || self.n_d == 0 {
            let (f, j) = self.map_with_jacobian_lanes(dual_params, x, y);
            return newton_from_jacobian(f, j, qx, qy);
        }
        // The rational layout scaled by its denominator D: with R = N/D,
        //   D (f − q) = x N + D (T − q),   A = D² J = D N I + 2 (N′D − N D′) p pᵀ + D² J_T,
        // and the step −J⁻¹(f − q) = −D adj(A) · D(f − q) / det A: one division (det A,
        // whose sign is det J's) instead of two (1/D and 1/det J).
        let [k, d, p, ..] = self.split(&self.params);
        let r2 = x * x + y * y;
        let (num, dnum) = poly1_with_derivative(k, r2);
        let (den, dden) = poly1_with_derivative(d, r2);
        let (tx, ty) = self.decentering(x, y, r2);
        // J_T is written out here and in `jacobian_kdp` rather than shared: a shared helper
        // changed the code generated for the whole block kernel and made the 5-coefficient
        // camera 18 % slower (criterion, alternating binaries).
        let mut jt = [[Lanes([0.0; B]); 2]; 2];
        if let [p1, p2] = *p {
            let cross = x * (2.0 * p1) + y * (2.0 * p2);
            jt = [
                [y * (2.0 * p1) + x * (6.0 * p2), cross],
                [cross, y * (6.0 * p1) + x * (2.0 * p2)],
            ];
        }
        let rx = x * num + den * (tx - qx);
        let ry = y * num + den * (ty - qy);
        let dn = den * num;
        let g = (dnum * den - num * dden) * 2.0;
        let d2 = den * den;
        let gxy = g * x * y;
        let a00 = dn + g * x * x + d2 * jt[0][0];
        let a01 = gxy + d2 * jt[0][1];
        let a10 = gxy + d2 * jt[1][0];
        let a11 = dn + g * y * y + d2 * jt[1][1];
        let det = a00 * a11 - a01 * a10;
        let s = den * det.recip();
        NewtonLanes {
            err2: rx * rx + ry * ry,
            weight: d2,
            dx: (a01 * ry - a11 * rx) * s,
            dy: (a10 * rx - a00 * ry) * s,
            det,
        }
    }

    #[inline(always)]
    fn inverse_start_lanes<const B: usize>(&self, x: Lanes<B>, y: Lanes<B>) -> (Lanes<B>, Lanes<B>) {
        if !self.analytic_jacobian() {
            return self.safe_start_lanes(x, y, self.radial_lanes(x, y));
        }
        // Two steps of OpenCV's fixed point s ← (q − T(s)) / R(s), with T the decentering
        // term: the first is q / R(q); the second takes the start close enough that two
        // Newton steps reach round-off, which saves the block a Jacobian evaluation.
        // D / N is R's reciprocal in one division; a factor outside (0.1, ∞), past a pole
        // or a fold, falls back to 1 (the block's verdict then sends the lane to Newton).
        let [k, d, ..] = self.split(&self.params);
        let (mut sx, mut sy) = (x, y);
        for _ in 0..2 {
            let r2 = sx * sx + sy * sy;
            let num = poly1_with_derivative(k, r2).0;
            let inv = if d.is_empty() {
                num.recip()
            } else {
                poly1_with_derivative(d, r2).0 / num
            };
            let (tx, ty) = self.decentering(sx, sy, r2);
            for l in 0..B {
                let il = inv.0[l];
                let il = if il > 0.0 && il < 10.0 { il } else { 1.0 };
                sx.0[l] = (x.0[l] - tx.0[l]) * il;
                sy.0[l] = (y.0[l] - ty.0[l]) * il;
            }
        }
        (sx, sy)
    }

    #[inline(always)]
    fn inverse_start(&self, q: [f64; 2]) -> [f64; 2] {
        // One fixed-point step, q / R(|q|²): OpenCV's first iterate, and already close
        // for the radial part; a non-positive factor (past a pole) falls back to q.
        let f = self.radial_factor(q[0] * q[0] + q[1] * q[1]);
        if f > 0.1 && f.is_finite() {
            [q[0] / f, q[1] / f]
        } else {
            q
        }
    }
}

fn examples() -> Vec<Example> {
    let l = |k, d, p, s, t| Layout::from_pairs(&[("k", k), ("d", d), ("p", p), ("s", s), ("tilt", t)]);
    let ex = Example::with_layout;
    use Direction::{Correction, Distortion};
    // OpenCV's sample camera (samples/data/left_intrinsics.yml): its 640×480 frame corner
    // is at r ≈ 0.76 in normalized units.
    let opencv_left = [-0.266373, -0.038589, 0.238392, 0.001783, -0.000281];
    vec![
        ex("opencv-left", Distortion, l(3, 0, 2, 0, 0), &opencv_left, 0.8),
        ex(
            "opencv-left-as-correction",
            Correction,
            l(3, 0, 2, 0, 0),
            &opencv_left,
            0.8,
        ),
        ex("pincushion-k1", Distortion, l(1, 0, 0, 0, 0), &[0.05], 1.5),
        ex("barrel-k1-folds", Distortion, l(1, 0, 0, 0, 0), &[-0.3], 1.0),
        // A real 8-coefficient rational camera: an Azure Kinect colour camera's factory
        // calibration (ROS camera_info, rational_polynomial, 1280×720, fx ≈ 611.9), whose
        // frame corner is at r ≈ 1.2.
        ex(
            "kinect-rational-8",
            Distortion,
            l(3, 3, 2, 0, 0),
            &[
                0.5463702082633972,
                -2.601414203643799,
                1.4684650897979736,
                0.42450839281082153,
                -2.430366039276123,
                1.4001946449279785,
                0.0008451102185063064,
                -0.0003721700340975076,
            ],
            1.2,
        ),
        ex(
            "prism-12",
            Distortion,
            l(3, 3, 2, 4, 0),
            &[
                -0.2, 0.05, -0.01, 0.01, 0.0, 0.0, 1e-3, -5e-4, 2e-3, -1e-4, -1.5e-3, 2e-4,
            ],
            0.9,
        ),
        ex(
            "tilt-14",
            Distortion,
            l(3, 3, 2, 4, 2),
            &[
                -0.2, 0.05, -0.01, 0.01, 0.0, 0.0, 1e-3, -5e-4, 2e-3, -1e-4, -1.5e-3, 2e-4, 0.01, -0.02,
            ],
            0.9,
        ),
        ex(
            "metashape-p3p4",
            Distortion,
            l(4, 0, 4, 0, 0),
            &[-0.1, 0.02, -0.003, 1e-4, 2e-4, -3e-4, 0.05, -0.01],
            1.0,
        ),
        // Drap & Lefèvre Table 1 (Nikon D700, mm, PhotoModeler-style correction); the
        // 36 × 24 mm frame corner is at r ≈ 21.6 mm.
        ex(
            "d700-correction-mm",
            Correction,
            l(3, 0, 0, 0, 0),
            &[1.532e-4, -9.656e-8, 7.245e-11],
            21.7,
        ),
    ]
}
