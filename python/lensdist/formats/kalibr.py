"""Kalibr camchain YAML (``kalibr``): ``camchain.yaml`` / ``imucam-chain.yaml``, one
``cam0``, ``cam1`` … block per camera.

**Schema** (``aslam_offline_calibration/kalibr/python/kalibr_common/ConfigReader.py`` in
ethz-asl/kalibr, ``CameraParameters`` and ``AslamCamera``): ``camera_model`` with
``intrinsics``, ``distortion_model`` with ``distortion_coeffs``, ``resolution`` [w, h];
``T_cam_imu``, ``T_cn_cnm1``, ``cam_overlaps``, ``rostopic``, ``timeshift_cam_imu`` and any
other key are the rig's, not the lens's: they are kept in ``source["extras"]`` and written
back; converted to another format, which has no place for them, they are named as dropped
(``lensdist convert``: "dropped: T_cam_imu, …").

**Camera models** (``intrinsics``):

* ``pinhole``: [fu, fv, pu, pv] — OpenCV's K without skew, OpenCV's pixel origin (Kalibr
  projects with u = fu·x/z + pu on OpenCV images: ``PinholeProjection.hpp``);
* ``omni``: [xi, fu, fv, pu, pv] — Mei's unified model; with ``radtan`` it is lensdist's
  ``unified`` model [xi, k1, k2, p1, p2] (``OmniProjection.hpp``);
* ``ds``: [xi, alpha, fu, fv, pu, pv] — double sphere, lensdist's ``double_sphere``
  [xi, alpha] (``DoubleSphereProjection.hpp``);
* ``eucm``: [alpha, beta, fu, fv, pu, pv] — the extended unified model, lensdist's
  ``eucm`` [alpha, beta] (``ExtendedUnifiedProjection.hpp``).

The last three map a ray to normalized coordinates ((u − pu)/fu, (v − pv)/fv) themselves;
lensdist holds them as distortion models from the pinhole-normalized ray (x/z, y/z) to
those coordinates, so they cover rays in front of the camera (z > 0). They need the
``unified``, ``double_sphere`` and ``eucm`` models of lensdist's core; a build without
them refuses such a file with a message that says so.

**Distortion models** (``distortion_coeffs``, ``checkDistortion``'s counts):

* ``radtan`` [k1, k2, p1, p2] — OpenCV's first four coefficients, same order and signs
  (``RadialTangentialDistortion.hpp``): ``ld.Brown`` k1 k2 p1 p2;
* ``equidistant`` [k1, k2, k3, k4] — OpenCV's fisheye (``EquidistantDistortion.hpp``):
  ``kannala_brandt``;
* ``fov`` [w] — Devernay & Faugeras' FOV model, ``FovDistortion.hpp``:
  r_d = atan(2 r_u tan(w/2)) / w and back r_u = tan(w r_d) / (2 tan(w/2)). That is
  lensdist's ``fov`` model with k0 = 0 and ω = w in the **correction** direction (its
  formula f(r) = k0 + tan(ω r)/(2 r tan(ω/2)) maps distorted to ideal radii); Kalibr
  treats w² < 1e-5 as no distortion, lensdist evaluates the formula's limit there (they
  differ by less than 1e-6 of the radius);
* ``none`` [] — no distortion (a pinhole camera; with ``omni`` the unified model with
  zero radtan terms).

All in normalized coordinates, distortion direction but for FOV. Kalibr accepts
``ds`` and ``eucm`` only with ``none``, ``omni`` with ``radtan`` or ``none``.

**Written** in Kalibr's own layout (``yaml.dump`` of the dict: keys in alphabetical
order), numbers in the shortest repr that reads back to the same double. Cameras are
named by their keys ``cam0``, ``cam1`` …; cameras with other names are written as
``cam0``, ``cam1`` … in their order. Kalibr has no skew: a camera with skew is refused.

**Represented** (``ld.convert``): Brown within k1 k2 p1 p2, Kannala–Brandt within
k1..k4, FOV (k0 = 0, correction), unified, double sphere and EUCM exactly; anything
else fitted over the frame — to equidistant from a fisheye/wide model, otherwise to
radtan.
"""

from __future__ import annotations

import json
import re
from collections.abc import Mapping
from pathlib import Path
from typing import Any

