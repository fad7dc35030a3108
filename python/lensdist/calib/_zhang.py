"""Zhang's closed-form start (Z. Zhang, "A flexible new technique for camera calibration",
MSR-TR-98-71 / PAMI 2000, Sec. 3.1 and Appendix A-B): a homography per view, the image of
the absolute conic B = K⁻ᵀK⁻¹ from the homographies, K from B, and each pose from K and its
homography.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray

from ._rotation import nearest_rotation

Array = NDArray[np.float64]

#: Zhang's system is rank-deficient (the views' planes are parallel, or too few views for
#: the form) when its second-smallest singular value, relative to the largest, is below
#: this: in float64 a well-posed system's is > 1e-4 on any target seen at ≳ 5° of tilt,
#: a degenerate noiseless one's ~1e-16, a degenerate noisy one's at the noise level.
RANK_TOL = 1e-6


def normalizing(points: Array) -> Array:
    """Hartley's similarity taking ``points`` (N, 2) to zero mean and mean distance √2:
    without it the DLT's 9 columns differ by up to 1e11 in scale (pixels² vs 1)."""
    n = len(points)
    c = points.sum(axis=0) / n
    d = np.sqrt(np.square(points - c).sum(axis=1)).sum() / n
    s = np.sqrt(2.0) / d if d > 0 else 1.0
    return np.array([[s, 0.0, -s * c[0]], [0.0, s, -s * c[1]], [0.0, 0.0, 1.0]])


def homography(src: Array, dst: Array) -> Array:
    """The DLT homography H with dst ~ H src for (N, 2) point sets, N ≥ 4, normalized so
    that H[2, 2] = 1 where possible (else ‖H‖ = 1)."""
    ts, td = normalizing(src), normalizing(dst)
    n = len(src)
    sh = np.ones((n, 3))
    sh[:, :2] = src * ts[0, 0] + ts[:2, 2]
    d = dst * td[0, 0] + td[:2, 2]
    a = np.zeros((n, 2, 9))
    a[:, 0, 0:3] = sh
    a[:, 0, 6:9] = -d[:, :1] * sh
    a[:, 1, 3:6] = sh
    a[:, 1, 6:9] = -d[:, 1:] * sh
    a2 = a.reshape(2 * n, 9)
    # The eigenvector of AᵀA's smallest eigenvalue is A's last right singular vector; on
    # normalized points its squared condition is harmless for a start, at 1/10 the cost.
    h = np.linalg.eigh(a2.T @ a2)[1][:, 0].reshape(3, 3)
    out = np.linalg.solve(td, h @ ts)
    return np.asarray(out / out[2, 2] if abs(out[2, 2]) > 1e-12 * np.abs(out).max() else out)


def homographies(srcs: list[Array], dsts: list[Array]) -> list[Array]:
    """:func:`homography` of each pair; views with equal point counts (the usual case: one
    target) are solved together in batched arrays, which costs what two views do alone."""
    if len({len(x) for x in srcs}) != 1 or len(srcs) < 2:
        return [homography(a, b) for a, b in zip(srcs, dsts, strict=True)]
    src, dst = np.stack(srcs), np.stack(dsts)  # (V, N, 2)
    ts, td = _normalizing_batch(src), _normalizing_batch(dst)
    v, n = src.shape[:2]
    sh = np.ones((v, n, 3))
    sh[..., :2] = src * ts[:, None, 0, 0, None] + ts[:, None, :2, 2]
    d = dst * td[:, None, 0, 0, None] + td[:, None, :2, 2]
    a = np.zeros((v, n, 2, 9))
    a[:, :, 0, 0:3] = sh
    a[:, :, 0, 6:9] = -d[..., :1] * sh
    a[:, :, 1, 3:6] = sh
    a[:, :, 1, 6:9] = -d[..., 1:] * sh
    a2 = a.reshape(v, 2 * n, 9)
    h = np.linalg.eigh(np.matmul(a2.transpose(0, 2, 1), a2))[1][:, :, 0].reshape(v, 3, 3)
    out = np.linalg.solve(td, h @ ts)
    result = []
    for o in out:
        result.append(o / o[2, 2] if abs(o[2, 2]) > 1e-12 * np.abs(o).max() else o)
    return result


