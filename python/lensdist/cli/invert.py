"""``lensdist invert``: the inverse of a radial (+ decentering) Brown model, as the
Drap–Lefèvre series and as the frame-optimal fit, side by side with their residuals."""

from __future__ import annotations

import argparse
import json
import math
import sys
from typing import Any

from .._plotting import check_plot
from ..camera import Camera
from ..fitting.inverse import InverseReport, fit_inverse, inverse_report, series_inverse
from ..fitting.series import series_convergence_radius
from ..frame import Frame
from ..model.brown import Brown
from ..studies.drap_plots import plot_inverse_residuals
from ._common import add_camera_arg, read_camera

#: What the frame's units mean for the coefficients and which direction is the default:
#: models in mm come from photogrammetry tools (PhotoModeler, Australis), which correct
#: measured points; models in focal-normalized units come from OpenCV-style tools, which
#: distort ideal ones.
DEFAULT_DIRECTION = {"mm": "correction", "px": "distortion"}

METHODS = ("series", "fit", "both")


class InvertError(ValueError):
    pass


def add_parser(sub: Any) -> None:
    p = sub.add_parser(
        "invert",
        help="inverse coefficients of a radial Brown model: series and frame-optimal fit",
        description="Invert r' = r (1 + k1 r² + k2 r⁴ + …) [+ decentering] in the same Brown "
        "form: the exact series of Drap & Lefèvre (2016), the least-squares or minimax fit over "
        "the frame, or both, each with its round-trip residual over the full frame in pixels, "
        "the series' radius of convergence and the frame's corner radius.",
    )
    p.add_argument("--k", nargs="+", type=float, metavar="K", help="k1 k2 ... (or --camera)")
    p.add_argument("--p", nargs=2, type=float, metavar="P", help="decentering p1 p2 (fit only)")
    p.add_argument(
        "--units",
        choices=("mm", "px"),
        default="mm",
        help="mm: --k in mm and --frame, --center, --pixel-size in mm; px: --frame and --center "
        "in pixels with --focal in pixels, and --k in focal-normalized units (default mm)",
    )
    p.add_argument("--frame", nargs=2, type=float, metavar=("W", "H"), help="(or --camera)")
    add_camera_arg(p)
    p.add_argument(
        "--center",
        nargs=2,
        type=float,
        metavar=("CX", "CY"),
        help="centre of distortion from the frame's top-left corner (default: the middle)",
    )
    p.add_argument(
        "--pixel-size",
        type=float,
        help="mm per pixel; needed with --units mm, because the residuals and their shares "
        "below 0.2 px and 1 px are in pixels",
    )
    p.add_argument("--focal", type=float, help="focal length in pixels (with --units px)")
    p.add_argument("--order", type=int, default=9, help="inverse coefficients b1..bN (default 9)")
    p.add_argument("--method", choices=METHODS, default="both", help="default both")
    p.add_argument(
        "--criterion",
        choices=("lsq", "minimax"),
        default="lsq",
        help="fit criterion: least squares over the frame or smallest max error (default lsq)",
    )
    p.add_argument(
        "--direction",
        choices=("distortion", "correction"),
        help="direction of the given model (default: correction for mm, distortion for px)",
    )
    p.add_argument("--json", action="store_true", help="print JSON instead of the table")
    p.add_argument("--plot", metavar="FILE.png", help="residual plots (needs matplotlib)")


def _frame(a: argparse.Namespace) -> tuple[Frame, str]:
    w, h = a.frame
    if a.center is not None:
        cx, cy = a.center
        # A centre of distortion is where the optical axis meets the sensor; one outside
        # the frame is a centre in other units or from another origin, and the frame's
        # radii from it overflow the model's polynomials.
        if not (0 <= cx <= w and 0 <= cy <= h):
            raise InvertError(
                f"--center ({cx:g}, {cy:g}) lies outside the {w:g} × {h:g} frame; give the "
                "centre of distortion in the frame's units from its top-left corner"
            )
    if a.units == "mm":
        if a.focal is not None:
            raise InvertError("--focal goes with --units px; with mm give --pixel-size")
        if a.pixel_size is None:
            # Without it the 0.2 px and 1 px thresholds would be applied to millimetres.
            raise InvertError(
                "--units mm needs --pixel-size MM (mm per pixel): the residuals are reported "
                "in pixels"
            )
        return Frame(w, h, center=a.center, pixel_size=a.pixel_size), "mm"
    if a.focal is None or not a.focal > 0:
        raise InvertError("--units px needs --focal F (the focal length in pixels, > 0)")
    if a.pixel_size is not None:
        raise InvertError("--pixel-size goes with --units mm; with px the pixel is 1/--focal")
    f = a.focal
    center = None if a.center is None else (a.center[0] / f, a.center[1] / f)
    return Frame(w / f, h / f, center=center, pixel_size=1 / f), "normalized"


