"""What ``lensdist calibrate`` says about a calibration: one line per image, the summary,
and the same facts as one JSON object. Plain functions of the detections and the
:class:`~lensdist.calib.calibrate.Calibration`, so the command stays orchestration."""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass, field
from typing import Any

import numpy as np
from numpy.typing import NDArray

from ._projection import INTRINSICS
from .calibrate import Calibration

#: Per-image statuses. "rejected": found, but the points are not a smooth image of the
#: target (``_planarity``: a pattern taken for another, points out of order).
DETECTED, NOT_FOUND, UNREADABLE, REJECTED = "detected", "not found", "unreadable", "rejected"


@dataclass(frozen=True, eq=False)
class ImageResult:
    """One input image: its ``status``, the detected ``points`` (None unless detected),
    its ``size`` (w, h; None when unreadable) and, when unreadable or rejected, the
    one-line ``error``."""

    path: str
    status: str
    points: NDArray[np.float64] | None = field(default=None, repr=False)
    size: tuple[int, int] | None = None
    error: str = ""


def _num(v: float) -> float | None:
    """JSON has no NaN or inf: null."""
    return float(v) if math.isfinite(v) else None


def views(images: Sequence[ImageResult]) -> list[int]:
    """Indices of the images that became views, in order."""
    return [i for i, r in enumerate(images) if r.status == DETECTED]


def image_lines(
    images: Sequence[ImageResult], what: str, cal: Calibration | None = None
) -> list[str]:
    """``left01.jpg: 54 points, RMS 0.194 px`` per image; the RMS once calibrated,
    outliers marked, skipped images saying why."""
    per_view = {i: v for v, i in enumerate(views(images))}
    outliers = set() if cal is None else set(cal.outlier_views)
    out = []
    for i, r in enumerate(images):
        if r.status == UNREADABLE:
            out.append(f"{r.path}: unreadable, skipped ({r.error})")
        elif r.status == NOT_FOUND:
            out.append(f"{r.path}: no {what} found, skipped")
        elif r.status == REJECTED:
            out.append(f"{r.path}: {what} found but rejected, skipped: {r.error}")
        else:
            assert r.points is not None
            line = f"{r.path}: {len(r.points)} points"
            if cal is not None:
                v = per_view[i]
                line += f", RMS {cal.per_view_rms[v]:.4f} px"
                if v in outliers:
                    line += " OUTLIER"
            out.append(line)
    return out


def _with_std(name: str, value: float, std: float, unit: str) -> str:
    if std == 0.0:
        return f"  {name:<6} {value:.8g}{unit} (fixed)"
    sigma = "?" if not math.isfinite(std) else f"{std:.2g}"
    return f"  {name:<6} {value:.8g} ± {sigma}{unit}"


def uncertainty_summary(cal: Calibration) -> tuple[float, float]:
    """The projection's 1σ (px) at the image centre and its largest at the corners."""
    cam = cal.camera
    w, h = cam.size
    corners = np.array([[-0.5, -0.5], [w - 0.5, -0.5], [-0.5, h - 0.5], [w - 0.5, h - 0.5]])
    centre = np.array([[(w - 1) / 2, (h - 1) / 2]])
    s = cal.projection_uncertainty(np.vstack([centre, corners]))
    return float(s[0]), float(np.max(s[1:]))


def summary_lines(
    cal: Calibration, images: Sequence[ImageResult], model: str, skew: bool
) -> list[str]:
    """The fit's RMS, every parameter with its 1σ, and the projection's uncertainty."""
    cam = cal.camera
    assert cam.model is not None
    n_points = sum(len(r) for r in cal.residuals)
    lines = [
        f"calibrated {model} from {len(cal.poses)} of {len(images)} images ({n_points} points, "
        f"{cam.width} × {cam.height} px): RMS {cal.rms_px:.6f} px, objective "
        f"{cal.objective:.6g} px², {cal.iterations} iterations"
        + ("" if cal.converged else " (not converged)"),
        "intrinsics (px, OpenCV's origin; ± 1σ):",
    ]
    values = {"fx": cam.fx, "fy": cam.fy, "skew": cam.skew, "cx": cam.cx, "cy": cam.cy}
    for n in INTRINSICS:
        if n == "skew" and not skew:
            continue
        lines.append(_with_std(n, values[n], cal.std[n], " px"))
    lines.append(f"distortion ({cam.model.registry_name}, {cam.model.direction}, normalized):")
    for n, v in zip(cam.model.param_names, cam.model.params, strict=True):
        lines.append(_with_std(n, float(v), cal.std[n], ""))
    lines.append(uncertainty_line(cal))
    return lines


def uncertainty_line(cal: Calibration) -> str:
    """``projection uncertainty (1σ): 0.00183 px at the centre, up to 21.2 px at the
    corners``: the report's line and the figure's title, the same figures."""
    mid, corner = uncertainty_summary(cal)
    # NaN: a corner has no undistorted position under the model (its fold or pole).
    at_corners = f"up to {corner:.3g} px" if math.isfinite(corner) else "undetermined"
    return f"projection uncertainty (1σ): {mid:.3g} px at the centre, {at_corners} at the corners"


def as_json(
    cal: Calibration,
    images: Sequence[ImageResult],
    *,
    target: dict[str, Any],
    model: str,
    skew: bool,
    fixed: Sequence[str],
    output: str | None,
    format: str | None,
    plot: str | None,
) -> dict[str, Any]:
    """Everything the text report says, as plain data (null for NaN)."""
    cam = cal.camera
    assert cam.model is not None
    idx = views(images)
    view_of = {i: v for v, i in enumerate(idx)}
    rows = []
    for i, r in enumerate(images):
        v = view_of.get(i)
        rows.append(
            {
                "path": r.path,
                "status": r.status,
                "points": None if r.points is None else len(r.points),
                "view": v,
                "rms_px": None if v is None else _num(cal.per_view_rms[v]),
                "outlier": v is not None and v in cal.outlier_views,
                "error": r.error or None,
            }
        )
    params = {"fx": cam.fx, "fy": cam.fy, "skew": cam.skew, "cx": cam.cx, "cy": cam.cy}
    params.update(zip(cam.model.param_names, cam.model.params.tolist(), strict=True))
    mid, corner = uncertainty_summary(cal)
    return {
        "images": rows,
        "target": target,
        "image_size": list(cam.size),
        "model": model,
        "family": cam.model.registry_name,
        "direction": cam.model.direction,
        "skew": skew,
        "fixed": list(fixed),
        "views": len(cal.poses),
        "points": sum(len(r) for r in cal.residuals),
        "rms_px": _num(cal.rms_px),
        "objective": _num(cal.objective),
        "iterations": cal.iterations,
        "converged": cal.converged,
        "params": {k: _num(v) for k, v in params.items()},
        "std": {k: _num(v) for k, v in cal.std.items()},
        "projection_uncertainty_px": {"centre": _num(mid), "corners_max": _num(corner)},
        "warnings": list(cal.warnings),
        "outliers": [images[idx[v]].path for v in cal.outlier_views],
        # Poses carry the target's length unit (mm); the camera file has none.
        "poses": [
            {
                "image": images[idx[v]].path,
                "rvec": p.rvec.tolist(),
                "tvec_mm": p.t.tolist(),
            }
            for v, p in enumerate(cal.poses)
        ],
        "output": output,
        "format": format,
        "plot": plot,
    }
