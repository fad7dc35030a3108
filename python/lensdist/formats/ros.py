"""ROS camera_info YAML (``ros``): the calibration file ``camera_calibration`` writes
(``ost.yaml``) and ``camera_info_manager`` loads.

**Schema** (``camera_calibration_parsers/src/parse_yml.cpp`` in ros-perception/
image_common): ``image_width``, ``image_height``, ``camera_name``, and the matrices of a
``sensor_msgs/CameraInfo`` message as ``{rows, cols, data}`` maps: ``camera_matrix`` (K,
3×3), ``distortion_model``, ``distortion_coefficients`` (D, 1×n),
``rectification_matrix`` (R, 3×3) and ``projection_matrix`` (P, 3×4). As in the parser, a
missing ``distortion_model`` means ``plumb_bob`` and a missing ``camera_name`` "unknown".

**Conventions** (``sensor_msgs/msg/CameraInfo.msg`` and ``sensor_msgs/distortion_models.h``):
K is OpenCV's camera matrix of the raw (distorted) image, with OpenCV's pixel origin
(centre of the top-left pixel at (0, 0); ``image_geometry`` hands K and D to OpenCV
unchanged), so it is read as it is (skew = K[0,1]). D is OpenCV's vector in its order:

* ``plumb_bob``: k1, k2, t1, t2, k3 (4 values accepted too) — Brown, normalized,
  distortion direction;
* ``rational_polynomial``: k1, k2, t1, t2, k3, k4, k5, k6 — Brown with the denominator
  d1..d3 = k4..k6;
* ``equidistant`` (and ROS 2's ``fisheye``): k1..k4 of OpenCV's fisheye model
  (Kannala–Brandt).

Real files also hold other counts: a ``rational_polynomial`` D of 5 values (a camera's
``camera_info`` echoed from its driver, as in the fixture from zengletian1491/rgbd_tm).
``image_geometry`` (``PinholeCameraModel``, for plumb_bob and rational_polynomial alike)
hands D to OpenCV whatever its length, and OpenCV takes 4, 5, 8, 12 or 14 values: such a
D is read as those OpenCV coefficients — what ROS computes with — with a warning and
``source["note"]`` saying so, and written back with the model name and count read while
the camera is unchanged. Other counts are refused. An empty D is a camera without
distortion (a pinhole camera is written so).

**Kept**: R and P (the rectification and the projection of the rectified image) are
not part of the lens; they are kept in ``source`` and written back unchanged while the
camera still equals the one read. A new camera is written with R = I and P = [K | 0], the
monocular case of ``CameraInfo.msg``. So ``lensdist convert`` lists an R other than I or
a P other than [K | 0] as dropped — by any other format, and by ROS itself for a camera
that is no longer the one read (``camera_calibration`` writes the rectified camera,
``getOptimalNewCameraMatrix``'s, in P even for a single camera).

**Written** as ``camera_calibration_parsers`` writes it (same keys, same order), numbers
in the shortest repr that reads back to the same double; the camera's name is the
``camera_name``. One camera per file.

**Represented** (``ld.convert``): Brown within k1..k3, p1 p2 (plumb_bob) or with the
three-term denominator (rational_polynomial) exactly, Kannala–Brandt within k1..k4
exactly (equidistant); anything else fitted over the frame — to equidistant k1..k4 from a
fisheye/wide model, to rational_polynomial from a model with a denominator, otherwise to
plumb_bob.
"""

from __future__ import annotations

import re
import warnings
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
    Map,
    canonical_brown,
    canonical_fisheye,
    exact_or_none,
    fitted,
    kannala_brandt,
    line_of,
    load_yaml,
    mark,
    normalized,
    one_camera,
    opencv_vector,
    pinhole_k,
    require,
    yaml_name,
)

PLUMB_BOB_LENGTHS = (4, 5)
RATIONAL_LENGTHS = (8,)
#: What ``image_geometry`` accepts for either model: it passes D to OpenCV unchanged.
OPENCV_LENGTHS = (4, 5, 8, 12, 14)
FISHEYE_MODELS = ("equidistant", "fisheye")


def _matrix(root: Map, key: str, path: Path, shape: tuple[int, int] | None) -> list[float]:
    node = require(root, key, path)
    line = line_of(root, key)
    if not isinstance(node, Map):
        raise FormatError(path, "expected {rows, cols, data}", field=key, line=line)
    rows = integer(require(node, "rows", path, key), path, f"{key}.rows", line)
    cols = integer(require(node, "cols", path, key), path, f"{key}.cols", line)
    data = numbers(require(node, "data", path, key), path, f"{key}.data", line)
    if shape is not None and (rows, cols) != shape:
        raise FormatError(
            path, f"expected {shape[0]}×{shape[1]}, got {rows}×{cols}", field=key, line=line
        )
    if rows < 0 or cols < 0 or rows * cols != len(data):
        raise FormatError(
            path,
            f"{rows}×{cols} needs {rows * cols} values, got {len(data)}",
            field=f"{key}.data",
            line=line,
        )
    return data


