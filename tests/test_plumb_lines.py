"""Plumb lines (lensdist.calib.plumb): the straightness measure, distortion recovered from
lines alone on synthetic grids, and on real data — Zhang's five images and OpenCV's
left*.jpg — against those cameras' full calibrations."""

from __future__ import annotations

import functools
import math
import warnings
from pathlib import Path

import cv2
import numpy as np
import pytest
from _fixtures import LEFT_YML

import lensdist as ld
from lensdist.calib import _plumb_families as fam
from lensdist.calib._plumb_lines import as_lines, fit_lines, scaled, scaled_jacobian
from lensdist.calib.plumb import _Problem

ROOT = Path(__file__).resolve().parent.parent
ZHANG = ROOT / "python" / "lensdist" / "studies" / "data" / "zhang1998"
LEFT = sorted((ROOT / "examples" / "left").glob("left*.jpg"))

#: The brief asks for the ideal points up to the unidentifiable map to 0.01 px; noise-free
#: LM stops at the rounding level (measured ≤ 1e-11 px): 1e-6 leaves room for other CPUs
#: and BLAS builds while still failing any real bias.
RECOVERY_PX = 1e-6
#: Gaussian noise of this σ per coordinate on the distorted points.
NOISE_PX = 0.1
#: An RMS over M ≈ 2900 noisy distances varies by about 1/√(2M) ≈ 1.3 % from draw to
#: draw: 5 % is nearly four of those.
NOISE_DRAW = 0.05
#: With noise, the fitted correction's straightness and the true correction's measure the
#: same noise on the same points: measured within 0.5 % of each other; 3 % allows for
#: another noise draw's fit.
NOISE_AGREEMENT = 0.03
#: Figures of the fixed data sets (Zhang's, OpenCV's images) are deterministic to
#: rounding; this absorbs other builds of BLAS and OpenCV (0.1 %).
FIGURE_REL = 1e-3
#: Zhang's published calibration (Ma, Chen & Moore, Table III, model #0): J = 144.8802 px²
#: over 5 × 256 points, α γ u0 β v0 and k1, k2 on r², r⁴.
ZHANG_J, ZHANG_POINTS = 144.8802, 1280
ZHANG_K = (832.4860, 0.2042, 303.9605, 832.5157, 206.5811)
ZHANG_DIST = (-0.2286, 0.1905)
#: The centre of distortion from lines alone against the principal point of a full
#: calibration: they are different quantities (and the principal point is uncertain by a
#: few px itself); measured 8.6 px apart on Zhang's data.
CENTER_AGREEMENT_PX = 15.0


# --- synthetic lines ----------------------------------------------------------------------


def grid_lines(size=(1280, 960), n=9, per_line=40, angles=(0, 90)) -> list[np.ndarray]:
    """Lines of ``per_line`` points across the frame, ``n`` per direction (degrees)."""
    w, h = size
    c = np.array([w / 2, h / 2])
    reach = 0.6 * math.hypot(w, h)
    out = []
    for a in np.radians(angles):
        t = np.array([math.cos(a), math.sin(a)])
        normal = np.array([-t[1], t[0]])
        for off in np.linspace(-0.8, 0.8, n) * min(w, h) / 2:
            pts = c + off * normal + np.linspace(-reach, reach, 400)[:, None] * t
            inside = (pts >= 0).all(axis=1) & (pts[:, 0] <= w) & (pts[:, 1] <= h)
            pts = pts[inside]
            out.append(pts[np.linspace(0, len(pts) - 1, per_line).astype(int)])
    return out


CENTER = (653.0, 471.0)  # off the frame's middle, so that a wrong centre shows
R = 800.0  # a length of the frame: coefficients below are given per R


def _poly_truth() -> ld.Model:
    # Degree 3, correction; its linear part is not the identity (a scale and a shear),
    # which lines cannot see: the fit returns it as an affine map of this one.
    a = [0.1, 0.02, -0.05, 0.03]
    b = [0.05, -0.1, 0.02, 0.12]
    params = (
        [v / R**2 for v in a]
        + [3e-5, -2e-5, 1e-5, 1.01, 0.003, 0.0]
        + [v / R**2 for v in b]
        + [1e-5, 2e-5, -3e-5, -0.002, 0.995, 0.0]
    )
    return ld.model("polynomial", params, "correction", CENTER)