def _inverses(
    a: argparse.Namespace, model: Brown, frame: Frame
) -> dict[str, tuple[Brown, InverseReport]]:
    out: dict[str, tuple[Brown, InverseReport]] = {}
    if a.method in ("series", "both"):
        s = series_inverse(model, a.order)
        out["series"] = (s, inverse_report(model, s, frame))
    if a.method in ("fit", "both"):
        out[f"fit ({a.criterion})"] = fit_inverse(model, frame, a.order, a.criterion)
    return out


def _finite(v: float) -> float | None:
    return v if math.isfinite(v) else None


#: fx and fy (or the pixel pitches) closer than this, relative, are taken as one: a report
#: that gives the format in mm to 6 digits makes square pixels differ by up to ~1e-4 (the
#: D300's: 6e-5), and 1e-3 of the corner radius is well under the residuals' precision.
SQUARE_TOL = 1e-3


def _from_camera(a: argparse.Namespace, cam: Camera) -> None:
    """Fills the model and frame options from a camera file's camera."""
    given = [f for f in ("k", "p", "frame", "center", "pixel_size", "focal", "direction")]
    clash = [f"--{f.replace('_', '-')}" for f in given if getattr(a, f) is not None]
    if clash:
        raise InvertError(f"--camera gives the model and frame: drop {', '.join(clash)}")
    m = cam.model
    if m is None or m.registry_name != "brown" or m.center is not None:
        raise InvertError(
            f"--camera: invert takes a radial (+ decentering) Brown model; camera {cam.name!r} "
            f"has {'none' if m is None else m.registry_name}"
        )
    lay = m.layout()
    if lay.get("d") or lay.get("s") or lay.get("tilt") or lay.get("p", 0) > 2 or not lay["k"]:
        raise InvertError(
            f"--camera: camera {cam.name!r} has terms invert does not take ({lay}); only k "
            "and p1, p2"
        )
    params = dict(zip(m.param_names, m.params.tolist(), strict=True))
    a.k = [params[f"k{i + 1}"] for i in range(lay["k"])]
    p = [params["p1"], params["p2"]] if lay.get("p") else []
    a.p = p if any(p) else None  # zero decentering is the radial model the series takes
    a.direction = m.direction
    w, h = cam.size
    # The frame runs from the top-left pixel's outer corner, OpenCV's (-0.5, -0.5).
    if cam.units == "mm":
        assert cam.pixel_pitch_mm is not None
        px, py = cam.pixel_pitch_mm
        if abs(px - py) > SQUARE_TOL * px:
            raise InvertError(f"--camera: camera {cam.name!r} has non-square pixels ({px}, {py})")
        a.units, a.pixel_size = "mm", px
        a.frame = [w * px, h * px]
        a.center = [(cam.cx + 0.5) * px, (cam.cy + 0.5) * px]
    elif cam.units == "normalized":
        if abs(cam.fx - cam.fy) > SQUARE_TOL * abs(cam.fx) or cam.skew != 0.0:
            raise InvertError(
                f"--camera: camera {cam.name!r} has fx {cam.fx:g} ≠ fy {cam.fy:g} or skew: a "
                "radial model in one focal length needs square pixels"
            )
        a.units, a.focal = "px", cam.fx
        a.frame = [float(w), float(h)]
        a.center = [cam.cx + 0.5, cam.cy + 0.5]
    else:
        raise InvertError(
            f"--camera: camera {cam.name!r} is in {cam.units} units; invert "
            "takes mm or focal-normalized models"
        )


