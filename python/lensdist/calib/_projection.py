"""The projection of target points into pixels and its Jacobians:

    X_c = R X + t,   x = (X_c / Z_c, Y_c / Z_c),   x_d = distort(x; θ),
    u = fx x_d + s y_d + cx,   v = fy y_d + cy.

The distortion's Jacobians come from the core (dual numbers). A *correction* family's
formula g maps distorted → ideal, so x_d = g⁻¹(x) is the core's exact inverse and, by the
implicit-function theorem on g(x_d; θ) = x, ∂x_d/∂x = J_g⁻¹ and ∂x_d/∂θ = −J_g⁻¹ ∂g/∂θ,
both evaluated at x_d.
"""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray

from ..model.base import Model, RegistryModel
from ..model.brown import Brown

Array = NDArray[np.float64]

#: The intrinsics' names, in the order of the parameter vector (then the model's own).
INTRINSICS = ("fx", "fy", "skew", "cx", "cy")


def inv2(j: Array) -> Array:
    """Inverses of (..., 2, 2) matrices, written out (LAPACK per 2×2 costs 50× more)."""
    a, b, c, d = j[..., 0, 0], j[..., 0, 1], j[..., 1, 0], j[..., 1, 1]
    det = a * d - b * c
    out = np.empty_like(j)
    out[..., 0, 0], out[..., 0, 1] = d / det, -b / det
    out[..., 1, 0], out[..., 1, 1] = -c / det, a / det
    return out


@dataclass(frozen=True)
class Family:
    """A distortion family as calibration uses it: name, layout, direction."""

    name: str
    layout: Mapping[str, int]
    direction: str

    def model(self, theta: Array) -> Model:
        # Built directly, not through ld.model: LM builds one per step and the registry
        # look-up would cost as much as the step's distortion.
        if self.name == "brown":
            return Brown.from_params(theta.tolist(), self.layout, self.direction)
        return RegistryModel(self.name, self.layout, theta.tolist(), self.direction)


def distort(m: Model, x: Array, threads: int | None) -> Array:
    """ideal → distorted normalized points (NaN where the model has no image)."""
    return m.distort(x, threads=threads)


def distortion_jacobians(m: Model, x: Array, xd: Array, threads: int | None) -> tuple[Array, Array]:
    """∂x_d/∂x (M, 2, 2) and ∂x_d/∂θ (M, 2, P) at the ideal points ``x`` (whose distorted
    images are ``xd``)."""
    if m.direction == "distortion":
        return m.jacobian(x, "point", threads), m.jacobian(x, "params", threads)
    jp = inv2(m.jacobian(xd, "point", threads))
    return jp, -jp @ m.jacobian(xd, "params", threads)


def project(
    k5: Array,
    m: Model,
    rs: Array,
    ts: Array,
    obj: Array,
    bounds: list[tuple[int, int]],
    threads: int | None,
) -> tuple[Array, Array, Array, Array]:
    """Pixels of every point (M, 2), and what the Jacobians need: the camera-frame points
    (M, 3), the ideal normalized points (M, 2) and their distorted images (M, 2).

    ``k5`` is (fx, fy, skew, cx, cy); ``rs`` (V, 3, 3), ``ts`` (V, 3) the poses;
    ``obj`` (M, 3) the target points, view v's in rows ``bounds[v]``."""
    n = bounds[0][1] - bounds[0][0]
    if all(hi - lo == n for lo, hi in bounds):
        # One target in every view: all poses in one batched product.
        xc = (obj.reshape(len(bounds), n, 3) @ rs.transpose(0, 2, 1) + ts[:, None]).reshape(-1, 3)
    else:
        xc = np.empty_like(obj)
        for v, (lo, hi) in enumerate(bounds):
            xc[lo:hi] = obj[lo:hi] @ rs[v].T + ts[v]
    x = xc[:, :2] / xc[:, 2:]
    xd = distort(m, x, threads)
    fx, fy, s, cx, cy = k5
    uv = np.column_stack([fx * xd[:, 0] + s * xd[:, 1] + cx, fy * xd[:, 1] + cy])
    return uv, xc, x, xd


def jacobians(
    k5: Array,
    m: Model,
    ts: Array,
    xc: Array,
    x: Array,
    xd: Array,
    view_of: NDArray[np.intp],
    threads: int | None,
) -> Array:
    """∂uv/∂(fx, fy, skew, cx, cy, θ, δω, δt) as (5 + P + 6, M, 2), parameter first (each
    column is then one contiguous block for the element-wise work below); the last six
    are for each point's own pose, δω the left rotation increment R ← exp([δω]×) R."""
    n = len(x)
    fx, fy, s = k5[0], k5[1], k5[2]
    jx, jt = distortion_jacobians(m, x, xd, threads)
    na = 5 + jt.shape[2]
    j = np.zeros((na + 6, n, 2))
    j[0, :, 0] = xd[:, 0]
    j[2, :, 0] = xd[:, 1]
    j[3, :, 0] = 1.0
    j[1, :, 1] = xd[:, 1]
    j[4, :, 1] = 1.0
    jtt = jt.transpose(2, 0, 1)  # (P, M, 2)
    j[5:na, :, 0] = fx * jtt[:, :, 0] + s * jtt[:, :, 1]
    j[5:na, :, 1] = fy * jtt[:, :, 1]
    # ∂uv/∂X_c = A J_x J_proj (J_proj: the perspective division's), written out: NumPy's
    # batched 2×2 products cost more than these element-wise ones.
    iz = 1.0 / xc[:, 2]
    gu0 = (fx * jx[:, 0, 0] + s * jx[:, 1, 0]) * iz  # row u of A J_x, over Z_c
    gu1 = (fx * jx[:, 0, 1] + s * jx[:, 1, 1]) * iz
    gv0 = fy * jx[:, 1, 0] * iz
    gv1 = fy * jx[:, 1, 1] * iz
    # ∂X_c/∂δt = I, so these columns are ∂uv/∂X_c itself.
    c = j[na + 3 :]
    c[0, :, 0], c[1, :, 0] = gu0, gu1
    c[0, :, 1], c[1, :, 1] = gv0, gv1
    c[2, :, 0] = -(gu0 * x[:, 0] + gu1 * x[:, 1])
    c[2, :, 1] = -(gv0 * x[:, 0] + gv1 * x[:, 1])
    # ∂X_c/∂δω = −[R X]×; row c of −chain [R X]× is −c · (rx × e_k) = (rx × c)_k.
    rx = xc - ts[view_of]
    r0, r1, r2 = rx[:, 0:1], rx[:, 1:2], rx[:, 2:3]
    j[na] = r1 * c[2] - r2 * c[1]
    j[na + 1] = r2 * c[0] - r0 * c[2]
    j[na + 2] = r0 * c[1] - r1 * c[0]
    return j
