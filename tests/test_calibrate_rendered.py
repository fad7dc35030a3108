"""ld.calibrate on *rendered* wide-angle chessboard images (issue #20, point 4): the corners
come from ``ld.detect_chessboard`` on 640 × 640 uint8 images of a 9 × 6 board drawn
through a known fisheye camera, not from exact projections plus noise
(tests/test_calibrate_wide.py), so the detector's own errors on a strongly curved board —
its sub-pixel bias where the squares' sides are not straight — are in the data.

Rendering (no warp or remap): each pixel's ray is the truth camera's exact inverse (a
correction model's own formula; for a distortion model Newton on the forward map, started
from the core's inverse on a 16 px grid, as the core's iterative inverse of all 409,600
pixels takes 0.3–0.7 s), intersected with the board's plane; each pixel is the board's
cells box-filtered over its footprint there. About 0.2 s per camera and 10 ms per view.

The fisheye families (eucm, double_sphere, unified, fov as a correction model) each on a
board rendered through a camera of the same family, recovering its pinhole; OpenCV's
rational model (``brown:k3d3p2``) on a ~120° fisheye against
``cv2.calibrateCamera(..., CALIB_RATIONAL_MODEL)`` on the same detected corners."""

from __future__ import annotations

import cv2  # the detector's backend and the rational model's oracle ([test] extra)
import numpy as np
import pytest
from test_calibrate_scenes import WIDE_SIZE, project, target, wide_scene

import lensdist as ld

#: The board: 9 × 6 inner corners of 25 mm squares (the wide-angle scenes' board).
PATTERN = (9, 6)
SQUARE = 0.025
#: Views per camera: 7 keep the file near 2 s on 2 cores and still pin the principal
#: point (its std 0.07–0.1 px).
VIEWS = 7
#: The poses: wide_scene's for an 11 × 8 grid, so that the outer squares' corners — one
#: square beyond the inner corners, what the detector must see whole — lie inside the frame
#: with its 5 px margin. (A white quiet zone one more square wide is drawn beyond them,
#: where it falls in the frame; the rest of the frame is mid grey.)
POSE_GRID = (PATTERN[0] + 2, PATTERN[1] + 2)
#: Seed of the poses. On seed 3 the detector finds all 7 boards through every camera. Not
#: every seed is as kind (measured with this file's renderer, 7 views): on seeds 0, 2 and 4
#: cv2.findChessboardCorners misses one or two steeply tilted boards at the frame's edge,
#: and on 0 one found view is 0.7 px off. Two starts that failed on other seeds' exact
#: projections are tested in tests/test_calibrate_wide.py — double sphere ended,
#: converged and warning-free, in a local minimum (ξ ≈ 0.5, α ≈ 0.76, fx ≈ 470–500 for
#: the true −0.2, 0.59, 250; RMS 0.004 px vs 5e-14 from the truth) on seeds 1 and 5, and
#: EUCM on seed 0's first five views reported converged at 123 px.
POSE_SEED = 3
#: cv2.cornerSubPix's half-window (px). The default (11, 11) — a 23 px search window —
#: spans whole squares where the board is small or steeply tilted (down to ~10 px a side
#: here) and drags corners toward their neighbours: 0.74–0.91 px RMS, up to 7.9 px, on
#: these views; (5, 5) stays inside the saddle: 0.035 px ((3, 3): 0.044, (7, 7): 0.034).
WINDOW = (5, 5)
#: Grey levels of the black and white squares and the background (not 0 and 255: no
#: clipping of the filtered edges).
DARK, LIGHT, GREY = 20.0, 240.0, 130.0

