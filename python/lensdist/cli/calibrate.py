"""``lensdist calibrate IMAGES... --chessboard 9x6 --square 25mm --model brown:k3p2 -o FILE``:
detect a planar target in each image, calibrate (``ld.calibrate``), report every image
and parameter, write the camera file, optionally a figure (docs/calibration.md#command-line).

Everything that can be refused without looking at an image — the target, the model, the
names to fix, the output path and whether its format can hold the model — is refused
first, so a typo costs no detection."""

from __future__ import annotations

import argparse
import glob
import json
import math
import os
import re
import sys
from collections.abc import Callable
from concurrent.futures import ThreadPoolExecutor
from dataclasses import dataclass
from typing import Any

import numpy as np

from .._atomic import refuse_same_file
from ..calib import _families
from ..calib._planarity import Checker
from ..calib._projection import INTRINSICS, Family
from ..calib._report import (
    DETECTED,
    NOT_FOUND,
    REJECTED,
    UNREADABLE,
    ImageResult,
    as_json,
    image_lines,
    summary_lines,
    views,
)
from ..calib.calibrate import calibrate, parse_model
from ..calib.detect import (
    EXTRA_EXTENSIONS,
    Detection,
    detect_chessboard,
    detect_circles,
    target_points,
)
from ..camera import Camera
from ..formats import NotRepresentable, get
from ..formats._io import dumps, format_for_path, write
from ..image.batch import one_line
from ..image.files import IMAGE_EXTENSIONS
from ._common import CliError, say

#: Fewer views than this is refused: Zhang's closed form needs 3 views for a camera with
#: a free principal point (with 1 or 2, ld.calibrate assumes the centre or zero skew and
#: warns); --min-views lowers it for a user who accepts that.
MIN_VIEWS = 3
MAX_JOBS = 64
#: mm per unit of --square: poses come out in mm whatever the unit typed.
LENGTH_UNITS = {"mm": 1.0, "cm": 10.0, "m": 1000.0, "in": 25.4}
#: The probe camera of the format check: a plausible frame; its values only need to be
#: non-zero where the calibration will make them non-zero.
PROBE_SIZE, PROBE_F = (1000, 750), 800.0
#: Each free distortion parameter of the probe is moved this far from the neutral start,
#: so that a format that holds only zero k3 (Kalibr's radtan) refuses a free k3 now.
PROBE_STEP = 1e-3

_PATTERN = re.compile(r"^\s*(\d+)\s*[x×X]\s*(\d+)\s*$")
_LENGTH = re.compile(r"^\s*([0-9]*\.?[0-9]+(?:[eE][-+]?[0-9]+)?)\s*([a-z]*)\s*$")
_GLOB = re.compile(r"[*?\[]")


@dataclass(frozen=True)
class Target:
    kind: str  # "chessboard", "circles" or "asymmetric_circles" (target_points' kinds)
    pattern: tuple[int, int]
    spacing_mm: float

    @property
    def what(self) -> str:
        w, h = self.pattern
        return f"{w}×{h} " + self.kind.replace("_", " ")

    def detect(self, path: str) -> Detection:
        if self.kind == "chessboard":
            return detect_chessboard(path, self.pattern)
        return detect_circles(path, self.pattern, symmetric=self.kind == "circles")

    def as_json(self) -> dict[str, Any]:
        return {"kind": self.kind, "pattern": list(self.pattern), "spacing_mm": self.spacing_mm}


# --- argument types: each error names its flag (argparse prefixes "argument --flag:") --


def pattern_arg(text: str) -> tuple[int, int]:
    m = _PATTERN.match(text)
    if not m or int(m[1]) < 3 or int(m[2]) < 3:
        raise argparse.ArgumentTypeError(
            f"expected inner corners (or circles) per row × rows as WxH, each at least 3, "
            f"e.g. 9x6; got {text!r}"
        )
    return int(m[1]), int(m[2])


def length_mm(text: str) -> float:
    """``25mm``, ``2.5cm``, ``0.025m``, ``1in`` or a bare number of mm → mm."""
    m = _LENGTH.match(text.lower())
    unit = m[2] if m else ""
    if not m or (unit and unit not in LENGTH_UNITS):
        raise argparse.ArgumentTypeError(
            f"expected a positive length with an optional unit ({', '.join(LENGTH_UNITS)}; "
            f"none means mm), e.g. 25mm; got {text!r}"
        )
    v = float(m[1]) * LENGTH_UNITS[unit or "mm"]
    if not (math.isfinite(v) and v > 0):
        raise argparse.ArgumentTypeError(f"expected a positive, finite length, got {text!r}")
    return v


