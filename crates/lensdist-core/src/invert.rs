//! Exact inversion of a direct map: a closed form where the model has one, otherwise a
//! trust-region Newton iteration confined to the invertible domain, with a verdict per point.

use crate::model::Model;
use crate::scalar::{Dual, Lanes, Real};

/// What happened to one point.
#[repr(u8)]
#[derive(Clone, Copy, Debug, PartialEq, Eq, Default)]
pub enum Status {
    /// Inverted: the residual is at round-off and the point lies in the invertible domain.
    #[default]
    Converged = 0,
    /// The input had a NaN or an infinity.
    NonFinite = 1,
    /// No preimage inside the invertible domain: the point lies past the fold.
    OutsideDomain = 2,
    /// The iteration ran out of steps or stalled away from a solution.
    NotConverged = 3,
}

/// Per-point report of an inversion.
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct PointInfo {
    pub status: Status,
    pub iterations: u32,
    /// |f(x) − q| at the returned point, in the model's units (NaN when there is none).
    pub residual: f64,
}

/// The verdicts of a block of `B` points, one array per field: a batch copies each field
/// out in one vector move instead of gathering it from `B` records.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct BlockInfo<const B: usize> {
    pub status: [Status; B],
    pub iterations: [u32; B],
    pub residual: [f64; B],
}

impl<const B: usize> Default for BlockInfo<B> {
    fn default() -> Self {
        BlockInfo {
            status: [Status::default(); B],
            iterations: [0; B],
            residual: [0.0; B],
        }
    }
}

impl<const B: usize> BlockInfo<B> {
    /// Lane `l`'s verdict.
    #[inline(always)]
    pub fn get(&self, l: usize) -> PointInfo {
        PointInfo {
            status: self.status[l],
            iterations: self.iterations[l],
            residual: self.residual[l],
        }
    }

    #[inline(always)]
    fn set(&mut self, l: usize, info: PointInfo) {
        self.status[l] = info.status;
        self.iterations[l] = info.iterations;
        self.residual[l] = info.residual;
    }
}

#[derive(Clone, Copy, Debug)]
pub struct InverseOptions {
    pub max_iterations: u32,
    /// Radius of the invertible disk of the direct map (`inf` when it never folds).
    pub domain_radius: f64,
}

impl Default for InverseOptions {
    fn default() -> Self {
        InverseOptions {
            max_iterations: 100,
            domain_radius: f64::INFINITY,
        }
    }
}

/// Newton stops once |f(x) − q| ≤ RESIDUAL_TOL·(|q| + |x|); one more Newton step (quadratic
/// convergence) then takes the point error from ~1e-14 to round-off.
///
/// The tolerance is relative to the size of the point and its preimage, not to 1: the same
/// lens in mm, pixels or kilopixels then gets the same verdicts (an absolute floor would
/// accept anything at 1e-10 units and nothing at 1e10). |q| + |x| is zero only at a fixed
/// point at the origin, where the residual is exactly zero too.
const RESIDUAL_TOL: f64 = 1e-14;
/// When no step can lower the residual any further, the iteration has reached the
/// round-off floor of evaluating f; a residual up to this (relative) is still a solution
/// (terms of size ~100 cancelling near a frame corner leave ~1e-13 of noise).
const STALL_ACCEPT_TOL: f64 = 1e-11;
/// A step shorter than this (relative to |q| + |x|) changes nothing in f64.
const STEP_TOL: f64 = 4.0 * f64::EPSILON;
/// A start past the domain moves to this fraction of its radius, along the same direction.
const START_INSIDE: f64 = 0.9;
/// Iterates are kept this far inside the domain boundary, where the Jacobian is singular.
const BOUNDARY_MARGIN: f64 = 1e-12;
/// A preimage more than this many times farther out than its target is "far": there the
/// map compresses strongly (a fisheye near 90°, a model that saturates, EUCM, double
/// sphere, Ma's #4), and |x| alone would make the tolerance absurdly loose — a Newton
/// iterate drifting off to 1e23 towards a bound the target lies past would pass it with a
/// residual of 5 % of |q|. For far points the |x| part of the tolerance is weighted by the
/// Jacobian's size (≤ 1): the round-off of evaluating f there is ~ε·|x|·‖J‖, not ε·|x|.
/// Every other point (|x| ≤ 16 |q|: all of a normal lens's frame) is judged as before.
const FAR_RATIO: f64 = 16.0;
/// An iterate this far out (relative to |q|, past `FAR_RATIO`) that is not a solution is
/// running off to infinity: the target lies past the bound of a saturating map and has no
/// preimage at all (OUTSIDE_DOMAIN, not NOT_CONVERGED).
const RUNAWAY_RATIO: f64 = 1e6;

