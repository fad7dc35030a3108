"""Planar-target calibration with any distortion model of the zoo (issue #12): Zhang's
closed-form start, then Levenberg–Marquardt over intrinsics, distortion and poses with
the poses eliminated by their Schur complement (docs/calibration.md)."""

from __future__ import annotations

import functools
import re
from collections.abc import Callable, Iterable, Mapping
from dataclasses import dataclass, field
from typing import Any, ParamSpec, TypeVar

import numpy as np
from numpy.typing import NDArray

from ..camera import Camera
from ..fitting.linear import one_blas_thread
from ..model.base import Model
from ..model.family import family_of
from ..model.registry import describe
from . import _domain, _families, _inputs, _lm, _planarity, _projection, _uncertainty, _zhang
from ._lm import Index, Mask
from ._projection import INTRINSICS, Family
from ._rotation import log_so3

Array = NDArray[np.float64]
_P = ParamSpec("_P")
_R = TypeVar("_R")

#: LM iterations (Jacobian evaluations) allowed; a calibration from Zhang's start needs
#: 5 to 20.
MAX_ITERATIONS = 200

#: A view is an outlier when its RMS is above this many times the median view's (a
#: correct view's RMS scatters by ~1/√(2N) ≈ 10 % around the median at N = 50 points, so
#: 3× is far outside that) and above OUTLIER_FLOOR_PX (below it nothing is wrong
#: with any view: a noiseless scene's RMS ratios are round-off).
OUTLIER_FACTOR = 3.0
OUTLIER_FLOOR_PX = 0.01
#: The rule needs a median of views that are not the one being judged.
OUTLIER_MIN_VIEWS = 3

#: An eigenvalue of the equilibrated reduced normal matrix below this fraction of the
#: largest means a direction the data do not determine (float64 resolves ~1e-16; a
#: well-posed calibration's smallest ratio is ~1e-6 to 1e-9).
UNDETERMINED = 1e-12

#: With several starts (``_families.wide_starts``), each runs this many LM steps before
#: the best goes on: the wrong starts' costs are then 2–40× the right one's.
START_STEPS = 8

#: A fit is implausibly bad when its RMS is above BAD_FIT_PX — what a view may miss its
#: own smooth image by before it is refused (``_planarity.MISFIT_PX``) — and above
#: BAD_FIT_FACTOR times the views' median leave-one-out misfit (``_planarity``: noise of
#: σ px adds ~2.4 σ to it, so a right fit's RMS is at most ~0.6× it plus the model's own
#: error). LM from a wrong start can stop there, "converged" (123 px RMS, fx = 43 for the
#: true 305, on 5 views of a 120° EUCM lens whose median misfit is 0.05 px); the fit is
#: then tried from Zhang's most assuming K (``_zhang.centred_intrinsics``) and a
#: 90°-field one, and flagged when still bad.
BAD_FIT_PX = _planarity.MISFIT_PX
BAD_FIT_FACTOR = 10.0

#: Radii sampled when fitting Brown's radial terms to an EUCM's profile (``_eucm_start``).
RADIAL_SAMPLES = 64

#: Zhang's system of views whose target planes are all parallel has rank 2 whatever the
#: count (Zhang, Sec. 3.3); its third singular value over its first
#: (``_zhang.plane_spread``) below this is flagged: 0.01 for four parallel views of a
#: k1 = −0.1 lens, 0.3–0.5 for views tilted 11°–40° in varied directions (OpenCV's
#: left*.jpg: 0.50).
PARALLEL_TOL = 0.05

#: Below this many points ``threads=None`` runs the core on one thread: its calls then
#: take 10–400 µs, the order of a thread pool's wake-up, and on a busy machine waiting
#: for free cores cost far more (a 20-view calibration: 2.4 s on all cores of a loaded
#: 2-core machine against 0.27 s on one).
ONE_THREAD_BELOW = 20_000

_SPEC = re.compile(r"([a-z]+)(\d+)")


