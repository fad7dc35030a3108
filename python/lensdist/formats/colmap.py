"""COLMAP: ``cameras.txt`` (format ``colmap``), ``cameras.bin`` (format ``colmap-bin``) and
the image → camera table of ``images.txt`` or ``images.bin``.

**Files.** ``cameras.txt`` holds comment lines starting with ``#`` and one line per camera,
``CAMERA_ID MODEL WIDTH HEIGHT PARAMS[]``, the parameters in the order of the model's
``params_info`` (COLMAP ``src/colmap/sensor/models.h``; the same layout as
``scripts/python/read_write_model.py``, ``read_cameras_text``). Cameras are named by their id
("1", "2", …). ``cameras.bin`` is little-endian: a uint64 camera count, then per camera an
uint32 id (COLMAP's ``camera_t``; ``read_write_model.py`` packs it as int32, the same
bytes below 2³¹), an int32 model id, uint64 width, uint64 height and the parameters as
float64 (``read_cameras_binary`` / ``write_cameras_binary`` of ``read_write_model.py``).
``images.txt`` has two lines per image, ``IMAGE_ID QW QX QY QZ TX TY TZ CAMERA_ID NAME`` and
the 2-D points; :func:`read_colmap_images` reads which camera each image uses and
:func:`colmap_image_cameras` (``ld.colmap_image_cameras(model_dir)``) gives every image
its :class:`~lensdist.Camera`. A ``cameras.txt`` is read on its own; ``images.txt`` is
never needed for it.

**Binary models.** COLMAP's mapper writes ``sparse/0/{cameras,images,points3D}.bin`` by
default; such a folder is a project as a text one is. ``images.bin`` is little-endian
(``ReadImagesBinary`` / ``WriteImagesBinary`` of COLMAP's
``src/colmap/scene/reconstruction_io_binary.cc``): a uint64 image count, then per image a
uint32 image id, the pose qvec (w, x, y, z) and tvec as float64, a uint32 camera id, the
name ending in a NUL byte, a uint64 count of 2-D points and per point x, y as float64 and
a uint64 point3D id. Image and camera ids are kept as stored (camera 0 included). A model
folder is read in the form COLMAP's ``Reconstruction::Read`` takes: binary where
``cameras.bin`` and ``images.bin`` are there, else text (a folder holding both forms is
read as binary, as COLMAP reads it). A truncated or malformed ``images.bin`` is a
``FormatError`` naming the file, the byte offset and the image. ``ld.undistort_images``
writes its output model in the input's form: ``images.bin`` beside ``cameras.bin``
(``points3D.bin``, ``rigs.bin`` and ``frames.bin`` copied) for a binary model, the text
files for a text one, since COLMAP reads a model only when its files are all of one
form.

**Sources.** COLMAP's ``src/colmap/sensor/models.h`` (each model's ``params_info``,
``ImgFromCam``, ``CamFromImg`` and ``Distortion``; ``models/brown_conrady.h``),
``scripts/python/read_write_model.py`` (the text and binary layouts) and the "Camera
Models" page of its documentation, https://colmap.github.io/cameras.html.

**Pixel origin.** COLMAP puts (0, 0) at the *upper-left corner* of the upper-left pixel, so
that pixel's centre is (0.5, 0.5) (models.h: "the upper left image corner has the
coordinate (0, 0) … the upper left pixel center has coordinate (0.5, 0.5)"). lensdist uses
OpenCV's pixel centres: the reader subtracts 0.5 from cx and cy, the writer adds it back.
Its default principal point, ``width / 2.0`` (``InitializeParams``), is therefore the image
centre (W − 1)/2 in lensdist terms.

**Models.** All of COLMAP's models work in focal-normalized coordinates x = (u − cx)/fx
(units ``"normalized"``); ``f`` models have fx = fy = f. COLMAP names → lensdist models:

| COLMAP (id) | params after f / fx fy, cx cy | lensdist model |
|---|---|---|
| SIMPLE_PINHOLE (0), PINHOLE (1) | — | none |
| SIMPLE_RADIAL (2) | k | brown k1 = k |
| RADIAL (3) | k1 k2 | brown k1 k2 |
| OPENCV (4) | k1 k2 p1 p2 | brown k1 k2, p1 p2 (OpenCV's order) |
| OPENCV_FISHEYE (5) | k1 k2 k3 k4 | kannala_brandt k1..k4 |
| FULL_OPENCV (6) | k1 k2 p1 p2 k3 k4 k5 k6 | brown k1 k2 k3, denominator d1..d3 = k4..k6, p1 p2 |
| FOV (7) | omega | fov, direction correction, k0 = 0, ω = omega |
| SIMPLE_RADIAL_FISHEYE (8) | k | kannala_brandt k1 = k |
| RADIAL_FISHEYE (9) | k1 k2 | kannala_brandt k1 k2 |
| THIN_PRISM_FISHEYE (10) | k1 k2 p1 p2 k3 k4 sx1 sy1 | thin_prism_fisheye (same order) |
| RAD_TAN_THIN_PRISM_FISHEYE (11) | k0..k5 p0 p1 s0..s3 | rad_tan_thin_prism_fisheye (same order) |
| SIMPLE_DIVISION (12), DIVISION (13) | k | fitzgibbon, direction correction, λ = k |
| SIMPLE_FISHEYE (14), FISHEYE (15) | — | kannala_brandt with no terms (θ_d = θ) |
| EUCM (16) | alpha beta | eucm (alpha, beta) |
| EQUIRECTANGULAR (17) | w h | refused: a spherical panorama has no focal length |
| BROWN_CONRADY (text only) | k1 k2 k3 p1 p2 | brown k1 k2 k3, p1 p2 |

How each was checked against models.h:

* SIMPLE_RADIAL … FULL_OPENCV: ``Distortion`` adds du = u·(k1 r² + k2 r⁴ …) + 2 p1 u v +
  p2 (r² + 2u²) to the ideal point (ideal → distorted, as OpenCV); FULL_OPENCV's radial
  factor is (1 + k1 r² + k2 r⁴ + k3 r⁶)/(1 + k4 r² + k5 r⁴ + k6 r⁶) — OpenCV's rational
  model, so k4..k6 are lensdist's denominator, not numerator terms. k4 = k5 = k6 = 0 reads
  as OpenCV's 5-coefficient model (no denominator), so an OpenCV k1 k2 p1 p2 k3 camera
  goes to COLMAP and back unchanged.
* The fisheye models first map the ideal point to (u, v)·θ/r with θ = atan(r)
  (``FisheyeFromNormal``) and distort that with θ² = u² + v² of the mapped point, so
  OPENCV_FISHEYE, SIMPLE_RADIAL_FISHEYE and RADIAL_FISHEYE are θ_d = θ (1 + k1 θ² + k2 θ⁴
  …): lensdist's kannala_brandt with 4, 1 and 2 terms. THIN_PRISM_FISHEYE adds OpenCV's
  tangential and sx1 θ², sy1 θ² on those coordinates; RAD_TAN_THIN_PRISM_FISHEYE (Project
  Aria's Fisheye624) scales by 1 + k0 θ² + … + k5 θ¹² and then adds tangential and thin
  prism terms on the scaled point.
* FOV: COLMAP's ``Distortion`` is r_d = atan(2 r tan(ω/2))/ω and its ``Undistortion``
  r_u = tan(ω r_d)/(2 tan(ω/2)). The second is the FOV term of lensdist's ``fov`` (Grompone
  von Gioi et al. eq. 3) with k0 = 0, so COLMAP's FOV is ``fov`` as a **correction**
  model, parameters [0, ω]. (As a distortion model with the same ω it would be off by tens
  of pixels at the edge of a wide lens.) For ω² < 1e-4 COLMAP evaluates a second-order
  series instead (a relative difference below ω⁴, < 1e-8); ω = 0 exactly is COLMAP's
  identity and reads as a camera without distortion.
* SIMPLE_DIVISION / DIVISION: ``CamFromImg`` (distorted → ideal) is x_u = x_d / (1 + k
  r_d²) — Fitzgibbon's division model, a **correction** model (lensdist ``fitzgibbon``,
  λ = k); ``ImgFromCam`` is its closed-form inverse 2 / (1 + √(1 − 4 k r_u²)), which is
  lensdist's inverse too.
* EUCM: ``ImgFromCam`` x_d = x / (α ρ + 1 − α), ρ = √(β r² + 1) on the normalized ideal
  point: lensdist's ``eucm`` with (alpha, beta).
* BROWN_CONRADY (``models/brown_conrady.h``, the newest model, "f, cx, cy, k1, k2, k3,
  p1, p2") is read and written in ``cameras.txt``; its binary model id is not in the
  released model table this module was checked against, so ``cameras.bin`` refuses it.

THIN_PRISM_FISHEYE, RAD_TAN_THIN_PRISM_FISHEYE and EUCM need zoo models of those names;
where this build lacks them, reading such a camera is a ``FormatError`` that says so.

**Numbers.** Every value is parsed with ``float()`` from the file's text (``cameras.bin``:
the doubles as stored) and written with ``repr`` (shortest round trip), so
``read(write(camera)) == camera``. A camera read from a file keeps the file's own tokens in
``camera.source``; writing that camera back reproduces them digit for digit (e.g. "540",
not "540.0").

**Large files.** A camera list of one camera per image (a bundle adjustment's 700,000) is
read in arrays where every line is well formed and every camera of the pinhole or Brown
models passes the constructor's checks in arrays (``formats/_colmap_columns.py``); any
other file, and any camera at a bound, goes through the constructor one at a time, which
names the first fault's line. The answer is the same either way (tested camera by camera
and on mutated files); BENCHMARKS.md has the times.

**Writing other cameras.** The writer picks the smallest COLMAP model that holds the
camera exactly: SIMPLE_PINHOLE / PINHOLE without distortion; SIMPLE_RADIAL / RADIAL when
fx = fy and the model is radial k1 (k2); OPENCV for k1, k2, p1, p2; FULL_OPENCV for up
to k3 with up to three denominator terms; SIMPLE_RADIAL_FISHEYE / RADIAL_FISHEYE /
OPENCV_FISHEYE for Kannala–Brandt with 1, 2 or up to 4 terms (SIMPLE_FISHEYE / FISHEYE
with none); SIMPLE_DIVISION / DIVISION for Fitzgibbon's model; FOV for ``fov`` [0, ω] as a
correction model; the thin-prism fisheye and EUCM models for their zoo models. It never
picks BROWN_CONRADY (FULL_OPENCV holds the same cameras and every COLMAP reads it). Names
that are integers become camera ids — every id as read, 0 included (COLMAP and pycolmap
accept it; renumbering would leave ``images.txt`` pointing at other cameras or none);
other names get the next free ids. Anything else (thin prism on a pinhole model, tilt,
Metashape's p3/p4, a centre of distortion, a correction-direction Brown, skew) is
``NotRepresentable`` for ``ld.write``; ``ld.convert`` fits OPENCV, then FULL_OPENCV
(OPENCV_FISHEYE first for fisheye models) over the image frame and reports the fidelity.
COLMAP has no skew: a skewed camera is refused by ``ld.write`` and fitted by
``ld.convert`` with K's skew set to 0."""

