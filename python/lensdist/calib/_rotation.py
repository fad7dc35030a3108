"""Rotations as rotation vectors (axis × angle, OpenCV's ``rvec``) and back.

LM updates a pose by a small rotation on the left, R ← exp([δ]×) R, so the Jacobian with
respect to δ at 0 is the same simple cross-product form for every pose and nothing here
needs the derivative of the exponential map; ``rvec`` is only what a result reports.
"""

from __future__ import annotations

import numpy as np
from numpy.typing import NDArray

Array = NDArray[np.float64]

#: Below this angle (rad) the series of sin θ/θ and (1 − cos θ)/θ² are used: their first
#: omitted terms (θ⁴/120, θ⁴/720) are below 1e-34 there.
SMALL_ANGLE = 1e-8


def cross_matrix(v: Array) -> Array:
    """[v]× for ``(..., 3)`` vectors: ``(..., 3, 3)`` with [v]× w = v × w."""
    out = np.zeros((*v.shape[:-1], 3, 3))
    out[..., 0, 1], out[..., 0, 2] = -v[..., 2], v[..., 1]
    out[..., 1, 0], out[..., 1, 2] = v[..., 2], -v[..., 0]
    out[..., 2, 0], out[..., 2, 1] = -v[..., 1], v[..., 0]
    return out


def exp_so3(w: Array) -> Array:
    """Rodrigues' formula for ``(..., 3)`` rotation vectors: ``(..., 3, 3)`` matrices."""
    theta = np.linalg.norm(w, axis=-1)[..., None, None]
    small = theta < SMALL_ANGLE
    t = np.where(small, 1.0, theta)
    a = np.where(small, 1.0 - theta**2 / 6.0, np.sin(t) / t)
    b = np.where(small, 0.5 - theta**2 / 24.0, (1.0 - np.cos(t)) / t**2)
    k = cross_matrix(w)
    return np.eye(3) + a * k + b * (k @ k)


def log_so3(r: Array) -> Array:
    """The rotation vector of a 3×3 rotation matrix (angle in [0, π])."""
    c = np.clip((np.trace(r) - 1.0) / 2.0, -1.0, 1.0)
    theta = float(np.arccos(c))
    axis_sin = np.array([r[2, 1] - r[1, 2], r[0, 2] - r[2, 0], r[1, 0] - r[0, 1]]) / 2.0
    if theta < SMALL_ANGLE:
        return axis_sin  # sin θ ≈ θ
    if np.pi - theta > 1e-6:
        return axis_sin * (theta / np.sin(theta))
    # Near π, sin θ loses the axis: read it from the symmetric part R + I = 2 a aᵀ.
    s = (r + np.eye(3)) / 2.0
    i = int(np.argmax(np.diag(s)))
    axis = s[:, i] / np.sqrt(s[i, i])
    # The sign of the axis is free at exactly π; keep the one the antisymmetric part has.
    if float(axis @ axis_sin) < 0:
        axis = -axis
    return axis * theta


def nearest_rotation(m: Array) -> Array:
    """The rotation closest to ``m`` in the Frobenius norm (SVD, det +1)."""
    u, _, vt = np.linalg.svd(m)
    d = np.sign(np.linalg.det(u @ vt))
    return np.asarray(u @ np.diag([1.0, 1.0, d]) @ vt)