/// The |x| term of the tolerance (see [`FAR_RATIO`]).
#[inline(always)]
fn x_scale(xn: f64, qn: f64, j: &[[f64; 2]; 2]) -> f64 {
    if xn <= FAR_RATIO * qn {
        xn
    } else {
        let rms = ((j[0][0] * j[0][0] + j[0][1] * j[0][1] + j[1][0] * j[1][0] + j[1][1] * j[1][1]) * 0.5).sqrt();
        // NaN (an overflowing Jacobian) keeps the strict end: no |x| allowance.
        xn * if rms < 1.0 {
            rms
        } else if rms >= 1.0 {
            1.0
        } else {
            0.0
        }
    }
}

/// Below and above these, a sum of squares of coordinates loses digits to underflow or
/// overflows: |v| ~ 1e-200 would square to 0 and make every residual test pass (0 ≤ 0),
/// |v| ~ 1e200 to inf and make it fail or pass whatever the point.
const SQUARES_MIN: f64 = 1e-290;
const SQUARES_MAX: f64 = 1e290;

/// |v|, exact at every scale of float64. Not `hypot` throughout: libm's costs ~20 ns and
/// the batch calls this several times per step, so it is the fallback only where the
/// squares leave the safe range.
#[inline(always)]
pub(crate) fn norm(v: [f64; 2]) -> f64 {
    let s = v[0] * v[0] + v[1] * v[1];
    if s > SQUARES_MIN && s < SQUARES_MAX {
        s.sqrt()
    } else {
        v[0].hypot(v[1])
    }
}

/// The residual |f(x) − q| reported for a returned point: the model's direct map
/// evaluated once at x, the same way for every model and every path (closed form,
/// Newton, the block kernels' scalar fallback).
#[inline(always)]
fn residual_at<M: Model>(m: &M, x: [f64; 2], q: [f64; 2]) -> f64 {
    let f = m.apply(x);
    norm([f[0] - q[0], f[1] - q[1]])
}