from ..camera import Camera
from ..model.base import Model
from ..model.brown import Brown
from ..model.registry import model as build_model
from ._base import Format, FormatError, NotRepresentable
from ._fields import shortest as fmt
from ._fields import value_integer as integer
from ._fields import value_numbers as numbers
from .opencv import (
    WIDE,
    Map,
    Seq,
    canonical_brown,
    canonical_fisheye,
    exact_or_none,
    fitted,
    kannala_brandt,
    line_of,
    load_yaml,
    mark,
    no_skew,
    require,
)

_CAM = re.compile(r"cam(\d+)")
#: Intrinsics per camera model: (count, names before the pinhole core).
CAMERA_MODELS = {"pinhole": (4, 0), "omni": (5, 1), "ds": (6, 2), "eucm": (6, 2)}
DISTORTION_COUNTS = {"radtan": 4, "equidistant": 4, "fov": 1, "none": 0}
#: What this module writes itself; every other key of a camera block is kept.
OWN_KEYS = ("camera_model", "intrinsics", "distortion_model", "distortion_coeffs", "resolution")
#: lensdist's zoo model of each Kalibr projection (with its distortion).
ZOO = {"omni": "unified", "ds": "double_sphere", "eucm": "eucm"}


def _zoo(name: str, params: list[float], path: Path, field: str, line: int | None) -> Model:
    try:
        return build_model(name, params, "distortion")
    except ValueError as e:
        if "unknown model" in str(e):
            raise FormatError(
                path,
                f"needs lensdist's {name!r} model, which this build of lensdist lacks",
                field=field,
                line=line,
            ) from None
        raise FormatError(path, str(e), field=field, line=line) from None


def _camera(block: Map, key: str, path: Path) -> Camera:
    where = f"{key}."
    cm_node = require(block, "camera_model", path, key)
    cm = str(cm_node).strip()
    if cm not in CAMERA_MODELS:
        raise FormatError(
            path,
            f"unknown camera model {cm!r}; expected one of {list(CAMERA_MODELS)}",
            field=where + "camera_model",
            line=line_of(block, "camera_model"),
        )
    iline = line_of(block, "intrinsics")
    intr = numbers(require(block, "intrinsics", path, key), path, where + "intrinsics", iline)
    n, lead = CAMERA_MODELS[cm]
    if len(intr) != n:
        raise FormatError(
            path,
            f"{cm} has {n} intrinsics, got {len(intr)}",
            field=where + "intrinsics",
            line=iline,
        )
    extra, (fx, fy, cx, cy) = intr[:lead], intr[lead:]
    dm = str(block.get("distortion_model", "none")).strip()
    dline = line_of(block, "distortion_coeffs")
    if dm not in DISTORTION_COUNTS:
        raise FormatError(
            path,
            f"unknown distortion model {dm!r}; expected one of {list(DISTORTION_COUNTS)}",
            field=where + "distortion_model",
            line=line_of(block, "distortion_model"),
        )
    coeffs = numbers(
        block.get("distortion_coeffs", Seq()), path, where + "distortion_coeffs", dline
    )
    if len(coeffs) != DISTORTION_COUNTS[dm]:
        raise FormatError(
            path,
            f"{dm} has {DISTORTION_COUNTS[dm]} coefficients, got {len(coeffs)}",
            field=where + "distortion_coeffs",
            line=dline,
        )
    model: Model | None = None
    field = where + "distortion_model"
    cfield = where + "camera_model"
    if cm == "pinhole":
        if dm == "radtan":
            model = Brown.from_opencv(coeffs)
        elif dm == "equidistant":
            model = kannala_brandt(coeffs, path, where + "distortion_coeffs", dline)
        elif dm == "fov":
            model = build_model("fov", [0.0, coeffs[0]], "correction", None, {"k": 2})
    elif cm == "omni":
        if dm not in ("radtan", "none"):
            raise FormatError(path, f"omni takes radtan or none, not {dm!r}", field=field)
        model = _zoo("unified", [extra[0], *(coeffs or [0.0] * 4)], path, cfield, iline)
    else:
        if dm != "none":
            raise FormatError(path, f"{cm} takes no distortion model, not {dm!r}", field=field)
        model = _zoo(ZOO[cm], extra, path, cfield, iline)
    rline = line_of(block, "resolution")
    res = numbers(require(block, "resolution", path, key), path, where + "resolution", rline)
    if len(res) != 2:
        raise FormatError(path, "expected [width, height]", field=where + "resolution", line=rline)
    size = (
        integer(res[0], path, where + "resolution"),
        integer(res[1], path, where + "resolution"),
    )
    extras = {k: v for k, v in block.items() if k not in OWN_KEYS}
    source: dict[str, Any] = {"format": "kalibr", "extras": extras, "distortion_model": dm}
    try:
        return Camera(
            size=size,
            fx=fx,
            fy=fy,
            cx=cx,
            cy=cy,
            model=model,
            name=key,
            convention="kalibr",
            source=source,
        )
    except ValueError as e:
        raise FormatError(path, str(e), field=where + "intrinsics", line=iline) from None