from __future__ import annotations

import functools
import math
import re
import struct
from collections.abc import Mapping, Sequence
from dataclasses import dataclass, replace
from pathlib import Path, PurePosixPath
from typing import Any

import numpy as np

from ..camera import Camera, _renamed
from ..model.base import Model
from ..model.brown import Brown
from ..model.registry import model as build_model
from ..model.registry import registry
from . import _colmap_columns
from ._base import Format, FormatError, NotRepresentable, Project, ProjectFiles
from ._fields import DECIMAL, DIGITS, token_count, token_number
from ._files import file_bytes, read_file
from ._gc import without_gc
from ._represent import fit_best

CONVENTION = "colmap"


@dataclass(frozen=True)
class ColmapModel:
    """One COLMAP camera model: its name, binary id (None: text only) and parameters."""

    name: str
    id: int | None
    params: tuple[str, ...]

    @property
    def single_focal(self) -> bool:
        return self.params[0] == "f"

    @property
    def n_pinhole(self) -> int:
        return 3 if self.single_focal else 4

    @property
    def extra(self) -> tuple[str, ...]:
        return self.params[self.n_pinhole :]

    @property
    def brown_columns(self) -> _colmap_columns.Columns | None:
        """Which of the extra parameters make Brown's k, d and p groups, for the readers'
        array path (``_colmap_columns``): ((), (), ()) for a pinhole, ``None`` for a model
        whose lensdist model is no Brown."""
        return _brown_columns(self.name)


def _m(name: str, id_: int | None, params: str) -> ColmapModel:
    return ColmapModel(name, id_, tuple(p.strip() for p in params.split(",")))