def _normalizing_batch(points: Array) -> Array:
    """:func:`normalizing` of each (N, 2) set of a (V, N, 2) stack: (V, 3, 3)."""
    c = points.mean(axis=1)
    d = np.sqrt(np.square(points - c[:, None]).sum(axis=2)).mean(axis=1)
    s = np.where(d > 0, np.sqrt(2.0) / np.where(d > 0, d, 1.0), 1.0)
    t = np.zeros((len(points), 3, 3))
    t[:, 0, 0] = t[:, 1, 1] = s
    t[:, 0, 2], t[:, 1, 2] = -s * c[:, 0], -s * c[:, 1]
    t[:, 2, 2] = 1.0
    return t


def _v(h: Array, i: int, j: int) -> Array:
    """Zhang's v_ij (eq. 8): h_iᵀ B h_j = v_ijᵀ b, b = (B11, B12, B22, B13, B23, B33)."""
    a, b = h[:, i], h[:, j]
    return np.array(
        [
            a[0] * b[0],
            a[0] * b[1] + a[1] * b[0],
            a[1] * b[1],
            a[2] * b[0] + a[0] * b[2],
            a[2] * b[1] + a[1] * b[2],
            a[2] * b[2],
        ]
    )


@dataclass(frozen=True)
class Start:
    """K from Zhang's closed form, the form it used (one of ``FORMS``: ``"full"`` with
    the skew free, ``"zero skew"``, ``"zero skew, centred principal point"``) and why a
    reduced one (``""``: the form asked for; ``"views"``: too few views for more;
    ``"rank"``: the fuller forms were rank-deficient or gave no camera)."""

    K: Array
    form: str
    reason: str


FORMS = ("full", "zero skew", "zero skew, centred principal point")


def _rows(hs: list[Array]) -> Array:
    rows = []
    for h in hs:
        rows.append(_v(h, 0, 1))
        rows.append(_v(h, 0, 0) - _v(h, 1, 1))
    return np.array(rows)


def plane_spread(hs: list[Array]) -> float:
    """The third singular value of Zhang's 6-unknown system over its first (rows
    normalized): parallel target planes all give the same two constraints, so it is ~0
    for them (up to the distortion the homographies do not model: 0.01 on a k1 = −0.1
    lens), 0.3–0.5 for views tilted 11°–40° in varied directions."""
    v = _rows(hs)
    v = v / np.linalg.norm(v, axis=1, keepdims=True)
    sv = np.linalg.svd(v, compute_uv=False)
    return float(sv[2] / sv[0]) if len(sv) > 2 else 0.0


def _homogeneous(hs: list[Array], form: str) -> Array | None:
    """b from the null vector of Zhang's system in the full or zero-skew form (B12 = 0
    in the centred coordinates of ``intrinsics``); ``None`` when rank-deficient."""
    free = [0, 1, 2, 3, 4, 5] if form == FORMS[0] else [0, 2, 3, 4, 5]
    v = _rows(hs)[:, free]
    v = v / np.linalg.norm(v, axis=1, keepdims=True)
    sv, vt = np.linalg.svd(v, full_matrices=False)[1:]
    needed = len(free) - 1
    if len(sv) < needed or sv[needed - 1] < RANK_TOL * sv[0]:
        return None
    b = np.zeros(6)
    b[free] = vt[-1]
    return b


def _centred(hs: list[Array]) -> Array | None:
    """b with zero skew and the principal point at the origin, B = diag(b11, b22, 1): the
    constraints are then inhomogeneous in (b11, b22), solved by least squares (as OpenCV's
    initIntrinsicParams2D does; the homogeneous form lets noise flip B33's sign on one
    weakly tilted view); square pixels (b11 = b22) when that gives no camera."""
    v = _rows(hs)
    a, y = v[:, [0, 2]], -v[:, 5]
    sol = np.linalg.lstsq(a, y, rcond=None)[0]
    if not np.all(sol > 0):
        sq = np.linalg.lstsq(a.sum(axis=1, keepdims=True), y, rcond=None)[0]
        if not sq[0] > 0:
            return None
        sol = np.array([sq[0], sq[0]])
    return np.array([sol[0], 0.0, sol[1], 0.0, 0.0, 1.0])


