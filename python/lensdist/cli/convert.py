"""``lensdist convert IN --to FORMAT``: a camera file in another tool's terms — exact where
the target's model family holds the source, fitted over the frame otherwise — with its
fidelity in pixels."""

from __future__ import annotations

import argparse
import json
import math
import sys
from dataclasses import replace
from typing import Any

from .._atomic import atomic_write, check_output
from ..camera import Camera
from ..fitting.minimax import CRITERIA
from ..formats import get, table
from ..formats._io import CameraConversion, convert, dumps
from ._common import CliError, add_image_size_arg, input_files, say
from ._lensfun import add_lensfun_args, read_cli_cameras

#: The default --max-error: a hundredth of a pixel, below any detector's precision, so a
#: conversion that passes it changes no measurement.
DEFAULT_MAX_ERROR = 0.01


def add_parser(sub: Any) -> None:
    p = sub.add_parser(
        "convert",
        help="convert a camera file to another tool's format, with its fidelity in pixels",
        description="Read IN (any readable format; IN#NAME for one camera of several) and "
        "write it as FORMAT: an exact parameter mapping where FORMAT's model family can hold "
        "the camera, otherwise a fit over the whole image frame (by default one that "
        "makes the max error smallest, see --criterion). Each camera's fidelity — "
        "mean, p99 and max error in pixels over the frame and where the worst one is — goes "
        "to stderr, with the least-squares fit's mean and max beside a minimax fit's. A "
        "conversion whose max error exceeds --max-error is refused (exit 3) unless --force.",
    )
    p.add_argument("input", metavar="IN[#NAME]")
    p.add_argument("--to", required=True, metavar="FORMAT", help="the target format")
    p.add_argument("-o", "--output", help="output file, written atomically (default: stdout)")
    p.add_argument("--from", dest="source_format", metavar="FORMAT", help="IN's format")
    p.add_argument(
        "--max-error",
        type=float,
        default=DEFAULT_MAX_ERROR,
        metavar="PX",
        help=f"largest acceptable error in pixels over the frame (default {DEFAULT_MAX_ERROR})",
    )
    p.add_argument("--force", action="store_true", help="write even past --max-error")
    p.add_argument(
        "--criterion",
        choices=CRITERIA,
        default="minimax",
        help="what a fitted camera minimizes: its max error over the frame, what --max-error "
        "judges (minimax: the least-squares fit refined, both reported; the default), or "
        "the RMS error (lsq)",
    )
    p.add_argument(
        "--frame-check",
        action="store_true",
        help="also refuse when a pixel of the frame has no exact ideal position in the source "
        "or the result (the model's fold or pole inside the image)",
    )
    p.add_argument(
        "--samples",
        type=int,
        default=250_000,
        metavar="N",
        help="pixels of the frame grid the fidelity is measured on (default 250000)",
    )
    p.add_argument("--json", action="store_true", help="the fidelity report as JSON on stderr")
    add_image_size_arg(p)
    add_lensfun_args(p)
    p.add_argument(
        "--pixel-pitch",
        nargs="+",
        type=float,
        metavar="MM",
        help="pixel pitch in mm (one value, or x and y) for cameras whose file does not give "
        "it: formats in mm (PhotoModeler, Pix4D's .cam) need it",
    )


def _report(name: str, c: CameraConversion, dropped: list[str]) -> dict[str, Any]:
    f = c.fidelity
    return {
        "camera": name,
        # The source file's fields this camera carried that the target does not hold.
        "dropped": dropped,
        "format": c.format,
        "exact": c.exact,
        "model": None if c.camera.model is None else c.camera.model.registry_name,
        "criterion": None if c.exact else c.criterion,
        "mean_px": f.mean_px,
        "p99_px": f.p99_px,
        "max_px": f.max_px,
        "worst_px": list(f.worst),
        "n_points": f.n_points,
        "n_invalid": f.n_invalid,
        # The least-squares fit the minimax one was refined from, so the gain shows.
        "lsq": None
        if c.lsq is None
        else {"mean_px": c.lsq.mean_px, "p99_px": c.lsq.p99_px, "max_px": c.lsq.max_px},
    }