CASES = {
    # name: (truth, family, order, direction, line directions, the map lines cannot see)
    "division, 1 parameter": (
        ld.model("division", [1.0, 0.0, 0.25 / R**2], "correction", CENTER),
        "division",
        2,
        "correction",
        (0, 90),
        "similarity",
    ),
    "brown k1 k2, distortion": (
        ld.model("brown", [-0.2 / R**2, 0.05 / R**4], "distortion", CENTER),
        "brown",
        2,
        "distortion",
        (0, 90),
        "similarity",
    ),
    "polynomial, correction": (
        _poly_truth(),
        "polynomial",
        3,
        "correction",
        (0, 90, 45, 135),  # a grid of two directions leaves separable maps unseen
        "affine",
    ),
}


def _align(src: np.ndarray, dst: np.ndarray, kind: str) -> float:
    """The largest distance left after the best similarity (or affine map) src → dst."""
    if kind == "similarity":
        zs, zd = src[:, 0] + 1j * src[:, 1], dst[:, 0] + 1j * dst[:, 1]
        a = np.column_stack([zs, np.ones_like(zs)])
        coef, *_ = np.linalg.lstsq(a, zd, rcond=None)
        return float(np.abs(a @ coef - zd).max())
    a = np.column_stack([src, np.ones(len(src))])
    coef, *_ = np.linalg.lstsq(a, dst, rcond=None)
    return float(np.hypot(*(a @ coef - dst).T).max())


def _synthetic(name: str):
    truth, family, order, direction, angles, gauge = CASES[name]
    ideal = grid_lines(angles=angles)
    distorted = [truth.distort(line) for line in ideal]
    return truth, family, order, direction, ideal, distorted, gauge


# The polynomial's centre is not identifiable: "fit" is an error (test_fit_refusals).
@pytest.mark.parametrize(
    "name, center",
    [(n, c) for n in CASES for c in ("given", "fit") if (CASES[n][1], c) != ("polynomial", "fit")],
)
def test_noise_free_lines_give_back_the_ideal_points(name, center):
    _, family, order, direction, ideal, distorted, gauge = _synthetic(name)
    before = ld.straightness(distorted)
    assert before.rms_px > 2.0  # a real distortion: several px off straight
    res = ld.fit_plumb_line(
        distorted, family, order, CENTER if center == "given" else "fit", direction=direction
    )
    corrected = np.concatenate([res.model.undistort(d) for d in distorted])
    assert _align(corrected, np.concatenate(ideal), gauge) < RECOVERY_PX
    assert res.max_error < RECOVERY_PX and res.mean_error <= res.max_error
    if center == "fit":
        assert np.hypot(*(np.array(res.model.center) - CENTER)) < RECOVERY_PX


@pytest.mark.parametrize("name", list(CASES))
def test_noisy_lines_are_straightened_to_the_noise(name):
    truth, family, order, direction, _, distorted, _ = _synthetic(name)
    rng = np.random.default_rng(12)
    noisy = [d + rng.normal(0.0, NOISE_PX, d.shape) for d in distorted]
    center = CENTER if family == "polynomial" else "fit"
    res = ld.fit_plumb_line(noisy, family, order, center, direction=direction)
    by_truth = ld.straightness(noisy, truth).rms_px
    # σ √(1 − 2/N) (a line's angle and offset take two of its N degrees of freedom), in
    # the corrected image: scaled by the correction's local magnification.
    pts = np.concatenate(distorted)
    if direction == "correction":
        det = np.linalg.det(truth.jacobian(pts, wrt="point"))
    else:
        det = 1 / np.linalg.det(truth.jacobian(truth.undistort(pts), wrt="point"))
    expected = NOISE_PX * math.sqrt(1 - 2 / 40) * math.sqrt(np.mean(np.abs(det)))
    assert by_truth == pytest.approx(expected, rel=NOISE_DRAW)
    assert res.mean_error == pytest.approx(by_truth, rel=NOISE_AGREEMENT)


def test_the_variable_projection_jacobian_is_exact():
    truth, *_ = CASES["division, 1 parameter"]
    rng = np.random.default_rng(3)
    lines = as_lines([truth.distort(x) + rng.normal(0, 0.5, x.shape) for x in grid_lines()])
    u = (lines.points - lines.points.mean(axis=0)) / R
    g = fam.gauge("brown", 2)
    theta, c = np.array([0.05, -0.02, 0.003, -0.002]), np.array([0.01, -0.02])
    for direction in ("correction", "distortion"):
        prob = _Problem(lines, u, "brown", direction, c)

        def residual(z, prob=prob):
            q, _ = prob.corrected(g, z[:4], z[4:], True, False)
            return scaled(fit_lines(q, lines), lines, prob.extent0)

        q, dq = prob.corrected(g, theta, c, True, True)
        jac = scaled_jacobian(fit_lines(q, lines), dq, lines, prob.extent0)
        z, h = np.concatenate([theta, c]), 1e-6
        numeric = np.column_stack(
            [(residual(z + h * e) - residual(z - h * e)) / (2 * h) for e in np.eye(len(z))]
        )
        # Central differences at h = 1e-6 are good to ~1e-9 on entries of order 1.
        assert np.abs(jac - numeric).max() < 1e-7, direction