def parse_model(spec: str) -> tuple[str, dict[str, int] | None]:
    """``"brown:k3p2"`` → ``("brown", {"k": 3, "p": 2})``: a registry name, then after a
    colon each layout group's letters and count. ``"brown"`` alone is OpenCV's five
    coefficients (``{"k": 3, "p": 2}``); any other name alone gives ``(name, None)`` and
    :func:`calibrate` takes the family's default layout (``"ma9"`` → ``("ma9", None)``)."""
    if not isinstance(spec, str) or not spec:
        raise ValueError(f"model spec: expected a string such as 'brown:k3p2', got {spec!r}")
    name, _, groups = spec.partition(":")
    _families.check_family(name)
    if not groups:
        alone = family_of(name, "calibrate").spec_layout
        return (name, None if alone is None else dict(alone))
    pos, layout = 0, {}
    for m in _SPEC.finditer(groups):
        if m.start() != pos:
            break
        if m[1] in layout:
            raise ValueError(f"model spec {spec!r}: group {m[1]!r} given twice")
        layout[m[1]] = int(m[2])
        pos = m.end()
    if pos != len(groups):
        raise ValueError(
            f"model spec {spec!r}: after ':' expected groups and counts such as 'k3p2', "
            f"could not read {groups[pos:]!r}"
        )
    return name, layout


@dataclass(frozen=True)
class Pose:
    """A view's pose: target point X → camera frame R X + t (OpenCV's rvec, tvec)."""

    R: Array
    t: Array

    @property
    def rvec(self) -> Array:
        """The rotation vector (axis × angle, rad) of ``R``: OpenCV's ``rvec``."""
        return log_so3(self.R)


@dataclass(frozen=True, eq=False)
class Calibration:
    """The result of :func:`calibrate`: the camera, every view's pose, the fit's residuals
    and statistics, and the parameters' covariance (docs/calibration.md)."""

    camera: Camera
    poses: tuple[Pose, ...]
    rms_px: float
    objective: float
    per_view_rms: Array
    residuals: tuple[Array, ...]
    warnings: tuple[str, ...]
    outlier_views: tuple[int, ...]
    iterations: int
    converged: bool
    param_names: tuple[str, ...]
    covariance: Array
    std: dict[str, float] = field(default_factory=dict)

    def projection_uncertainty(self, uv: Any) -> Array:
        """1σ uncertainty (pixels) of the undistorted position of the distorted pixels
        ``uv`` (..., 2): sqrt of the trace of its 2×2 covariance, propagated from
        ``covariance`` (intrinsics and distortion, the poses marginalized). Shape (...,)."""
        arr = np.asarray(uv, dtype=np.float64)
        if arr.ndim == 0 or arr.shape[-1] != 2:
            raise ValueError(f"uv: expected shape (..., 2), got {arr.shape}")
        cam = self.camera
        assert cam.model is not None
        k5 = np.array([cam.fx, cam.fy, cam.skew, cam.cx, cam.cy])
        out = _uncertainty.sigma(k5, cam.model, self.covariance, arr.reshape(-1, 2))
        return out.reshape(arr.shape[:-1])


def _same_layout(a: Mapping[str, int], b: Mapping[str, int]) -> bool:
    """Layouts equal once absent and zero-sized groups are the same thing."""
    return {g: n for g, n in a.items() if n} == {g: n for g, n in b.items() if n}


def _family(
    model: str, layout: Mapping[str, int] | None, init: Camera | None, direction: str | None = None
) -> tuple[Family, Array | None, list[str]]:
    """The family to calibrate, its parameters from ``init`` (``None``: the neutral start)
    and what to warn about."""
    if not isinstance(model, str):
        raise ValueError(f"model: expected a registry name or spec string, got {describe(model)}")
    name, spec_layout = parse_model(model) if ":" in model else (model, None)
    default = _families.check_family(name)
    if direction is not None and direction not in ("distortion", "correction"):
        raise ValueError(f"direction: expected 'distortion' or 'correction', got {direction!r}")
    asked, direction = direction, default if direction is None else direction
    if layout is not None and spec_layout is not None:
        raise ValueError(f"model {model!r} gives a layout and so does layout={dict(layout)}")
    given = layout if layout is not None else spec_layout
    lay = dict(given) if given is not None else _families.default_layout(name)
    theta0, warnings = None, []
    m = None if init is None else init.model
    if m is not None and m.registry_name == name:
        if m.center is not None:
            raise ValueError(
                "init: its model has a centre of distortion; calibration models distortion "
                "about the principal point"
            )
        if given is not None and not _same_layout(m.layout(), lay):
            raise ValueError(
                f"init: its {name} model has layout {m.layout()}, but the calibration asks "
                f"for {lay}"
            )
        if asked is not None and m.direction != asked:
            raise ValueError(
                f"init: its {name} model is a {m.direction} model, but direction="
                f"{direction!r} was asked for"
            )
        lay, direction, theta0 = m.layout(), m.direction, m.params.copy()
    elif m is not None:
        warnings.append(
            f"init: its model is {m.registry_name}, not {name}: only its intrinsics were used, "
            "the distortion starts at the neutral start"
        )
    fam = Family(name, lay, direction)
    try:
        fam.model(_families.start(name, lay))
    except ValueError as e:
        raise ValueError(f"model {model!r}, layout {lay}: {e}") from None
    return fam, theta0, warnings


