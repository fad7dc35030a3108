//! The invertible domain of a model's direct map, computed from the model itself.
//!
//! The domain is the largest origin-centred disk on which the Jacobian determinant of the
//! direct map stays positive. For a radial map r ↦ g(r) the determinant is
//! (g(r)/r)·g'(r), so the disk ends at the fold g'(r) = 0 (or a pole): past it two ideal
//! radii share one distorted radius and the inverse is not unique. Non-radial terms
//! (decentering, prism, tilt) make the boundary depend on the direction, so the radius is
//! the minimum over directions.

use crate::model::{lift, Model};
use crate::scalar::Dual;

/// The scan along a ray is geometric, so the grid is the same in any unit: from
/// [`SCAN_FLOOR`] × the scan limit to [`FINE_FROM`] × the limit at [`COARSE_PER_DECADE`]
/// samples a decade (4.9 % apart), then up to the limit at [`FINE_PER_DECADE`] (0.6 %
/// apart), where folds are (the limits are within a few times of the fold), before
/// bisection refines the crossing.
const SCAN_FLOOR: f64 = 1e-12;
const FINE_FROM: f64 = 1e-4;
const COARSE_PER_DECADE: usize = 48;
const FINE_PER_DECADE: usize = 384;
/// The lowest window the scan moves down to (see `fold_radius`): 1e-300, where every
/// model is its linear part, whose determinant at the centre is checked positive.
const WINDOW_END: f64 = 1e-300;
/// Directions scanned for a model without rotational symmetry (every 5°).
const RAY_DIRECTIONS: usize = 72;
/// Bisection steps: 60 halvings take any bracket below one ulp of the radius.
const BISECTIONS: usize = 60;
/// Golden-section steps refining the worst direction: 40 steps shrink the 10° bracket to
/// below 1e-8 rad.
const GOLDEN_STEPS: usize = 40;

/// det J at radius `r` along the unit direction `dir`.
fn det_at<M: Model>(m: &M, dp: &[Dual<2>], r: f64, dir: [f64; 2]) -> f64 {
    let (_, j) = m.map_with_jacobian(dp, [r * dir[0], r * dir[1]]);
    let det = j[0][0] * j[1][1] - j[0][1] * j[1][0];
    // A pole or overflow ends the domain as a fold does.
    if det.is_finite() {
        det
    } else {
        -1.0
    }
}

/// The first radius along direction `theta` at which the determinant stops being
/// positive, searched on `grid` (increasing radii, starting near 0).
fn first_fold<M: Model>(m: &M, dp: &[Dual<2>], theta: f64, grid: impl Iterator<Item = f64>) -> f64 {
    let theta = [theta.cos(), theta.sin()];
    let mut lo = 0.0;
    for r in grid {
        if det_at(m, dp, r, theta) <= 0.0 {
            let mut hi = r;
            for _ in 0..BISECTIONS {
                let mid = 0.5 * (lo + hi);
                if det_at(m, dp, mid, theta) > 0.0 {
                    lo = mid;
                } else {
                    hi = mid;
                }
            }
            return lo;
        }
        lo = r;
    }
    f64::INFINITY
}

/// The geometric scan grid from `floor` up to `limit` (see [`SCAN_FLOOR`]).
fn geometric_grid(floor: f64, limit: f64) -> impl Iterator<Item = f64> {
    let decades = |from: f64, to: f64| (to / from).log10();
    let segment = move |from: f64, to: f64, per_decade: usize| {
        let n = (decades(from, to) * per_decade as f64).round() as i32;
        let ratio = (to / from).powf(1.0 / n as f64);
        // Multiplying up keeps every sample an exact function of the limit's value, so a
        // limit λ times larger scans λ times larger radii (to rounding).
        (0..n).map(move |i| from * ratio.powi(i))
    };
    let fine = limit * FINE_FROM;
    segment(floor.min(fine), fine, COARSE_PER_DECADE)
        .chain(segment(fine, limit, FINE_PER_DECADE))
        .chain(std::iter::once(limit))
}

/// The radius of the invertible disk of `m`'s direct map, in the model's units: the first
/// fold, or where the model ends ([`Model::domain_end`]) if that comes first; `inf` when
/// the map neither folds within its scan limit nor ends, 0 when it is already singular at
/// the centre.
pub fn invertible_radius<M: Model>(m: &M) -> f64 {
    let end = m.domain_end();
    fold_radius(m, m.domain_scan_limit().min(end)).min(end)
}

fn fold_radius<M: Model>(m: &M, limit: f64) -> f64 {
    if !limit.is_finite() {
        return f64::INFINITY;
    }
    let dp = lift::<2>(m.params());
    if det_at(m, &dp, 0.0, [1.0, 0.0]) <= 0.0 {
        return 0.0;
    }
    let start = m.domain_scan_start().min(limit);
    let scan = |theta: f64| {
        let dir = [theta.cos(), theta.sin()];
        let (mut floor, mut top) = (start * SCAN_FLOOR, limit);
        // A first sample that already fails (a determinant that overflowed there: Brown
        // k = [0.25, 4e-292] scans to 1e145, where r⁴ is past float64) would end the disk
        // at 0. Move the scan down by its own span until its first sample is inside; the
        // fold then lies in that window, whose top failed as the first sample above it.
        while floor > WINDOW_END && det_at(m, &dp, floor, dir) <= 0.0 {
            top = floor;
            floor *= SCAN_FLOOR;
        }
        first_fold(m, &dp, theta, geometric_grid(floor, top))
    };
    if m.radially_symmetric() {
        return scan(0.0);
    }
    let step = std::f64::consts::TAU / RAY_DIRECTIONS as f64;
    let (mut best_theta, mut best) = (0.0, f64::INFINITY);
    for i in 0..RAY_DIRECTIONS {
        let theta = i as f64 * step;
        let r = scan(theta);
        if r < best {
            best = r;
            best_theta = theta;
        }
    }
    if !best.is_finite() {
        return best;
    }
    // Near the worst direction the fold radius varies smoothly: search a window around the
    // previous best on a fine local grid, then take the smallest radius seen anywhere.
    // No fold inside the window counts as one at its edge, which steers the search back.
    let near = |theta: f64| {
        let edge = 1.5 * best;
        let local = (1..=256).map(move |i| edge * i as f64 / 256.0);
        first_fold(m, &dp, theta, local).min(edge)
    };
    let invphi = (5f64.sqrt() - 1.0) / 2.0;
    let (mut a, mut b) = (best_theta - step, best_theta + step);
    let mut c = b - invphi * (b - a);
    let mut d = a + invphi * (b - a);
    let (mut fc, mut fd) = (near(c), near(d));
    for _ in 0..GOLDEN_STEPS {
        if fc < fd {
            b = d;
            d = c;
            fd = fc;
            c = b - invphi * (b - a);
            fc = near(c);
        } else {
            a = c;
            c = d;
            fc = fd;
            d = a + invphi * (b - a);
            fd = near(d);
        }
    }
    best.min(fc).min(fd)
}