#: The detected corners against the exact projections (px, RMS over a camera's views):
#: the box filter is symmetric about each side, so what is left is cornerSubPix's bias on
#: a curved saddle and the 8-bit quantization; measured 0.035–0.037 px (0.03–0.05 on
#: other seeds' fully detected views). A rendering, ordering or refinement-window error is
#: far above (the default window: 0.74 px).
DETECT_RMS_PX = 0.06
#: The fit's RMS bound (px). The images are noise-free, so the residuals are the
#: detector's errors above and a right fit ends at their level: measured 0.034–0.035 px
#: (0.028–0.036 over 8 seeds); one wrongly detected view lifts it to 0.2–0.3 px, a failed
#: start to ≥ 1 px.
RMS_MAX_PX = 0.05
#: Each of fx, fy, cx, cy within this many of its reported σ of the truth (99.95 % for a
#: right σ; as tests/test_calibrate_wide.py). The σ assumes independent corner errors,
#: which the detector's curvature-following bias is not quite: measured |z| ≤ 1.5 (the
#: pinholes) and ≤ 2.3 (the lenses' parameters: EUCM's α, β) here,
#: but up to 4.9 (the unified model's cx, 10 views of seed 7) elsewhere.
Z_MAX = 3.5

#: The fisheye families and the cameras that render their boards (the values of
#: tests/test_calibrate_wide.py: EUCM and double sphere near basalt's TUM VI calibrations,
#: the unified model near Kalibr's omni-radtan, the FOV camera as a correction model).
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
CENTRE = (321.3, 318.2)

#: The rational model's scene: an equidistant fisheye with small Kannala–Brandt terms,
#: 120° across the 640 px width (tests/test_calibrate_wide.py's FISHEYE): the rational
#: model only approximates it.
RATIONAL_TRUTH = (ld.model("kannala_brandt", [0.02, -0.005, 0.001, 0.0]), (305.0, 304.0))
#: Ours may not be worse than OpenCV's RMS by more than this (px): both minimize the same
#: sum of squares over the same float32 corners; along the nearly cancelling
#: numerator–denominator pair the cost is flat to ~1e-8 px (tests/test_calibrate_wide.py).
RMS_SLACK_PX = 1e-6
#: Where OpenCV's optimum has a pole or fold among the points, ours is the best without one
#: and may pay up to this (px; 2e-5 to 2e-4 px measured on synthetic scenes, 1.0e-4 on
#: this file's seed 2, where OpenCV's denominator vanishes at r = 1.74 among points out to
#: 1.86; seed 3's OpenCV optimum has no pole, so only the bound above applies there).
POLE_PRICE_PX = 5e-4
#: The fold may touch the outermost point (LM drives it there; the map is still one to
#: one), in a direction between the ones the library's check samples: within this of its
#: radius (tests/test_calibrate_wide.py's FOLD_REL).
FOLD_REL = 1e-6


# --- rendering -------------------------------------------------------------------------


#: The coarse grid (px) of the core's exact inverse that starts Newton at every pixel, and
#: Newton's steps: the rays agree with the core's inverse of every pixel to 1e-10
#: (normalized; 3e-8 px).
COARSE_PX = 16
NEWTON_STEPS = 3