#: COLMAP's models (models.h ``params_info``), in id order.
MODELS: dict[str, ColmapModel] = {
    m.name: m
    for m in (
        _m("SIMPLE_PINHOLE", 0, "f, cx, cy"),
        _m("PINHOLE", 1, "fx, fy, cx, cy"),
        _m("SIMPLE_RADIAL", 2, "f, cx, cy, k"),
        _m("RADIAL", 3, "f, cx, cy, k1, k2"),
        _m("OPENCV", 4, "fx, fy, cx, cy, k1, k2, p1, p2"),
        _m("OPENCV_FISHEYE", 5, "fx, fy, cx, cy, k1, k2, k3, k4"),
        _m("FULL_OPENCV", 6, "fx, fy, cx, cy, k1, k2, p1, p2, k3, k4, k5, k6"),
        _m("FOV", 7, "fx, fy, cx, cy, omega"),
        _m("SIMPLE_RADIAL_FISHEYE", 8, "f, cx, cy, k"),
        _m("RADIAL_FISHEYE", 9, "f, cx, cy, k1, k2"),
        _m("THIN_PRISM_FISHEYE", 10, "fx, fy, cx, cy, k1, k2, p1, p2, k3, k4, sx1, sy1"),
        _m(
            "RAD_TAN_THIN_PRISM_FISHEYE",
            11,
            "fx, fy, cx, cy, k0, k1, k2, k3, k4, k5, p0, p1, s0, s1, s2, s3",
        ),
        _m("SIMPLE_DIVISION", 12, "f, cx, cy, k"),
        _m("DIVISION", 13, "fx, fy, cx, cy, k"),
        _m("SIMPLE_FISHEYE", 14, "f, cx, cy"),
        _m("FISHEYE", 15, "fx, fy, cx, cy"),
        _m("EUCM", 16, "fx, fy, cx, cy, alpha, beta"),
        _m("EQUIRECTANGULAR", 17, "w, h"),
        _m("BROWN_CONRADY", None, "f, cx, cy, k1, k2, k3, p1, p2"),
    )
}
MODELS_BY_ID: dict[int, ColmapModel] = {m.id: m for m in MODELS.values() if m.id is not None}

#: COLMAP models whose lensdist model is a zoo model another part of lensdist provides.
ZOO_MODELS = {
    "THIN_PRISM_FISHEYE": "thin_prism_fisheye",
    "RAD_TAN_THIN_PRISM_FISHEYE": "rad_tan_thin_prism_fisheye",
    "EUCM": "eucm",
}
_KB_MODELS = {
    "SIMPLE_FISHEYE",
    "FISHEYE",
    "SIMPLE_RADIAL_FISHEYE",
    "RADIAL_FISHEYE",
    "OPENCV_FISHEYE",
}

HEADER = (
    "# Camera list with one line of data per camera:\n"
    "#   CAMERA_ID, MODEL, WIDTH, HEIGHT, PARAMS[]\n"
    "# Number of cameras: {n}\n"
)

#: A decimal number as C++ streams write it (no underscores, no hex, no nan/inf).
NUMBER = DECIMAL
_INT = DIGITS
_LINE = re.compile(r"\s*\d+\s+([A-Z_]+)\s+\d+\s+\d+(?:\s+\S+)*\s*")
#: The largest camera id and the most rows shared among cameras, for both readers.
MAX_ID = _colmap_columns.MAX_ID
MAX_SHARED = _colmap_columns.MAX_SHARED


# --- COLMAP values ↔ ld.Camera ------------------------------------------------------------


def _zoo(family: str, colmap: str, values: Sequence[float]) -> Model:
    if family not in registry():
        raise ValueError(
            f"COLMAP's {colmap} needs lensdist's {family!r} model, which this lensdist lacks"
        )
    return build_model(family, list(values), "distortion")


def distortion_model(name: str, extra: Sequence[float]) -> Model | None:
    """The lensdist model of COLMAP model ``name`` with its extra parameters (after the
    focal length and principal point), in normalized coordinates; ``None`` for none."""
    e = [float(v) for v in extra]
    if name in ("SIMPLE_PINHOLE", "PINHOLE"):
        return None
    if name in ("SIMPLE_RADIAL", "RADIAL"):
        return Brown(k=e)
    if name == "OPENCV":
        return Brown(k=e[0:2], p=e[2:4])
    if name == "FULL_OPENCV":
        # k4 = k5 = k6 = 0 is OpenCV's 5-coefficient model: read it as one (no denominator).
        den = e[5:8] if any(e[5:8]) else []
        return Brown(k=(e[0], e[1], e[4]), p=e[2:4], denominator=den)
    if name == "BROWN_CONRADY":
        return Brown(k=e[0:3], p=e[3:5])
    if name in _KB_MODELS:
        return build_model("kannala_brandt", e, "distortion")
    if name == "FOV":
        # ω = 0 is COLMAP's identity (its series branch); lensdist's fov needs ω ≠ 0.
        return None if e[0] == 0.0 else build_model("fov", [0.0, e[0]], "correction")
    if name in ("SIMPLE_DIVISION", "DIVISION"):
        return build_model("fitzgibbon", e, "correction")
    if name in ZOO_MODELS:
        return _zoo(ZOO_MODELS[name], name, e)
    if name == "EQUIRECTANGULAR":
        raise ValueError(
            "EQUIRECTANGULAR is a spherical panorama (no focal length, no principal point); "
            "lensdist cameras are perspective"
        )
    raise ValueError(f"unknown COLMAP camera model {name!r}; the models are {list(MODELS)}")


@functools.cache
def _brown_columns(name: str) -> _colmap_columns.Columns | None:
    # distortion_model itself, on the extra parameters 1, 2, … n: each group of the Brown it
    # makes names its columns (none is 0, so FULL_OPENCV's k4..k6 are its denominator).
    n = len(MODELS[name].extra)
    try:
        m = distortion_model(name, [float(i + 1) for i in range(n)])
    except ValueError:
        return None
    if m is None:
        return ((), (), ())
    if not isinstance(m, Brown) or m.s or m.tilt:
        return None
    return tuple(tuple(int(v) - 1 for v in g) for g in (m.k, m.denominator, m.p))  # type: ignore[return-value]


def camera_from_colmap(
    name: str,
    size: tuple[int, int],
    params: Sequence[float],
    camera_name: str = "",
    source: Mapping[str, Any] | None = None,
    models: dict[tuple[Any, ...], Model | None] | None = None,
) -> Camera:
    """The :class:`~lensdist.Camera` of COLMAP model ``name`` with ``params`` in COLMAP's
    order and origin (cx, cy from the corner of the first pixel). ``models``, a reader's
    cache, shares one (frozen) distortion model among the cameras with the same terms."""
    cm = MODELS.get(name)
    if cm is None:
        raise ValueError(f"unknown COLMAP camera model {name!r}; the models are {list(MODELS)}")
    if len(params) != len(cm.params):
        raise ValueError(
            f"{name}: expected {len(cm.params)} parameters ({', '.join(cm.params)}), "
            f"got {len(params)}"
        )
    p = [float(v) for v in params]
    if models is None:
        model = distortion_model(name, p[cm.n_pinhole :])
    else:
        key = (name, *p[cm.n_pinhole :])
        if key in models:
            model = models[key]
        else:
            model = distortion_model(name, p[cm.n_pinhole :])
            if len(models) < MAX_SHARED:
                models[key] = model
    if cm.single_focal:
        fx = fy = p[0]
        cx, cy = p[1], p[2]
    else:
        fx, fy, cx, cy = p[0:4]
    return Camera(
        size=size,
        fx=fx,
        fy=fy,
        cx=cx - 0.5,
        cy=cy - 0.5,
        model=model,
        units="normalized",
        name=camera_name,
        convention=CONVENTION,
        source=source,
    )


