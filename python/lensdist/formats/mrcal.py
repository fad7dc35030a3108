"""mrcal ``.cameramodel`` files (``mrcal``).

**Syntax.** A ``.cameramodel`` is the text of a Python ``dict`` literal with comments;
mrcal reads it with ``ast.literal_eval`` (``mrcal/cameramodel.py``,
``cameramodel._read_into_self``), and so does lensdist — the text is never evaluated.

**Keys** (same file): the lens model under ``lensmodel`` (current mrcal), ``lens_model``
(older mrcal) or ``distortion_model`` (the oldest files, with ``DISTORTION_…`` names that
mrcal itself renames to ``LENSMODEL_…``); ``intrinsics``; ``imagersize`` [width, height];
``extrinsics`` (the pose, ``rt_fromref``); ``valid_intrinsics_region`` (a contour in
pixels); ``optimization_inputs`` (a compressed, base-85 encoded record of the whole
calibration problem); ``icam_intrinsics``; older files' ``covariance_intrinsics``.

**Lens models** (mrcal's ``doc/lensmodels.org``): ``LENSMODEL_PINHOLE`` (intrinsics fx,
fy, cx, cy) and ``LENSMODEL_OPENCV4``, ``_OPENCV5``, ``_OPENCV8``, ``_OPENCV12``: the core
fx, fy, cx, cy followed by OpenCV's first 4, 5, 8 or 12 distortion coefficients in
OpenCV's order and meaning (k1, k2, p1, p2, k3, k4, k5, k6, s1..s4) — ``ld.Brown`` in
normalized coordinates, distortion direction. mrcal's other models (stereographic,
LATLON/LONLAT, splined stereographic, CAHVOR, CAHVORE) have no lensdist counterpart and
are refused.

**Pixel origin.** mrcal's pixel coordinates put the centre of the top-left pixel at
(0, 0): ``mrcal.sample_imager`` (``mrcal/utils.py``) documents its grid as running from
(0, 0) at the top-left to (W − 1, H − 1) at the bottom-right, and its OpenCV models are
OpenCV's. So cx, cy are taken as they are, no shift.

**Kept**: ``extrinsics`` and ``valid_intrinsics_region`` are kept in ``source``; the
extrinsics are always written back, the region only while the camera still equals the
one read (it is a contour of *this* calibration's valid area); a conversion to another
format lists both as dropped (the extrinsics only when they are not the reference's
zeros). **Dropped**:
``optimization_inputs``, ``icam_intrinsics`` and ``covariance_intrinsics`` — they describe
the solve that produced these exact intrinsics, and mrcal's own writer notes that
modifying the intrinsics invalidates them; a file written by lensdist carries no
uncertainty information.

**Written** in the current schema (``lensmodel``), in mrcal's layout, numbers in the
shortest repr that reads back to the same double: the smallest of
OPENCV4/5/8/12 that holds the model (the file's own when the camera is unchanged), or
PINHOLE. One camera per file, which mrcal does not name: it is read as "camera". mrcal
has no skew (refused).

**Represented** (``ld.convert``): Brown within k1..k3, d1..d3, p1 p2, s1..s4 exactly;
anything else fitted over the frame — to OPENCV8 from a model with a denominator or a
fisheye/wide model, otherwise to OPENCV5.
"""

from __future__ import annotations

import ast
import re
from collections.abc import Mapping
from dataclasses import replace
from pathlib import Path
from typing import Any

from ..camera import Camera
from ..model.base import Model
from ..model.brown import Brown
from ._base import Format, FormatError, NotRepresentable
from ._fields import shortest as fmt
from ._fields import value_integer as integer
from ._fields import value_numbers as numbers
from .opencv import (
    WIDE,
    canonical_brown,
    exact_or_none,
    fitted,
    mark,
    no_skew,
    normalized,
    one_camera,
    opencv_vector,
)

MODELS = {"LENSMODEL_PINHOLE": 0, "LENSMODEL_OPENCV4": 4, "LENSMODEL_OPENCV5": 5}
MODELS |= {"LENSMODEL_OPENCV8": 8, "LENSMODEL_OPENCV12": 12}
LENGTHS = (4, 5, 8, 12)
MODEL_KEYS = ("lensmodel", "lens_model", "distortion_model")


