//! The model abstraction: one generic definition per model, from which evaluation,
//! Jacobians (by dual numbers), the inverse and the invertible domain all follow.

use crate::scalar::{Dual, Lanes, Real};

/// Points handled together by the block kernels where the CPU offers nothing wider than
/// AVX2 (see [`crate::invert::invert_lanes`]; `batch` picks [`WIDE_BLOCK`] with AVX-512).
pub const BLOCK: usize = 8;
/// Points per block under AVX-512, whose 32 vector registers hold 16 lanes.
pub const WIDE_BLOCK: usize = 16;
/// Values and point Jacobians of `B` points, structure of arrays.
pub type LaneJac<const B: usize> = ([Lanes<B>; 2], [[Lanes<B>; 2]; 2]);
use std::collections::BTreeMap;
use std::fmt;

/// How many parameters a model has in each of its groups, e.g. `k=3, p=2` for Brown.
#[derive(Clone, Debug, Default, PartialEq, Eq)]
pub struct Layout(pub BTreeMap<String, usize>);

impl Layout {
    pub fn from_pairs(pairs: &[(&str, usize)]) -> Self {
        Layout(pairs.iter().map(|(k, v)| (k.to_string(), *v)).collect())
    }
    /// The count of group `key`, 0 when absent.
    pub fn get(&self, key: &str) -> usize {
        self.0.get(key).copied().unwrap_or(0)
    }
    /// Rejects keys the model does not know, naming them and the ones it does.
    pub fn check_keys(&self, model: &str, known: &[&str]) -> Result<(), ModelError> {
        match self.0.keys().find(|k| !known.contains(&k.as_str())) {
            Some(bad) => Err(ModelError(format!(
                "{model}: unknown layout group {bad:?}; the groups are {known:?}"
            ))),
            None => Ok(()),
        }
    }
}

/// A parameter set for the shared test suite: the model, and the radius (in its units)
/// its points are expected to reach, e.g. a frame corner.
#[derive(Clone, Debug)]
pub struct Example {
    pub label: &'static str,
    pub direction: Direction,
    pub layout: Layout,
    pub params: Vec<f64>,
    pub radius: f64,
}

impl Example {
    /// An example whose layout is the model's for `params.len()` parameters
    /// ([`Model::layout_for_count`]): every model but Brown, whose count does not fix it.
    pub fn new<M: Model>(label: &'static str, direction: Direction, params: &[f64], radius: f64) -> Self {
        let layout = M::layout_for_count(params.len()).unwrap_or_else(|e| panic!("example {label:?}: {e}"));
        Example::with_layout(label, direction, layout, params, radius)
    }

    /// An example with its layout given.
    pub fn with_layout(label: &'static str, direction: Direction, layout: Layout, params: &[f64], radius: f64) -> Self {
        Example {
            label,
            direction,
            layout,
            params: params.to_vec(),
            radius,
        }
    }
}

/// Which way a model's own formula ("the direct map") goes.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Direction {
    /// ideal → distorted (OpenCV, Metashape, COLMAP, ROS, Lensfun).
    Distortion,
    /// distorted → ideal (PhotoModeler).
    Correction,
}

impl Direction {
    pub fn parse(s: &str) -> Result<Self, ModelError> {
        match s {
            "distortion" => Ok(Direction::Distortion),
            "correction" => Ok(Direction::Correction),
            other => Err(ModelError(format!(
                "direction must be \"distortion\" or \"correction\", got {other:?}"
            ))),
        }
    }
    pub fn as_str(self) -> &'static str {
        match self {
            Direction::Distortion => "distortion",
            Direction::Correction => "correction",
        }
    }
}

/// An invalid model description: the message names the field at fault.
#[derive(Clone, Debug, PartialEq)]
pub struct ModelError(pub String);

impl fmt::Display for ModelError {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.write_str(&self.0)
    }
}

impl std::error::Error for ModelError {}

/// One parameter: its name and its unit, where `L` is the unit of the coordinates the
/// model works in (focal-normalized, mm or pixels).
#[derive(Clone, Debug, PartialEq)]
pub struct ParamSpec {
    pub name: String,
    pub unit: String,
}