# --- the straightness measure -------------------------------------------------------------


def test_straightness_by_hand():
    # (−1, 0), (0, h), (1, 0): the TLS line is y = h/3 (the scatter is diagonal, x the
    # long axis), distances −h/3, 2h/3, −h/3 with n = (0, 1), RMS h √2 / 3.
    h = 0.3
    s = ld.straightness([[[-1.0, 0.0], [0.0, h], [1.0, 0.0]], [[0, 0], [1, 1], [2, 2.0]]])
    assert np.allclose(s.distances[0], [-h / 3, 2 * h / 3, -h / 3], atol=1e-15)
    assert np.allclose(s.distances[1], 0.0, atol=1e-15)
    assert s.per_line[0] == pytest.approx(h * math.sqrt(2) / 3, rel=1e-14)
    assert s.rms_px == pytest.approx(math.sqrt(6 * h**2 / 9 / 6), rel=1e-14)
    assert s.max_px == pytest.approx(2 * h / 3, rel=1e-14)
    assert (s.n_points, s.n_invalid) == (6, 0)


def test_straightness_through_a_camera_is_its_undistortion():
    cam = ld.read(LEFT_YML)
    lines = _left_lines()[:15]
    by_camera = ld.straightness(lines, cam)
    by_hand = ld.straightness([cam.undistort_pixels(x) for x in lines])
    assert np.array_equal(by_camera.per_line, by_hand.per_line)


def test_points_without_an_ideal_position_are_counted_not_used():
    # A barrel Brown distortion in pixels, r_d = r (1 − 1e-6 r²), folds at r = 577 px,
    # where r_d = 385 px: a distorted point further out than that has no ideal position.
    m = ld.model("brown", [-1e-6], "distortion", (0.0, 0.0))
    xs = np.linspace(-700, 700, 15)  # steps of 100 px
    lines = [np.column_stack([xs, np.full(15, y)]) for y in (0, 200, 300)]
    lines.append(np.array([[0.0, 0], [1, 1], [np.nan, 2], [3, 3]]))
    s = ld.straightness(lines, m)
    nan = [np.isnan(d) for d in s.distances]
    # |x| ≥ 400 on y = 0 and y = 200 (√(385² − 200²) = 329), |x| ≥ 300 on y = 300 (241),
    # and the NaN given.
    assert [int(n.sum()) for n in nan] == [8, 8, 10, 1] and nan[3].tolist() == [0, 0, 1, 0]
    assert (s.n_points, s.n_invalid) == (49 - 27, 27)
    assert np.isfinite(s.rms_px) and np.isfinite(s.per_line).all()
    # A line left with 2 finite points has no straightness: NaN, and its points counted.
    s2 = ld.straightness([[[0.0, 0], [1, 1], [np.nan, 2]], [[0, 0], [1, 0], [2, 0.1]]])
    assert math.isnan(s2.per_line[0]) and np.isnan(s2.distances[0]).all()
    assert (s2.n_points, s2.n_invalid) == (3, 3)


@pytest.mark.parametrize(
    "lines, match",
    [
        ([np.zeros((5, 3))], r"lines\[0\]: expected shape \(\.\.\., 2\), got \(5, 3\)"),
        ([np.zeros((5, 2), np.float32)], r"lines\[0\]: expected a float64 array"),
        ([[[0, 0], [1, 1], [2, 2]], [[0, 0], [1, 1]]], r"lines\[1\]: has 2 points"),
        ([np.zeros((2, 3, 2))], r"lines\[0\]: expected shape \(N, 2\), got \(2, 3, 2\)"),
        ([], "no lines given"),
        ("lines", "expected a list of"),
        (np.zeros((4, 2)), r"an \(L, N, 2\) array, got an array of shape \(4, 2\)"),
    ],
)
def test_bad_lines_are_refused_by_name(lines, match):
    with pytest.raises(ValueError, match=match):
        ld.straightness(lines)


def test_straightness_refuses_what_is_not_a_model():
    with pytest.raises(ValueError, match=r"model must be an ld\.Camera"):
        ld.straightness(grid_lines()[:2], "brown")


# --- degenerate fits ----------------------------------------------------------------------


