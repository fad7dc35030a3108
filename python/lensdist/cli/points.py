"""``lensdist distort-points`` and ``undistort-points``: points through a model given on
the command line (normalized, or pixels through ``--K``) or read from a camera file."""

from __future__ import annotations

import argparse
from typing import Any

import numpy as np

from .._atomic import check_output
from ..camera import Camera
from ..model.base import DIRECTIONS, Model
from ..model.brown import Brown
from ..pixels import distort_pixels, undistort_pixels
from ._common import (
    MAX_THREADS,
    CliError,
    add_camera_arg,
    camera_matrix,
    flush_stdout,
    input_files,
    read_camera,
    say,
    threads_arg,
)
from .pointio import FORMATS, output_format, read_points, write_points

COMMANDS = ("distort-points", "undistort-points")


def _model_from_args(a: argparse.Namespace) -> Brown | None:
    pieces = (a.k, a.p, a.denominator, a.s, a.tilt)
    if a.opencv is not None:
        if any(x is not None for x in pieces):
            raise CliError("give either --opencv or --k/--p/--denominator/--s/--tilt, not both")
        return Brown.from_opencv(a.opencv, direction=a.direction or "distortion")
    if all(x is None for x in pieces):
        return None
    return Brown(
        k=a.k or (),
        p=a.p or (),
        denominator=a.denominator or (),
        s=a.s or (),
        tilt=a.tilt or (),
        direction=a.direction or "distortion",
    )


def _add_model_args(p: argparse.ArgumentParser) -> None:
    g = p.add_argument_group("model (Brown–Conrady, OpenCV's term order)")
    g.add_argument(
        "--opencv",
        nargs="+",
        type=float,
        metavar="C",
        help="OpenCV's 4, 5, 8, 12 or 14 coefficients: "
        "k1 k2 p1 p2 [k3 [k4 k5 k6 [s1..s4 [tx ty]]]]",
    )
    g.add_argument("--k", nargs="+", type=float, metavar="K", help="radial k1 k2 ... (any number)")
    g.add_argument("--p", nargs="+", type=float, metavar="P", help="decentering p1 p2 [p3 p4]")
    g.add_argument(
        "--denominator", nargs="+", type=float, metavar="D", help="rational terms (OpenCV k4 k5 k6)"
    )
    g.add_argument("--s", nargs=4, type=float, metavar="S", help="thin prism s1 s2 s3 s4")
    g.add_argument("--tilt", nargs=2, type=float, metavar="T", help="tilt tx ty (radians)")
    g.add_argument(
        "--direction",
        choices=DIRECTIONS,
        default=None,
        help="the model's own formula maps ideal→distorted (distortion: OpenCV, Metashape, "
        "COLMAP) or distorted→ideal (correction: PhotoModeler); default distortion",
    )


def _add_points_args(p: argparse.ArgumentParser) -> None:
    p.add_argument(
        "input",
        help="points: text separated by commas, tabs or spaces (columns x,y or u,v; a first row "
        "is a header only if it has no number; no rows is zero points), .npy of shape (N, 2) with "
        "real numbers, or - for either on stdin (pipes such as /dev/stdin and <(...) work as "
        "paths; camera files are read from files only)",
    )
    p.add_argument(
        "-o",
        "--output",
        help="output file (.csv, .npy, .json), written atomically and exactly as named; "
        "stdout CSV if omitted (columns u,v for pixels, x,y otherwise)",
    )
    p.add_argument("--format", choices=FORMATS, help="output format (default: from the extension)")
    add_camera_arg(p)
    p.add_argument(
        "--K",
        nargs="+",
        type=float,
        metavar="V",
        help="input in pixels through this camera matrix: fx fy cx cy, or 9 row-major values; "
        "without it (and without --camera) points are normalized coordinates",
    )
    p.add_argument(
        "--new-K",
        nargs="+",
        type=float,
        metavar="V",
        help="camera matrix of the ideal pixels (default: --K, or the camera file's K)",
    )
    p.add_argument(
        "--threads", type=threads_arg, help=f"threads, 1 to {MAX_THREADS} (default: all cores)"
    )
    p.add_argument(
        "--strict", action="store_true", help="exit with status 3 if any point has no result"
    )
    _add_model_args(p)