def _raw(root: Map, key: str) -> list[str] | None:
    node = root.get(key)
    if isinstance(node, Map) and isinstance(node.get("data"), list):
        return [str(x).strip() for x in node["data"]]
    return None


def _extras(root: Map, k: tuple[float, ...]) -> dict[str, list[str]]:
    """The rectification and projection matrices, where they say more than the camera: a
    rotation other than the identity, a P other than [K | 0] (camera_calibration writes the
    rectified camera there, getOptimalNewCameraMatrix's, for a single camera too). Other
    formats have no place for them: ``lensdist convert`` lists them as dropped."""
    fx, skew, cx, fy, cy = k
    implied = {
        "rectification_matrix": [1.0, 0.0, 0.0, 0.0, 1.0, 0.0, 0.0, 0.0, 1.0],
        "projection_matrix": [fx, skew, cx, 0.0, 0.0, fy, cy, 0.0, 0.0, 0.0, 1.0, 0.0],
    }
    out = {}
    for key, same in implied.items():
        raw = _raw(root, key)
        if raw is not None and [float(v) for v in raw] != same:
            out[key] = raw
    return out


def _read(text: str, path: Path) -> dict[str, Camera]:
    root = load_yaml(text, path)
    if not isinstance(root, Map):
        raise FormatError(path, "expected a mapping of camera_info fields")
    width = integer(
        require(root, "image_width", path), path, "image_width", line_of(root, "image_width")
    )
    height = integer(
        require(root, "image_height", path), path, "image_height", line_of(root, "image_height")
    )
    name = str(root.get("camera_name", "unknown"))
    k = _matrix(root, "camera_matrix", path, (3, 3))
    fx, skew, cx, fy, cy = pinhole_k(k, path, "camera_matrix", line_of(root, "camera_matrix"))
    dm = str(root.get("distortion_model", "plumb_bob")).strip()
    d = _matrix(root, "distortion_coefficients", path, None)
    dline = line_of(root, "distortion_coefficients")
    model: Model | None = None
    note = ""
    if dm not in ("plumb_bob", "rational_polynomial", *FISHEYE_MODELS):
        raise FormatError(
            path,
            f"unknown distortion model {dm!r}; expected plumb_bob, rational_polynomial, "
            "equidistant or fisheye",
            field="distortion_model",
            line=line_of(root, "distortion_model"),
        )
    if d:
        if dm in FISHEYE_MODELS:
            model = kannala_brandt(d, path, "distortion_coefficients", dline)
        else:
            lengths = PLUMB_BOB_LENGTHS if dm == "plumb_bob" else RATIONAL_LENGTHS
            if len(d) not in OPENCV_LENGTHS:
                raise FormatError(
                    path,
                    f"{dm} has {' or '.join(map(str, lengths))} coefficients (image_geometry "
                    f"passes OpenCV's 4, 5, 8, 12 or 14), got {len(d)}",
                    field="distortion_coefficients",
                    line=dline,
                )
            if len(d) not in lengths:
                note = (
                    f"{path}:{dline}: {dm} with {len(d)} coefficients (it has "
                    f"{' or '.join(map(str, lengths))}): read as OpenCV's {len(d)} "
                    "coefficients, as image_geometry hands D to OpenCV"
                )
                warnings.warn(note, stacklevel=2)
            model = Brown.from_opencv(d)
    for key, shape in (("rectification_matrix", (3, 3)), ("projection_matrix", (3, 4))):
        if key in root:
            _matrix(root, key, path, shape)
    source: dict[str, Any] = {
        "format": "ros",
        "distortion_model": dm,
        "n_coeffs": len(d),
        "R": _raw(root, "rectification_matrix"),
        "P": _raw(root, "projection_matrix"),
    }
    extras = _extras(root, (fx, skew, cx, fy, cy))
    if extras:
        source["extras"] = extras
    if note:
        source["note"] = note
    try:
        cam = Camera(
            size=(width, height),
            fx=fx,
            fy=fy,
            cx=cx,
            cy=cy,
            skew=skew,
            model=model,
            name=name,
            convention="ros",
            source=source,
        )
    except ValueError as e:
        raise FormatError(path, str(e), field="image_width") from None
    source["as_read"] = replace(cam, source=None)
    return {name: cam}


