"""OpenSfM and OpenDroneMap: ``cameras.json`` / ``camera_models.json`` and the ``cameras``
of ``reconstruction.json`` (format ``opensfm``).

**Files.** A ``cameras.json`` is one JSON object, camera name → camera; a
``reconstruction.json`` is a list of reconstructions, each with its own ``cameras``
object (OpenSfM ``opensfm/io.py``: ``cameras_from_json``, ``reconstructions_from_json``).
Both are read; a camera that appears in several reconstructions with the same values is
read once, with different values as "NAME (reconstruction i)". The writer writes a
``cameras.json``. ODM's ``cameras.json`` is the same object (its camera names look like
"v2 dji fc6310 5472 3648 brown 0.6666").

**Sources.** OpenSfM's ``opensfm/io.py`` (``camera_from_json``, ``camera_to_json``),
``opensfm/features.py`` (``normalized_image_coordinates``,
``denormalized_image_coordinates``), ``opensfm/src/geometry/camera_distortions_functions.h``
and ``doc/source/geometry.rst`` (https://opensfm.org/docs/geometry.html).

**Units and origin.** OpenSfM's *normalized image coordinates* have the image centre at 0
and the larger image side as 1 (``doc/source/geometry.rst``, "Normalized Image
Coordinates"), and its pixel coordinates are OpenCV's, the centre of the top-left pixel at
(0, 0): ``opensfm/features.py`` converts with pixel = n · max(w, h) − 0.5 + w/2 (the
matrix H of geometry.rst, with (w − 1)/2 on its diagonal's right). So, with s = max(width,
height):

    fx = focal_x · s,  cx = (width − 1)/2 + c_x · s,
    fy = focal_y · s,  cy = (height − 1)/2 + c_y · s

(``focal`` for both where a type has one focal; c_x = c_y = 0 where it has no principal
point). The distortion works on x/z, y/z, the focal-normalized ideal point (units
``"normalized"``), ideal → distorted (geometry.rst, "Camera Models";
``opensfm/src/geometry/camera_distortions_functions.h``: ``Forward`` distorts,
``Backward`` undistorts by Newton).

**Projection types** (``camera_from_json`` in io.py; keys missing from the file are 0 as
there, except the focal length, width and height, which are required):

| projection_type | keys | lensdist model |
|---|---|---|
| perspective (the default) | focal, k1, k2 | brown k1 k2 (1 + k1 r² + k2 r⁴, ``Disto24``) |
| simple_radial | focal_x, focal_y, c_x, c_y, k1 | brown k1 |
| radial | focal_x, focal_y, c_x, c_y, k1, k2 | brown k1 k2 |
| brown | focal_x, focal_y, c_x, c_y, k1, k2, k3, p1, p2 | brown k1 k2 k3, p1 p2 (OpenCV's order) |
| fisheye | focal, k1, k2 | kannala_brandt k1 k2 (θ = atan r, θ_d = θ (1 + k1 θ² + k2 θ⁴)) |
| fisheye_opencv | focal_x, focal_y, c_x, c_y, k1..k4 | kannala_brandt k1..k4 |
| fisheye62, fisheye624 | … | refused (no lensdist model, see below) |
| dual | transition, focal, k1, k2 | refused: a blend of perspective and fisheye projections |
| spherical, equirectangular | — | refused: panoramas have no focal length |

``DistoBrown`` (camera_distortions_functions.h) adds OpenCV's tangential terms in OpenCV's
order, 2 p1 x y + p2 (r² + 2x²); fisheye_opencv is ``Disto2468`` on the equidistant point
(x, y)·θ/r, i.e. θ (1 + k1 θ² + … + k4 θ⁸). fisheye62 / fisheye624 put six radial terms on θ
and tangential (and thin-prism) terms on the equidistant point, which no lensdist model
has. Note geometry.rst shows p1, p2 in fisheye_opencv's formula; io.py reads and writes
only k1..k4, as here.

Any key that is not a parameter of the camera's type (a ``k3`` in a perspective camera,
which OpenSfM would silently ignore) is an error; keys ending in ``_prior`` are accepted
and kept.

**Numbers.** Values are parsed by Python's JSON reader (``float()`` on the file's digits;
NaN and Infinity refused) and written with ``repr`` (shortest round trip). The products
focal · s and sums (w − 1)/2 + c_x · s round: a camera read from a file keeps the file's
object in ``camera.source`` and writing it back reproduces its keys and values exactly.
For a new camera the writer picks, next to fx / s, the float whose product gives fx back
exactly when there is one, so ``read(write(camera)) == camera`` for cameras that came from
OpenSfM values and almost always for others (at most one unit in the last place off
where no such float exists).

**Writing other cameras.** The smallest type that holds the camera exactly: perspective
(fx = fy, principal point at the image centre, brown k1 k2), simple_radial (k1), radial
(k1 k2), brown (up to k3 with p1 p2; padded with zeros), fisheye (Kannala–Brandt k1 k2,
centred and square), fisheye_opencv (up to four terms). Anything else — a denominator,
thin prism, tilt, Metashape's p3/p4, a correction model, a centre of distortion, skew — is
``NotRepresentable`` for ``ld.write`` and fitted by ``ld.convert`` (brown, or
fisheye_opencv for fisheye models; K's skew set to 0), which reports the fidelity.
"""