impl ParamSpec {
    pub fn new(name: impl Into<String>, unit: impl Into<String>) -> Self {
        ParamSpec {
            name: name.into(),
            unit: unit.into(),
        }
    }
}

/// A block's values and Jacobians gathered from a per-point evaluation `jac`: the lane
/// path of models without a formula over `Lanes`.
#[inline(always)]
pub fn lanes_by_point<const B: usize>(
    x: Lanes<B>,
    y: Lanes<B>,
    jac: impl Fn([f64; 2]) -> ([f64; 2], [[f64; 2]; 2]),
) -> LaneJac<B> {
    let mut f = [Lanes([0.0; B]); 2];
    let mut j = [[Lanes([0.0; B]); 2]; 2];
    for l in 0..B {
        let (fl, jl) = jac([x.0[l], y.0[l]]);
        for a in 0..2 {
            f[a].0[l] = fl[a];
            for b in 0..2 {
                j[a][b].0[l] = jl[a][b];
            }
        }
    }
    (f, j)
}

/// One Newton step for a block of points towards targets q: the residual |f(x) − q|² as
/// `err2 / weight` (a model may scale both to save a division), the step, and a quantity
/// with the sign of det J.
pub struct NewtonLanes<const B: usize> {
    pub err2: Lanes<B>,
    pub weight: Lanes<B>,
    pub dx: Lanes<B>,
    pub dy: Lanes<B>,
    pub det: Lanes<B>,
}