def _fixed(fix: Iterable[str], names: tuple[str, ...], gauge: tuple[int, ...], skew: bool) -> Mask:
    """The boolean mask of free parameters."""
    if isinstance(fix, str):
        fix = (fix,)
    free = np.ones(len(names), bool)
    for f in fix:
        if f not in names:
            raise ValueError(f"fix: unknown parameter {f!r}; the parameters are {list(names)}")
        free[names.index(f)] = False
    for i in gauge:
        free[len(INTRINSICS) + i] = False
    if not skew:
        free[INTRINSICS.index("skew")] = False
    return free


def _zhang_start(
    objs: list[Array], imgs: list[Array], size: tuple[int, int], skew: bool
) -> tuple[Array, list[Array], list[str], tuple[str, ...]]:
    """K from Zhang's closed form, the homographies, the warnings it raises and what it
    had to assume, as the parameters LM must keep fixed (too few views to determine them)."""
    hs = _zhang.homographies([o[:, :2] for o in objs], imgs)
    start = _zhang.intrinsics(hs, size, skew)
    if start is None:
        raise ValueError(
            f"Zhang's closed form: the {len(hs)} views determine no camera (their target "
            "planes are all parallel to each other or to the image: rank-deficient); add "
            "views at other tilts, or give init="
        )
    warnings: list[str] = []
    v = len(hs)
    # The assumptions a view count forces stay fixed in LM too: one planar view cannot
    # separate the principal point from the pose, two cannot determine the skew.
    keep: tuple[str, ...] = ()
    if v == 1:
        keep = ("skew", "cx", "cy")
        warnings.append(
            "1 view: the start and the calibration assume zero skew and the principal "
            "point at the image centre"
        )
    elif v == 2:
        keep = ("skew",)
        warnings.append(
            "2 views: the start and the calibration assume zero skew"
            + (
                "; the start also put the principal point at the image centre (the "
                "zero-skew system gave no camera)"
                if start.form == _zhang.FORMS[2]
                else ""
            )
        )
    elif start.reason == "rank":
        warnings.append(
            f"Zhang's system gave no camera in a fuller form (rank-deficient, or too "
            f"noisy): the start assumed {start.form}"
        )
    spread = _zhang.plane_spread([_zhang.centring(size) @ h for h in hs])
    if v >= 3 and spread < PARALLEL_TOL:
        warnings.append(
            f"the {v} views' target planes are (nearly) parallel (Zhang's system: third "
            f"singular value {spread:.1e} of the first, rank-deficient): the focal length "
            "and principal point are weakly determined; add views tilted other ways"
        )
    return start.K, hs, warnings, keep


def _init_poses(
    k: Array,
    m: Any,
    objs: list[Array],
    imgs: list[Array],
) -> tuple[Array, Array]:
    """Every view's pose from the homography between the target and the undistorted,
    normalized image points of the starting camera."""
    fx, fy, s, cx, cy = k[0, 0], k[1, 1], k[0, 1], k[0, 2], k[1, 2]
    srcs, dsts = [], []
    for v, (o, i) in enumerate(zip(objs, imgs, strict=True)):
        yd = (i[:, 1] - cy) / fy
        xd = np.column_stack([(i[:, 0] - cx - s * yd) / fx, yd])
        x = xd if m is None else m.undistort(xd)
        ok = np.all(np.isfinite(x), axis=1)
        if ok.sum() < _inputs.MIN_POINTS:
            raise ValueError(
                f"view {v}: only {int(ok.sum())} of its points have an undistorted position "
                "under the starting camera; a pose needs 4"
            )
        srcs.append(o[ok, :2])
        dsts.append(x[ok])
    poses = [_zhang.pose(np.eye(3), h) for h in _zhang.homographies(srcs, dsts)]
    return np.array([r for r, _ in poses]), np.array([t for _, t in poses])