def test_fit_refusals():
    lines = grid_lines()
    with pytest.raises(ValueError, match="got 1 line; a fit needs at least 2"):
        ld.fit_plumb_line(lines[:1], "division", 1)
    bad = [x.copy() for x in lines]
    bad[1][2, 0] = np.nan
    with pytest.raises(ValueError, match=r"lines\[1\]\[2\] is not finite"):
        ld.fit_plumb_line(bad, "division", 1)
    with pytest.raises(ValueError, match="centre of a polynomial model is not identifiable"):
        ld.fit_plumb_line(lines, "polynomial", 3, "fit")
    with pytest.raises(ValueError, match="order 1 is all gauge"):
        ld.fit_plumb_line(lines, "polynomial", 1)
    with pytest.raises(ValueError, match="not powers of a length"):
        ld.fit_plumb_line(lines, "kannala_brandt", 2)
    with pytest.raises(ValueError, match=r"^fit_plumb_line: unknown model 'spline'"):
        ld.fit_plumb_line(lines, "spline")
    with pytest.raises(ValueError, match=r"lines fix it at 1\.0"):
        ld.fit_plumb_line(lines, "radial", 2, init=[1.1, 0.0, 0.0])
    with pytest.raises(ValueError, match="fixed set of parameters"):
        ld.fit_plumb_line(lines, "fitzgibbon", 2)
    with pytest.raises(ValueError, match="equations"):
        ld.fit_plumb_line([x[:3] for x in lines[:3]], "radial", 4)


def test_lines_through_the_centre_see_no_radial_distortion():
    c = np.array(CENTER)
    star = [c + np.linspace(-300, 300, 20)[:, None] * [math.cos(a), math.sin(a)] for a in (0, 1, 2)]
    truth = ld.model("division", [1.0, 0.0, 0.25 / R**2], "correction", CENTER)
    with pytest.raises(ValueError, match="do not determine d1, d2 of division"):
        ld.fit_plumb_line([truth.distort(x) for x in star], "division", 2, CENTER)


def test_a_poorly_determined_fit_warns():
    truth, *_ = CASES["division, 1 parameter"]
    lines = [truth.distort(x) for x in grid_lines()]
    with pytest.warns(ld.PlumbLineWarning, match="determine the radial model poorly"):
        ld.fit_plumb_line(lines, "radial", 10, CENTER)  # r⁷, r⁸, r⁹ barely differ on [0, 1]


def test_init_starts_the_fit_there():
    truth, family, order, _, _, distorted, _ = _synthetic("division, 1 parameter")
    res = ld.fit_plumb_line(distorted, family, order, "fit", init=truth)
    assert res.max_error < RECOVERY_PX
    # Started at the answer, LM has nothing to do but confirm it.
    assert res.evaluations <= 5


# --- Zhang's data -------------------------------------------------------------------------


def _zhang_lines() -> list[list[np.ndarray]]:
    """Per image, the 16 rows and 16 columns of the 16 × 16 corners (straight on the
    target): Model.txt gives each square's 4 corners on the plane, data1..5 the same
    corners detected in each image."""
    plane = np.loadtxt(ZHANG / "Model.txt").reshape(-1, 2)
    images = [np.loadtxt(ZHANG / f"data{i}.txt").reshape(-1, 2) for i in range(1, 6)]
    rows = [np.flatnonzero(np.isclose(plane[:, 1], y)) for y in np.unique(plane[:, 1])]
    cols = [np.flatnonzero(np.isclose(plane[:, 0], x)) for x in np.unique(plane[:, 0])]
    rows = [r[np.argsort(plane[r, 0])] for r in rows]
    cols = [c[np.argsort(plane[c, 1])] for c in cols]
    assert len(rows) == len(cols) == 16 and all(len(r) == 16 for r in rows + cols)
    return [[img[i] for i in rows + cols] for img in images]


def _zhang_camera() -> ld.Camera:
    fx, skew, cx, fy, cy = ZHANG_K
    return ld.Camera((640, 480), fx, fy, cx, cy, skew=skew, model=ld.Brown(k=list(ZHANG_DIST)))