def add_parser(sub: Any) -> None:
    d = sub.add_parser(
        "distort-points",
        help="ideal → distorted points",
        description="Map ideal points to distorted ones. Per-point flags say which points "
        "could not be mapped (NaN in the output).",
    )
    _add_points_args(d)
    u = sub.add_parser(
        "undistort-points",
        help="distorted → ideal points (exact inverse, flagged)",
        description="Map distorted points to ideal ones with the exact inverse. Points with no "
        "ideal position inside the model's invertible domain come out NaN and flagged.",
    )
    _add_points_args(u)


def _model_meta(model: Model | None) -> dict[str, Any]:
    if model is None:
        return {"family": "pinhole"}
    r = model.invertible_radius
    return {
        "family": model.registry_name,
        "direction": model.direction,
        "params": dict(zip(model.param_names, model.params.tolist(), strict=True)),
        "invertible_radius": r if np.isfinite(r) else None,
    }


def _from_camera_file(a: argparse.Namespace, undistort: bool, pts: Any) -> tuple[Any, Any, Camera]:
    cam = read_camera(a.camera, a.camera_format, a.image_size)
    new = None
    if a.new_K is not None:
        k = camera_matrix(a.new_K, "--new-K")
        assert k is not None
        if k[1, 0] != 0 or k[2, 0] != 0 or k[2, 1] != 0 or k[2, 2] != 1:
            raise CliError("--new-K: expected [[fx, s, cx], [0, fy, cy], [0, 0, 1]]")
        new = Camera(cam.size, k[0, 0], k[1, 1], k[0, 2], k[1, 2], k[0, 1])
    if undistort:
        out, info = cam.undistort_pixels(pts, new, return_info=True, threads=a.threads)
    else:
        out, info = cam.distort_pixels(pts, new, return_info=True, threads=a.threads)
    return out, info, cam


def run(a: argparse.Namespace) -> int:
    undistort = a.command == "undistort-points"
    model = _model_from_args(a)
    if a.camera is not None:
        if model is not None or a.K is not None or a.direction is not None:
            raise CliError("--camera gives the model and K: do not give --K or model options too")
    elif model is None:
        raise CliError(
            "no model: give --camera FILE, or --opencv k1 k2 p1 p2 [k3 ...], or --k ... [--p p1 p2]"
        )
    K = camera_matrix(a.K, "--K")
    new_K = camera_matrix(a.new_K, "--new-K")
    if new_K is not None and K is None and a.camera is None:
        raise CliError("--new-K needs --K or --camera")
    fmt = output_format(a.output, a.format)
    if a.output and a.output != "-":
        # Never over an input (the points or the camera file), before either is read.
        check_output(a.output, [*input_files(a.input), *input_files(a.camera)])
    if a.camera is not None:
        # Read before the points: a wrong camera file is reported without reading input.
        read_camera(a.camera, a.camera_format, a.image_size)
    pts = read_points(a.input)
    meta: dict[str, Any] = {"command": a.command}
    if a.camera is not None:
        out, info, cam = _from_camera_file(a, undistort, pts)
        meta["camera"] = {"file": a.camera, "name": cam.name, "convention": cam.convention}
        meta["model"] = _model_meta(cam.model)
        meta["units"] = "pixels"
        pixels = True
    else:
        assert model is not None
        if K is None:
            fn = model.undistort if undistort else model.distort
            out, info = fn(pts, return_info=True, threads=a.threads)
        else:
            pfn = undistort_pixels if undistort else distort_pixels
            out, info = pfn(pts, K, model, new_K, return_info=True, threads=a.threads)
        meta["model"] = _model_meta(model)
        meta["units"] = "pixels" if K is not None else "normalized"
        pixels = K is not None
    columns = ("u", "v") if pixels else ("x", "y")
    write_points(a.output, fmt, out, info, meta, columns)
    flush_stdout()
    say(info.summary())
    return 3 if (a.strict and info.n_failed) else 0