def _dropped_line(to: str, dropped: dict[str, list[str]]) -> str | None:
    """One line naming the fields the conversion drops (with their cameras where the
    file has several), or None when it drops none."""
    by_field: dict[str, list[str]] = {}
    for cam, fields in dropped.items():
        for f in fields:
            by_field.setdefault(f, []).append(cam)
    if not by_field:
        return None
    several = len(dropped) > 1
    shown = [
        f"{f} ({', '.join(cams)})" if several and len(cams) < len(dropped) else f
        for f, cams in by_field.items()
    ]
    return f"lensdist convert: dropped: {', '.join(shown)} ({to} has no place for them)"


def _gain(c: CameraConversion) -> str:
    """The least-squares fit's figures beside the minimax one's (empty when exact)."""
    if c.exact:
        return ""
    if c.lsq is None:
        return "; fitted by least squares (--criterion lsq)"
    return (
        f"; fitted by its max error (--criterion minimax), least squares gave mean "
        f"{c.lsq.mean_px:.3g} px, max {c.lsq.max_px:.3g} px"
    )


def _pitch(v: list[float]) -> tuple[float, float]:
    if len(v) not in (1, 2) or not all(math.isfinite(x) and x > 0 for x in v):
        raise CliError(f"--pixel-pitch: expected one or two positive sizes in mm, got {v}")
    return (v[0], v[-1])


def run(a: argparse.Namespace) -> int:
    if a.to not in table():
        raise CliError(f"--to: unknown format {a.to!r}; the formats are {sorted(table())}")
    target = get(a.to)
    if target.write is None:
        raise CliError(f"--to: format {a.to!r} is read-only")
    if not (math.isfinite(a.max_error) and a.max_error >= 0):
        raise CliError(f"--max-error: expected a non-negative number of pixels, got {a.max_error}")
    if a.samples < 4:
        raise CliError(f"--samples: expected at least 4 pixels, got {a.samples}")
    if a.output and a.output != "-":
        # Never over the input (a file, or a file of its folder), before it is read.
        check_output(a.output, input_files(a.input))
    elif target.binary:
        raise CliError(f"--to {a.to} is a binary format: give -o FILE")
    spec, fmt, cams = read_cli_cameras(a.input, a.source_format, a)
    if len(cams) > 1 and not target.multi:
        raise CliError(
            f"{spec} holds {len(cams)} cameras and {a.to} holds one: pick one as IN#NAME "
            f"(names: {list(cams)[:10]})"
        )
    if a.pixel_pitch is not None:
        pitch = _pitch(a.pixel_pitch)
        cams = {
            n: c if c.pixel_pitch_mm is not None else replace(c, pixel_pitch_mm=pitch)
            for n, c in cams.items()
        }
    out: dict[str, Camera] = {}
    reports = []
    worst = 0.0
    bad_frame = []
    dropped: dict[str, list[str]] = {}
    for n, cam in cams.items():
        c = convert(cam, a.to, a.samples, criterion=a.criterion)
        out[n] = c.camera
        dropped[n] = list(c.dropped)
        rep = _report(n, c, dropped[n])
        reports.append(rep)
        worst = max(worst, c.fidelity.max_px)
        if c.fidelity.n_invalid:
            bad_frame.append(n)
        if not a.json:
            how = "exact" if c.exact else "fitted"
            say(f"{n}: {fmt} → {a.to} ({how}): {c.fidelity.summary()}{_gain(c)}")
    if a.json:
        say(json.dumps(reports))
    else:
        line = _dropped_line(a.to, dropped)
        if line is not None:
            say(line)
    if a.frame_check and bad_frame:
        say(
            f"lensdist convert: refused: {len(bad_frame)} camera(s) {bad_frame[:5]} have frame "
            "pixels without an exact ideal position (--frame-check)"
        )
        return 3
    if worst > a.max_error and not a.force:
        say(
            f"lensdist convert: refused: max error {worst:.3g} px exceeds --max-error "
            f"{a.max_error:g} px (a fit cannot hold the source exactly; --force writes it anyway"
            + (", --criterion minimax fits the max error" if a.criterion == "lsq" else "")
            + ")"
        )
        return 3
    text = dumps(out, a.to)
    if a.output and a.output != "-":
        if target.binary:
            with atomic_write(a.output, "wb") as fb:
                fb.write(text.encode("latin-1"))
        else:
            with atomic_write(a.output) as f:
                f.write(text)
    else:
        if sys.stdout is None:
            raise CliError("cannot write the result: standard output is closed")
        sys.stdout.write(text)
    return 0