def test_zhang_lines_straightened_as_well_as_by_the_calibration():
    per_image = _zhang_lines()
    lines = [x for img in per_image for x in img]
    before = ld.straightness(lines)
    calibrated = ld.straightness(lines, _zhang_camera())
    res = ld.fit_plumb_line(lines, "division", 2, "fit")
    assert before.rms_px == pytest.approx(0.5492, rel=FIGURE_REL)
    assert before.max_px == pytest.approx(2.2998, rel=FIGURE_REL)
    assert calibrated.rms_px == pytest.approx(0.1077, rel=FIGURE_REL)
    assert res.mean_error == pytest.approx(0.1042, rel=FIGURE_REL)
    # Lines alone straighten the corners a little better than the full calibration does
    # (which fits poses and the pinhole too), and both far below its reprojection RMS:
    # that one is 2-D and holds the poses' errors, the straightness is the 1-D distance
    # left after each line's own fit.
    reprojection = math.sqrt(ZHANG_J / ZHANG_POINTS)
    assert reprojection == pytest.approx(0.3364, abs=1e-4)
    assert res.mean_error < calibrated.rms_px < reprojection / math.sqrt(2)
    centre_gap = math.hypot(res.model.center[0] - ZHANG_K[2], res.model.center[1] - ZHANG_K[4])
    assert centre_gap < CENTER_AGREEMENT_PX
    # Image by image, each image's own fit is as straight as the calibration makes it.
    for img in per_image:
        own = ld.fit_plumb_line(img, "division", 2, "fit").mean_error
        assert own <= ld.straightness(img, _zhang_camera()).rms_px * 1.01


def test_zhang_free_centre_does_not_shrink_the_image():
    # Distances in the corrected image shrink with the image: minimizing them, Brown's
    # correction with a free centre once ran to (−260, −399) px, where it shrinks the
    # image by 0.68 and "straightens" the lines to 0.078 px. The fit's residual is each
    # line's distance rescaled to its measured length, blind to that scale.
    lines = [x for img in _zhang_lines() for x in img]
    res = ld.fit_plumb_line(lines, "brown", 2, "fit")
    pts = np.concatenate(lines)
    assert ((pts.min(axis=0) <= res.model.center) & (res.model.center <= pts.max(axis=0))).all()
    magnification = np.sqrt(np.abs(np.linalg.det(res.model.jacobian(pts, wrt="point"))))
    # Measured 1.00 to 1.07 over the points (0.68 when it ran away).
    assert np.abs(magnification - 1).max() < 0.1


# --- OpenCV's left*.jpg -------------------------------------------------------------------


@functools.cache
def _left_detections() -> tuple[ld.Detection, ...]:
    return tuple(ld.detect_chessboard(p) for p in LEFT)


def _left_lines() -> list[np.ndarray]:
    """Each image's 6 rows of 9 corners and 9 columns of 6."""
    out = []
    for d in _left_detections():
        g = d.points.reshape(6, 9, 2)
        out += [g[i] for i in range(6)] + [g[:, j] for j in range(9)]
    return out


def test_left_images_straightened_as_well_as_by_opencvs_calibration():
    dets = _left_detections()
    assert all(d.found for d in dets) and len(dets) == 13
    lines = _left_lines()
    assert len(lines) == 13 * 15
    obj = ld.target_points((9, 6), 25.0).astype(np.float32)
    rms, k, dist, _, _ = cv2.calibrateCamera(
        [obj] * len(dets), [d.points.astype(np.float32) for d in dets], (640, 480), None, None
    )
    calibrated = ld.Camera(
        (640, 480), k[0, 0], k[1, 1], k[0, 2], k[1, 2], model=ld.Brown.from_opencv(dist)
    )
    sample = ld.read(LEFT_YML)
    before = ld.straightness(lines)
    by_calibration = ld.straightness(lines, calibrated)
    by_sample = ld.straightness(lines, sample)
    res = ld.fit_plumb_line(lines, "division", 2, "fit")
    assert rms == pytest.approx(0.4087, rel=FIGURE_REL * 10)  # OpenCV's own figure, 2-D
    assert before.rms_px == pytest.approx(0.6847, rel=FIGURE_REL)
    assert by_calibration.rms_px == pytest.approx(0.1521, rel=FIGURE_REL * 10)
    assert by_sample.rms_px == pytest.approx(0.1520, rel=FIGURE_REL)
    assert res.mean_error == pytest.approx(0.1456, rel=FIGURE_REL)
    # Lines alone reach (slightly beat) the calibrations' straightness.
    assert res.mean_error < min(by_calibration.rms_px, by_sample.rms_px)
    # The worst point is a corner of left02 (its column 0) 2.6 px off its line under
    # every model: a detection error, which OpenCV's per-view error of left02 (1.18 px
    # against 0.16–0.38 for the others) shows as well.
    worst = int(np.nanargmax(by_sample.per_line))
    assert (worst // 15, worst % 15) == (1, 6)
    assert res.max_error == pytest.approx(2.618, rel=FIGURE_REL * 10)


def test_no_warnings_on_the_real_fits():
    lines = _left_lines()
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        ld.fit_plumb_line(lines, "brown", 2, "fit")