def model_arg(text: str) -> tuple[str, Family]:
    """The spec as typed and its family, checked now (layout included)."""
    try:
        name, layout = parse_model(text)
        lay = dict(layout) if layout is not None else _families.default_layout(name)
        fam = Family(name, lay, _families.check_family(name))
        fam.model(_families.start(name, lay))
    except ValueError as e:
        raise argparse.ArgumentTypeError(str(e)) from None
    return text, fam


def _jobs_arg(text: str) -> int:
    try:
        n = int(text)
    except ValueError:
        n = 0
    if not 1 <= n <= MAX_JOBS:
        raise argparse.ArgumentTypeError(f"expected 1 to {MAX_JOBS} images at once, got {text!r}")
    return n


def _min_views_arg(text: str) -> int:
    try:
        n = int(text)
    except ValueError:
        n = 0
    if n < 1:
        raise argparse.ArgumentTypeError(f"expected a whole number of views ≥ 1, got {text!r}")
    return n


def add_parser(sub: Any) -> None:
    p = sub.add_parser(
        "calibrate",
        help="calibrate a camera from images of a chessboard or circle grid",
        description="Detect the target in each image (OpenCV, the opencv extra), calibrate "
        "intrinsics and distortion over all views (Zhang's start, then Levenberg–Marquardt), "
        "print each image's RMS and every parameter with its 1σ, and write the camera file. "
        "Images without a target are listed and skipped; fewer than --min-views views is an "
        "error.",
    )
    p.add_argument(
        "images",
        nargs="+",
        metavar="IMAGE",
        help="JPEG, PNG, TIFF, GIF or BMP files, folders (their such files, sorted) or "
        "quoted glob patterns ('shots/left*.jpg'); one camera, so one image size",
    )
    t = p.add_mutually_exclusive_group(required=True)
    t.add_argument(
        "--chessboard", type=pattern_arg, metavar="WxH", help="a chessboard of W × H inner corners"
    )
    t.add_argument(
        "--circles", type=pattern_arg, metavar="WxH", help="a grid of W × H dark circles"
    )
    p.add_argument(
        "--asymmetric",
        action="store_true",
        help="--circles is OpenCV's asymmetric grid (--square is then the distance between rows)",
    )
    p.add_argument(
        "--square",
        "--spacing",
        dest="square",
        type=length_mm,
        required=True,
        metavar="LENGTH",
        help="the square side (or circle spacing) with a unit: mm, cm, m, in (a bare number is "
        "mm); only the poses depend on it — the camera file has no length unit",
    )
    p.add_argument(
        "--model",
        type=model_arg,
        default="brown:k3p2",
        metavar="SPEC",
        help="the distortion model: a registry name with an optional layout, e.g. "
        "brown:k3p2 (OpenCV's 5 coefficients, the default), brown:k6p2, kannala_brandt, ma9",
    )
    p.add_argument(
        "--direction",
        choices=("distortion", "correction"),
        help="the model's direction (default: the family's, see lensdist models): e.g. "
        "--model fov --direction correction is the FOV camera of a fisheye",
    )
    p.add_argument(
        "--skew",
        action="store_true",
        help="estimate the skew too (default: held at 0, as OpenCV does)",
    )
    p.add_argument(
        "--fix",
        action="append",
        default=[],
        metavar="NAMES",
        help="parameters held at their start, comma-separated: fx, fy, cx, cy, skew or the "
        "model's (k3, p1, …); repeatable",
    )
    p.add_argument(
        "-o",
        "--output",
        metavar="FILE",
        help="the camera file, in the format its name asks for (camera.yaml: opencv-yaml, "
        "cameras.txt: colmap, …) or --format; written atomically; checked before detection",
    )
    p.add_argument("--format", metavar="FORMAT", help="the output's format (see lensdist formats)")
    p.add_argument("--plot", metavar="FILE.png", help="residuals, coverage and uncertainty")
    p.add_argument("--json", action="store_true", help="print one JSON object instead")
    p.add_argument(
        "--min-views",
        type=_min_views_arg,
        default=MIN_VIEWS,
        metavar="N",
        help=f"fewest views with a target to calibrate from (default {MIN_VIEWS})",
    )
    p.add_argument(
        "--jobs",
        type=_jobs_arg,
        metavar="N",
        help="images detected at once (default min(4, cores))",
    )
    p.add_argument(
        "--no-progress", action="store_true", help="no progress bar (shown on a terminal)"
    )


# --- checks before any image is read ---------------------------------------------------