def _literal(text: str, path: Path) -> tuple[dict[str, Any], dict[str, int]]:
    """The file's dict and each key's line."""
    try:
        tree = ast.parse(text, filename=str(path), mode="eval")
    except SyntaxError as e:
        raise FormatError(path, f"not a Python dict literal: {e.msg}", line=e.lineno) from None
    except (RecursionError, MemoryError, ValueError) as e:
        raise FormatError(path, f"not a Python dict literal ({type(e).__name__})") from None
    if not isinstance(tree.body, ast.Dict):
        raise FormatError(path, "expected a Python dict literal { ... }", line=1)
    out: dict[str, Any] = {}
    lines: dict[str, int] = {}
    for k, v in zip(tree.body.keys, tree.body.values, strict=True):
        line = getattr(k if k is not None else v, "lineno", None)
        if not (isinstance(k, ast.Constant) and isinstance(k.value, str)):
            raise FormatError(path, "expected string keys", line=line)
        try:
            out[k.value] = ast.literal_eval(v)
        except (ValueError, TypeError, SyntaxError, RecursionError, MemoryError) as e:
            raise FormatError(
                path, f"not a literal value ({type(e).__name__})", field=k.value, line=line
            ) from None
        lines[k.value] = line or 0
    return out, lines


def _numbers(v: Any, path: Path, field: str, line: int | None) -> list[float]:
    """A list of Python numbers (a quoted number is not one: mrcal refuses it too)."""
    if not isinstance(v, list | tuple) or not all(
        isinstance(x, int | float) and not isinstance(x, bool) for x in v
    ):
        raise FormatError(
            path, f"expected a list of numbers, got {v!r}"[:200], field=field, line=line
        )
    return numbers(list(v), path, field, line)


def _read(text: str, path: Path) -> dict[str, Camera]:
    d, lines = _literal(text, path)

    def line(key: str) -> int | None:
        return lines.get(key)

    key = next((k for k in MODEL_KEYS if k in d), None)
    if key is None:
        raise FormatError(path, "missing (or lens_model, distortion_model)", field="lensmodel")
    name = d[key]
    if not isinstance(name, str):
        raise FormatError(path, f"expected a model name, got {name!r}", field=key, line=line(key))
    lensmodel = name.replace("DISTORTION_", "LENSMODEL_", 1) if key == "distortion_model" else name
    if lensmodel not in MODELS:
        raise FormatError(
            path,
            f"lensdist reads {list(MODELS)}, not {name!r}",
            field=key,
            line=line(key),
        )
    for req in ("intrinsics", "imagersize"):
        if req not in d:
            raise FormatError(path, "missing", field=req)
    intr = _numbers(d["intrinsics"], path, "intrinsics", line("intrinsics"))
    n = MODELS[lensmodel]
    if len(intr) != 4 + n:
        raise FormatError(
            path,
            f"{lensmodel} has {4 + n} intrinsics, got {len(intr)}",
            field="intrinsics",
            line=line("intrinsics"),
        )
    fx, fy, cx, cy = intr[:4]
    model: Model | None = Brown.from_opencv(intr[4:]) if n else None
    size_v = _numbers(d["imagersize"], path, "imagersize", line("imagersize"))
    if len(size_v) != 2:
        raise FormatError(
            path, "expected [width, height]", field="imagersize", line=line("imagersize")
        )
    size = (integer(size_v[0], path, "imagersize"), integer(size_v[1], path, "imagersize"))
    extr = None
    if "extrinsics" in d:
        extr = _numbers(d["extrinsics"], path, "extrinsics", line("extrinsics"))
        if len(extr) != 6:
            raise FormatError(
                path, "expected 6 values (rt_fromref)", field="extrinsics", line=line("extrinsics")
            )
    region = None
    if d.get("valid_intrinsics_region") is not None:
        region = d["valid_intrinsics_region"]
        if not isinstance(region, list | tuple) or not all(
            isinstance(p, list | tuple) and len(p) == 2 for p in region
        ):
            raise FormatError(
                path,
                "expected a list of [x, y]",
                field="valid_intrinsics_region",
                line=line("valid_intrinsics_region"),
            )
        region = [_numbers(p, path, "valid_intrinsics_region", None) for p in region]
    source: dict[str, Any] = {
        "format": "mrcal",
        "lensmodel": lensmodel,
        "extrinsics": extr,
        "valid_intrinsics_region": region,
    }
    # What other formats have no place for (formats/_extras.py): the camera's pose, unless
    # it is the reference's own (all zeros), and the region where the fit is trusted.
    extras = {
        k: v
        for k, v in (("extrinsics", extr), ("valid_intrinsics_region", region))
        if v is not None and (k != "extrinsics" or any(v))
    }
    if extras:
        source["extras"] = extras
    try:
        cam = Camera(
            size=size,
            fx=fx,
            fy=fy,
            cx=cx,
            cy=cy,
            model=model,
            name="camera",
            convention="mrcal",
            source=source,
        )
    except ValueError as e:
        raise FormatError(path, str(e), field="intrinsics", line=line("intrinsics")) from None
    source["as_read"] = replace(cam, source=None)
    return {cam.name: cam}