def _brown(m: Model) -> Brown:
    return m if isinstance(m, Brown) else Brown.from_params(m.params.tolist(), m.layout())


def _colmap_extra(m: Model | None, square: bool) -> tuple[str, list[float]] | None:
    """The smallest COLMAP model holding the distortion ``m`` exactly, with its extra
    parameters; ``None`` when none does."""
    if m is None:
        return ("SIMPLE_PINHOLE" if square else "PINHOLE"), []
    if m.center is not None:
        return None
    fam, d = m.registry_name, m.direction
    if fam == "brown" and d == "distortion":
        b = _brown(m)
        if b.s or b.tilt or len(b.p) not in (0, 2):
            return None
        k, dd = list(b.k), list(b.denominator)
        p = list(b.p) or [0.0, 0.0]
        if not dd and not b.p and len(k) <= 2 and square:
            return ("SIMPLE_RADIAL", k or [0.0]) if len(k) <= 1 else ("RADIAL", k)
        if not dd and len(k) <= 2:
            k = [*k, 0.0, 0.0][:2]
            return "OPENCV", [*k, *p]
        if len(k) <= 3 and len(dd) <= 3:
            k = [*k, 0.0, 0.0, 0.0][:3]
            dd = [*dd, 0.0, 0.0, 0.0][:3]
            return "FULL_OPENCV", [k[0], k[1], *p, k[2], *dd]
        return None
    if fam == "kannala_brandt" and d == "distortion":
        k = [float(v) for v in m.params]
        if not k:
            return ("SIMPLE_FISHEYE" if square else "FISHEYE"), []
        if len(k) == 1 and square:
            return "SIMPLE_RADIAL_FISHEYE", k
        if len(k) == 2 and square:
            return "RADIAL_FISHEYE", k
        if len(k) <= 4:
            return "OPENCV_FISHEYE", [*k, 0.0, 0.0, 0.0, 0.0][:4]
        return None
    if fam == "fitzgibbon" and d == "correction":
        return ("SIMPLE_DIVISION" if square else "DIVISION"), [float(m.params[0])]
    if fam == "fov" and d == "correction" and len(m.params) == 2 and m.params[0] == 0.0:
        return "FOV", [float(m.params[1])]
    for colmap, zoo in ZOO_MODELS.items():
        if fam == zoo and d == "distortion" and len(m.params) == len(MODELS[colmap].extra):
            return colmap, [float(v) for v in m.params]
    return None


def colmap_params(camera: Camera) -> tuple[str, list[float]]:
    """(COLMAP model name, its parameters in COLMAP's order and origin) holding ``camera``
    exactly; :class:`NotRepresentable` when no COLMAP model does."""
    cam = camera
    if cam.skew != 0.0:
        raise NotRepresentable(f"camera {camera.name!r}: COLMAP has no skew ({cam.skew:g})")
    if cam.units != "normalized":
        try:
            cam = cam.with_units("normalized")
        except ValueError as e:
            raise NotRepresentable(str(e)) from None
    square = cam.fx == cam.fy
    hit = _colmap_extra(cam.model, square)
    if hit is None:
        m = cam.model
        what = "?" if m is None else f"{m.registry_name} {m.direction} {m.layout()}"
        raise NotRepresentable(
            f"camera {camera.name!r}: no COLMAP model holds {what} exactly "
            "(ld.convert(camera, 'colmap') fits one)"
        )
    name, extra = hit
    cx, cy = cam.cx + 0.5, cam.cy + 0.5
    pinhole = [cam.fx, cx, cy] if MODELS[name].single_focal else [cam.fx, cam.fy, cx, cy]
    return name, [*pinhole, *extra]


def _geometry(c: Camera) -> tuple[Any, ...]:
    return (c.size, c.fx, c.fy, c.cx, c.cy, c.skew, c.model, c.units, c.unit_px)


def _source_params(camera: Camera) -> tuple[str, list[str]] | None:
    """The file's own model name and tokens when ``camera`` is still what they give."""
    src = camera.source or {}
    name, tokens, size = src.get("colmap_model"), src.get("colmap_params"), src.get("size")
    if isinstance(tokens, str):
        tokens = tokens.split()  # as the readers keep them (see read_cameras_text)
    if not isinstance(name, str) or not isinstance(tokens, list | tuple) or size != camera.size:
        return None
    try:
        again = camera_from_colmap(name, camera.size, [float(t) for t in tokens])
    except (ValueError, TypeError):
        return None
    if _geometry(again) != _geometry(camera):
        return None
    return name, [str(t) for t in tokens]


def _params_for_write(camera: Camera) -> tuple[str, list[str]]:
    own = _source_params(camera)
    if own is not None:
        return own
    name, values = colmap_params(camera)
    return name, [repr(float(v)) for v in values]


def _ids(cameras: Mapping[str, Camera]) -> dict[str, int]:
    """Camera ids: integer names keep theirs (0 included: images.txt refers to the cameras
    by them), the others take the next free ones."""
    ids: dict[str, int] = {}
    used: set[int] = set()
    for name in cameras:
        if _INT.fullmatch(name) and 0 <= int(name) <= MAX_ID and int(name) not in used:
            ids[name] = int(name)
            used.add(int(name))
    nxt = 1
    for name in cameras:
        if name not in ids:
            while nxt in used:
                nxt += 1
            ids[name] = nxt
            used.add(nxt)
    return ids


# --- cameras.txt ----------------------------------------------------------------------------


#: The token parsers (``_fields``, where every format's numbers are parsed).
_number = token_number
_count = token_count


