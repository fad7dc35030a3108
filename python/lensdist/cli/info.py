"""``lensdist info FILE``: what a camera file holds, and how much its lens distorts."""

from __future__ import annotations

import argparse
import json
import math
from typing import Any

import numpy as np

from ..camera import Camera
from ._common import add_image_size_arg
from ._lensfun import add_lensfun_args, read_cli_cameras


def add_parser(sub: Any) -> None:
    p = sub.add_parser(
        "info",
        help="what a camera file holds: format, model, units, parameters, distortion in pixels",
        description="Read a camera file (any readable format; FILE#NAME for one camera of "
        "several) and print, per camera, the format, model, direction, units, parameters, "
        "the distortion in pixels at the edge midpoints and corners of the image, and the "
        "model's invertible domain against the frame.",
    )
    p.add_argument(
        "file",
        metavar="FILE[#NAME]",
        help="a camera file; for a Lensfun database, DB#LENS (the lens's Lensfun name) "
        "with --focal, --image-size and --crop gives the camera Lensfun corrects that "
        "image with",
    )
    p.add_argument("--format", metavar="FORMAT", help="the file's format (default: detected)")
    p.add_argument("--json", action="store_true", help="print JSON")
    add_image_size_arg(p)
    add_lensfun_args(p)


def describe(cam: Camera) -> dict[str, Any]:
    """The facts ``info`` prints about one camera, as plain data."""
    m = cam.model
    d: dict[str, Any] = {
        "name": cam.name,
        "convention": cam.convention,
        "size": list(cam.size),
        "fx": cam.fx,
        "fy": cam.fy,
        "cx": cam.cx,
        "cy": cam.cy,
        "skew": cam.skew,
        "pixel_pitch_mm": None if cam.pixel_pitch_mm is None else list(cam.pixel_pitch_mm),
        "units": cam.units,
        "unit_px": cam.unit_px,
        "model": None,
    }
    if m is not None:
        d["model"] = {
            "family": m.registry_name,
            "direction": m.direction,
            "params": dict(zip(m.param_names, m.params.tolist(), strict=True)),
            "center": None if m.center is None else list(m.center),
        }
    marks = cam.landmarks()
    pts = np.array(list(marks.values()))
    ideal = np.asarray(cam.undistort_pixels(pts))
    shift = np.hypot(*(ideal - pts).T)
    d["distortion_px"] = {
        k: (float(v) if math.isfinite(v) else None) for k, v in zip(marks, shift, strict=True)
    }
    d["domain"] = _domain(cam, pts, ideal)
    return d


def _domain(cam: Camera, corners_px: np.ndarray, ideal_px: np.ndarray) -> dict[str, Any]:
    """The model's invertible radius against the frame, both in the model's units on the
    side of the model's input (ideal points for a distortion model, distorted ones for a
    correction model)."""
    m = cam.model
    if m is None:
        return {"invertible_radius": None, "frame_radius": None, "covers_frame": True}
    side = ideal_px if m.direction == "distortion" else corners_px
    xy = np.asarray(cam.to_model(side))
    if m.center is not None:
        xy = xy - np.asarray(m.center)
    r = np.hypot(*xy.T)
    radius = m.invertible_radius
    finite = bool(np.isfinite(r).all())
    frame_r = float(r.max()) if finite else None
    return {
        "invertible_radius": radius if math.isfinite(radius) else None,
        "frame_radius": frame_r,
        "covers_frame": finite
        and (not math.isfinite(radius) or (frame_r is not None and frame_r <= radius)),
    }


def _num(v: float | None) -> str:
    return "—" if v is None else f"{v:.6g}"


def _text(fmt: str, d: dict[str, Any]) -> list[str]:
    lines = [f"camera {d['name']!r} ({fmt}, {d['convention']})"]
    w, h = d["size"]
    lines.append(
        f"  image {w} × {h} px; fx {d['fx']:.10g}, fy {d['fy']:.10g}, cx {d['cx']:.10g}, "
        f"cy {d['cy']:.10g}, skew {d['skew']:.6g} (px, OpenCV origin)"
    )
    if d["pixel_pitch_mm"] is not None:
        px, py = d["pixel_pitch_mm"]
        lines.append(f"  pixel pitch {px:.6g} × {py:.6g} mm")
    m = d["model"]
    if m is None:
        lines.append("  model: pinhole (no distortion)")
        return lines
    units = d["units"] + (f" (1 unit = {d['unit_px']:.6g} px)" if d["unit_px"] else "")
    lines.append(f"  model: {m['family']}, {m['direction']}, in {units} coordinates")
    params = ", ".join(f"{k} {v:.10g}" for k, v in m["params"].items())
    lines.append(f"  parameters: {params or 'none'}")
    dist = ", ".join(f"{k} {_num(v)}" for k, v in d["distortion_px"].items())
    lines.append(f"  distortion (px): {dist}")
    dom = d["domain"]
    if dom["frame_radius"] is None:
        lines.append(
            "  invertible domain: the frame reaches past it (some border pixels have no ideal "
            "position)"
        )
    else:
        verdict = "covers the frame" if dom["covers_frame"] else "ends inside the frame"
        lines.append(
            "  invertible domain: radius "
            f"{_num(dom['invertible_radius']) if dom['invertible_radius'] else 'inf (no fold)'}"
            " vs the frame's "
            f"{dom['frame_radius']:.6g} (model units): {verdict}"
        )
    return lines


def run(a: argparse.Namespace) -> int:
    spec, fmt, cams = read_cli_cameras(a.file, a.format, a)
    described = [describe(c) for c in cams.values()]
    if a.json:
        print(json.dumps({"file": spec, "format": fmt, "cameras": described}, indent=2))
        return 0
    print(f"{spec}: {fmt}, {len(cams)} camera{'s' if len(cams) != 1 else ''}")
    for d in described:
        print("\n".join(_text(fmt, d)))
    return 0