def _read(text: str, path: Path) -> dict[str, Camera]:
    root = load_yaml(text, path)
    if not isinstance(root, Map):
        raise FormatError(path, "expected cam0, cam1 … at the top of the file")
    keys = [k for k in root if _CAM.fullmatch(k)]
    if not keys:
        raise FormatError(path, "no camera: expected cam0, cam1 …", field="cam0")
    out = {}
    for k in keys:
        block = root[k]
        if not isinstance(block, Map):
            raise FormatError(path, "expected a camera's fields", field=k, line=line_of(root, k))
        out[k] = _camera(block, k, path)
    return out


# --- writing --------------------------------------------------------------------------

_PLAIN = re.compile(r"[A-Za-z0-9_./+-]+")


def _scalar(v: Any) -> str:
    s = str(v)
    return (
        s
        if _PLAIN.fullmatch(s) and s.lower() not in ("null", "true", "false", "~")
        else json.dumps(s)
    )


def _emit(key: str, v: Any, indent: str) -> list[str]:
    """A kept value of the file, in block style for maps and sequences of sequences."""
    if isinstance(v, dict):
        out = [f"{indent}{key}:"]
        for k, x in v.items():
            out += _emit(k, x, indent + "  ")
        return out
    if isinstance(v, list):
        if v and all(
            isinstance(x, list) and not any(isinstance(y, list | dict) for y in x) for x in v
        ):
            return [f"{indent}{key}:"] + [
                f"{indent}- [" + ", ".join(_scalar(y) for y in x) + "]" for x in v
            ]
        if all(not isinstance(x, list | dict) for x in v):
            return [f"{indent}{key}: [" + ", ".join(_scalar(x) for x in v) + "]"]
        return [f"{indent}{key}: {json.dumps(_plain(v))}"]
    return [f"{indent}{key}: {_scalar(v)}"]


def _plain(v: Any) -> Any:
    if isinstance(v, dict):
        return {str(k): _plain(x) for k, x in v.items()}
    if isinstance(v, list):
        return [_plain(x) for x in v]
    return str(v)


def _own(cam: Camera) -> dict[str, Any]:
    """camera_model, intrinsics, distortion_model, distortion_coeffs for ``cam``
    (normalized units)."""
    no_skew(cam, "Kalibr")
    core = [cam.fx, cam.fy, cam.cx, cam.cy]
    m = cam.model
    if m is None:
        return {
            "camera_model": "pinhole",
            "intrinsics": core,
            "distortion_model": "none",
            "distortion_coeffs": [],
        }
    if m.center is not None:
        raise NotRepresentable(f"camera {cam.name!r}: Kalibr has no centre of distortion")
    name, p = m.registry_name, m.params.tolist()
    if name == "brown" and m.direction == "distortion":
        b = m if isinstance(m, Brown) else Brown.from_params(p, m.layout())
        if len(b.k) <= 2 and not (b.denominator or b.s or b.tilt) and len(b.p) in (0, 2):
            c = [*b.k, 0.0, 0.0][:2] + [*b.p, 0.0, 0.0][:2]
            return {
                "camera_model": "pinhole",
                "intrinsics": core,
                "distortion_model": "radtan",
                "distortion_coeffs": c,
            }
    if name == "kannala_brandt" and m.direction == "distortion" and len(p) <= 4:
        c = [*p, 0.0, 0.0, 0.0, 0.0][:4]
        return {
            "camera_model": "pinhole",
            "intrinsics": core,
            "distortion_model": "equidistant",
            "distortion_coeffs": c,
        }
    if name == "fov" and m.direction == "correction" and len(p) == 2 and p[0] == 0.0:
        return {
            "camera_model": "pinhole",
            "intrinsics": core,
            "distortion_model": "fov",
            "distortion_coeffs": [p[1]],
        }
    if name == "unified" and m.direction == "distortion" and len(p) == 5:
        dm = "radtan" if any(p[1:]) else "none"
        return {
            "camera_model": "omni",
            "intrinsics": [p[0], *core],
            "distortion_model": dm,
            "distortion_coeffs": p[1:] if any(p[1:]) else [],
        }
    if name in ("double_sphere", "eucm") and m.direction == "distortion" and len(p) == 2:
        cm = "ds" if name == "double_sphere" else "eucm"
        return {
            "camera_model": cm,
            "intrinsics": [*p, *core],
            "distortion_model": "none",
            "distortion_coeffs": [],
        }
    raise NotRepresentable(
        f"camera {cam.name!r}: Kalibr has no {name} model with these terms (ld.convert fits one)"
    )


