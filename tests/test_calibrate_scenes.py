"""Synthetic planar-target scenes with a known camera, shared by the calibration tests
(a helper module: it holds no tests; named test_calibrate_* to sit with them)."""

from __future__ import annotations

import numpy as np

from lensdist.calib._rotation import exp_so3

#: The true pinhole of every scene: fx, fy, skew, cx, cy (pixels, 640 × 480).
K_TRUE = (800.0, 810.0, 0.5, 322.0, 241.0)
SIZE = (640, 480)
#: Pixels kept clear of the image border, as a detector would.
MARGIN_PX = 5.0


def target(nx: int = 11, ny: int = 8, square: float = 0.03) -> np.ndarray:
    """An nx × ny grid of points (m), centred, Z = 0: 88 points by default."""
    gx, gy = np.meshgrid(np.arange(nx) * square, np.arange(ny) * square)
    return np.column_stack(
        [gx.ravel() - nx * square / 2, gy.ravel() - ny * square / 2, np.zeros(nx * ny)]
    )


def project(model, k5, r, t, obj):
    xc = obj @ r.T + t
    xd = model.distort(xc[:, :2] / xc[:, 2:])
    fx, fy, s, cx, cy = k5
    return np.column_stack([fx * xd[:, 0] + s * xd[:, 1] + cx, fy * xd[:, 1] + cy])


def scene(model, views=20, noise=0.0, seed=0, k5=K_TRUE, obj=None):
    """(target points, image points per view, poses) of ``views`` random views of the
    target tilted 11°–40°, 0.45–0.7 m away, fully inside the image; Gaussian noise of
    ``noise`` px per coordinate. The poses are drawn from ``seed``, the noise from
    ``seed + 1000`` (so the same poses can be seen with several noise draws)."""
    rng = np.random.default_rng(seed)
    obj = target() if obj is None else obj
    imgs, poses = [], []
    while len(imgs) < views:
        axis = rng.normal(size=3)
        axis[2] *= 0.3
        r = exp_so3(axis / np.linalg.norm(axis) * rng.uniform(0.2, 0.7))
        t = np.array([rng.uniform(-0.1, 0.1), rng.uniform(-0.08, 0.08), rng.uniform(0.45, 0.7)])
        uv = project(model, k5, r, t, obj)
        inside = np.all(uv > MARGIN_PX) and np.all(uv < np.array(SIZE) - MARGIN_PX)
        if inside:
            imgs.append(uv)
            poses.append((r, t))
    noise_rng = np.random.default_rng(seed + 1000)
    imgs = [uv + noise_rng.normal(scale=noise, size=uv.shape) for uv in imgs] if noise else imgs
    return obj, imgs, poses


def values(cal) -> np.ndarray:
    """The calibrated fx, fy, skew, cx, cy and the model's parameters, in param_names' order."""
    c = cal.camera
    return np.concatenate([[c.fx, c.fy, c.skew, c.cx, c.cy], c.model.params])


#: The wide-angle scenes' frame: 640 × 640, as the issue's real wide-angle set.
WIDE_SIZE = (640, 640)


def wide_scene(model, k5, views=12, noise=0.0, seed=0, size=WIDE_SIZE, nx=9, ny=6, square=0.025):
    """``wide_scene(model, k5)``: (target (N, 3), image points per view, poses) of an
    nx × ny chessboard held close to a wide-angle camera, views spread over the whole frame
    (the board's centre up to ~55° off the axis, tilted up to 50°), every point inside the
    frame; Gaussian noise of ``noise`` px. Poses from ``seed``, noise from ``seed + 1000``."""
    rng = np.random.default_rng(seed)
    obj = target(nx, ny, square)
    w, h = size
    imgs, poses = [], []
    while len(imgs) < views:
        axis = rng.normal(size=3)
        axis[2] *= 0.3
        r = exp_so3(axis / np.linalg.norm(axis) * rng.uniform(0.15, 0.85))
        z = rng.uniform(0.12, 0.3)
        off = np.tan(rng.uniform(0.0, 0.95)) * z
        phi = rng.uniform(0.0, 2 * np.pi)
        t = np.array([off * np.cos(phi), off * np.sin(phi), z])
        xc = obj @ r.T + t
        if np.any(xc[:, 2] <= 0.02):
            continue
        uv = project(model, k5, r, t, obj)
        inside = np.all(np.isfinite(uv)) and np.all(uv > MARGIN_PX)
        if inside and np.all(uv < np.array([w, h]) - 1 - MARGIN_PX):
            imgs.append(uv)
            poses.append((r, t))
    noise_rng = np.random.default_rng(seed + 1000)
    imgs = [uv + noise_rng.normal(scale=noise, size=uv.shape) for uv in imgs] if noise else imgs
    return obj, imgs, poses
