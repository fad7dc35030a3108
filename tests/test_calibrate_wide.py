"""ld.calibrate on wide-angle views (issue #20, point 4): 12 views of a 9 × 6 board held
close to a 640 × 640 camera of ~120° field, the board's points out to r ≈ 2.2 (normalized).

OpenCV's rational model (``brown:k3d3p2``) against ``cv2.calibrateCamera`` with
``CALIB_RATIONAL_MODEL`` on the same float32 corners, the oracle of its cost; no pole or
fold among the observed radii; every std finite. The fisheye families (eucm,
double_sphere, unified, fov) from their starts, recovering the camera that rendered the
views."""

from __future__ import annotations

import importlib

import cv2  # the oracle (pyproject's [test] extra)
import numpy as np
import pytest
from test_calibrate_scenes import WIDE_SIZE, project, target, wide_scene

import lensdist as ld

#: The module itself (``lensdist.calib.calibrate`` is the function of that name).
_calibrate = importlib.import_module("lensdist.calib.calibrate")

#: The lens of the rational-model scenes: an equidistant fisheye with small Kannala–Brandt
#: terms, 120° across the 640 px width (f · 60° = 320 px), as real wide-angle lenses are
#: nearer to equidistant than to any polynomial: the rational model only approximates it,
#: which is where its numerator and denominator come to nearly cancel.
FISHEYE = ld.model("kannala_brandt", [0.02, -0.005, 0.001, 0.0])
FISHEYE_K5 = (305.0, 304.0, 0.0, 321.3, 318.2)
#: Corner noise (px per coordinate): a chessboard detector's on a sharp 640 × 640 image
#: (the issue's real set reaches RMS 0.27 px).
NOISE_PX = 0.15
#: Seeds of the views: on 9 OpenCV's optimum has neither pole nor fold among the points;
#: on 1 its denominator's zero is inside (at r = 2.09, points out to 2.15), on 2 it folds
#: just inside the outermost point; on 7 the old unconstrained LM put a pole at r = 1.59
#: among points out to 2.04.
SEEDS = (1, 2, 7, 9)

#: Ours may not be worse than OpenCV's RMS by more than this (px) where OpenCV's own
#: solution is valid: both minimize the same sum of squares, and along the nearly
#: cancelling numerator–denominator pair the cost is flat to ~1e-8 px (seed 2 ends 3e-8 px
#: above OpenCV, a different point of that valley).
RMS_SLACK_PX = 1e-6
#: Where OpenCV's optimum has a pole among the points, ours is the best without one, and
#: pays for it at most this (px; measured 2e-5 to 2e-4 px over 12 seeds, far below the
#: corners' precision).
POLE_PRICE_PX = 5e-4


def _rmax(obj, poses):
    """The largest ideal radius of the target points under ``poses`` ((R, t) pairs)."""
    out = 0.0
    for r, t in poses:
        xc = obj @ np.asarray(r).T + np.asarray(t).ravel()
        out = max(out, float(np.hypot(*(xc[:, :2] / xc[:, 2:]).T).max()))
    return out


def _first_pole(denominator):
    """The smallest r > 0 where 1 + d1 r² + d2 r⁴ + d3 r⁶ = 0 (inf: none)."""
    roots = np.roots(np.r_[1.0, denominator][::-1])
    s = roots.real[(np.abs(roots.imag) < 1e-9) & (roots.real > 0)]
    return float(np.sqrt(s.min())) if s.size else np.inf


#: The fold may touch the outermost point (LM drives it there; the map is still one to
#: one), in a direction between the ones the check samples: within this of its radius.
FOLD_REL = 1e-6


@pytest.fixture(scope="module", params=SEEDS)
def rational(request):
    obj, imgs, _ = wide_scene(FISHEYE, FISHEYE_K5, noise=NOISE_PX, seed=request.param)
    o32 = [obj.astype(np.float32)] * len(imgs)
    i32 = [u.astype(np.float32) for u in imgs]
    rms, _, d, rvecs, tvecs = cv2.calibrateCamera(
        o32, i32, WIDE_SIZE, None, None, flags=cv2.CALIB_RATIONAL_MODEL
    )
    poses_cv = [(cv2.Rodrigues(r)[0], t) for r, t in zip(rvecs, tvecs, strict=True)]
    r_cv, d_cv = _rmax(obj, poses_cv), d.ravel()[:8]
    invertible = ld.Brown.from_opencv(d_cv).invertible_radius
    cv_pole_inside = min(_first_pole(d_cv[5:8]), invertible) < r_cv
    cal = ld.calibrate(o32, i32, WIDE_SIZE, model="brown:k3d3p2", skew=False)
    return obj, cal, rms, cv_pole_inside