def _vector(cam: Camera, src: Mapping[str, Any], same: bool) -> tuple[str, tuple[float, ...]]:
    m = cam.model
    if m is None:
        return "LENSMODEL_PINHOLE", ()
    if m.registry_name != "brown" or m.center is not None:
        raise NotRepresentable(
            f"camera {cam.name!r}: mrcal has no {m.registry_name} model (ld.convert fits one)"
        )
    b = m if isinstance(m, Brown) else Brown.from_params(m.params.tolist(), m.layout())
    if b.tilt:
        raise NotRepresentable(f"camera {cam.name!r}: mrcal's OpenCV models have no tilt")
    lengths: tuple[int, ...] = LENGTHS
    own = MODELS.get(str(src.get("lensmodel")), 0)
    if same and own:
        lengths = (own,)  # the file's own model, when the camera is still the one read
    try:
        v = opencv_vector(b, lengths)
    except NotRepresentable:
        v = opencv_vector(b, LENGTHS)
    return f"LENSMODEL_OPENCV{len(v)}", v


def _write(cameras: Mapping[str, Camera]) -> str:
    _, cam0 = one_camera(cameras, "an mrcal .cameramodel")
    no_skew(cam0, "mrcal")
    cam = normalized(cam0)
    src = cam0.source or {}
    if src.get("format") != "mrcal":
        src = {}
    same = src.get("as_read") == cam0
    lensmodel, d = _vector(cam, src, same)
    intr = [cam.fx, cam.fy, cam.cx, cam.cy, *d]
    extr = src.get("extrinsics") or [0.0] * 6
    out = [
        "{",
        f"    'lensmodel':  '{lensmodel}',",
        "",
        "    # intrinsics are fx,fy,cx,cy,distortion0,distortion1,....",
        "    'intrinsics': [ " + " ".join(fmt(v) + "," for v in intr) + "],",
        "",
    ]
    region = src.get("valid_intrinsics_region")
    if region and same:
        out.append("    'valid_intrinsics_region': [")
        out += [f"    [ {fmt(p[0])}, {fmt(p[1])} ]," for p in region]
        out += ["],", ""]
    out += [
        "    # extrinsics are rt_fromref",
        "    'extrinsics': [ " + " ".join(fmt(v) + "," for v in extr) + "],",
        "",
        f"    'imagersize': [ {cam.width}, {cam.height},],",
        "}",
    ]
    return "\n".join(out) + "\n"


def _represent(camera: Camera) -> Camera:
    # mrcal has no skew: a skewed camera is fitted with K's skew 0 (never exact).
    src = camera.source or {}
    keep: dict[str, Any] = {}
    if src.get("format") == "mrcal":
        # The extrinsics are written back; the region only with the camera as read.
        keep["extrinsics"] = src.get("extrinsics")
        extras = src.get("extras") or {}
        if "extrinsics" in extras:
            keep["extras"] = {"extrinsics": extras["extrinsics"]}
    exact = exact_or_none(camera, "brown", {"k": 3, "d": 3, "p": 2, "s": 4}, skew=False)
    if exact is not None:
        return mark(canonical_brown(exact, LENGTHS), camera, "mrcal", format="mrcal", **keep)
    m = camera.model
    if m is not None and (m.registry_name in WIDE or m.layout().get("d", 0) > 0):
        fit = fitted(camera, "brown", {"k": 3, "d": 3, "p": 2}, skew=False)
    else:
        fit = fitted(camera, "brown", {"k": 3, "p": 2}, skew=False)
    return mark(canonical_brown(fit, LENGTHS), camera, "mrcal", format="mrcal", **keep)


_KEY = re.compile(
    r"""['"](lensmodel|lens_model|distortion_model)['"]\s*:\s*['"](LENSMODEL|DISTORTION)_"""
)


def _detect(head: str, path: Path) -> bool:
    return head.lstrip().startswith(("{", "#")) and _KEY.search(head) is not None


FORMATS: tuple[Format, ...] = (
    Format(
        name="mrcal",
        tool="mrcal .cameramodel",
        extensions=(".cameramodel",),
        detect=_detect,
        read=_read,
        write=_write,
        represent=_represent,
        multi=False,
        summary="LENSMODEL_PINHOLE and OPENCV4/5/8/12: fx fy cx cy + OpenCV's coefficients; "
        "normalized, distortion direction, pixel centres at integers",
    ),
)