from __future__ import annotations

import json
import math
from collections.abc import Callable, Mapping, Sequence
from dataclasses import replace
from pathlib import Path
from typing import Any

from ..camera import Camera
from ..model.base import Model
from ..model.brown import Brown
from ..model.registry import model as build_model
from ._base import Format, FormatError, NotRepresentable
from ._represent import fit_best

CONVENTION = "opensfm"


#: Each readable projection type: its parameter keys, in the order written.
TYPES: dict[str, tuple[str, ...]] = {
    "perspective": ("focal", "k1", "k2"),
    "simple_radial": ("focal_x", "focal_y", "c_x", "c_y", "k1"),
    "radial": ("focal_x", "focal_y", "c_x", "c_y", "k1", "k2"),
    "brown": ("focal_x", "focal_y", "c_x", "c_y", "k1", "k2", "p1", "p2", "k3"),
    "fisheye": ("focal", "k1", "k2"),
    "fisheye_opencv": ("focal_x", "focal_y", "c_x", "c_y", "k1", "k2", "k3", "k4"),
}
REFUSED = {
    "fisheye62": "six radial terms on θ with tangential terms on the equidistant point",
    "fisheye624": "six radial terms on θ with tangential and thin-prism terms",
    "dual": "a blend of the perspective and fisheye projections",
    "spherical": "a spherical panorama (no focal length)",
    "equirectangular": "a spherical panorama (no focal length)",
}
REQUIRED = ("focal", "focal_x", "focal_y")
#: Keys every camera object may have besides its parameters.
COMMON = ("projection_type", "width", "height")


def _is_number(v: Any) -> bool:
    return isinstance(v, int | float) and not isinstance(v, bool)


# --- OpenSfM object ↔ ld.Camera --------------------------------------------------------------