def test_rational_model_reaches_opencvs_cost(rational):
    _, cal, rms_cv, cv_pole_inside = rational
    assert cal.converged
    if cv_pole_inside:
        assert rms_cv <= cal.rms_px <= rms_cv + POLE_PRICE_PX
    else:
        assert cal.rms_px <= rms_cv + RMS_SLACK_PX


def test_rational_model_has_no_pole_or_fold_among_the_points(rational):
    obj, cal, _, _ = rational
    m = cal.camera.model
    r_max = _rmax(obj, [(p.R, p.t) for p in cal.poses])
    assert _first_pole(np.asarray(m.denominator)) > r_max
    assert m.invertible_radius > r_max * (1 - FOLD_REL)


def test_rational_model_std_is_finite(rational):
    _, cal, _, _ = rational
    assert all(np.isfinite(v) for v in cal.std.values()), cal.std
    assert cal.std["fx"] > 0 and cal.std["d3"] > 0


#: The fisheye families and the cameras that render their views: EUCM and double sphere
#: near basalt's TUM VI calibrations (α ≈ 0.6, ξ ≈ −0.2), the unified model near
#: Kalibr's omni-radtan ones (ξ ≈ 0.9), the FOV camera (ω ≈ 0.92, a correction model
#: here: distorted → ideal is tan(ω r_d) / (2 tan(ω/2))).
FISHEYES = {
    "eucm": (ld.model("eucm", [0.6, 1.1]), (305.0, 304.0), None),
    "double_sphere": (ld.model("double_sphere", [-0.2, 0.59]), (250.0, 249.0), None),
    "unified": (
        ld.model("unified", [0.9, -0.25, 0.08, 5e-4, -3e-4], layout={"k": 2, "p": 2}),
        (560.0, 559.0),
        None,
    ),
    "fov": (ld.model("fov", [0.0, 0.92], direction="correction"), (280.0, 279.0), "correction"),
}
#: Every parameter within this many reported σ of the truth (99.9 % for a right σ).
Z_MAX = 3.5
#: ... and the fit's RMS within 10 % of the noise's (√2 σ per point for 2 coordinates).
RMS_REL = 0.1


@pytest.mark.parametrize("name", list(FISHEYES))
def test_fisheye_families_recover_the_rendering_camera(name):
    truth, (fx, fy), direction = FISHEYES[name]
    k5 = (fx, fy, 0.0, 321.3, 318.2)
    obj, imgs, _ = wide_scene(truth, k5, noise=NOISE_PX, seed=3)
    cal = ld.calibrate(obj, imgs, WIDE_SIZE, model=name, skew=False, direction=direction)
    assert cal.converged and cal.warnings == ()
    assert abs(cal.rms_px - NOISE_PX * np.sqrt(2)) < RMS_REL * NOISE_PX * np.sqrt(2)
    got = np.r_[cal.camera.fx, cal.camera.fy, cal.camera.cx, cal.camera.cy, cal.camera.model.params]
    want = np.r_[k5[0], k5[1], k5[3], k5[4], truth.params]
    names = ["fx", "fy", "cx", "cy", *cal.camera.model.param_names]
    sd = np.array([cal.std[n] for n in names])
    free = sd > 0  # FOV's k0 is held (a gauge of the scale)
    z = (got - want)[free] / sd[free]
    assert np.all(np.abs(z) < Z_MAX), dict(zip(np.array(names)[free], z.round(2), strict=True))


def test_eucm_leaves_its_start():
    """α = 0 zeroes β's column of the Jacobian; from there LM stalled after one step."""
    obj, imgs, _ = wide_scene(FISHEYE, FISHEYE_K5, noise=NOISE_PX, seed=0)
    cal = ld.calibrate(obj, imgs, WIDE_SIZE, model="eucm", skew=False)
    assert cal.converged and cal.rms_px < 2 * NOISE_PX


def test_direction_is_checked():
    obj, imgs, _ = wide_scene(FISHEYE, FISHEYE_K5, views=3, seed=0)
    with pytest.raises(ValueError, match="direction: expected 'distortion' or 'correction'"):
        ld.calibrate(obj, imgs, WIDE_SIZE, model="fov", direction="inverse")