class _Problem:
    """The observations in flat arrays, and the residual and Jacobian callbacks of LM."""

    def __init__(self, fam: Family, objs: list[Array], imgs: list[Array], threads: int | None):
        self.fam = fam
        self.obj = np.concatenate(objs)
        self.obs = np.concatenate(imgs)
        counts = np.array([len(o) for o in objs])
        self.starts: Index = np.concatenate([[0], np.cumsum(counts)[:-1]]).astype(np.intp)
        self.view_of: Index = np.repeat(np.arange(len(objs)), counts).astype(np.intp)
        ends = np.cumsum(counts)
        self.bounds = [(int(lo), int(hi)) for lo, hi in zip(ends - counts, ends, strict=True)]
        self.threads = threads
        #: Why the last evaluated parameters were refused (a pole or fold), for messages.
        self.refused = ""

    def evaluate(self, st: _lm.State) -> tuple[Array, object]:
        self.refused = ""
        try:
            m = self.fam.model(st.a[len(INTRINSICS) :])
        except ValueError:
            return np.full_like(self.obs, np.nan), None  # parameters the model refuses
        uv, xc, x, xd = _projection.project(
            st.a[: len(INTRINSICS)], m, st.rs, st.ts, self.obj, self.bounds, self.threads
        )
        # A point behind the camera has no projection.
        uv[xc[:, 2] <= 0] = np.nan
        if m.direction == "distortion":
            # A pole or fold among the observed radii: the parameters are refused as a
            # point behind the camera is (a correction family's exact inverse is NaN
            # outside its invertible domain already).
            why = _domain.violation(m, x[xc[:, 2] > 0], self.threads)
            if why:
                self.refused = why
                return np.full_like(self.obs, np.nan), None
        return uv - self.obs, (m, xc, x, xd)

    def jacobian(self, st: _lm.State, cache: object) -> Array:
        assert isinstance(cache, tuple)
        m: Model = cache[0]
        xc: Array = cache[1]
        x: Array = cache[2]
        xd: Array = cache[3]
        return _projection.jacobians(
            st.a[: len(INTRINSICS)], m, st.ts, xc, x, xd, self.view_of, self.threads
        )


def _reduced_jacobian(j: Array, free: Mask, bounds: list[tuple[int, int]]) -> Array:
    """The Jacobian of the free camera parameters with each view's pose projected out:
    per view, J_a − Q Qᵀ J_a with Q an orthonormal basis of its pose columns (QR).
    (J_aᵀ J_a reduced this way is the Schur complement U − W V⁻¹ Wᵀ, without forming
    it: the normal equations square the condition number, and on a rational model's
    near-cancelling numerator and denominator that cancellation ate every digit — an
    "equilibrated" eigenvalue of −0.33 measured, and every std NaN.) (2M, n_free)."""
    ja = j[np.flatnonzero(free)]
    jp = j[-6:]
    out = np.empty((ja.shape[1] * 2, len(ja)))
    for lo, hi in bounds:
        a = ja[:, lo:hi].reshape(len(ja), -1).T
        q = np.linalg.qr(jp[:, lo:hi].reshape(6, -1).T)[0]
        out[2 * lo : 2 * hi] = a - q @ (q.T @ a)
    return out


def _covariance(
    jr: Array | None, free: Mask, names: tuple[str, ...], dof: int, cost: float
) -> tuple[Array, list[str]]:
    """σ² S⁻¹ over the free parameters (S = J_rᵀ J_r, ``jr`` the reduced Jacobian: the
    poses marginalized), embedded in zeros for the fixed ones, from the SVD of the
    column-equilibrated ``jr``; and warnings for directions the data do not determine and
    for parameters whose variance is not finite."""
    cov = np.zeros((len(names), len(names)))
    if not free.any() or jr is None:
        return cov, []  # everything held: only the poses were fitted
    free_names = [n for n, f in zip(names, free, strict=True) if f]
    if not np.all(np.isfinite(jr)):
        cov[np.ix_(free, free)] = np.nan
        return cov, [
            "the covariance is not determined (the Jacobian at the solution is not finite): "
            "no std for " + ", ".join(free_names)
        ]
    d = np.linalg.norm(jr, axis=0)
    d = np.where(d > 0, d, 1.0)
    try:
        _, sv, vt = np.linalg.svd(jr / d, full_matrices=False)
    except np.linalg.LinAlgError as e:
        cov[np.ix_(free, free)] = np.nan
        return cov, [f"the covariance is not determined ({e}): no std for " + ", ".join(free_names)]
    w = sv * sv  # the eigenvalues of the equilibrated S, largest first
    warnings = []
    if w[-1] < UNDETERMINED * w[0]:
        v = vt[-1]
        involved = [free_names[i] for i in np.argsort(-np.abs(v)) if abs(v[i]) > 0.3]
        warnings.append(
            "the data do not determine a combination of "
            + ", ".join(involved)
            + f" (eigenvalue ratio {w[-1] / w[0]:.1e}); fix one of them, or add views"
        )
    sigma2 = 2.0 * cost / dof if dof > 0 else np.nan
    with np.errstate(divide="ignore", invalid="ignore"):
        inv = (vt.T / np.where(w > 0, w, 0.0)) @ vt
    cov_free = sigma2 * inv / np.outer(d, d)
    cov[np.ix_(free, free)] = (cov_free + cov_free.T) / 2  # exactly symmetric
    bad = [n for n, v in zip(free_names, np.diag(cov_free), strict=True) if not np.isfinite(v)]
    if bad:
        warnings.append(
            "the covariance is not finite for " + ", ".join(bad) + ": their std is not "
            "determined ("
            + ("no residual degrees of freedom" if dof <= 0 else "a direction with no information")
            + ")"
        )
    return cov, warnings