/// A distortion model, written once over its scalar type.
///
/// The implementor holds its structure (how many coefficients of each kind) and its
/// parameter values; `map` takes the parameters as an argument so that the same formula
/// differentiates with respect to them.
pub trait Model: Send + Sync + Clone + 'static {
    /// The registry name.
    const NAME: &'static str;
    /// One line for `models()`; the full formula lives in the model's module docs.
    const SUMMARY: &'static str;
    /// The group names of the layout, e.g. `["k", "d", "p", "s", "tilt"]` for Brown.
    const LAYOUT_KEYS: &'static [&'static str];
    /// The direction the model's formula is usually given in (users may pick either).
    const DEFAULT_DIRECTION: Direction = Direction::Distortion;

    /// The layout of a parameter vector of length `n`, for models whose layout follows
    /// from the count (a polynomial of some order, a fixed set of coefficients).
    fn layout_for_count(n: usize) -> Result<Layout, ModelError> {
        Err(ModelError(format!(
            "{}: the layout cannot be inferred from {n} parameters; give it explicitly",
            Self::NAME
        )))
    }

    /// Builds the model from its layout (how many parameters of each group) and values.
    fn from_layout(direction: Direction, layout: &Layout, params: Vec<f64>) -> Result<Self, ModelError>;
    /// Example parameter sets that the shared test suite runs every model through.
    fn examples() -> Vec<Example>;

    fn direction(&self) -> Direction;
    fn layout(&self) -> Layout;
    /// Parameter names and units, in the order of `params`.
    fn param_specs(&self) -> Vec<ParamSpec>;
    fn params(&self) -> &[f64];
    /// The direct map (ideal → distorted for a distortion model, distorted → ideal for a
    /// correction model) at point `p` with parameters `params`.
    fn map<T: Real>(&self, params: &[T], p: [T; 2]) -> [T; 2];

    /// Whether the map commutes with rotations about the origin; then the invertible
    /// domain is found along a single ray.
    fn radially_symmetric(&self) -> bool;
    /// A radius beyond which no fold of the direct map can start (or beyond which the
    /// model is not meant to be used); the domain search scans up to it. It must scale with
    /// the units: coordinates λ times larger (and coefficients rescaled to match) give a
    /// limit λ times larger.
    fn domain_scan_limit(&self) -> f64;

    /// The smallest radius from which a term of the map may bend it (|c|^(-1/e) for a term
    /// c·r^e): the domain scan starts [`crate::domain`]'s twelve decades below the smaller
    /// of this and the scan limit. A model whose coefficients span many decades (Brown with
    /// p2 = 1e-30 beside k1 = −0.5) needs it: twelve decades below its limit lie past its
    /// fold. Scales with the units as the limit does. Default: the limit.
    fn domain_scan_start(&self) -> f64 {
        self.domain_scan_limit()
    }

    /// Where the model itself ends: the radius of a pole or branch end of its formula
    /// (FOV's tan(ω r) at ω r = π/2), past which it is not defined even where the formula
    /// still evaluates. The invertible domain is the smaller of this and the fold, and the
    /// direct map is NaN past it.
    fn domain_end(&self) -> f64 {
        f64::INFINITY
    }

    /// Whether `map` may be instantiated at [`Lanes`]: true when the formula takes no branch
    /// on a value (`Real::re`), which at `Lanes` would follow the first lane for all of them.
    const LANE_MAP: bool = false;

    /// Direct map and its Jacobian with respect to the point, `j[row][col] = ∂out_row/∂p_col`.
    /// `dual_params` is `self.params()` lifted to `Dual<2>` once by the caller, so the hot
    /// loop allocates nothing. Models may override this with an analytic version; the test
    /// suite compares both.
    #[inline(always)]
    fn map_with_jacobian(&self, dual_params: &[Dual<2>], p: [f64; 2]) -> ([f64; 2], [[f64; 2]; 2]) {
        dual_jacobian(self, dual_params, p)
    }

    /// `map_with_jacobian` for `B` points at once (structure of arrays). The default
    /// loops over the lanes; a model whose Jacobian is written over `T: Real` can evaluate
    /// all lanes in one SIMD pass instead.
    #[inline(always)]
    fn map_with_jacobian_lanes<const B: usize>(&self, dual_params: &[Dual<2>], x: Lanes<B>, y: Lanes<B>) -> LaneJac<B> {
        lanes_by_point(x, y, |p| self.map_with_jacobian(dual_params, p))
    }

    /// A Newton step of the block kernel at (x, y) towards (qx, qy). The default takes the
    /// map and Jacobian from `map_with_jacobian_lanes`; a model may fold the step into its
    /// own formula (Brown's rational layout saves one division per evaluation).
    #[inline(always)]
    fn newton_lanes<const B: usize>(
        &self,
        dual_params: &[Dual<2>],
        x: Lanes<B>,
        y: Lanes<B>,
        qx: Lanes<B>,
        qy: Lanes<B>,
    ) -> NewtonLanes<B> {
        let (f, j) = self.map_with_jacobian_lanes(dual_params, x, y);
        newton_from_jacobian(f, j, qx, qy)
    }

    /// |f(x) − q|² of a block as `(err2, weight)` with |f − q|² = err2 / weight: the check
    /// that accepts a Newton iterate, without the Jacobian. The default evaluates the map
    /// with its Jacobian; a model may provide the value alone.
    #[inline(always)]
    fn residual_lanes<const B: usize>(
        &self,
        dual_params: &[Dual<2>],
        x: Lanes<B>,
        y: Lanes<B>,
        qx: Lanes<B>,
        qy: Lanes<B>,
    ) -> (Lanes<B>, Lanes<B>) {
        let (f, _) = self.map_with_jacobian_lanes(dual_params, x, y);
        residual_from_value(f, qx, qy)
    }

    /// An exact inverse of the direct map, where the model has one: `Some(NaN, NaN)` when
    /// the point has no admissible preimage.
    fn closed_form_inverse(&self, _q: [f64; 2]) -> Option<[f64; 2]> {
        None
    }

    /// Whether `closed_form_inverse` answers every point (then the block kernels skip
    /// Newton).
    fn has_closed_form_inverse(&self) -> bool {
        false
    }

    /// The starting point of the Newton inversion.
    #[inline(always)]
    fn inverse_start(&self, q: [f64; 2]) -> [f64; 2] {
        q
    }

    /// `inverse_start` for a block of points.
    #[inline(always)]
    fn inverse_start_lanes<const B: usize>(&self, x: Lanes<B>, y: Lanes<B>) -> (Lanes<B>, Lanes<B>) {
        let (mut sx, mut sy) = (x, y);
        for l in 0..B {
            let s = self.inverse_start([x.0[l], y.0[l]]);
            sx.0[l] = s[0];
            sy.0[l] = s[1];
        }
        (sx, sy)
    }

    /// Evaluates the direct map at `p` in f64.
    #[inline(always)]
    fn apply(&self, p: [f64; 2]) -> [f64; 2] {
        self.map(self.params(), p)
    }
}