def _exact_views(name, seed, views):
    """tests/test_calibrate_rendered.py's poses (wide_scene's for an 11 × 8 grid, 7 views
    of ``seed``) with the 9 × 6 board's exact projections through FISHEYES[name]: the
    first ``views`` of them, the truth and its k5."""
    truth, (fx, fy), _ = FISHEYES[name]
    k5 = (fx, fy, 0.0, 321.3, 318.2)
    _, _, poses = wide_scene(truth, k5, views=7, seed=seed, nx=11, ny=8, square=0.025)
    obj = target(9, 6, 0.025)
    return obj, [project(truth, k5, r, t, obj) for r, t in poses[:views]], truth, k5


#: Noiseless corners: the truth is recovered to round-off (measured: ≤ 2e-12 in fx, RMS
#: ~5e-14 px; a local minimum is ≥ 1e-3 px and 200+ px off in fx). The reported σ are
#: the round-off's too (~1e-12 px), so the bounds are absolute.
EXACT_RMS_PX = 1e-9
EXACT_PX = 1e-6  # fx, fy, cx, cy
EXACT_PARAM = 1e-9  # the lens's parameters


def _assert_exact(cal, truth, k5):
    assert cal.converged and cal.warnings == (), cal.warnings
    assert cal.rms_px < EXACT_RMS_PX, cal.rms_px
    c = cal.camera
    got = np.r_[c.fx, c.fy, c.cx, c.cy]
    assert np.all(np.abs(got - np.r_[k5[0], k5[1], k5[3], k5[4]]) < EXACT_PX), got
    assert np.all(np.abs(c.model.params - truth.params) < EXACT_PARAM), c.model.params


@pytest.mark.parametrize("seed", [1, 5])
def test_double_sphere_reaches_the_truth_not_the_valleys_other_minimum(seed):
    """From the neutral start (ξ = α = 0) LM ended, converged and warning-free, at
    ξ ≈ 0.50 / 0.61, α ≈ 0.757, fx ≈ 470 / 503 (RMS 0.0039 / 0.0015 px) for the true
    −0.2, 0.59, 250: the other minimum of the (ξ, α, f) valley. The start at ξ = −0.3,
    α = 0.5, both run to convergence (``_families.converge_all``), reaches the truth."""
    obj, imgs, truth, k5 = _exact_views("double_sphere", seed, 7)
    cal = ld.calibrate(obj, imgs, WIDE_SIZE, model="double_sphere", skew=False)
    _assert_exact(cal, truth, k5)


def test_eucm_retries_a_fit_far_above_its_points_misfit():
    """On seed 0's first 5 views Zhang's K is fx = 40 for the true 305, and LM stopped there,
    "converged", at 123 px RMS (fx = 42.9). A fit that far above the views' own misfit
    (median 0.05 px) is tried again from Zhang's centred K (fx = 501) and a 90° one."""
    obj, imgs, truth, k5 = _exact_views("eucm", 0, 5)
    cal = ld.calibrate(obj, imgs, WIDE_SIZE, model="eucm", skew=False)
    _assert_exact(cal, truth, k5)


def test_a_fit_still_far_above_its_points_misfit_is_flagged(monkeypatch):
    """Without the further starts the same views end at 123 px: never silently."""
    monkeypatch.setattr(_calibrate, "_fallback_starts", lambda *args: [], raising=False)
    obj, imgs, _, _ = _exact_views("eucm", 0, 5)
    cal = ld.calibrate(obj, imgs, WIDE_SIZE, model="eucm", skew=False)
    assert cal.rms_px > 100
    assert any("far above what the views' points allow" in w for w in cal.warnings), cal.warnings
    # LM's own tests passed there (a local minimum), but the verdict is not "converged".
    assert not cal.converged


def test_double_sphere_flags_a_second_minimum_that_fits_as_well():
    """With 0.15 px noise on 7 views the valley's two minima fit within the noise (seed 1:
    objective 16.41 px² at ξ = 0.52, α = 0.758, fx = 477 against 16.42 at the truth's
    −0.20, 0.590, 250): the lower one is kept and the other reported, as its std (α's:
    0.004) do not reach it."""
    truth, (fx, fy), _ = FISHEYES["double_sphere"]
    obj, imgs, _ = wide_scene(truth, (fx, fy, 0.0, 321.3, 318.2), views=7, noise=NOISE_PX, seed=1)
    cal = ld.calibrate(obj, imgs, WIDE_SIZE, model="double_sphere", skew=False)
    assert cal.converged
    assert any("another start converged to a different camera" in w for w in cal.warnings), (
        cal.warnings
    )