def _ideal_rays(camera: ld.Camera) -> np.ndarray:
    """(H, W, 2): each pixel's ideal normalized point (x, y) = (X/Z, Y/Z) of its ray, NaN
    where the camera has none."""
    w, h = camera.size
    model = camera.model
    pix = np.stack(np.meshgrid(np.arange(w, dtype=float), np.arange(h, dtype=float)), -1)
    xd = camera.to_normalized(pix.reshape(-1, 2))
    if model.direction == "correction":
        x = model.undistort(xd)  # the model's formula itself: exact, NaN outside its domain
        with np.errstate(invalid="ignore"):
            x[~np.all(np.isfinite(x), axis=1)] = np.nan
        return x.reshape(h, w, 2)
    # The core's exact inverse on a coarse grid, bilinearly interpolated to every pixel,
    # then Newton on the forward map x_d = distort(x) (to ~1e-15 in 3 steps).
    n = COARSE_PX
    g = np.arange(0, max(w, h) + n, n, dtype=float)
    gx, gy = g[: -(-w // n) + 1], g[: -(-h // n) + 1]
    xc = model.undistort(camera.to_normalized(np.stack(np.meshgrid(gx, gy), -1).reshape(-1, 2)))
    xc = xc.reshape(len(gy), len(gx), 2)
    px, py = pix[..., 0] / n, pix[..., 1] / n
    ix, iy = px.astype(int), py.astype(int)
    tx, ty = (px - ix)[..., None], (py - iy)[..., None]
    x = (
        (xc[iy, ix] * (1 - tx) + xc[iy, ix + 1] * tx) * (1 - ty)
        + (xc[iy + 1, ix] * (1 - tx) + xc[iy + 1, ix + 1] * tx) * ty
    ).reshape(-1, 2)
    for _ in range(NEWTON_STEPS):
        f = model.distort(x) - xd
        j = model.jacobian(x, wrt="point")  # (N, 2, 2): ∂x_d[a] / ∂x[b]
        det = j[:, 0, 0] * j[:, 1, 1] - j[:, 0, 1] * j[:, 1, 0]
        x = (
            x
            - np.column_stack(
                [
                    j[:, 1, 1] * f[:, 0] - j[:, 0, 1] * f[:, 1],
                    j[:, 0, 0] * f[:, 1] - j[:, 1, 0] * f[:, 0],
                ]
            )
            / det[:, None]
        )
    with np.errstate(invalid="ignore"):
        # A pixel without a ray (none near it on the grid, or Newton off its domain): NaN.
        miss = np.hypot(*(model.distort(x) - xd).T) * camera.fx > 1e-9
        x[miss | ~np.all(np.isfinite(x), axis=1)] = np.nan
    return x.reshape(h, w, 2)


def _board_uv(rays, r, t):
    """Each ray's point on the board's plane at pose (r, t), in squares from the first inner
    corner of target(9, 6) (NaN where the ray misses the plane or has none)."""
    # Ray s (x, y, 1) in the board's frame: Rᵀ(s d − t); its Z = 0 fixes s.
    rt = r.T
    tb = rt @ t
    x, y = rays[..., 0], rays[..., 1]
    with np.errstate(invalid="ignore", divide="ignore"):
        s = tb[2] / (x * rt[2, 0] + y * rt[2, 1] + rt[2, 2])
        s = np.where(s > 0, s, np.nan)
        u = (s * (x * rt[0, 0] + y * rt[0, 1] + rt[0, 2]) - tb[0]) / SQUARE + PATTERN[0] / 2
        v = (s * (x * rt[1, 0] + y * rt[1, 1] + rt[1, 2]) - tb[1]) / SQUARE + PATTERN[1] / 2
    return u, v


#: The box filter's width over each pixel's footprint on the board: 1 is the pixel's own
#: area (a perfect lens); 2 adds about a pixel of optical blur, as a real lens has, which
#: lowers cornerSubPix's error from 0.06 to 0.035 px RMS here.
BLUR = 2.0
#: The crop's sampling step (px): the board's extent is found on every STEP-th ray.
STEP = 8


def _levels() -> np.ndarray:
    """The grey level of each unit cell [i, i + 1) × [j, j + 1) of the board's plane, at
    [j + 3, i + 3]: the 10 × 7 squares (the corner cell at (−1, −1) white), a white quiet
    zone one square wide around them, mid grey beyond (the outermost ring of the table)."""
    nx, ny = PATTERN[0] + 5, PATTERN[1] + 5
    table = np.full((ny, nx), GREY)
    table[1:-1, 1:-1] = LIGHT
    j, i = np.mgrid[-1 : PATTERN[1], -1 : PATTERN[0]]
    table[2:-2, 2:-2] = np.where((i + j) % 2 == 0, LIGHT, DARK)
    return table


def _render(rays: np.ndarray, r: np.ndarray, t: np.ndarray) -> np.ndarray:
    """The uint8 image of the board at pose (r, t) seen along ``rays``: each pixel the
    board's cells box-filtered over its footprint on the plane (BLUR × its finite
    differences along each board axis; exact for a footprint under a square). Only the
    board's bounding box (found on a coarse grid of rays, padded by a cell) is computed."""
    h, w = rays.shape[:2]
    img = np.full((h, w), GREY)
    cu, cv = _board_uv(rays[::STEP, ::STEP], r, t)
    with np.errstate(invalid="ignore"):
        near = (cu > -3) & (cu < PATTERN[0] + 2) & (cv > -3) & (cv < PATTERN[1] + 2)
    rows, cols = np.nonzero(near)
    if rows.size:
        y0, y1 = max(rows.min() - 1, 0) * STEP, min((rows.max() + 2) * STEP, h)
        x0, x1 = max(cols.min() - 1, 0) * STEP, min((cols.max() + 2) * STEP, w)
        u, v = _board_uv(rays[y0:y1, x0:x1], r, t)
        valid = np.isfinite(u) & np.isfinite(v)
        u, v = np.where(valid, u, -100.0), np.where(valid, v, -100.0)
        (iu, wu), (iv, wv) = _box(u), _box(v)
        table = _levels()
        crop = 0.0
        for a in (0, 1):
            for b in (0, 1):
                cells = table[
                    np.clip(iv + b + 3, 0, table.shape[0] - 1),
                    np.clip(iu + a + 3, 0, table.shape[1] - 1),
                ]
                crop = crop + wu[a] * wv[b] * cells
        img[y0:y1, x0:x1] = np.where(valid, crop, GREY)
    return img.round().astype(np.uint8)


def _box(a):
    """The two cells a box of width BLUR × a's local step, centred at a, can cover (the
    one left of the nearest integer and the one right of it) and their weights."""
    step = BLUR * np.hypot(*np.gradient(a))
    n = np.round(a)
    right = np.clip(0.5 + (a - n) / np.maximum(step, 1e-12), 0.0, 1.0)
    return (n.astype(int) - 1, ((1.0 - right), right))


def _rendered_views(truth, k5):
    """(target points, detected corners per view, their exact projections, views missed)."""
    camera = ld.Camera(WIDE_SIZE, k5[0], k5[1], k5[3], k5[4], model=truth)
    rays = _ideal_rays(camera)
    _, _, poses = wide_scene(
        truth, k5, views=VIEWS, seed=POSE_SEED, nx=POSE_GRID[0], ny=POSE_GRID[1], square=SQUARE
    )
    obj = target(*PATTERN, SQUARE)
    found, exact, missed = [], [], 0
    for r, t in poses:
        det = ld.detect_chessboard(_render(rays, r, t), PATTERN, window=WINDOW)
        if not det.found:
            missed += 1
            continue
        uv = project(truth, k5, r, t, obj)
        pts = det.points
        # The board's 180° symmetry: OpenCV may list the corners from the other end.
        if np.hypot(*(pts[::-1] - uv).T).mean() < np.hypot(*(pts - uv).T).mean():
            pts = pts[::-1].copy()
        found.append(pts)
        exact.append(uv)
    return obj, found, exact, missed


def _rms(a, b):
    d = np.concatenate(a) - np.concatenate(b)
    return float(np.sqrt(np.mean(np.sum(d * d, axis=1))))


# --- the fisheye families ----------------------------------------------------------------


@pytest.fixture(scope="module", params=list(FISHEYES))
def fisheye(request):
    name = request.param
    truth, (fx, fy), direction = FISHEYES[name]
    k5 = (fx, fy, 0.0, *CENTRE)
    obj, found, exact, missed = _rendered_views(truth, k5)
    cal = ld.calibrate(obj, found, WIDE_SIZE, model=name, skew=False, direction=direction)
    return truth, k5, found, exact, missed, cal


def test_rendered_fisheye_boards_are_detected(fisheye):
    _, _, found, exact, missed, _ = fisheye
    assert missed == 0
    assert _rms(found, exact) < DETECT_RMS_PX, _rms(found, exact)


def test_fisheye_families_calibrate_rendered_boards(fisheye):
    _, k5, _, _, _, cal = fisheye
    assert cal.converged and cal.warnings == (), cal.warnings
    assert cal.rms_px < RMS_MAX_PX, cal.rms_px
    names = ["fx", "fy", "cx", "cy"]
    sd = np.array([cal.std[n] for n in names])
    assert np.all(np.isfinite(sd) & (sd > 0)), sd
    got = np.r_[cal.camera.fx, cal.camera.fy, cal.camera.cx, cal.camera.cy]
    z = (got - np.r_[k5[0], k5[1], k5[3], k5[4]]) / sd
    assert np.all(np.abs(z) < Z_MAX), dict(zip(names, z.round(2), strict=True))


def test_fisheye_families_recover_the_lens_from_rendered_boards(fisheye):
    """The distortion's own parameters too: the start reached the truth's basin (double
    sphere's local minimum, POSE_SEED's note, fits as well but is 170–300 σ off in α)."""
    truth, _, _, _, _, cal = fisheye
    names = np.array(cal.camera.model.param_names)
    sd = np.array([cal.std[n] for n in names])
    free = sd > 0  # FOV's k0 is held (a gauge of the scale)
    assert np.all(np.isfinite(sd)), sd
    z = (cal.camera.model.params - truth.params)[free] / sd[free]
    assert np.all(np.abs(z) < Z_MAX), dict(zip(names[free], z.round(2), strict=True))


# --- OpenCV's rational model -------------------------------------------------------------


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


@pytest.fixture(scope="module")
def rational():
    truth, (fx, fy) = RATIONAL_TRUTH
    obj, found, exact, missed = _rendered_views(truth, (fx, fy, 0.0, *CENTRE))
    o32 = [obj.astype(np.float32)] * len(found)
    i32 = [u.astype(np.float32) for u in found]
    rms, _, d, rvecs, tvecs = cv2.calibrateCamera(
        o32, i32, WIDE_SIZE, None, None, flags=cv2.CALIB_RATIONAL_MODEL
    )
    poses_cv = [(cv2.Rodrigues(r)[0], t) for r, t in zip(rvecs, tvecs, strict=True)]
    d_cv = d.ravel()[:8]
    invertible = ld.Brown.from_opencv(d_cv).invertible_radius
    cv_pole_inside = min(_first_pole(d_cv[5:8]), invertible) < _rmax(obj, poses_cv)
    cal = ld.calibrate(o32, i32, WIDE_SIZE, model="brown:k3d3p2", skew=False)
    return obj, found, exact, missed, cal, rms, cv_pole_inside


def test_rendered_wide_board_is_detected(rational):
    _, found, exact, missed, *_ = rational
    assert missed == 0
    assert _rms(found, exact) < DETECT_RMS_PX, _rms(found, exact)


def test_rational_model_reaches_opencvs_cost_on_rendered_board(rational):
    obj, _, _, _, cal, rms_cv, cv_pole_inside = rational
    assert cal.converged and cal.warnings == (), cal.warnings
    assert cal.rms_px < RMS_MAX_PX, cal.rms_px
    if cv_pole_inside:
        assert rms_cv <= cal.rms_px <= rms_cv + POLE_PRICE_PX
    else:
        assert cal.rms_px <= rms_cv + RMS_SLACK_PX
    m = cal.camera.model
    r_max = _rmax(obj, [(p.R, p.t) for p in cal.poses])
    assert _first_pole(np.asarray(m.denominator)) > r_max
    assert m.invertible_radius > r_max * (1 - FOLD_REL)
    assert all(np.isfinite(v) for v in cal.std.values()), cal.std
    assert cal.std["fx"] > 0 and cal.std["d3"] > 0