def _k_from_b(b: Array) -> Array | None:
    """Zhang's Appendix B; ``None`` when B is not positive definite (no camera)."""
    if b[0] < 0:
        b = -b
    b11, b12, b22, b13, b23, b33 = b
    den = b11 * b22 - b12 * b12
    if b11 <= 0 or den <= 0:
        return None
    v0 = (b12 * b13 - b11 * b23) / den
    lam = b33 - (b13 * b13 + v0 * (b12 * b13 - b11 * b23)) / b11
    if lam / b11 <= 0:
        return None
    alpha = np.sqrt(lam / b11)
    beta = np.sqrt(lam * b11 / den)
    gamma = -b12 * alpha * alpha * beta / lam
    u0 = gamma * v0 / beta - b13 * alpha * alpha / lam
    return np.array([[alpha, gamma, u0], [0.0, beta, v0], [0.0, 0.0, 1.0]])


def centring(image_size: tuple[int, int]) -> Array:
    """Pixels → coordinates centred on the image and scaled by its size: B's entries then
    have comparable sizes and the centred principal point is B13 = B23 = 0."""
    w, h = image_size
    s = 2.0 / (w + h)
    return np.array([[s, 0.0, -s * (w - 1) / 2], [0.0, s, -s * (h - 1) / 2], [0.0, 0.0, 1.0]])


def intrinsics(hs: list[Array], image_size: tuple[int, int], skew: bool) -> Start | None:
    """K from the homographies (object plane → pixels), in the least-assuming form the
    views determine: full (skew free; needs 3 views), zero skew (2), zero skew and the
    principal point at the image centre (1). ``None`` when even the last gives no camera."""
    n = centring(image_size)
    hn = [n @ hh for hh in hs]
    wanted = FORMS[0] if skew else FORMS[1]
    by_views = FORMS[0] if len(hs) >= 3 else FORMS[1] if len(hs) == 2 else FORMS[2]
    first = max(FORMS.index(wanted), FORMS.index(by_views))
    for form in FORMS[first:]:
        b = _centred(hn) if form == FORMS[2] else _homogeneous(hn, form)
        k = None if b is None else _k_from_b(b)
        if k is None:
            continue
        reason = "" if form == wanted else "views" if form == by_views else "rank"
        return Start(np.asarray(np.linalg.solve(n, k), np.float64), form, reason)
    return None


def centred_intrinsics(hs: list[Array], image_size: tuple[int, int]) -> Array | None:
    """K in Zhang's most assuming form (zero skew, the principal point at the image
    centre; ``FORMS[2]``) whatever the view count: two unknowns, so a start where the
    fuller forms, fitted to a strongly distorted lens's homographies, give nonsense (fx = 40
    for the true 305 on 5 views of a 120° EUCM lens; this form: 501). ``None``: no camera."""
    n = centring(image_size)
    b = _centred([n @ hh for hh in hs])
    k = None if b is None else _k_from_b(b)
    return None if k is None else np.asarray(np.linalg.solve(n, k), np.float64)


def pose(k: Array, h: Array) -> tuple[Array, Array]:
    """R (orthonormalized) and t of the view whose homography is ``h`` (Zhang, eq. 2),
    with the target in front of the camera (t_z > 0)."""
    m = np.linalg.solve(k, h)
    lam = 1.0 / np.linalg.norm(m[:, 0])
    if m[2, 2] * lam < 0:
        lam = -lam
    r1, r2, t = lam * m[:, 0], lam * m[:, 1], lam * m[:, 2]
    r = nearest_rotation(np.column_stack([r1, r2, np.cross(r1, r2)]))
    return r, t