/// Solves f(x) = q for x, where f is `m`'s direct map; `dp` is `m.params()` lifted to
/// `Dual<2>` (see [`crate::model::lift`]).
pub fn invert_point<M: Model>(m: &M, dp: &[Dual<2>], q: [f64; 2], opts: &InverseOptions) -> ([f64; 2], PointInfo) {
    const NAN2: [f64; 2] = [f64::NAN, f64::NAN];
    if !(q[0].is_finite() && q[1].is_finite()) {
        let info = PointInfo {
            status: Status::NonFinite,
            iterations: 0,
            residual: f64::NAN,
        };
        return (NAN2, info);
    }
    let rmax = opts.domain_radius * (1.0 - BOUNDARY_MARGIN);
    let clip = |x: [f64; 2]| {
        let n2 = x[0] * x[0] + x[1] * x[1];
        if n2 > rmax * rmax {
            let s = rmax / n2.sqrt();
            [x[0] * s, x[1] * s]
        } else {
            x
        }
    };
    let qn = norm(q);
    if let Some(x) = m.closed_form_inverse(q) {
        let residual = residual_at(m, x, q);
        let xn = norm(x);
        let xs = if xn <= FAR_RATIO * qn {
            xn
        } else {
            x_scale(xn, qn, &m.map_with_jacobian(dp, x).1)
        };
        if residual <= STALL_ACCEPT_TOL * (qn + xs) && xn <= opts.domain_radius {
            let info = PointInfo {
                status: Status::Converged,
                iterations: 0,
                residual,
            };
            return (x, info);
        }
        // The closed form picked no admissible root (its root selection can miss one that
        // exists, e.g. for perturbed parameters near a branch): Newton decides.
    }

    // A start past the domain would be clipped onto its boundary, where J is singular
    // (a fold) or unbounded (FOV's pole) and Newton crawls: start inside it instead.
    let start = m.inverse_start(q);
    let sn = norm(start);
    let mut x = if sn > rmax {
        let s = START_INSIDE * rmax / sn;
        [start[0] * s, start[1] * s]
    } else {
        start
    };
    let (f0, mut j) = m.map_with_jacobian(dp, x);
    let mut r = [f0[0] - q[0], f0[1] - q[1]];
    let mut rn = norm(r);
    // The first trust radius, in the units of the problem: the target, the start or the
    // residual, whichever is largest (all zero only when the start is already exact).
    let mut delta = qn.max(norm(x)).max(rn);
    let mut iterations = 0;
    let mut status = Status::NotConverged;
    while rn.is_finite() {
        let det = j[0][0] * j[1][1] - j[0][1] * j[1][0];
        let mut dx = [
            -(j[1][1] * r[0] - j[0][1] * r[1]) / det,
            -(j[0][0] * r[1] - j[1][0] * r[0]) / det,
        ];
        if !(dx[0].is_finite() && dx[1].is_finite()) {
            // Singular Jacobian: fall back to steepest descent on |r|².
            dx = [-(j[0][0] * r[0] + j[1][0] * r[1]), -(j[0][1] * r[0] + j[1][1] * r[1])];
        }
        let scale = qn + x_scale(norm(x), qn, &j);
        if rn <= RESIDUAL_TOL * scale {
            // One more step takes the point to round-off, except where it does not: next
            // to a fold or pole the step can overshoot (or be clipped onto the boundary)
            // and land far from the solution. The polished point is kept only where its
            // own residual is no worse, so the residual reported is the returned point's.
            let polished = clip([x[0] + dx[0], x[1] + dx[1]]);
            if polished[0].is_finite() && polished[1].is_finite() {
                let (fp, jp) = m.map_with_jacobian(dp, polished);
                let rp = norm([fp[0] - q[0], fp[1] - q[1]]);
                if rp <= rn {
                    x = polished;
                    j = jp;
                    rn = rp;
                }
            }
            status = Status::Converged;
            break;
        }
        if iterations >= opts.max_iterations {
            break;
        }
        iterations += 1;
        let dn = norm(dx);
        if dn > delta {
            dx = [dx[0] * delta / dn, dx[1] * delta / dn];
        }
        let xn = clip([x[0] + dx[0], x[1] + dx[1]]);
        let (fn_, jn) = m.map_with_jacobian(dp, xn);
        let rn_vec = [fn_[0] - q[0], fn_[1] - q[1]];
        let rnn = norm(rn_vec);
        let taken = norm([xn[0] - x[0], xn[1] - x[1]]);
        if rnn < rn {
            x = xn;
            j = jn;
            r = rn_vec;
            rn = rnn;
            delta = delta.max(2.0 * taken);
        } else {
            delta = 0.25 * taken;
            if delta <= STEP_TOL * (qn + norm(x)) || delta == 0.0 {
                if rn <= STALL_ACCEPT_TOL * (qn + x_scale(norm(x), qn, &j)) {
                    status = Status::Converged;
                }
                break;
            }
        }
    }
    if status == Status::Converged {
        // A solution must lie where the map is locally invertible; anything else is a
        // preimage past the fold. (`j` is the Jacobian at the last iterate, one round-off
        // step from x.)
        let det = j[0][0] * j[1][1] - j[0][1] * j[1][0];
        if det.is_nan() || det <= 0.0 || norm(x) > opts.domain_radius {
            status = Status::OutsideDomain;
        } else {
            // The verdict and the reported residual are those of the returned point,
            // evaluated as every other path evaluates it (the iteration's own value may
            // come from a model's analytic Jacobian override, an ulp away).
            rn = residual_at(m, x, q);
            if rn.is_nan() || rn > STALL_ACCEPT_TOL * (qn + x_scale(norm(x), qn, &j)) {
                status = Status::NotConverged;
            }
        }
    } else if norm(x) >= rmax * (1.0 - 1e-9) || norm(x) > RUNAWAY_RATIO * FAR_RATIO * qn {
        // Stuck on the boundary of the domain, or running off to infinity after the bound
        // of a saturating map: the target has no preimage inside the domain.
        status = Status::OutsideDomain;
    }
    let info = PointInfo {
        status,
        iterations,
        residual: rn,
    };
    if status == Status::Converged {
        (x, info)
    } else {
        (NAN2, info)
    }
}

/// Plain Newton steps the block path takes before its check: from the model's start,
/// three steps reach round-off for ordinary lenses (the error squares at each step).
const BLOCK_STEPS: u32 = 3;
/// From this many steps on, the block checks its iterate's residual alone before paying
/// for another Jacobian.
const CHEAP_CHECK_FROM: u32 = 2;

