"""1σ uncertainty of undistorted pixel positions, propagated from the covariance of the
intrinsics and distortion (the poses marginalized out).

The map is p(uv; a) = K x, x = undistort(K⁻¹ uv; θ), with the calibrated K as the ideal
camera. For a fixed observed uv, K x_d = uv gives ∂x_d/∂k = −A⁻¹ D(x_d) (A the upper 2×2
of K, D(x_d) = ∂(K x_d)/∂(fx, fy, skew, cx, cy)), so

    ∂p/∂k = D(x) + A H ∂x_d/∂k,    ∂p/∂θ = A ∂x/∂θ,

with H = ∂x/∂x_d the undistortion's Jacobian (the inverse of the distortion's at x for a
distortion family; the correction formula's own at x_d for a correction family).
"""

from __future__ import annotations

import numpy as np
from numpy.typing import NDArray

from ..model.base import Model
from ._projection import inv2

Array = NDArray[np.float64]


def _d(xy: Array) -> Array:
    """∂(K xy)/∂(fx, fy, skew, cx, cy): (M, 2, 5)."""
    out = np.zeros((len(xy), 2, 5))
    out[:, 0, 0] = xy[:, 0]
    out[:, 0, 2] = xy[:, 1]
    out[:, 0, 3] = 1.0
    out[:, 1, 1] = xy[:, 1]
    out[:, 1, 4] = 1.0
    return out


def undistorted_jacobian(k5: Array, m: Model, uv: Array) -> tuple[Array, Array]:
    """The undistorted pixels of ``uv`` (M, 2) and ∂p/∂(fx, fy, skew, cx, cy, θ) (M, 2, 5+P)."""
    fx, fy, s, cx, cy = k5
    yd = (uv[:, 1] - cy) / fy
    xd = np.column_stack([(uv[:, 0] - cx - s * yd) / fx, yd])
    x = m.undistort(xd)
    a2 = np.array([[fx, s], [0.0, fy]])
    if m.direction == "distortion":
        h = inv2(m.jacobian(x, "point"))
        dx_dtheta = -h @ m.jacobian(x, "params")
    else:
        h = m.jacobian(xd, "point")
        dx_dtheta = m.jacobian(xd, "params")
    dxd_dk = -inv2(np.broadcast_to(a2, (len(uv), 2, 2)).copy()) @ _d(xd)
    jk = _d(x) + a2 @ h @ dxd_dk
    jt = a2 @ dx_dtheta
    p = np.column_stack([fx * x[:, 0] + s * x[:, 1] + cx, fy * x[:, 1] + cy])
    return p, np.concatenate([jk, jt], axis=2)


def sigma(k5: Array, m: Model, cov: Array, uv: Array) -> Array:
    """sqrt(trace) of the 2×2 covariance of each undistorted position: (M,), pixels (NaN
    where the point has no undistorted position)."""
    _, j = undistorted_jacobian(k5, m, uv)
    c = np.einsum("mij,jk,mik->m", j, cov, j)
    return np.sqrt(np.maximum(c, 0.0))