def camera_from_opensfm(obj: Mapping[str, Any], name: str = "") -> Camera:
    """The :class:`~lensdist.Camera` of one OpenSfM camera object (already checked)."""
    pt = obj.get("projection_type", "perspective")
    w, h = int(obj["width"]), int(obj["height"])
    s = float(max(w, h))

    def g(k: str) -> float:
        return float(obj.get(k, 0.0))

    if "focal" in TYPES[pt]:
        fx = fy = g("focal") * s
        cx, cy = (w - 1) / 2, (h - 1) / 2
    else:
        fx, fy = g("focal_x") * s, g("focal_y") * s
        cx, cy = (w - 1) / 2 + g("c_x") * s, (h - 1) / 2 + g("c_y") * s
    model: Model
    if pt in ("perspective", "radial"):
        model = Brown(k=(g("k1"), g("k2")))
    elif pt == "simple_radial":
        model = Brown(k=(g("k1"),))
    elif pt == "brown":
        model = Brown(k=(g("k1"), g("k2"), g("k3")), p=(g("p1"), g("p2")))
    elif pt == "fisheye":
        model = build_model("kannala_brandt", [g("k1"), g("k2")], "distortion")
    else:
        model = build_model("kannala_brandt", [g(f"k{i}") for i in range(1, 5)], "distortion")
    return Camera(
        size=(w, h),
        fx=fx,
        fy=fy,
        cx=cx,
        cy=cy,
        model=model,
        units="normalized",
        name=name,
        convention=CONVENTION,
    )


def _solve(target: float, make: Callable[[float], float], guess: float) -> float:
    """A float next to ``guess`` (within 8 units in the last place) with ``make(v) ==
    target`` exactly; the closest one when none is."""
    best, err = guess, abs(make(guess) - target)
    lo = hi = guess
    for _ in range(8):
        if err == 0.0:
            break
        lo, hi = math.nextafter(lo, -math.inf), math.nextafter(hi, math.inf)
        for v in (lo, hi):
            e = abs(make(v) - target)
            if e < err:
                best, err = v, e
    return best


def _kind(m: Model | None, centred_square: bool) -> tuple[str, dict[str, float]] | None:
    """The smallest projection type holding distortion ``m`` and its distortion keys."""
    if m is None:  # as perspective (or radial) with zero terms
        m = Brown(k=(0.0, 0.0))
    if m.center is not None or m.direction != "distortion":
        return None
    if m.registry_name == "brown":
        b = m if isinstance(m, Brown) else Brown.from_params(m.params.tolist(), m.layout())
        if b.denominator or b.s or b.tilt or len(b.p) not in (0, 2) or len(b.k) > 3:
            return None
        k = [*b.k]
        if not b.p and len(k) == 2 and centred_square:
            return "perspective", {"k1": k[0], "k2": k[1]}
        if not b.p and len(k) == 1:
            return "simple_radial", {"k1": k[0]}
        if not b.p and len(k) == 2:
            return "radial", {"k1": k[0], "k2": k[1]}
        k = [*k, 0.0, 0.0, 0.0][:3]
        p = [*b.p] or [0.0, 0.0]
        return "brown", {"k1": k[0], "k2": k[1], "p1": p[0], "p2": p[1], "k3": k[2]}
    if m.registry_name == "kannala_brandt":
        k = [float(v) for v in m.params]
        if len(k) == 2 and centred_square:
            return "fisheye", {"k1": k[0], "k2": k[1]}
        if len(k) <= 4:
            k = [*k, 0.0, 0.0, 0.0, 0.0][:4]
            return "fisheye_opencv", {f"k{i + 1}": k[i] for i in range(4)}
    return None