/// A set of lanes of a block, bit `l` for lane `l` (blocks have at most 32 lanes). The
/// block's bookkeeping is done on masks: arrays of `bool` were scanned lane by lane and
/// cost a fifth of the block (perf, 24 MP inverse map).
type Mask = u32;

/// Every lane of a block of `B`.
#[inline(always)]
const fn all_lanes<const B: usize>() -> Mask {
    assert!(B <= 32);
    if B == 32 {
        Mask::MAX
    } else {
        (1 << B) - 1
    }
}

/// The lanes where `f` holds. Kept as this fold on purpose: a plain loop, or `&` in place
/// of the callers' `&&`, changed how LLVM vectorized the whole block and made it 1.3–2×
/// slower (alternating binaries, 24 MP inverse map).
#[inline(always)]
fn mask<const B: usize>(f: impl Fn(usize) -> bool) -> Mask {
    (0..B).fold(0, |m, l| m | ((f(l) as Mask) << l))
}

/// Inverts `B` points with branch-free Newton steps evaluated in lockstep (SIMD where
/// the model provides `map_with_jacobian_lanes`), then hands every lane that did not meet
/// [`invert_point`]'s tolerance and domain tests to `invert_point` — so each result and
/// verdict obeys `invert_point`'s rules; the easy points are just faster.
///
/// Every decision is taken per lane: a lane stops at the first check it passes and keeps
/// that iterate, whatever its neighbours do, so a point gets the same bits in any block
/// (and the batch pads its remainder into a block rather than taking another path).
///
/// `info` receives the verdicts; without it (an image map) no residual is computed.
#[inline(always)]
pub fn invert_lanes<M: Model, const B: usize>(
    m: &M,
    dp: &[Dual<2>],
    qx: Lanes<B>,
    qy: Lanes<B>,
    opts: &InverseOptions,
    mut info: Option<&mut BlockInfo<B>>,
) -> (Lanes<B>, Lanes<B>) {
    let mut out = [Lanes([f64::NAN; B]); 2];
    if m.has_closed_form_inverse() {
        for l in 0..B {
            let (xl, il) = invert_point(m, dp, [qx.0[l], qy.0[l]], opts);
            out[0].0[l] = xl[0];
            out[1].0[l] = xl[1];
            if let Some(info) = info.as_deref_mut() {
                info.set(l, il);
            }
        }
        return (out[0], out[1]);
    }
    let q2 = qx * qx + qy * qy;
    // (|q| + |x|)² ≥ |q|² + |x|²: a slightly stricter test than `invert_point`'s, with no sqrt.
    let tol2 = |x: Lanes<B>, y: Lanes<B>| (q2 + x * x + y * y) * (RESIDUAL_TOL * RESIDUAL_TOL);
    let (mut x, mut y) = m.inverse_start_lanes(qx, qy);
    // Lanes already answered: a lane that passes a check while others do not is written out
    // at once (rare: in most blocks every lane passes the same check).
    let mut done: Mask = 0;
    let mut steps = 0;
    let block = Block {
        m,
        dp,
        q: [qx, qy],
        q2,
        opts,
    };
    loop {
        let n = m.newton_lanes(dp, x, y, qx, qy);
        if steps > 0 {
            // (|f − q|² = err2 / weight, compared without the division.)
            let t = tol2(x, y);
            let pass = mask::<B>(|l| n.err2.0[l] <= t.0[l] * n.weight.0[l]);
            // A lane that passes here is returned as it is, with the residual just
            // computed, like one passing the cheap check below: polishing it by the step
            // at hand would return a point whose residual nobody evaluated (next to a fold
            // the step can overshoot), and evaluating it costs a sixth of the block
            // (Kinect rational camera, 1M points: 30 → 36 ms). Its error is at most the
            // tolerance over J's smallest singular value, far inside the 1e-12 bound.
            let at = [x, y, n.err2, n.weight, n.det];
            if block.accept(pass, &mut done, at, steps, &mut out, info.as_deref_mut()) {
                return (out[0], out[1]);
            }
        }
        if steps == BLOCK_STEPS {
            break;
        }
        x = x + n.dx;
        y = y + n.dy;
        steps += 1;
        if steps >= CHEAP_CHECK_FROM {
            // From the second step on, the iterate is usually at round-off already: check
            // its residual alone, without the Jacobian, and keep it unpolished if it passes
            // (its error is then ≤ the tolerance over the smallest singular value of J, far
            // inside the 1e-12 round-trip bound). The Jacobian's sign comes from the
            // previous iterate, one round-off-sized step away.
            let (err2, weight) = m.residual_lanes(dp, x, y, qx, qy);
            let t = tol2(x, y);
            let pass = mask::<B>(|l| err2.0[l] <= t.0[l] * weight.0[l]);
            if block.accept(
                pass,
                &mut done,
                [x, y, err2, weight, n.det],
                steps,
                &mut out,
                info.as_deref_mut(),
            ) {
                return (out[0], out[1]);
            }
        }
    }
    // Out of steps: the lanes that never passed take the careful path.
    block.careful(!done & all_lanes::<B>(), &mut out, info);
    (out[0], out[1])
}