def _distortion(cam: Camera) -> tuple[str, tuple[float, ...]]:
    m = cam.model
    if m is None:
        return "plumb_bob", ()
    if m.center is not None:
        raise NotRepresentable(f"camera {cam.name!r}: ROS has no centre of distortion")
    if m.registry_name == "kannala_brandt" and m.direction == "distortion" and len(m.params) <= 4:
        return "equidistant", tuple([*m.params.tolist(), 0.0, 0.0, 0.0, 0.0][:4])
    if m.registry_name != "brown":
        raise NotRepresentable(
            f"camera {cam.name!r}: ROS has no {m.registry_name} model (ld.convert fits one)"
        )
    b = m if isinstance(m, Brown) else Brown.from_params(m.params.tolist(), m.layout())
    if b.s or b.tilt:
        raise NotRepresentable(f"camera {cam.name!r}: ROS's models have no thin prism or tilt")
    if b.denominator:
        return "rational_polynomial", opencv_vector(b, RATIONAL_LENGTHS)
    return "plumb_bob", opencv_vector(b, PLUMB_BOB_LENGTHS)


def _mat(key: str, rows: int, cols: int, data: list[str]) -> list[str]:
    return [f"{key}:", f"  rows: {rows}", f"  cols: {cols}", "  data: [" + ", ".join(data) + "]"]


def _write(cameras: Mapping[str, Camera]) -> str:
    name, cam0 = one_camera(cameras, "ROS camera_info")
    cam = normalized(cam0)
    src = cam0.source or {}
    same = src.get("format") == "ros" and src.get("as_read") == cam0
    read_dm, n = src.get("distortion_model"), src.get("n_coeffs")
    if (
        same
        and isinstance(cam.model, Brown)
        and read_dm in ("plumb_bob", "rational_polynomial")
        and isinstance(n, int)
    ):
        # As read: a rational_polynomial D of 5 stays 5 (the same map, ROS's own words).
        dm, d = str(read_dm), opencv_vector(cam.model, (n,))
    else:
        dm, d = _distortion(cam)
    if same and src.get("distortion_model") == "fisheye" and dm == "equidistant":
        dm = "fisheye"
    k = [cam.fx, cam.skew, cam.cx, 0.0, cam.fy, cam.cy, 0.0, 0.0, 1.0]
    r = src.get("R") if same else None
    p = src.get("P") if same else None
    if r is None:
        r = [fmt(v) for v in (1.0, 0.0, 0.0, 0.0, 1.0, 0.0, 0.0, 0.0, 1.0)]
    if p is None:
        p = [fmt(v) for v in (cam.fx, cam.skew, cam.cx, 0.0, 0.0, cam.fy, cam.cy, 0.0)]
        p += [fmt(v) for v in (0.0, 0.0, 1.0, 0.0)]
    shown = yaml_name(name)
    lines = [
        f"image_width: {cam.width}",
        f"image_height: {cam.height}",
        f"camera_name: {shown}",
        *_mat("camera_matrix", 3, 3, [fmt(v) for v in k]),
        f"distortion_model: {dm}",
        *_mat("distortion_coefficients", 1, len(d), [fmt(v) for v in d]),
        *_mat("rectification_matrix", 3, 3, list(r)),
        *_mat("projection_matrix", 3, 4, list(p)),
    ]
    return "\n".join(lines) + "\n"


def _represent(camera: Camera) -> Camera:
    src = camera.source or {}
    if src.get("format") == "ros" and src.get("as_read") == camera:
        # A ROS file's own camera, unchanged: it is written back as read, its R and P
        # with it (so a conversion to ROS drops nothing of a ROS file).
        return camera

    def canon(c: Camera) -> Camera:
        m = c.model
        if m is not None and m.registry_name == "brown":
            has_d = m.layout().get("d", 0) > 0
            return canonical_brown(c, RATIONAL_LENGTHS if has_d else PLUMB_BOB_LENGTHS)
        return canonical_fisheye(c)

    for family, layout in (
        ("brown", {"k": 3, "d": 3, "p": 2}),
        ("kannala_brandt", {"k": 4}),
    ):
        exact = exact_or_none(camera, family, layout)
        if exact is not None:
            return mark(canon(exact), camera, "ros")
    m = camera.model
    assert m is not None
    if m.registry_name in WIDE:
        fit = fitted(camera, "kannala_brandt", {"k": 4})
    elif m.layout().get("d", 0) > 0:
        fit = fitted(camera, "brown", {"k": 3, "d": 3, "p": 2})
    else:
        fit = fitted(camera, "brown", {"k": 3, "p": 2})
    return mark(canon(fit), camera, "ros")


def _detect(head: str, path: Path) -> bool:
    return (
        "opencv-matrix" not in head
        and re.search(r"^camera_matrix\s*:", head, re.M) is not None
        and re.search(r"^distortion_coefficients\s*:", head, re.M) is not None
        and re.search(r"^image_width\s*:", head, re.M) is not None
    )


FORMATS: tuple[Format, ...] = (
    Format(
        name="ros",
        tool="ROS camera_info YAML (camera_calibration_parsers)",
        extensions=(".yaml", ".yml"),
        detect=_detect,
        read=_read,
        write=_write,
        represent=_represent,
        multi=False,
        summary="K, D (plumb_bob, rational_polynomial, equidistant), R, P; OpenCV's "
        "conventions: normalized, distortion direction, pixel centres at integers",
    ),
)