def _write(cameras: Mapping[str, Camera]) -> str:
    names = list(cameras)
    if not (all(_CAM.fullmatch(n) for n in names) and len(set(names)) == len(names)):
        names = [f"cam{i}" for i in range(len(cameras))]
    lines: list[str] = []
    for key, cam0 in zip(names, cameras.values(), strict=True):
        cam = cam0
        if cam.units != "normalized":
            try:
                cam = cam.with_units("normalized")
            except ValueError as e:
                raise NotRepresentable(str(e)) from None
        own = _own(cam)
        src = cam0.source or {}
        extras = src.get("extras") if src.get("format") == "kalibr" else None
        fields: dict[str, Any] = dict(extras or {})
        fields.update({k: v for k, v in own.items()})
        fields["resolution"] = [cam.width, cam.height]
        lines.append(f"{key}:")
        for k in sorted(fields):
            v = fields[k]
            if k in OWN_KEYS:
                if isinstance(v, list):
                    shown = [str(x) if isinstance(x, int) else fmt(x) for x in v]
                    lines.append(f"  {k}: [" + ", ".join(shown) + "]")
                else:
                    lines.append(f"  {k}: {v}")
            else:
                lines += _emit(k, v, "  ")
    return "\n".join(lines) + "\n"


# --- representing ---------------------------------------------------------------------


def _represent(camera: Camera) -> Camera:
    # Kalibr has no skew: a skewed camera is fitted with K's skew 0 (never exact).
    src = camera.source or {}
    keep = {"extras": src["extras"]} if src.get("format") == "kalibr" and "extras" in src else {}
    exact = exact_or_none(camera, "brown", {"k": 2, "p": 2}, skew=False)
    if exact is not None:
        return mark(canonical_brown(exact, (4,)), camera, "kalibr", format="kalibr", **keep)
    exact = exact_or_none(camera, "kannala_brandt", {"k": 4}, skew=False)
    if exact is not None:
        return mark(canonical_fisheye(exact), camera, "kalibr", format="kalibr", **keep)
    for family, direction in (
        ("fov", "correction"),
        ("unified", "distortion"),
        ("double_sphere", "distortion"),
        ("eucm", "distortion"),
    ):
        m = camera.model
        if m is not None and m.registry_name == family and m.direction == direction:
            c = exact_or_none(camera, family, m.layout(), direction, skew=False)
            if c is not None:
                try:
                    _own(c)
                except NotRepresentable:
                    break
                return mark(c, camera, "kalibr", format="kalibr", **keep)
    m = camera.model
    if m is not None and m.registry_name in WIDE:
        fit = canonical_fisheye(fitted(camera, "kannala_brandt", {"k": 4}, skew=False))
    else:
        fit = canonical_brown(fitted(camera, "brown", {"k": 2, "p": 2}, skew=False), (4,))
    return mark(fit, camera, "kalibr", format="kalibr", **keep)


def _detect(head: str, path: Path) -> bool:
    return (
        re.search(r"^cam\d+\s*:", head, re.M) is not None
        and re.search(r"^\s+camera_model\s*:", head, re.M) is not None
    )


FORMATS: tuple[Format, ...] = (
    Format(
        name="kalibr",
        tool="Kalibr camchain YAML",
        extensions=("camchain.yaml", "chain.yaml"),
        detect=_detect,
        read=_read,
        write=_write,
        represent=_represent,
        multi=True,
        summary="cam0, cam1 …: pinhole/omni/ds/eucm with radtan/equidistant/fov/none; "
        "normalized, OpenCV's pixel centres (FOV in the correction direction)",
    ),
)