def _target(a: argparse.Namespace) -> Target:
    if a.chessboard is not None:
        if a.asymmetric:
            raise CliError("--asymmetric goes with --circles, not --chessboard")
        return Target("chessboard", a.chessboard, a.square)
    kind = "asymmetric_circles" if a.asymmetric else "circles"
    return Target(kind, a.circles, a.square)


def _fixed(a: argparse.Namespace, fam: Family) -> list[str]:
    names = INTRINSICS + fam.model(_families.start(fam.name, fam.layout)).param_names
    out = [n.strip() for item in a.fix for n in item.split(",") if n.strip()]
    for n in out:
        if n not in names:
            raise CliError(f"--fix: unknown parameter {n!r}; the parameters are {list(names)}")
    return list(dict.fromkeys(out))


def _probe(fam: Family, fixed: list[str], skew: bool) -> Camera:
    """A camera of the family with every parameter the calibration frees non-zero."""
    theta = _families.start(fam.name, fam.layout)
    names = fam.model(theta).param_names
    free = np.array([n not in fixed for n in names])
    free[list(_families.gauge(fam.name, fam.layout))] = False
    try:
        model = fam.model(theta + PROBE_STEP * free)
    except ValueError:
        model = fam.model(theta)  # a family that refuses the step: its start still tells
    w, h = PROBE_SIZE
    s = 1.0 if skew and "skew" not in fixed else 0.0
    return Camera((w, h), PROBE_F, PROBE_F, w / 2, h / 2, skew=s, model=model)


def _output_format(a: argparse.Namespace, spec: str, fam: Family, fixed: list[str]) -> str | None:
    if a.output is None:
        if a.format is not None:
            raise CliError("--format goes with -o FILE")
        return None
    from .._atomic import check_output

    check_output(a.output)
    try:
        f = get(a.format) if a.format is not None else format_for_path(a.output)
    except ValueError as e:
        raise CliError(f"-o: {e}".replace("give format=", "give --format")) from None
    if f.write is None:
        raise CliError(f"--format: {f.name!r} is read-only; see lensdist formats")
    try:
        dumps(_probe(fam, fixed, a.skew), f.name)
    except NotRepresentable as e:
        raise CliError(
            f"-o {a.output}: {f.name} cannot hold a {spec} camera"
            f"{' with skew' if a.skew else ''}: {e} (choose another format, or a --model it "
            "holds)"
        ) from None
    return f.name


def _folder(path: str) -> list[str]:
    """A folder's images (JPEG, PNG, TIFF, GIF, BMP), sorted, hidden files left out."""
    endings = (*IMAGE_EXTENSIONS, *EXTRA_EXTENSIONS)
    return [
        os.path.join(path, n)
        for n in sorted(os.listdir(path))
        if not n.startswith(".")
        and os.path.splitext(n)[1].lower() in endings
        and os.path.isfile(os.path.join(path, n))
    ]


def _inputs(items: list[str]) -> list[str]:
    """Files as given, folders as their images, patterns the shell did not expand as
    their matches; each once, in order."""
    out: list[str] = []
    for item in items:
        if _GLOB.search(item) and not os.path.exists(item):
            hits = sorted(glob.glob(item))
            if not hits:
                raise CliError(f"{item}: no file matches")
            out.extend(x for h in hits for x in (_folder(h) if os.path.isdir(h) else [h]))
        elif os.path.isdir(item):
            found = _folder(item)
            if not found:
                raise CliError(f"{item}: a folder with no JPEG, PNG, TIFF, GIF or BMP files")
            out.extend(found)
        elif os.path.exists(item):
            out.append(item)
        else:
            raise CliError(f"{item}: no such file")
    return list(dict.fromkeys(out))


# --- detection ------------------------------------------------------------------------


def _detect_one(target: Target, path: str) -> ImageResult:
    try:
        d = target.detect(path)
    except ImportError:
        raise  # no OpenCV: the one-line install hint, not a skipped image per file
    except (ValueError, OSError) as e:
        # A corrupt or unreadable image is one image less, not the end of the command.
        return ImageResult(path, UNREADABLE, error=one_line(e, path).removeprefix(f"{path}: "))
    if not d.found:
        return ImageResult(path, NOT_FOUND, size=d.image_size)
    return ImageResult(path, DETECTED, points=np.asarray(d.points), size=d.image_size)