def _on_one_blas_thread(f: Callable[_P, _R]) -> Callable[_P, _R]:
    """``f`` with BLAS on one thread: the matrices are small (≤ 10⁴ × 30), and on a busy
    2-core machine OpenBLAS's threads made one 1404 × 9 SVD take 13 ms instead of 0.9 ms."""

    @functools.wraps(f)
    def wrapped(*args: _P.args, **kwargs: _P.kwargs) -> _R:
        with one_blas_thread():
            return f(*args, **kwargs)

    return wrapped


@_on_one_blas_thread
def calibrate(
    object_points: Any,
    image_points: Any,
    image_size: tuple[int, int],
    model: str = "brown",
    layout: Mapping[str, int] | None = None,
    fix: Iterable[str] = (),
    skew: bool = True,
    init: Camera | None = None,
    *,
    direction: str | None = None,
    threads: int | None = None,
) -> Calibration:
    """Calibrate a camera from views of a planar target.

    ``object_points``: the target's points (N, 3) with Z = 0, or (N, 2), one array per view
    or one for all; ``image_points``: (N, 2) pixels per view (OpenCV's origin: pixel
    centres at integers); ``image_size`` (width, height). ``model``: a registry name
    (``ld.models()``) with an optional ``layout``, or a spec string such as
    ``"brown:k3p2"`` (:func:`parse_model`). ``fix``: parameters held at their start
    (``"fx"``, ``"fy"``, ``"skew"``, ``"cx"``, ``"cy"`` or the model's ``param_names``);
    ``skew=False`` holds the skew at 0; ``init``: an ``ld.Camera`` whose intrinsics and
    distortion start LM instead of Zhang's closed form; ``direction``: ``"distortion"`` or
    ``"correction"`` (default: the family's, ``ld.registry()``) — e.g. the FOV camera of a
    fisheye is ``model="fov", direction="correction"``. See docs/calibration.md.
    """
    size = _inputs.image_size(image_size)
    objs, imgs = _inputs.views(object_points, image_points)
    for v, why in _planarity.Checker().problems(objs, imgs):
        raise ValueError(f"view {v}: {why}; fix or remove this view")
    outside = _inputs.outside_image(imgs, size)
    if init is not None and not isinstance(init, Camera):
        raise ValueError(f"init: expected an ld.Camera, got {type(init).__name__}")
    if init is not None and init.units != "normalized":
        init = init.with_units("normalized")
    fam, theta0, warnings = _family(model, layout, init, direction)
    warnings += outside
    theta_start = _families.start(fam.name, fam.layout)
    names = INTRINSICS + fam.model(theta_start).param_names
    free = _fixed(fix, names, _families.gauge(fam.name, fam.layout), skew)
    if init is None:
        k, hs, w, keep = _zhang_start(objs, imgs, size, skew)
        warnings += w
        for n in keep:
            free[names.index(n)] = False
        theta = theta_start
    else:
        k = init.K
        theta = theta_start if theta0 is None else theta0
    if not skew:
        k = k.copy()
        k[0, 1] = 0.0
    a0 = np.concatenate([[k[0, 0], k[1, 1], k[0, 1], k[0, 2], k[1, 2]], theta])
    m_points = sum(len(o) for o in objs)
    n_free = int(free.sum()) + 6 * len(objs)
    if 2 * m_points < n_free:
        raise ValueError(
            f"calibrate: {m_points} points give {2 * m_points} equations for {n_free} "
            f"unknowns ({int(free.sum())} camera parameters and 6 per view)"
        )
    if threads is None and m_points < ONE_THREAD_BELOW:
        threads = 1
    prob = _Problem(fam, objs, imgs, threads)
    if init is None:
        poses = [_zhang.pose(k, h) for h in hs]
        rs, ts = np.array([p[0] for p in poses]), np.array([p[1] for p in poses])
    else:
        rs, ts = _init_poses(k, fam.model(theta), objs, imgs)
    starts = [_lm.State(a0, rs, ts)]
    if init is None:
        held = ~free[len(INTRINSICS) :]
        for t in _families.wide_starts(fam.name, fam.layout):
            t[held] = theta[held]  # a held parameter stays at its start
            try:
                r2, t2 = _init_poses(k, fam.model(t), objs, imgs)
            except ValueError:
                continue  # the start has no undistorted position for a view's points
            starts.append(_lm.State(np.concatenate([a0[: len(INTRINSICS)], t]), r2, t2))
        rational = fam.layout.get("d", 0) and fam.layout.get("k", 0)
        if rational and family_of(fam.name, "calibrate").rational_eucm_start:
            eucm = _eucm_start(objs, imgs, size, skew, free, fam, theta)
            if eucm is not None:
                starts.append(eucm)
    converge_all = _families.converge_all(fam.name)
    res, rivals = _best_start(prob, starts, free, converge_all)
    if not np.isfinite(res.cost):
        raise ValueError(_no_start_message(prob, starts[0], init is not None))
    scale = _misfit_scale(objs, imgs)
    bad_rms = max(BAD_FIT_PX, BAD_FIT_FACTOR * scale)
    if init is None and np.sqrt(2 * res.cost / m_points) > bad_rms:
        more = _fallback_starts(objs, imgs, size, fam, free, starts)
        if more:
            again, others = _best_start(prob, more, free, converge_all)
            if again.cost < res.cost:
                res, rivals = again, others
    if not res.converged:
        warnings.append(f"Levenberg–Marquardt: {res.reason}")
    st = res.state
    # The covariance from the Jacobian at the solution itself (one more evaluation).
    e, cache = prob.evaluate(st)
    resid = -e
    sq = np.sum(resid * resid, axis=1)
    objective = float(np.sum(sq))
    per_view = np.sqrt(np.add.reduceat(sq, prob.starts) / np.diff([*prob.starts, m_points]))
    rms = float(np.sqrt(objective / m_points))
    # Not converged either, whatever LM's own tests said: a fit far above what its points
    # allow (a local minimum, or a model that cannot fit the lens). (A fit at its model's
    # fold or pole is a minimum on the domain's edge: converged, and warned of below.)
    converged = res.converged and rms <= bad_rms
    if rms > bad_rms:
        warnings.append(
            f"the fit's RMS ({rms:.3g} px) is far above what the views' points allow (each "
            f"is {scale:.3g} px, median RMS, from the smooth image of "
            "its neighbours): LM stopped in a local minimum, or the model cannot fit the "
            "lens; give init= or try another model"
        )
    if cache is not None and fam.direction == "distortion":
        assert isinstance(cache, tuple)
        edge = _domain.at_edge(cache[0], cache[2])
        if edge:
            warnings.append(edge)
    jr = None if cache is None else _reduced_jacobian(prob.jacobian(st, cache), free, prob.bounds)
    cov, w = _covariance(jr, free, names, 2 * m_points - n_free, res.cost)
    warnings += w
    warnings += _rival_minimum(res, rivals, free, names, cov, 2 * m_points - n_free)
    outliers = _outliers(per_view)
    if outliers:
        warnings.append(
            f"views {list(outliers)} have an RMS above {OUTLIER_FACTOR:g}× the median view's "
            f"({float(np.median(per_view)):.3g} px): "
            + ", ".join(f"{per_view[v]:.3g} px" for v in outliers)
        )
    a = st.a
    camera = Camera(
        size=size,
        fx=float(a[0]),
        fy=float(a[1]),
        cx=float(a[3]),
        cy=float(a[4]),
        skew=float(a[2]),
        model=fam.model(a[len(INTRINSICS) :]),
    )
    split = np.split(resid, prob.starts[1:])
    return Calibration(
        camera=camera,
        poses=tuple(Pose(r.copy(), t.copy()) for r, t in zip(st.rs, st.ts, strict=True)),
        rms_px=rms,
        objective=objective,
        per_view_rms=per_view,
        residuals=tuple(split),
        warnings=tuple(warnings),
        outlier_views=outliers,
        iterations=res.iterations,
        converged=converged,
        param_names=names,
        covariance=cov,
        std={n: float(np.sqrt(cov[i, i])) for i, n in enumerate(names)},
    )