def opensfm_object(camera: Camera) -> dict[str, Any]:
    """The OpenSfM camera object holding ``camera`` exactly (see the module docs);
    :class:`NotRepresentable` when no projection type does."""
    cam = camera
    if cam.skew != 0.0:
        raise NotRepresentable(f"camera {camera.name!r}: OpenSfM has no skew ({cam.skew:g})")
    if cam.units != "normalized":
        try:
            cam = cam.with_units("normalized")
        except ValueError as e:
            raise NotRepresentable(str(e)) from None
    w, h = cam.size
    s = float(max(w, h))
    c0x, c0y = (w - 1) / 2, (h - 1) / 2
    centred_square = cam.fx == cam.fy and cam.cx == c0x and cam.cy == c0y
    hit = _kind(cam.model, centred_square)
    if hit is None:
        m = cam.model
        what = "?" if m is None else f"{m.registry_name} {m.direction} {m.layout()}"
        raise NotRepresentable(
            f"camera {camera.name!r}: no OpenSfM projection type holds {what} exactly "
            "(ld.convert(camera, 'opensfm') fits one)"
        )
    pt, dist = hit

    def focal(f: float) -> float:
        return _solve(f, lambda v: v * s, f / s)

    obj: dict[str, Any] = {"projection_type": pt, "width": w, "height": h}
    if "focal" in TYPES[pt]:
        obj["focal"] = focal(cam.fx)
    else:
        obj["focal_x"] = focal(cam.fx)
        obj["focal_y"] = focal(cam.fy)
        obj["c_x"] = _solve(cam.cx, lambda v: c0x + v * s, (cam.cx - c0x) / s)
        obj["c_y"] = _solve(cam.cy, lambda v: c0y + v * s, (cam.cy - c0y) / s)
    for key in TYPES[pt]:
        if key in dist:
            obj[key] = dist[key]
    return obj


def _geometry(c: Camera) -> tuple[Any, ...]:
    return (c.size, c.fx, c.fy, c.cx, c.cy, c.skew, c.model, c.units, c.unit_px)


def _object_for_write(camera: Camera) -> dict[str, Any]:
    own = (camera.source or {}).get("opensfm")
    if isinstance(own, Mapping):
        try:
            again = camera_from_opensfm(own)
        except (ValueError, KeyError, TypeError):
            again = None
        if again is not None and _geometry(again) == _geometry(camera):
            return dict(own)
    return opensfm_object(camera)


# --- reading ---------------------------------------------------------------------------------


def _check(obj: Any, name: str, path: Path) -> None:
    """Every problem of one camera object as a FormatError naming the field."""
    if not isinstance(obj, dict):
        raise FormatError(path, f"expected a JSON object, got {type(obj).__name__}", field=name)
    pt = obj.get("projection_type", "perspective")
    field = f"{name}.projection_type"
    if not isinstance(pt, str):
        raise FormatError(path, f"expected a string, got {pt!r}", field=field)
    if pt in REFUSED:
        raise FormatError(path, f"{pt} is {REFUSED[pt]}; lensdist has no model for it", field=field)
    if pt not in TYPES:
        raise FormatError(
            path, f"unknown projection type {pt!r}; OpenSfM's are {[*TYPES, *REFUSED]}", field=field
        )
    keys = TYPES[pt]
    for k, v in obj.items():
        if k in COMMON or k.endswith("_prior"):
            continue
        if k not in keys:
            raise FormatError(
                path,
                f"not a parameter of projection type {pt} (its are {', '.join(keys)})",
                field=f"{name}.{k}",
            )
        if not _is_number(v) or not math.isfinite(float(v)):
            raise FormatError(path, f"expected a finite number, got {v!r}", field=f"{name}.{k}")
    for k in ("width", "height"):
        v = obj.get(k)
        if v is None:
            raise FormatError(path, "missing (the image size in pixels)", field=f"{name}.{k}")
        if not _is_number(v) or not float(v).is_integer() or v <= 0:
            raise FormatError(
                path, f"expected a positive whole number, got {v!r}", field=f"{name}.{k}"
            )
    for k in keys:
        if k in REQUIRED and k not in obj:
            raise FormatError(path, f"missing (projection type {pt})", field=f"{name}.{k}")


def _camera(obj: Any, name: str, path: Path) -> Camera:
    _check(obj, name, path)
    try:
        cam = camera_from_opensfm(obj, name)
    except ValueError as e:
        raise FormatError(path, str(e), field=name) from None
    return replace(cam, source={"opensfm": dict(obj)})


def _cameras(obj: Any, path: Path, field: str) -> dict[str, Any]:
    if not isinstance(obj, dict):
        raise FormatError(
            path, f"expected an object of cameras, got {type(obj).__name__}", field=field
        )
    return obj