def _detect_all(target: Target, paths: list[str], jobs: int, progress: bool) -> list[ImageResult]:
    from tqdm import tqdm

    bar = tqdm(
        total=len(paths), unit="img", desc="detecting", file=sys.stderr, disable=not progress
    )
    try:
        one: Callable[[str], ImageResult] = lambda p: _detect_one(target, p)  # noqa: E731
        if jobs == 1 or len(paths) == 1:
            results = []
            for p in paths:
                results.append(one(p))
                bar.update()
            return results
        # OpenCV's detector and the image decoders release the GIL: threads suffice.
        with ThreadPoolExecutor(max_workers=jobs, thread_name_prefix="lensdist-detect") as ex:
            results = []
            for r in ex.map(one, paths):
                results.append(r)
                bar.update()
            return results
    finally:
        bar.close()


def _check_planes(images: list[ImageResult], obj: np.ndarray) -> list[ImageResult]:
    """Each detection that is not a smooth image of the target rejected, with the reason
    (ld.calibrate would refuse the whole calibration for it)."""
    check = Checker()
    out = []
    for r in images:
        why = (
            "" if r.status != DETECTED or r.points is None else check.problem(obj[:, :2], r.points)
        )
        out.append(ImageResult(r.path, REJECTED, size=r.size, error=why) if why else r)
    return out


def _one_size(images: list[ImageResult]) -> tuple[int, int]:
    sizes = {r.size: r.path for r in images if r.status == DETECTED and r.size is not None}
    if len(sizes) > 1:
        shown = ", ".join(f"{p} {s[0]}×{s[1]}" for s, p in list(sizes.items())[:3])
        raise CliError(f"images of different sizes ({shown}): calibrate one camera at a time")
    (size,) = sizes
    assert size is not None
    return size


# --- the command ----------------------------------------------------------------------


def run(a: argparse.Namespace) -> int:
    spec, fam = a.model if isinstance(a.model, tuple) else model_arg(a.model)
    if a.direction is not None:
        fam = Family(fam.name, fam.layout, a.direction)
    target = _target(a)
    fixed = _fixed(a, fam)
    paths = _inputs(a.images)  # listed, not read
    # Neither output over an image or over the other, before any image is read.
    refuse_same_file([a.output, a.plot], paths)
    fmt = _output_format(a, spec, fam, fixed)
    if a.plot:
        from .._plotting import check_plot

        check_plot(a.plot)
    progress = not a.no_progress and sys.stderr is not None and sys.stderr.isatty()
    jobs = a.jobs or min(4, os.cpu_count() or 1)
    images = _detect_all(target, paths, jobs, progress)
    obj = target_points(target.pattern, target.spacing_mm, target.kind)
    images = _check_planes(images, obj)
    idx = views(images)
    if len(idx) < a.min_views:
        skipped = [r.path for r in images if r.status not in (DETECTED, REJECTED)][:5]
        rejected = [r for r in images if r.status == REJECTED]
        raise CliError(
            f"only {len(idx)} of {len(images)} images show the {target.what} "
            f"(need {a.min_views}; --min-views)"
            + (f"; not found or unreadable: {', '.join(skipped)}" if skipped else "")
            + (
                f"; rejected: {rejected[0].path} ({rejected[0].error})"
                + (f" and {len(rejected) - 1} more" if len(rejected) > 1 else "")
                if rejected
                else ""
            )
        )
    size = _one_size(images)
    pts = [images[i].points for i in idx]
    try:
        cal = calibrate(
            [obj] * len(idx), pts, size, model=spec, fix=fixed, skew=a.skew, direction=a.direction
        )
    except ValueError:
        if not a.json:
            # What was detected, so the one-line refusal that follows can be placed.
            print("\n".join(image_lines(images, target.what)))
        raise
    if not a.json:
        print("\n".join(image_lines(images, target.what, cal)))
        print("\n".join(summary_lines(cal, images, spec, a.skew)))
        for w in cal.warnings:
            say(f"warning: {w}")
    if a.output is not None:
        assert fmt is not None
        write(cal.camera, a.output, fmt)
    if a.plot:
        from ..calib.plot import plot_calibration

        title = f"lensdist calibrate: {spec}, {len(idx)} views of the {target.what}"
        plot_calibration(cal, [p for p in pts if p is not None], a.plot, title=title)
    if a.json:
        doc = as_json(
            cal,
            images,
            target=target.as_json(),
            model=spec,
            skew=a.skew,
            fixed=fixed,
            output=a.output,
            format=fmt,
            plot=a.plot,
        )
        print(json.dumps(doc, indent=2))
    else:
        if a.output is not None:
            print(f"wrote {a.output} ({fmt})")
        if a.plot:
            print(f"wrote {a.plot}")
    return 0