def _eucm_start(
    objs: list[Array],
    imgs: list[Array],
    size: tuple[int, int],
    skew: bool,
    free: Mask,
    fam: Family,
    theta: Array,
) -> _lm.State | None:
    """A start for Brown with a denominator on a wide-angle lens: K and the poses of an
    EUCM calibration (two parameters that cannot fold for α ∈ [0, 1], β > 0, from α = 1/2:
    it converges in ~8 steps on a 120° lens), and the radial terms fitted to the EUCM's
    radial profile g(s) = x_d / x over the observed radii: k·s − g(s) d·s = g(s) − 1, linear
    least squares (N(s) = g(s) D(s)). From the identity and Zhang's K, LM bends the
    numerator into a fold at the outermost points and stops there (RMS 1.6–4.7 px against
    OpenCV's 0.20 on 12 views of a 120° lens). ``None`` when the EUCM fit fails or the
    fitted terms have a pole or fold among the observed radii."""
    fix = [n for n, f in zip(INTRINSICS, free[: len(INTRINSICS)], strict=True) if not f]
    try:
        pre = calibrate(objs, imgs, size, model="eucm", fix=fix, skew=skew)
    except ValueError:
        return None
    cam = pre.camera
    assert cam.model is not None
    rs = np.array([p.R for p in pre.poses])
    ts = np.array([p.t for p in pre.poses])
    # The ideal normalized points under the EUCM's poses: the radii to fit over, and where
    # the fitted terms may have no pole or fold.
    xc = [o @ r.T + t for o, r, t in zip(objs, rs, ts, strict=True)]
    x = np.concatenate([c[:, :2] / c[:, 2:] for c in xc])
    r_max = float(np.hypot(x[:, 0], x[:, 1]).max())
    s = np.linspace(0.0, r_max, RADIAL_SAMPLES)[1:] ** 2
    g = cam.model.distort(np.column_stack([np.sqrt(s), np.zeros_like(s)]))[:, 0] / np.sqrt(s)
    nk, nd = fam.layout["k"], fam.layout["d"]
    a = np.column_stack([s ** (i + 1) for i in range(nk)] + [-g * s ** (i + 1) for i in range(nd)])
    t = theta.copy()
    held_t = ~free[len(INTRINSICS) :]
    sol = np.linalg.lstsq(a / s[:, None], (g - 1) / s, rcond=None)[0]
    t[: nk + nd] = sol
    t[held_t] = theta[held_t]
    m = fam.model(t)
    if _domain.violation(m, x):
        return None
    a5 = np.array([cam.fx, cam.fy, cam.skew, cam.cx, cam.cy])
    return _lm.State(np.concatenate([a5, t]), rs, ts)