/// What every check of a block refers to.
struct Block<'a, M: Model, const B: usize> {
    m: &'a M,
    dp: &'a [Dual<2>],
    q: [Lanes<B>; 2],
    q2: Lanes<B>,
    opts: &'a InverseOptions,
}

impl<M: Model, const B: usize> Block<'_, M, B> {
    /// Writes out the lanes that pass (`pass`) at this check for the first time — the
    /// iterate `at = [x, y, err2, weight, det]` with |f − q|² = err2 / weight — where it
    /// lies inside the domain with det J > 0, and hands those that do not to
    /// [`invert_point`]. True when every lane of the block has now been answered.
    #[inline(always)]
    fn accept(
        &self,
        pass: Mask,
        done: &mut Mask,
        at: [Lanes<B>; 5],
        steps: u32,
        out: &mut [Lanes<B>; 2],
        mut info: Option<&mut BlockInfo<B>>,
    ) -> bool {
        let new = pass & !*done;
        if new == 0 {
            return false;
        }
        let [x, y, err2, weight, det] = at;
        let r2max = self.opts.domain_radius * self.opts.domain_radius;
        let r2 = x * x + y * y;
        // NaN anywhere fails these comparisons and takes the careful path, as do far
        // preimages, whose tolerance needs the Jacobian (see FAR_RATIO).
        let far2 = self.q2 * (FAR_RATIO * FAR_RATIO);
        // Targets whose squares underflow or overflow (|q| past ~1e±145) fail the block's
        // sqrt-free tests for no reason or pass them for any point: the careful path,
        // which measures with a scale-safe norm, judges them.
        let ok = mask::<B>(|l| {
            r2.0[l] < r2max
                && det.0[l] > 0.0
                && r2.0[l] <= far2.0[l]
                && self.q2.0[l] > SQUARES_MIN
                && self.q2.0[l] < SQUARES_MAX
        });
        let good = new & ok;
        if good != 0 {
            for l in 0..B {
                let g = good >> l & 1 != 0;
                out[0].0[l] = if g { x.0[l] } else { out[0].0[l] };
                out[1].0[l] = if g { y.0[l] } else { out[1].0[l] };
            }
            if let Some(info) = info.as_deref_mut() {
                // Whole lanes at a time: the division and root vectorize, where one lane
                // at a time they are a tenth of the block's cost.
                let residual = (err2 / weight).sqrt();
                for l in 0..B {
                    let g = good >> l & 1 != 0;
                    info.residual[l] = if g { residual.0[l] } else { info.residual[l] };
                    info.iterations[l] = if g { steps } else { info.iterations[l] };
                    info.status[l] = if g { Status::Converged } else { info.status[l] };
                }
            }
        }
        self.careful(new & !ok, out, info);
        *done |= new;
        *done == all_lanes::<B>()
    }

    /// Answers the lanes of `lanes` by [`invert_point`].
    #[inline(always)]
    fn careful(&self, mut lanes: Mask, out: &mut [Lanes<B>; 2], mut info: Option<&mut BlockInfo<B>>) {
        while lanes != 0 {
            let l = lanes.trailing_zeros() as usize;
            lanes &= lanes - 1;
            let (xp, ip) = invert_point(self.m, self.dp, [self.q[0].0[l], self.q[1].0[l]], self.opts);
            out[0].0[l] = xp[0];
            out[1].0[l] = xp[1];
            if let Some(info) = info.as_deref_mut() {
                info.set(l, ip);
            }
        }
    }
}