def run(a: argparse.Namespace) -> int:
    if a.camera is not None:
        _from_camera(a, read_camera(a.camera, a.camera_format, a.image_size))
    elif a.k is None or a.frame is None:
        raise InvertError("give --k and --frame, or --camera FILE")
    if isinstance(a.order, int) and a.order < 1:
        raise InvertError(f"--order must be at least 1, got {a.order}")
    if a.p and a.method in ("series", "both"):
        raise InvertError("the series inverts a radial model; drop --p or use --method fit")
    if a.plot:
        check_plot(a.plot)
    frame, unit = _frame(a)
    direction = a.direction or DEFAULT_DIRECTION[a.units]
    model = Brown(k=a.k, p=a.p or (), direction=direction)
    results = _inverses(a, model, frame)
    conv = series_convergence_radius(model.k)
    first = next(iter(results.values()))[1]
    # Each report carries its own warnings (the series' says where it diverges); print
    # each distinct one once.
    warnings = list(dict.fromkeys(w for _, report in results.values() for w in report.warnings))
    px = "px"
    if a.json:
        doc = {
            "model": {
                "k": list(model.k),
                "p": list(model.p),
                "direction": direction,
                "units": unit,
            },
            "frame": {
                "width": frame.width,
                "height": frame.height,
                "center": list(frame.origin),
                "pixel_size": frame.pixel_size,
                "corner_radius": frame.corner_radius,
            },
            "inverse_input_radius": first.inverse_input_radius,
            "convergence_radius": _finite(conv),
            "invertible_radius": _finite(model.invertible_radius),
            "residual_units": px,
            "methods": {
                name: {
                    "b": list(inv.k),
                    "p": list(inv.p),
                    "direction": inv.direction,
                    "report": {
                        key: (_finite(v) if isinstance(v, float) else v)
                        for key, v in rep.as_dict().items()
                        if key
                        in (
                            "mean_px",
                            "p99_px",
                            "max_px",
                            "share_below_0_2px",
                            "share_below_1px",
                            "n_points",
                            "n_failed",
                            "worst_point",
                        )
                    },
                }
                for name, (inv, rep) in results.items()
            },
            "warnings": warnings,
        }
        print(json.dumps(doc, indent=2))
    else:
        print(_table(model, frame, unit, px, conv, first, results))
        for w in warnings:
            print(f"warning: {w}", file=sys.stderr)
    if a.plot:
        plot_inverse_residuals(
            model, frame, {n: inv for n, (inv, _) in results.items()}, a.plot, px
        )
        print(f"wrote {a.plot}", file=sys.stderr)
    return 0


def _table(
    model: Brown,
    frame: Frame,
    unit: str,
    px: str,
    conv: float,
    first: InverseReport,
    results: dict[str, tuple[Brown, InverseReport]],
) -> str:
    u = "" if unit == "normalized" else f" {unit}"
    w_px, h_px = frame.size_px
    cx, cy = frame.origin
    lines = [
        f"model: {model.direction} k = {' '.join(f'{v:.6g}' for v in model.k)}"
        + (f", p = {' '.join(f'{v:.6g}' for v in model.p)}" if model.p else "")
        + f" ({unit} units)",
        f"frame: {frame.width:.6g} × {frame.height:.6g}{u}"
        + (f" ({w_px:.0f} × {h_px:.0f} px)" if frame.pixel_size else "")
        + f", centre of distortion ({cx:.6g}, {cy:.6g}){u}",
        f"{'frame corner radius':<27}{frame.corner_radius:.6g}{u}",
        f"{'inverse used up to':<27}{first.inverse_input_radius:.6g}{u}",
        f"{'series convergence radius':<27}{conv:.6g}{u}",
        f"{'model fold':<27}"
        + (
            f"{model.invertible_radius:.6g}{u}"
            if math.isfinite(model.invertible_radius)
            else "none"
        ),
        "",
    ]
    names = list(results)
    width = 24
    lines.append(f"{'':<14}" + "".join(f"{n:>{width}}" for n in names))
    n_k = max(len(inv.k) for inv, _ in results.values())
    for i in range(n_k):
        row = [inv.k[i] if i < len(inv.k) else math.nan for inv, _ in results.values()]
        lines.append(f"{'b' + str(i + 1):<14}" + "".join(f"{v:>{width}.12g}" for v in row))
    if any(inv.p for inv, _ in results.values()):
        for i in range(2):
            row = [inv.p[i] if inv.p else 0.0 for inv, _ in results.values()]
            lines.append(f"{'p' + str(i + 1):<14}" + "".join(f"{v:>{width}.12g}" for v in row))
    stats = [
        (f"mean {px}", lambda r: f"{r.mean_px:.3g}"),
        (f"p99 {px}", lambda r: f"{r.p99_px:.3g}"),
        (f"max {px}", lambda r: f"{r.max_px:.3g}"),
        (f"< 0.2 {px}", lambda r: f"{100 * r.share_below_0_2px:.2f} %"),
        (f"< 1 {px}", lambda r: f"{100 * r.share_below_1px:.2f} %"),
    ]
    for label, fmt in stats:
        lines.append(
            f"{label:<14}" + "".join(f"{fmt(rep):>{width}}" for _, rep in results.values())
        )
    lines.append(
        f"({first.n_points} frame points; the inverse is r = r'(1 + b1 r'² + b2 r'⁴ + …), "
        f"a {next(iter(results.values()))[0].direction} model)"
    )
    return "\n".join(lines)