def _reject_constant(c: str) -> float:
    raise ValueError(f"{c} is not a number JSON allows")


def read_cameras(text: str, path: Path) -> dict[str, Camera]:
    """The cameras of an OpenSfM / ODM cameras.json or reconstruction.json."""
    try:
        data = json.loads(text, parse_constant=_reject_constant)
    except json.JSONDecodeError as e:
        raise FormatError(path, f"not valid JSON: {e.msg}", line=e.lineno) from None
    except ValueError as e:
        raise FormatError(path, str(e)) from None
    out: dict[str, Camera] = {}
    if isinstance(data, list):
        for i, rec in enumerate(data):
            if not isinstance(rec, dict) or "cameras" not in rec:
                raise FormatError(
                    path, "expected a reconstruction with cameras", field=f"[{i}].cameras"
                )
            for name, obj in _cameras(rec["cameras"], path, f"[{i}].cameras").items():
                cam = _camera(obj, name, path)
                if name in out and _geometry(out[name]) != _geometry(cam):
                    name = f"{name} (reconstruction {i})"
                    cam = replace(cam, name=name)
                out.setdefault(name, cam)
        return out
    if not isinstance(data, dict):
        raise FormatError(path, f"expected a JSON object or list, got {type(data).__name__}")
    if isinstance(data.get("cameras"), dict) and "projection_type" not in data.get("cameras", {}):
        data = data["cameras"]  # one reconstruction object
    for name, obj in data.items():
        out[name] = _camera(obj, name, path)
    return out


def write_cameras(cameras: Mapping[str, Camera]) -> str:
    """An OpenSfM cameras.json holding ``cameras`` (NotRepresentable for one it cannot)."""
    data = {name: _object_for_write(cam) for name, cam in cameras.items()}
    return json.dumps(data, indent=4, ensure_ascii=False, allow_nan=False) + "\n"


def _detect(head: str, path: Path) -> bool:
    h = head.lstrip()
    return h[:1] in ("{", "[") and '"projection_type"' in head


# --- representation -----------------------------------------------------------------------------


def _as_opensfm(camera: Camera, extra: Mapping[str, Any] | None = None) -> Camera:
    obj = opensfm_object(camera)
    cam = camera_from_opensfm(obj, camera.name)
    return replace(cam, source={"opensfm": obj, **(extra or {})})


def represent(camera: Camera) -> Camera:
    """``camera`` as OpenSfM holds it: exactly when a projection type can, otherwise
    brown (k1 k2 k3 p1 p2) or fisheye_opencv fitted over the frame."""
    if camera.skew == 0.0:
        try:
            return _as_opensfm(camera)
        except NotRepresentable:
            pass
    brown: tuple[str, dict[str, int]] = ("brown", {"k": 3, "p": 2})
    fish: tuple[str, dict[str, int]] = ("kannala_brandt", {"k": 4})
    fisheye = camera.model is not None and camera.model.registry_name in (
        "kannala_brandt",
        "fov",
        "eucm",
        "thin_prism_fisheye",
        "rad_tan_thin_prism_fisheye",
    )
    candidates: Sequence[tuple[str, dict[str, int]]] = (fish, brown) if fisheye else (brown, fish)
    return fit_best(camera, candidates, _as_opensfm, "OpenSfM")


FORMATS: tuple[Format, ...] = (
    Format(
        name="opensfm",
        tool="OpenSfM / ODM cameras.json (and reconstruction.json's cameras)",
        extensions=("cameras.json", "camera_models.json"),
        detect=_detect,
        read=read_cameras,
        write=write_cameras,
        represent=represent,
        multi=True,
        summary="normalized by max(width, height), principal point from the image centre; "
        "OpenCV's pixel centres; distortion direction on focal-normalized points",
    ),
)

__all__ = ["FORMATS", "TYPES", "camera_from_opensfm", "opensfm_object"]