@without_gc
def read_cameras_text(text: str, path: Path) -> dict[str, Camera]:
    """Every camera of a COLMAP ``cameras.txt``, named by id."""
    try:
        # A plain file (every line well formed, every camera passing the checks) in arrays;
        # the loop below reads any other and names its first fault.
        return _colmap_columns.read_text(text, MODELS, _columns_maker())
    except (_colmap_columns.NotPlain, ValueError):
        pass
    out: dict[str, Camera] = {}
    # The text after the id → the camera checked for it, and the models made.
    made: dict[str, Camera] = {}
    models: dict[tuple[Any, ...], Model | None] = {}
    for i, raw in enumerate(text.splitlines(), 1):
        line = raw.strip()
        if not line or line[0] == "#":
            continue
        # The text after the id, as read for a camera before: that camera's checked fields
        # (only the id is new), without splitting the line into its tokens.
        head = line.split(None, 1)
        cam = made.get(head[1]) if len(head) == 2 and head[0].isdecimal() else None
        if cam is not None:
            key = str(int(head[0]))
            if int(head[0]) > MAX_ID or key in out:
                pass  # read in full below, which names the error
            else:
                out[key] = _renamed(cam, name=key)
                continue
        tok = line.split()
        if len(tok) < 4:
            raise FormatError(
                path,
                f"expected CAMERA_ID MODEL WIDTH HEIGHT PARAMS[], got {len(tok)} fields",
                field="camera",
                line=i,
            )
        cid_t, name, w_t, h_t = tok[:4]
        params = tok[4:]
        # str.isdecimal is _INT's \d+ (Unicode's Nd digits), without a regex per token.
        if not cid_t.isdecimal():
            _count(cid_t, path, "CAMERA_ID", i)
        cid = int(cid_t)
        if cid > MAX_ID:
            raise FormatError(path, f"camera id {cid} is out of range", field="CAMERA_ID", line=i)
        key = str(cid)
        if key in out:
            raise FormatError(
                path,
                f"camera {key} is defined twice (line {_first_line(text, key)})",
                field="CAMERA_ID",
                line=i,
            )
        cm = MODELS.get(name)
        if cm is None:
            raise FormatError(
                path,
                f"unknown camera model {name!r}; COLMAP's are {list(MODELS)}",
                field="MODEL",
                line=i,
            )
        if not (w_t.isdecimal() and h_t.isdecimal()):
            _count(w_t, path, "WIDTH", i)
            _count(h_t, path, "HEIGHT", i)
        w, h = int(w_t), int(h_t)
        if len(params) != len(cm.params):
            raise FormatError(
                path,
                f"{name}: expected {len(cm.params)} parameters ({', '.join(cm.params)}), got "
                f"{len(params)}",
                field="PARAMS",
                line=i,
            )
        values = [
            _number(t, path, f"{name} {p}", i) for t, p in zip(params, cm.params, strict=True)
        ]
        # The file's tokens as one string: a list of them took 600 bytes a camera, a third
        # of what 700,000 cameras of their own need.
        source = _colmap_columns.ColmapSource(name, " ".join(params), (w, h))
        try:
            cam = camera_from_colmap(name, (w, h), values, key, source, models)
        except ValueError as e:
            raise FormatError(path, str(e), field=f"camera {key}", line=i) from None
        if len(made) < MAX_SHARED and len(head) == 2:
            made[head[1]] = cam
        out[key] = cam
    return out


def _columns_maker() -> _colmap_columns.Make:
    """The constructor's camera of one row, for ``_colmap_columns`` (its prototypes and
    the rows its array checks leave to the constructor), sharing models as the loop does."""
    models: dict[tuple[Any, ...], Model | None] = {}

    def make(
        name: str, size: tuple[int, int], values: list[float], key: str, source: Mapping[str, Any]
    ) -> Camera:
        return camera_from_colmap(name, size, values, key, source, models)

    return make


def _first_line(text: str, key: str) -> int:
    """The line that first defines camera ``key`` (for the error on its second): found
    again on that error instead of kept for every camera."""
    for i, raw in enumerate(text.splitlines(), 1):
        tok = raw.split(None, 1)
        if tok and tok[0].isdecimal() and str(int(tok[0])) == key:
            return i
    raise AssertionError(f"camera {key} was read from no line")


def write_cameras_text(cameras: Mapping[str, Camera]) -> str:
    """COLMAP ``cameras.txt`` holding ``cameras`` (NotRepresentable for one it cannot)."""
    ids = _ids(cameras)
    rows = []
    for key, cam in cameras.items():
        name, tokens = _params_for_write(cam)
        rows.append(f"{ids[key]} {name} {cam.width} {cam.height} {' '.join(tokens)}".rstrip())
    return HEADER.format(n=len(rows)) + "".join(r + "\n" for r in rows)


def _detect_text(head: str, path: Path) -> bool:
    if "CAMERA_ID, MODEL, WIDTH, HEIGHT, PARAMS[]" in head:
        return True
    lines = [s for s in head.splitlines()[:200] if s.strip() and not s.lstrip().startswith("#")]
    if not lines:
        return False
    for s in lines[:5]:
        m = _LINE.fullmatch(s)
        if m is None or m.group(1) not in MODELS:
            return False
    return True


# --- cameras.bin ----------------------------------------------------------------------------


_BIN_HEAD = struct.Struct("<IiQQ")
#: A model id's parameters as float64 in cameras.bin, by the number of them.
_BIN_PARAMS = {n: struct.Struct("<" + "d" * n) for n in {len(m.params) for m in MODELS.values()}}


@without_gc
def read_cameras_binary(text: str, path: Path) -> dict[str, Camera]:
    """Every camera of a COLMAP ``cameras.bin`` (``text``: its bytes as latin-1)."""
    data = text.encode("latin-1")
    size = len(data)
    at = 0

    def short(n: int, what: str) -> FormatError:
        return FormatError(
            path, f"truncated at byte {at} (needs {n} more bytes for {what})", field=what
        )

    try:
        # One model's records, all passing the checks, in arrays (see read_cameras_text).
        return _colmap_columns.read_binary(data, MODELS_BY_ID, _columns_maker())
    except (_colmap_columns.NotPlain, ValueError):
        pass
    if size < 8:
        raise short(8, "number of cameras")
    (count,) = struct.unpack_from("<Q", data, 0)
    at = 8
    # Each camera takes at least 24 bytes: a count past that is a corrupt file, not a loop.
    if count * 24 > size:
        raise FormatError(path, f"claims {count} cameras in {size} bytes", field="count")
    out: dict[str, Camera] = {}
    # The bytes of (model id, width, height, parameters) → the camera checked for them.
    made: dict[bytes, Camera] = {}
    models: dict[tuple[Any, ...], Model | None] = {}
    head, isfinite = _BIN_HEAD, math.isfinite
    for i in range(count):
        if at + head.size > size:
            raise short(head.size, f"camera {i + 1}")
        cid, mid, w, h = head.unpack_from(data, at)
        cm = MODELS_BY_ID.get(mid)
        key = str(cid)
        if cm is None:
            raise FormatError(
                path,
                f"unknown model id {mid}; COLMAP's are 0..{max(MODELS_BY_ID)}",
                field=f"camera {key} model_id",
            )
        start = at + 4
        at += head.size
        fmt = _BIN_PARAMS[len(cm.params)]
        if at + fmt.size > size:
            raise short(fmt.size, f"camera {key} params")
        end = at + fmt.size
        if key in out:
            raise FormatError(path, f"camera {key} is defined twice", field="camera_id")
        shared = data[start:end]
        cam = made.get(shared)
        if cam is not None:
            out[key] = _renamed(cam, name=key)
            at = end
            continue
        values = list(fmt.unpack_from(data, at))
        at = end
        if not all(map(isfinite, values)):
            raise FormatError(path, f"non-finite parameter {values}", field=f"camera {key} params")
        # The doubles themselves (written back with repr): a string of them cost 2 µs a
        # camera.
        source = _colmap_columns.ColmapSource(cm.name, tuple(values), (w, h))
        try:
            cam = camera_from_colmap(cm.name, (w, h), values, key, source, models)
        except ValueError as e:
            raise FormatError(path, str(e), field=f"camera {key}") from None
        if len(made) < MAX_SHARED:
            made[shared] = cam
        out[key] = cam
    if at != size:
        raise FormatError(path, f"{size - at} bytes after the last camera", field="end")
    return out