def _misfit_scale(objs: list[Array], imgs: list[Array]) -> float:
    """The views' median leave-one-out misfit (px, ``_planarity``): how far each point is
    from the smooth image of its neighbours, the scale a right fit's residuals stay near."""
    checker = _planarity.Checker()
    return float(
        np.median([checker.misfit(o[:, :2], i)[0] for o, i in zip(objs, imgs, strict=True)])
    )


def _fallback_starts(
    objs: list[Array],
    imgs: list[Array],
    size: tuple[int, int],
    fam: Family,
    free: Mask,
    starts: list[_lm.State],
) -> list[_lm.State]:
    """Starts for a fit that ended implausibly bad (``BAD_FIT_FACTOR``): each distortion
    start of ``starts`` with the pinhole of Zhang's most assuming form and with a
    90°-field one (f = half the image's larger side), both centred; the poses from each
    (``_init_poses``). Held intrinsics keep their value."""
    hs = _zhang.homographies([o[:, :2] for o in objs], imgs)
    w, h = size
    f = max(w, h) / 2
    wide = np.array([[f, 0.0, (w - 1) / 2], [0.0, f, (h - 1) / 2], [0.0, 0.0, 1.0]])
    ks = [_zhang.centred_intrinsics(hs, size), wide]
    held = ~free[: len(INTRINSICS)]
    out = []
    for k in ks:
        if k is None:
            continue
        k5 = np.array([k[0, 0], k[1, 1], 0.0, k[0, 2], k[1, 2]])
        for st in starts:
            a = st.a.copy()
            a[: len(INTRINSICS)] = np.where(held, st.a[: len(INTRINSICS)], k5)
            kk = np.array([[a[0], a[2], a[3]], [0.0, a[1], a[4]], [0.0, 0.0, 1.0]])
            try:
                rs, ts = _init_poses(kk, fam.model(a[len(INTRINSICS) :]), objs, imgs)
            except ValueError:
                continue  # no pose for a view under this start
            out.append(_lm.State(a, rs, ts))
    return out