/// |f − q|² with weight 1, from a map value.
#[inline(always)]
pub fn residual_from_value<const B: usize>(f: [Lanes<B>; 2], qx: Lanes<B>, qy: Lanes<B>) -> (Lanes<B>, Lanes<B>) {
    let (rx, ry) = (f[0] - qx, f[1] - qy);
    (rx * rx + ry * ry, Lanes([1.0; B]))
}

/// The Newton step from a map value and Jacobian: dx = −J⁻¹ (f − q).
#[inline(always)]
pub fn newton_from_jacobian<const B: usize>(
    f: [Lanes<B>; 2],
    j: [[Lanes<B>; 2]; 2],
    qx: Lanes<B>,
    qy: Lanes<B>,
) -> NewtonLanes<B> {
    let rx = f[0] - qx;
    let ry = f[1] - qy;
    let det = j[0][0] * j[1][1] - j[0][1] * j[1][0];
    let inv = det.recip();
    NewtonLanes {
        err2: rx * rx + ry * ry,
        weight: Lanes([1.0; B]),
        dx: (j[0][1] * ry - j[1][1] * rx) * inv,
        dy: (j[1][0] * rx - j[0][0] * ry) * inv,
        det,
    }
}

/// `params` lifted to constants of `Dual<N>`.
pub fn lift<const N: usize>(params: &[f64]) -> Vec<Dual<N>> {
    params.iter().map(|&v| Dual::cst(v)).collect()
}

/// The point Jacobian computed with `Dual<2>`: the default of `map_with_jacobian` and the
/// reference every analytic override is tested against.
#[inline(always)]
pub fn dual_jacobian<M: Model>(m: &M, params: &[Dual<2>], p: [f64; 2]) -> ([f64; 2], [[f64; 2]; 2]) {
    let out = m.map(params, [Dual::var(p[0], 0), Dual::var(p[1], 1)]);
    (
        [out[0].re, out[1].re],
        [[out[0].eps[0], out[0].eps[1]], [out[1].eps[0], out[1].eps[1]]],
    )
}

/// Number of parameter directions carried per pass when differentiating with respect to
/// the parameters: a Jacobian of P parameters takes ⌈P / PARAM_CHUNK⌉ passes.
pub const PARAM_CHUNK: usize = 4;

/// The parameters lifted for each pass of [`param_jacobian_into`]: pass k carries the
/// derivatives of parameters k·C .. (k + 1)·C (C = PARAM_CHUNK). Built once per batch,
/// not per point: the allocations cost more than a point's map.
pub fn param_passes<M: Model>(m: &M) -> Vec<Vec<Dual<PARAM_CHUNK>>> {
    let base = m.params();
    (0..base.len())
        .step_by(PARAM_CHUNK)
        .map(|start| {
            base.iter()
                .enumerate()
                .map(|(i, &v)| {
                    if i >= start && i < start + PARAM_CHUNK {
                        Dual::var(v, i - start)
                    } else {
                        Dual::cst(v)
                    }
                })
                .collect()
        })
        .collect()
}

/// Jacobian of the direct map with respect to the parameters at `p`, row-major 2×P, into
/// `out` (2·P values), from the lifted `passes` of [`param_passes`].
pub fn param_jacobian_into<M: Model>(m: &M, passes: &[Vec<Dual<PARAM_CHUNK>>], p: [f64; 2], out: &mut [f64]) {
    let np = m.params().len();
    debug_assert_eq!(out.len(), 2 * np);
    let pt = [Dual::<PARAM_CHUNK>::cst(p[0]), Dual::cst(p[1])];
    for (k, params) in passes.iter().enumerate() {
        let start = k * PARAM_CHUNK;
        let end = (start + PARAM_CHUNK).min(np);
        let v = m.map(params, pt);
        out[start..end].copy_from_slice(&v[0].eps[..end - start]);
        out[np + start..np + end].copy_from_slice(&v[1].eps[..end - start]);
    }
}

/// Jacobian of the direct map with respect to the parameters at `p`, row-major 2×P.
pub fn param_jacobian<M: Model>(m: &M, p: [f64; 2]) -> Vec<f64> {
    let mut jac = vec![0.0; 2 * m.params().len()];
    param_jacobian_into(m, &param_passes(m), p, &mut jac);
    jac
}