def write_cameras_binary(cameras: Mapping[str, Camera]) -> str:
    """COLMAP ``cameras.bin`` holding ``cameras``, as latin-1 text (one char per byte)."""
    ids = _ids(cameras)
    parts = [struct.pack("<Q", len(cameras))]
    for key, cam in cameras.items():
        name, tokens = _params_for_write(cam)
        cm = MODELS[name]
        if cm.id is None:
            raise NotRepresentable(f"camera {key!r}: {name} has no id in cameras.bin")
        parts.append(struct.pack("<IiQQ", ids[key], cm.id, cam.width, cam.height))
        parts.append(struct.pack("<" + "d" * len(tokens), *(float(t) for t in tokens)))
    return b"".join(parts).decode("latin-1")


def _detect_binary(head: str, path: Path) -> bool:
    return path.name.lower().endswith("cameras.bin")


# --- representation ---------------------------------------------------------------------------


def _as_colmap(camera: Camera, extra_source: Mapping[str, Any] | None = None) -> Camera:
    name, values = colmap_params(camera)
    cam = camera_from_colmap(name, camera.size, values, camera.name)
    return replace(cam, source={"colmap_model": name, **(extra_source or {})})


def _fisheye_like(camera: Camera) -> bool:
    m = camera.model
    return m is not None and m.registry_name in (
        "kannala_brandt",
        "fov",
        "eucm",
        "thin_prism_fisheye",
        "rad_tan_thin_prism_fisheye",
    )


def represent(camera: Camera) -> Camera:
    """``camera`` as COLMAP holds it: exactly when a COLMAP model can (see the module
    docs), otherwise the best of OPENCV, FULL_OPENCV and OPENCV_FISHEYE fitted over the
    frame (the first within ``FIT_ACCEPT_PX``)."""
    if camera.skew == 0.0:
        try:
            return _as_colmap(camera)
        except NotRepresentable:
            pass
    brown: list[tuple[str, dict[str, int]]] = [
        ("brown", {"k": 2, "p": 2}),
        ("brown", {"k": 3, "d": 3, "p": 2}),
    ]
    fish: list[tuple[str, dict[str, int]]] = [("kannala_brandt", {"k": 4})]
    candidates = fish + brown if _fisheye_like(camera) else brown + fish
    return fit_best(camera, candidates, _as_colmap, "COLMAP")


# --- images.txt and model folders ---------------------------------------------------------


@dataclass(frozen=True)
class ColmapImage:
    """One image of a COLMAP ``images.bin``: ids as stored (uint32 image and camera ids),
    the pose cam_from_world (qvec w, x, y, z; tvec), the name and the 2-D points
    (``points``: a structured array of x, y as float64 and point3D_id as uint64)."""

    image_id: int
    qvec: tuple[float, float, float, float]
    tvec: tuple[float, float, float]
    camera_id: int
    name: str
    points: Any  # np.ndarray of POINT2D_DTYPE


#: One 2-D point of ``images.bin``: x, y (float64) and its point3D_id (uint64).
POINT2D_DTYPE = np.dtype([("x", "<f8"), ("y", "<f8"), ("id", "<u8")])
_IMAGE_HEAD = struct.Struct("<I7dI")
#: The fewest bytes an image takes in images.bin (head, empty name's NUL, point count).
_MIN_IMAGE = _IMAGE_HEAD.size + 1 + 8


def read_images_binary(path: str | Path) -> list[ColmapImage]:
    """Every image of a COLMAP ``images.bin`` (little-endian: uint64 count; per image
    uint32 image_id, qvec w x y z and tvec as float64, uint32 camera_id, the name ending in
    NUL, uint64 point count and per point x, y as float64 and uint64 point3D_id —
    ``ReadImagesBinary`` of COLMAP's ``scene/reconstruction_io_binary.cc``)."""

    p = Path(path)
    data = file_bytes(p, None)  # any size, but never a FIFO or a device
    at = 0

    def short(what: str, n: int) -> FormatError:
        return FormatError(
            p, f"truncated at byte {at} (needs {n} more bytes for {what})", field=what
        )

    if len(data) < 8:
        raise short("number of images", 8 - len(data))
    (count,) = struct.unpack_from("<Q", data, 0)
    at = 8
    if count * _MIN_IMAGE > len(data) - at:
        raise FormatError(p, f"claims {count} images in {len(data)} bytes", field="count")
    out: list[ColmapImage] = []
    ids: set[int] = set()
    names: set[str] = set()
    for i in range(count):
        what = f"image {i + 1}"
        if at + _IMAGE_HEAD.size > len(data):
            raise short(what, at + _IMAGE_HEAD.size - len(data))
        iid, qw, qx, qy, qz, tx, ty, tz, cid = _IMAGE_HEAD.unpack_from(data, at)
        what = f"image {i + 1} (id {iid})"
        if not all(math.isfinite(v) for v in (qw, qx, qy, qz, tx, ty, tz)):
            raise FormatError(p, f"non-finite pose at byte {at}", field=what)
        if iid in ids:
            raise FormatError(p, f"image id {iid} is defined twice (byte {at})", field=what)
        at += _IMAGE_HEAD.size
        end = data.find(b"\0", at)
        if end < 0:
            raise FormatError(
                p, f"truncated at byte {at} (the name has no terminating NUL)", field=what
            )
        name = data[at:end].decode("utf-8", "surrogateescape")
        if name in names:
            raise FormatError(p, f"image {name!r} is listed twice (byte {at})", field=what)
        at = end + 1
        what = f"image {i + 1} (id {iid}, {name!r})"
        if at + 8 > len(data):
            raise short(f"{what} number of 2-D points", at + 8 - len(data))
        (n,) = struct.unpack_from("<Q", data, at)
        at += 8
        if n * POINT2D_DTYPE.itemsize > len(data) - at:
            raise FormatError(
                p,
                f"truncated at byte {at} ({n} 2-D points need {n * POINT2D_DTYPE.itemsize} "
                f"bytes, {len(data) - at} left)",
                field=what,
            )
        pts = np.frombuffer(data, POINT2D_DTYPE, n, at).copy()
        at += n * POINT2D_DTYPE.itemsize
        out.append(ColmapImage(iid, (qw, qx, qy, qz), (tx, ty, tz), cid, name, pts))
        ids.add(iid)
        names.add(name)
    if at != len(data):
        raise FormatError(
            p, f"{len(data) - at} bytes after the last image (byte {at})", field="end"
        )
    return out