#: Another start's converged minimum is as good as the solution when its objective is
#: within this many noise variances (σ² = objective / dof) of it — a likelihood-ratio
#: test at ~3σ for one degree of freedom — and it is a different camera when a free
#: parameter is more than RIVAL_Z of its std away. Measured on wide_scene's views of the
#: ξ = −0.2, α = 0.59 double sphere with 0.15 px noise (7 and 12 views, seeds 0–9): on
#: 4 of 20 the valley's two minima (ξ = −0.2 and 0.52–0.62, fx 250 and 476–506) came
#: 0.65–2.3 σ² apart, 20–50 σ apart in α; on the others both starts met.
RIVAL_CHI2 = 9.0
RIVAL_Z = 3.5


def _rival_minimum(
    res: _lm.Result,
    rivals: list[_lm.Result],
    free: Mask,
    names: tuple[str, ...],
    cov: Array,
    dof: int,
) -> list[str]:
    """A warning when another start converged to a different camera that the data cannot
    tell from the solution (``RIVAL_CHI2``): the std then describe one of two minima."""
    if dof <= 0 or not free.any():
        return []
    sigma2 = 2.0 * res.cost / dof
    sd = np.sqrt(np.diag(cov))
    idx = np.flatnonzero(free)
    for r in rivals:
        if not (r.converged and np.isfinite(r.cost)):
            continue
        chi2 = 2.0 * (r.cost - res.cost) / sigma2 if sigma2 > 0 else np.inf
        with np.errstate(divide="ignore", invalid="ignore"):
            z = np.abs(r.state.a[idx] - res.state.a[idx]) / sd[idx]
        if chi2 < RIVAL_CHI2 and np.nanmax(z) > RIVAL_Z:
            other = ", ".join(f"{names[i]} = {r.state.a[i]:.4g}" for i in idx)
            return [
                f"another start converged to a different camera that fits as well "
                f"(objective {2 * r.cost:.4g} px² against {2 * res.cost:.4g}, "
                f"{chi2:.2g} noise variances apart): {other}; the data do not choose "
                "between the two and the std describe only this one — add views whose "
                "points reach further out, or fix a parameter"
            ]
    return []


def _best_start(
    prob: _Problem, starts: list[_lm.State], free: Mask, converge_all: bool = False
) -> tuple[_lm.Result, list[_lm.Result]]:
    """LM from the best of ``starts``: each runs START_STEPS Jacobians, the lowest cost goes
    on to convergence (its iterations counted with the ones before); with ``converge_all``
    (``_families.converge_all``) each runs to convergence and the lowest final cost wins,
    the others' results returned too (else that list is empty). One start: plain LM."""
    run = lambda st, n: _lm.solve(  # noqa: E731
        prob.evaluate, prob.jacobian, st, free, prob.starts, n
    )
    if len(starts) == 1:
        return run(starts[0], MAX_ITERATIONS), []
    if converge_all:
        done = [run(st, MAX_ITERATIONS) for st in starts]
        # The first start wins ties: the neutral one.
        best = min(range(len(done)), key=lambda i: (done[i].cost, i))
        return done[best], done[:best] + done[best + 1 :]
    tried = [run(st, START_STEPS) for st in starts]
    # The first start wins ties: the neutral one, whose results the docs quote.
    best = min(range(len(tried)), key=lambda i: (tried[i].cost, i))
    first = tried[best]
    if first.converged or not np.isfinite(first.cost):
        return first, []
    rest = run(first.state, MAX_ITERATIONS - first.iterations)
    return _lm.Result(
        rest.state,
        rest.cost,
        first.iterations + rest.iterations,
        rest.converged,
        rest.reason,
        rest.normal,
        rest.residuals,
    ), []


def _no_start_message(prob: _Problem, st: _lm.State, given: bool) -> str:
    """Why LM could not start, naming the views whose points have no projection."""
    e, _ = prob.evaluate(st)
    if prob.refused:
        return f"calibrate: the starting distortion is refused: {prob.refused}"
    bad = np.flatnonzero(~np.all(np.isfinite(e), axis=1))
    views = sorted({int(v) for v in prob.view_of[bad]})
    start = "init=" if given else "Zhang's start"
    shown = ", ".join(map(str, views[:8])) + (", …" if len(views) > 8 else "")
    return (
        f"calibrate: under {start}, {len(bad)} points of views [{shown}] have no projection "
        "(behind the camera or outside the model's domain); check those views' points "
        "against their target points"
    )


def _outliers(per_view: Array) -> tuple[int, ...]:
    if len(per_view) < OUTLIER_MIN_VIEWS:
        return ()
    med = float(np.median(per_view))
    bad = (per_view > OUTLIER_FACTOR * med) & (per_view > OUTLIER_FLOOR_PX)
    return tuple(int(v) for v in np.flatnonzero(bad))