def write_images_binary(images: Sequence[ColmapImage]) -> bytes:
    """COLMAP ``images.bin`` holding ``images`` (the layout of :func:`read_images_binary`)."""
    parts = [struct.pack("<Q", len(images))]
    for im in images:
        parts.append(_IMAGE_HEAD.pack(im.image_id, *im.qvec, *im.tvec, im.camera_id))
        parts.append(im.name.encode("utf-8", "surrogateescape") + b"\0")
        pts = np.asarray(im.points, POINT2D_DTYPE)
        parts.append(struct.pack("<Q", len(pts)))
        parts.append(pts.tobytes())
    return b"".join(parts)


def read_colmap_images(path: str | Path) -> dict[str, str]:
    """Image name → camera id (as the camera's name in ``ld.read_all``: "1", "2", …) from
    a COLMAP ``images.txt`` or ``images.bin`` (by its ending). In ``images.txt`` the image
    name is the rest of the line after CAMERA_ID (COLMAP's own reader stops at the first
    space; names without spaces read the same)."""
    p = Path(path)
    if p.suffix.lower() == ".bin":
        return {im.name: str(im.camera_id) for im in read_images_binary(p)}

    text = file_bytes(p, None).decode("utf-8-sig", errors="surrogateescape")
    out: dict[str, str] = {}
    where: dict[str, int] = {}
    lines = text.splitlines()
    i = 0
    while i < len(lines):
        line = lines[i].strip()
        i += 1
        if not line or line.startswith("#"):
            continue
        tok = line.split(maxsplit=9)
        if len(tok) < 10:
            raise FormatError(
                p,
                f"expected IMAGE_ID QW QX QY QZ TX TY TZ CAMERA_ID NAME, got {len(tok)} fields",
                field="image",
                line=i,
            )
        _count(tok[0], p, "IMAGE_ID", i)
        for t, f in zip(tok[1:8], ("QW", "QX", "QY", "QZ", "TX", "TY", "TZ"), strict=True):
            _number(t, p, f, i)
        cid = str(_count(tok[8], p, "CAMERA_ID", i))
        name = tok[9].strip()
        if name in out:
            raise FormatError(
                p, f"image {name!r} is listed twice (line {where[name]})", field="NAME", line=i
            )
        out[name] = cid
        where[name] = i
        i += 1  # the POINTS2D line that follows every image line (possibly empty)
    return out


def _model_form(d: Path) -> str | None:
    """The form COLMAP reads a model folder in (``Reconstruction::Read``): binary where
    the binary files are there, else text — lensdist needs only the cameras and images
    files; a folder with cameras alone answers by its cameras file, binary first."""
    for ext in ("bin", "txt"):
        if (d / f"cameras.{ext}").is_file() and (d / f"images.{ext}").is_file():
            return ext
    for ext in ("bin", "txt"):
        if (d / f"cameras.{ext}").is_file():
            return ext
    return None


def colmap_cameras_file(model_dir: str | Path) -> tuple[Path, str]:
    """The cameras file of a COLMAP model folder and its format: ``cameras.bin``
    ("colmap-bin") where the folder holds a binary model, else ``cameras.txt`` ("colmap"),
    the form COLMAP's own reader takes when a folder holds both."""
    d = Path(model_dir)
    form = _model_form(d)
    if form is None:
        raise FormatError(d, "no cameras.txt or cameras.bin in this folder (not a COLMAP model)")
    return d / f"cameras.{form}", "colmap-bin" if form == "bin" else "colmap"


def colmap_images_file(model_dir: str | Path) -> Path:
    """The images file of a COLMAP model folder, in the form of its cameras file
    (:func:`colmap_cameras_file`), else the other; its ending gives its form."""
    d = Path(model_dir)
    form = _model_form(d) or "bin"
    for name in (f"images.{form}", "images.txt" if form == "bin" else "images.bin"):
        if (d / name).is_file():
            return d / name
    raise FormatError(d, "no images.txt or images.bin in this COLMAP model folder")


def _read_cameras(path: Path, fmt: str) -> dict[str, Camera]:
    """The cameras file of a model folder, read as ``ld.read_all(path, fmt)`` reads it (this
    module's own formats: no detection, no registry)."""
    return read_file(next(f for f in FORMATS if f.name == fmt), path)


def colmap_image_cameras(model_dir: str | Path) -> dict[str, Camera]:
    """Image name → its :class:`~lensdist.Camera` for a COLMAP model folder (the one
    holding ``cameras.txt`` or ``cameras.bin``, and ``images.txt`` or ``images.bin``)."""
    d = Path(model_dir)

    cams_path, fmt = colmap_cameras_file(d)
    cams = _read_cameras(cams_path, fmt)
    images_path = colmap_images_file(d)
    out = {}
    for image, cid in read_colmap_images(images_path).items():
        if cid not in cams:
            raise FormatError(
                images_path,
                f"image {image!r} uses camera {cid}, which {cams_path.name} does not define",
                field="CAMERA_ID",
            )
        out[image] = cams[cid]
    return out


def colmap_image_files(model_dir: str | Path, image_dir: str | Path) -> dict[str, Path]:
    """Image name → its file for the images of a COLMAP model folder under ``image_dir``.

    COLMAP names each image by its path relative to the image folder it was given
    (``--image_path``), subfolders included — a rig's ``left/0001.png`` and
    ``right/0001.png`` — and reads it from ``image_path / NAME``; so does this, and an
    undistorted image is written under the same NAME in the output folder, where the
    output ``images.txt`` (``images.bin``) names it. The files are not checked for
    existence here. A name that is absolute or climbs out with ``..`` is a
    ``FormatError``: it names no file under any image folder."""
    images_path = colmap_images_file(model_dir)
    root = Path(image_dir)
    out: dict[str, Path] = {}
    for name in read_colmap_images(images_path):
        parts = PurePosixPath(name.replace("\\", "/")).parts
        if not parts or parts[0] == "/" or ".." in parts or ":" in parts[0]:
            raise FormatError(
                images_path,
                f"image name {name!r} is not a path inside the image folder",
                field="NAME",
            )
        out[name] = root.joinpath(*parts)
    return out


# --- a model as a project of image batches (the registry's hooks) -----------------------

#: COLMAP's pixel origin is the corner of the first pixel, lensdist's (OpenCV's) its centre.
PIXEL_ORIGIN = 0.5
#: A model's files besides cameras and images, copied unchanged into the output model:
#: points3D, and the rigs and frames newer COLMAPs write.
MODEL_EXTRAS = ("points3D", "rigs", "frames")
#: The formats whose output cameras make an output model with the images file beside them.
_MODEL_FORMATS = ("colmap", "colmap-bin")


def _model_dir(project: Project) -> Path:
    return project.path if project.path.is_dir() else project.path.parent


def project_of(path: Path) -> Project | None:
    """The registry's project hook (``Format.image_cameras``): a model folder, or its
    cameras file with ``images.txt`` or ``images.bin`` beside it, as a project — its
    images by name (a path under the image folder) on their cameras, every camera by id.
    A cameras file alone is a camera file (None)."""

    d = path if path.is_dir() else path.parent
    if not path.is_dir() and not any((d / n).is_file() for n in ("images.txt", "images.bin")):
        return None
    cams_path, fmt = colmap_cameras_file(d)

    def image_files(image_dir: Path) -> dict[str, Path]:
        return colmap_image_files(d, image_dir)

    return Project(
        tool="colmap",
        path=path,
        images=colmap_image_cameras(d),
        cameras=_read_cameras(cams_path, fmt),
        # A folder's cameras are in the form COLMAP reads; a file's, its own.
        format=fmt if path.is_dir() else None,
        listing=colmap_images_file(d),
        files=tuple(e for e in d.iterdir() if e.is_file()),
        image_files=image_files,
    )


def _moved_points(cam: Camera, new: Camera, xy: np.ndarray) -> tuple[np.ndarray, int]:
    """COLMAP 2-D points ``xy`` (N×2, COLMAP's origin) of camera ``cam`` at their ideal
    positions in ``new``; a point with none keeps its position and is counted."""
    uv = cam.undistort_pixels(xy - PIXEL_ORIGIN, new)
    moved = np.asarray(uv, dtype=float) + PIXEL_ORIGIN
    ok = np.isfinite(moved).all(axis=1)
    moved[~ok] = xy[~ok]
    return moved, int((~ok).sum())


def images_for_outputs(
    model_dir: Path,
    cams: Mapping[str, Camera],
    news: Mapping[str, Camera],
    undistort: bool,
) -> tuple[str, bytes, int]:
    """The file name and content of the image list of a batch's output model, in the
    input's form (``images.txt`` or ``images.bin``), and the number of 2-D points left as
    they were: ids, names and poses as they were; with ``undistort``, every 2-D point of
    an image on camera id ``cams[id]`` moved to its ideal position in ``news[id]`` (a point
    with none keeps its position and is counted)."""
    path = colmap_images_file(model_dir)
    if path.suffix.lower() == ".bin":
        if not undistort:
            return path.name, path.read_bytes(), 0
        images = read_images_binary(path)
        bad = 0
        for im in images:
            if len(im.points):
                xy = np.stack([im.points["x"], im.points["y"]], axis=1)
                moved, n = _moved_points(cams[str(im.camera_id)], news[str(im.camera_id)], xy)
                bad += n
                im.points["x"], im.points["y"] = moved[:, 0], moved[:, 1]
        return path.name, write_images_binary(images), bad
    text = path.read_text(encoding="utf-8-sig", errors="surrogateescape")
    if not undistort:
        return path.name, text.encode("utf-8", "surrogateescape"), 0
    lines = text.splitlines()
    out: list[str] = []
    bad = 0
    i = 0
    while i < len(lines):
        line = lines[i]
        out.append(line)
        i += 1
        s = line.strip()
        if not s or s.startswith("#"):
            continue
        cid = s.split(maxsplit=9)[8]
        if i >= len(lines):
            break
        fields = lines[i].split()
        i += 1
        if not fields:
            out.append(lines[i - 1])
            continue
        if len(fields) % 3:
            raise FormatError(path, "expected POINTS2D as X Y POINT3D_ID triples", line=i)
        xy = np.array([[float(fields[j]), float(fields[j + 1])] for j in range(0, len(fields), 3)])
        moved, n = _moved_points(cams[cid], news[cid], xy)
        bad += n
        for k in range(len(moved)):
            fields[3 * k] = repr(float(moved[k, 0]))
            fields[3 * k + 1] = repr(float(moved[k, 1]))
        out.append(" ".join(fields))
    return path.name, ("\n".join(out) + "\n").encode("utf-8", "surrogateescape"), bad


def write_project(
    project: Project, camera_format: str, new_cameras: Mapping[str, Camera], undistort: bool
) -> ProjectFiles | None:
    """The registry's project hook (``Format.write_project``): where the outputs' cameras
    are a COLMAP cameras file, the rest of an output model beside it — the image list
    (:func:`images_for_outputs`) and the model's other files (:data:`MODEL_EXTRAS`, in the
    image list's form) unchanged, as ids and 3-D points are as they were."""
    if camera_format not in _MODEL_FORMATS:
        return None
    d = _model_dir(project)
    name, data, bad = images_for_outputs(d, project.cameras, new_cameras, undistort)
    ext = Path(name).suffix
    note = f"{bad} 2-D point(s) of {name} have no ideal position: kept as they were"
    return ProjectFiles(
        files=((name, data),),
        copies=tuple((d / (stem + ext), stem + ext) for stem in MODEL_EXTRAS),
        notes=(note,) if bad else (),
    )


FORMATS: tuple[Format, ...] = (
    Format(
        name="colmap",
        tool="COLMAP cameras.txt",
        extensions=("cameras.txt",),
        detect=_detect_text,
        read=read_cameras_text,
        write=write_cameras_text,
        represent=represent,
        multi=True,
        image_cameras=project_of,
        folders=True,
        write_project=write_project,
        summary="pixels from the corner of the first pixel (cx − 0.5 on reading); "
        "focal-normalized models, distortion direction but FOV and DIVISION (correction)",
    ),
    Format(
        name="colmap-bin",
        tool="COLMAP cameras.bin",
        extensions=("cameras.bin",),
        detect=_detect_binary,
        read=read_cameras_binary,
        write=write_cameras_binary,
        represent=represent,
        multi=True,
        image_cameras=project_of,
        folders=True,
        write_project=write_project,
        summary="cameras.txt's models and origin as little-endian binary",
        binary=True,
    ),
)

__all__ = [
    "FORMATS",
    "MODELS",
    "POINT2D_DTYPE",
    "ColmapImage",
    "camera_from_colmap",
    "colmap_cameras_file",
    "colmap_image_cameras",
    "colmap_image_files",
    "colmap_images_file",
    "colmap_params",
    "images_for_outputs",
    "read_colmap_images",
    "read_images_binary",
    "write_images_binary",
]
