"""ORB-SLAM settings files: ORB-SLAM2's (``orbslam2``) and ORB-SLAM3's (``orbslam3``).

**Files.** Both are OpenCV FileStorage YAML (a ``%YAML:1.0`` header, flat keys with dots:
``Camera.fx: 517.306408``) that the systems read with ``cv::FileStorage``; OpenCV's parser
also takes ``key:value`` without the space (``Viewer.PointSize:2``, ``data:[…]`` in
ORB-SLAM2's ``Examples/Stereo/EuRoC.yaml``), and so does lensdist.

* **ORB-SLAM2** (raulmur/ORB_SLAM2 ``src/Tracking.cc``, ``Tracking::Tracking``):
  ``Camera.fx``, ``Camera.fy``, ``Camera.cx``, ``Camera.cy`` and OpenCV's ``Camera.k1``,
  ``Camera.k2``, ``Camera.p1``, ``Camera.p2`` with ``Camera.k3`` used when non-zero — the
  vector ORB-SLAM2 hands to ``cv::undistortPoints``: ``ld.Brown`` k1 k2 (k3), p1 p2,
  distortion direction, normalized coordinates, OpenCV's pixel centres. A missing
  coefficient is 0, as ``cv::FileNode`` gives it. The camera is called ``"Camera"``.
  A stereo file's rectification blocks (``LEFT.K``, ``LEFT.D``, ``LEFT.width``,
  ``LEFT.height``, ``LEFT.R``, ``LEFT.P``, the same for ``RIGHT``; ``Examples/Stereo/
  stereo_euroc.cc`` feeds them to ``cv::initUndistortRectifyMap``) are the raw cameras:
  they are read as two more cameras, ``"LEFT"`` and ``"RIGHT"`` (D: OpenCV's 4, 5, 8, 12
  or 14 values), and ``Camera.*`` is then the rectified camera.
* **ORB-SLAM3** (UZ-SLAMLab/ORB_SLAM3): ``Camera.type`` ``"PinHole"``, ``"Rectified"`` or
  ``"KannalaBrandt8"``. Settings files of version 1.0 (``File.version: "1.0"``,
  ``src/Settings.cc``) name the cameras ``Camera1.*`` and ``Camera2.*`` (stereo); older
  ones (``Tracking::ParseCamParamFile``) ``Camera.*`` and ``Camera2.*``, with a PinHole
  stereo pair's raw cameras in ``LEFT``/``RIGHT`` blocks as ORB-SLAM2. The cameras are
  called by their prefix (``"Camera1"``, ``"Camera2"``; ``"Camera"`` in the older files).
  PinHole: k1, k2, p1, p2 and ``k3`` when present, as ORB-SLAM2; no ``k1`` means no
  distortion. Rectified: a pinhole without distortion. KannalaBrandt8: ``k1..k4`` of
  ``CameraModels/KannalaBrandt8.cpp``'s ``project``, θ_d = θ + k1θ³ + k2θ⁵ + k3θ⁷ + k4θ⁹,
  u = fx·θ_d·cos ψ + cx — lensdist's ``kannala_brandt`` (OpenCV's fisheye) k1..k4.

**Image size.** ``Camera.width`` / ``Camera.height`` (one size for both cameras). ORB-SLAM2
files often lack them (ORB-SLAM2 measures the images): the size given to ``ld.read(...,
image_size=(w, h))`` (the CLI's ``--image-size``) is taken, else the one the principal
point suggests, round(2·cx + 1) × round(2·cy + 1), marked ``source["size_estimated"]``
and not written back. ORB-SLAM3's ``Camera.newWidth`` / ``Camera.newHeight`` (it resizes
the images and scales the calibration) are kept, not applied: the camera is the
calibration at the original size.

**Numbers** are read as the file writes them (float64). Both systems store them as
``float`` (float32): at most 6e-8 of the value, 3e-5 px for fx = 500. ORB-SLAM3 1.0's
``Settings::readCamera2`` takes camera 2's KannalaBrandt8 coefficients from ``Camera1.k1..k4``;
lensdist reads ``Camera2.k1..k4`` as the file states them and warns when they differ from
camera 1's (ORB-SLAM3 1.0 then runs camera 2 with camera 1's).

**Kept.** Every other entry of the file (``Camera.fps``, ``Camera.bf``, ``Stereo.*``,
``IMU.*``, ``ORBextractor.*``, ``Viewer.*``, ``LEFT.R``/``LEFT.P`` …) is kept in ``source``
as its text and written back after the cameras, so a camera read, changed and written
still runs in ORB-SLAM. Values that depend on the camera (``Camera.bf`` = baseline · fx,
``LEFT.P``) are written back as they were: update them yourself when the camera changes.

**Written** as the system's own examples: ``%YAML:1.0``, then ``Camera.*`` (ORB-SLAM2), or
``File.version: "1.0"``, ``Camera.type`` and ``Camera1.*`` / ``Camera2.*`` (ORB-SLAM3; the
older layout when the camera was read from an older file), ``Camera.width`` /
``Camera.height``, numbers in the shortest repr that reads back to the same double (integers
for the size, as ORB-SLAM3 requires). Neither system has skew or a centre of distortion;
both cameras of an ORB-SLAM3 pair share one type and one size. ORB-SLAM2 holds only
Brown k1 k2 k3 p1 p2 (``"Camera"``, plus ``"LEFT"``/``"RIGHT"`` for a stereo file).

**Represented** (``ld.convert``): Brown within k1..k3, p1 p2 exactly (both), Kannala–Brandt
within k1..k4 exactly (ORB-SLAM3); anything else fitted over the frame with K's skew 0 — to
KannalaBrandt8 from a fisheye/wide model in ORB-SLAM3, otherwise to k1 k2 p1 p2 k3.
"""

from __future__ import annotations

import re
import warnings
from collections.abc import Callable, Mapping
from pathlib import Path
from typing import Any

from ..camera import Camera
from ..model.base import Model
from ..model.brown import Brown
from ._base import Format, FormatError, NotRepresentable
from ._fields import shortest as fmt
from ._fields import value_integer as integer
from ._fields import value_number as number
from .opencv import (
    WIDE,
    Map,
    brown_from_opencv,
    canonical_brown,
    canonical_fisheye,
    exact_or_none,
    fitted,
    kannala_brandt,
    line_of,
    load_yaml,
    mark,
    matrix,
    no_skew,
    normalized,
    opencv_vector,
    pinhole_k,
    size_from_principal_point,
)

#: ORB-SLAM3's camera types (``Settings::readCamera1``).
TYPES = ("PinHole", "Rectified", "KannalaBrandt8")
#: The per-camera keys this module reads and writes.
PINHOLE_KEYS = ("fx", "fy", "cx", "cy")
BROWN_KEYS = ("k1", "k2", "p1", "p2", "k3")
KB_KEYS = ("k1", "k2", "k3", "k4")
#: The rectification blocks of a stereo file that are a raw camera (R and P are kept).
RAW_CAMERAS = ("LEFT", "RIGHT")
RAW_KEYS = ("K", "D", "width", "height")
#: OpenCV's parser takes ``key:value``; YAML needs ``key: value``.
_TIGHT = re.compile(r"^(\s*[A-Za-z_][\w.]*):(?=[^\s:])", re.M)


# --- the file as a tree, and the entries kept --------------------------------------------


def load_settings(text: str, path: Path) -> Map:
    """An OpenCV FileStorage settings file as a :class:`Map` (line numbers kept)."""
    root = load_yaml(_TIGHT.sub(r"\1: ", text), path)
    if not isinstance(root, Map):
        raise FormatError(path, "expected a mapping of settings")
    return root


def kept_entries(text: str, root: Map, own: Callable[[str], bool]) -> list[str]:
    """The text of every top-level entry of ``root`` that ``own`` does not claim, in file
    order, each with the comment lines just above it."""
    lines = text.splitlines()
    keys = sorted((ln, k) for k in root if (ln := root.key_lines.get(k)) is not None and ln >= 1)
    starts = []
    for i, (ln, _) in enumerate(keys):
        floor = keys[i - 1][0] if i else 0
        s = ln
        while s - 1 > floor and (not lines[s - 2].strip() or lines[s - 2].lstrip().startswith("#")):
            s -= 1
        starts.append(s)
    out = []
    for i, (_, k) in enumerate(keys):
        end = starts[i + 1] - 1 if i + 1 < len(keys) else len(lines)
        if not own(k):
            out.append("\n".join(lines[starts[i] - 1 : end]).rstrip())
    return [e for e in out if e]


def _num(root: Map, key: str, path: Path, default: float | None = None) -> float:
    if key not in root:
        if default is not None:
            return default
        raise FormatError(path, "missing", field=key, line=root.line)
    return number(root[key], path, key, line_of(root, key))


def _string(root: Map, key: str, path: Path) -> str:
    v = root[key]
    if not isinstance(v, str):
        raise FormatError(path, "expected a name", field=key, line=line_of(root, key))
    return str(v).strip()


# --- reading -------------------------------------------------------------------------


def _size(
    root: Map, path: Path, cx: float, cy: float, given: tuple[int, int] | None
) -> tuple[tuple[int, int], bool]:
    if "Camera.width" in root or "Camera.height" in root:
        w = integer(_need(root, "Camera.width", path), path, "Camera.width")
        h = integer(_need(root, "Camera.height", path), path, "Camera.height")
        return (w, h), False
    if given is not None:
        return given, False
    return size_from_principal_point(cx, cy), True


def _need(root: Map, key: str, path: Path) -> Any:
    if key not in root:
        raise FormatError(path, "missing", field=key, line=root.line)
    return root[key]


def _brown(root: Map, prefix: str, path: Path, k3_if_nonzero: bool) -> Model | None:
    if not any(prefix + k in root for k in BROWN_KEYS):
        return None
    d = [_num(root, prefix + k, path, 0.0) for k in BROWN_KEYS[:4]]
    k3 = _num(root, prefix + "k3", path, 0.0)
    if (prefix + "k3" in root) and (k3 != 0.0 or not k3_if_nonzero):
        d.append(k3)
    return brown_from_opencv(d, path, prefix + "k1", line_of(root, prefix + "k1"))


def _camera(
    root: Map,
    path: Path,
    prefix: str,
    model: Model | None,
    given: tuple[int, int] | None,
    source: dict[str, Any],
) -> Camera:
    fx, fy, cx, cy = (_num(root, prefix + k, path) for k in PINHOLE_KEYS)
    size, estimated = _size(root, path, cx, cy, given)
    try:
        return Camera(
            size=size,
            fx=fx,
            fy=fy,
            cx=cx,
            cy=cy,
            model=model,
            name=prefix.rstrip("."),
            convention=source["format"],
            source={**source, "size_estimated": estimated},
        )
    except ValueError as e:
        raise FormatError(
            path, str(e), field=prefix + "fx", line=line_of(root, prefix + "fx")
        ) from None


def _raw_cameras(root: Map, path: Path, source: dict[str, Any]) -> dict[str, Camera]:
    """The LEFT / RIGHT rectification blocks' raw cameras (OpenCV K and D)."""
    out = {}
    for side in RAW_CAMERAS:
        if f"{side}.K" not in root:
            continue
        key = f"{side}.K"
        _, _, k = matrix(root[key], path, key, line_of(root, key))
        fx, skew, cx, fy, cy = pinhole_k(k, path, key, line_of(root, key))
        model = None
        if f"{side}.D" in root:
            dk = f"{side}.D"
            _, _, d = matrix(root[dk], path, dk, line_of(root, dk))
            model = brown_from_opencv(d, path, dk, line_of(root, dk))
        w = integer(_need(root, f"{side}.width", path), path, f"{side}.width")
        h = integer(_need(root, f"{side}.height", path), path, f"{side}.height")
        try:
            out[side] = Camera(
                size=(w, h),
                fx=fx,
                fy=fy,
                cx=cx,
                cy=cy,
                skew=skew,
                model=model,
                name=side,
                convention=source["format"],
                source={**source, "raw": True, "size_estimated": False},
            )
        except ValueError as e:
            raise FormatError(path, str(e), field=key, line=line_of(root, key)) from None
    return out


def _own_key(k: str, prefixes: tuple[str, ...]) -> bool:
    if k in ("File.version", "Camera.type", "Camera.width", "Camera.height"):
        return True
    for p in prefixes:
        if k.startswith(p) and k[len(p) :] in (*PINHOLE_KEYS, *BROWN_KEYS, *KB_KEYS):
            return True
    return any(k == f"{s}.{r}" for s in RAW_CAMERAS for r in RAW_KEYS)


def _read2(text: str, path: Path, size: tuple[int, int] | None = None) -> dict[str, Camera]:
    root = load_settings(text, path)
    kept = kept_entries(text, root, lambda k: _own_key(k, ("Camera.",)))
    src: dict[str, Any] = {"format": "orbslam2", "layout": "2", "kept": kept}
    cam = _camera(root, path, "Camera.", _brown(root, "Camera.", path, True), size, src)
    return {"Camera": cam, **_raw_cameras(root, path, src)}


def _read3(text: str, path: Path, size: tuple[int, int] | None = None) -> dict[str, Camera]:
    root = load_settings(text, path)
    if "Camera.type" not in root:
        raise FormatError(path, "missing: ORB-SLAM3 names the model", field="Camera.type")
    kind = _string(root, "Camera.type", path)
    if kind not in TYPES:
        raise FormatError(
            path,
            f"unknown camera type {kind!r}; ORB-SLAM3 knows {list(TYPES)}",
            field="Camera.type",
            line=line_of(root, "Camera.type"),
        )
    v1 = "File.version" in root and _string(root, "File.version", path) == "1.0"
    prefixes = ("Camera1.", "Camera2.") if v1 else ("Camera.", "Camera2.")
    kept = kept_entries(text, root, lambda k: _own_key(k, prefixes))
    src: dict[str, Any] = {
        "format": "orbslam3",
        "layout": "1.0" if v1 else "old",
        "type": kind,
        "kept": kept,
    }
    out: dict[str, Camera] = {}
    for i, prefix in enumerate(prefixes):
        if i and prefix + "fx" not in root:
            break
        model: Model | None = None
        if kind == "PinHole":
            model = _brown(root, prefix, path, False)
        elif kind == "KannalaBrandt8":
            ks = [_num(root, prefix + k, path) for k in KB_KEYS]
            model = kannala_brandt(ks, path, prefix + "k1", line_of(root, prefix + "k1"))
        cam = _camera(root, path, prefix, model, size, src)
        out[cam.name] = cam
    if v1 and kind == "KannalaBrandt8" and "Camera2" in out:
        a, b = out["Camera1"].model, out["Camera2"].model
        if a is not None and b is not None and list(a.params) != list(b.params):
            warnings.warn(
                f"{path}: ORB-SLAM3 1.0 runs camera 2 with Camera1.k1..k4 (Settings.cc, "
                "readCamera2); this file's Camera2.k1..k4 differ: read as the file states them",
                stacklevel=2,
            )
    out.update(_raw_cameras(root, path, src))
    return out


# --- writing -------------------------------------------------------------------------


def _model_lines(cam: Camera, prefix: str, fisheye_ok: bool) -> tuple[str, list[str]]:
    """(ORB-SLAM3 type, the camera's ``prefix`` lines) for a normalized camera."""
    no_skew(cam, "ORB-SLAM")
    lines = [f"{prefix}{k}: {fmt(v)}" for k, v in zip(PINHOLE_KEYS, _k(cam), strict=True)]
    m = cam.model
    if m is None:
        return "PinHole", lines
    if m.center is not None:
        raise NotRepresentable(f"camera {cam.name!r}: ORB-SLAM has no centre of distortion")
    if fisheye_ok and m.registry_name == "kannala_brandt" and m.direction == "distortion":
        if len(m.params) > 4:
            raise NotRepresentable(f"camera {cam.name!r}: KannalaBrandt8 holds k1..k4")
        ks = [*m.params.tolist(), 0.0, 0.0, 0.0, 0.0][:4]
        return "KannalaBrandt8", lines + [
            f"{prefix}{k}: {fmt(v)}" for k, v in zip(KB_KEYS, ks, strict=True)
        ]
    if m.registry_name != "brown":
        raise NotRepresentable(
            f"camera {cam.name!r}: ORB-SLAM has no {m.registry_name} model (ld.convert fits one)"
        )
    b = m if isinstance(m, Brown) else Brown.from_params(m.params.tolist(), m.layout())
    if b.denominator or b.s or b.tilt:
        raise NotRepresentable(
            f"camera {cam.name!r}: ORB-SLAM holds k1 k2 p1 p2 k3 (no denominator, prism, tilt)"
        )
    d = opencv_vector(b, (4, 5))
    names = BROWN_KEYS[: len(d)]
    return "PinHole", lines + [f"{prefix}{k}: {fmt(v)}" for k, v in zip(names, d, strict=True)]


def _k(cam: Camera) -> tuple[float, float, float, float]:
    return (cam.fx, cam.fy, cam.cx, cam.cy)


def _raw_lines(cam: Camera, side: str) -> list[str]:
    """A LEFT / RIGHT block: OpenCV's K and D, as ``cv::initUndistortRectifyMap`` takes."""
    k = [cam.fx, cam.skew, cam.cx, 0.0, cam.fy, cam.cy, 0.0, 0.0, 1.0]
    out = [f"{side}.height: {cam.height}", f"{side}.width: {cam.width}"]
    m = cam.model
    if m is not None:
        if m.registry_name != "brown" or m.center is not None:
            raise NotRepresentable(f"camera {side}: a rectification block holds OpenCV's D")
        b = m if isinstance(m, Brown) else Brown.from_params(m.params.tolist(), m.layout())
        d = opencv_vector(b)
        out += _matrix(f"{side}.D", 1, len(d), d)
    out += _matrix(f"{side}.K", 3, 3, k)
    return out


def _matrix(key: str, rows: int, cols: int, data: Any) -> list[str]:
    return [
        f"{key}: !!opencv-matrix",
        f"   rows: {rows}",
        f"   cols: {cols}",
        "   dt: d",
        "   data: [" + ", ".join(fmt(v) for v in data) + "]",
    ]


def _kept(cameras: Mapping[str, Camera], fmt_name: str) -> tuple[list[str], str | None]:
    for cam in cameras.values():
        src = cam.source or {}
        if src.get("format") == fmt_name:
            return list(src.get("kept") or []), src.get("layout")
    return [], None


def _size_lines(cams: list[Camera]) -> list[str]:
    sizes = {c.size for c in cams}
    if len(sizes) > 1:
        raise NotRepresentable(f"ORB-SLAM's cameras share Camera.width/height; got {sorted(sizes)}")
    c = cams[0]
    src = c.source or {}
    if src.get("size_estimated") and c.size == size_from_principal_point(c.cx, c.cy):
        return []  # the file had none: do not invent one
    return [f"Camera.width: {c.width}", f"Camera.height: {c.height}"]


def _split(cameras: Mapping[str, Camera]) -> tuple[list[tuple[str, Camera]], dict[str, Camera]]:
    raw = {n: c for n, c in cameras.items() if n in RAW_CAMERAS}
    main = [(n, normalized(c)) for n, c in cameras.items() if n not in RAW_CAMERAS]
    return main, {n: normalized(c) for n, c in raw.items()}


def _write2(cameras: Mapping[str, Camera]) -> str:
    main, raw = _split(cameras)
    if len(main) != 1:
        raise NotRepresentable(
            f"an ORB-SLAM2 file holds one camera (and LEFT/RIGHT raw ones); got {len(main)}"
        )
    (_, cam) = main[0]
    _, lines = _model_lines(cam, "Camera.", False)
    kept, _ = _kept(cameras, "orbslam2")
    out = ["%YAML:1.0", "", *lines, *_size_lines([cam])]
    for side in RAW_CAMERAS:
        if side in raw:
            out += ["", *_raw_lines(raw[side], side)]
    return "\n".join(out + kept).rstrip() + "\n"


def _write3(cameras: Mapping[str, Camera]) -> str:
    main, raw = _split(cameras)
    if not 1 <= len(main) <= 2:
        raise NotRepresentable(f"an ORB-SLAM3 file holds one or two cameras; got {len(main)}")
    kept, layout = _kept(cameras, "orbslam3")
    old = layout == "old"
    prefixes = ("Camera.", "Camera2.") if old else ("Camera1.", "Camera2.")
    types, blocks = [], []
    for (_, cam), prefix in zip(main, prefixes, strict=False):
        kind, lines = _model_lines(cam, prefix, True)
        types.append(kind)
        blocks += ["", *lines]
    if len(set(types)) > 1:
        raise NotRepresentable(f"ORB-SLAM3's two cameras share one Camera.type; got {types}")
    kind = types[0]
    src = main[0][1].source or {}
    if (
        kind == "PinHole"
        and src.get("type") == "Rectified"
        and all(c.model is None for _, c in main)
    ):
        kind = "Rectified"
    head = ["%YAML:1.0", ""] + ([] if old else ['File.version: "1.0"', ""])
    out = [*head, f'Camera.type: "{kind}"', *blocks, "", *_size_lines([c for _, c in main])]
    if raw and not old:
        raise NotRepresentable("ORB-SLAM3 1.0 files have no LEFT/RIGHT rectification blocks")
    for side in RAW_CAMERAS:
        if side in raw:
            out += ["", *_raw_lines(raw[side], side)]
    return "\n".join(out + kept).rstrip() + "\n"


# --- representing ----------------------------------------------------------------------


def _represent(fmt_name: str, fisheye: bool) -> Callable[[Camera], Camera]:
    def rep(camera: Camera) -> Camera:
        src = camera.source or {}
        keep = {
            k: src[k]
            for k in ("kept", "layout", "type")
            if src.get("format") == fmt_name and k in src
        }
        exact = exact_or_none(camera, "brown", {"k": 3, "p": 2}, skew=False)
        if exact is not None:
            return mark(canonical_brown(exact, (4, 5)), camera, fmt_name, format=fmt_name, **keep)
        if fisheye:
            exact = exact_or_none(camera, "kannala_brandt", {"k": 4}, skew=False)
            if exact is not None:
                return mark(canonical_fisheye(exact), camera, fmt_name, format=fmt_name, **keep)
        m = camera.model
        if fisheye and m is not None and m.registry_name in WIDE:
            fit = canonical_fisheye(fitted(camera, "kannala_brandt", {"k": 4}, skew=False))
        else:
            fit = canonical_brown(fitted(camera, "brown", {"k": 3, "p": 2}, skew=False), (4, 5))
        return mark(fit, camera, fmt_name, format=fmt_name, **keep)

    return rep


# --- detection -------------------------------------------------------------------------

_TYPE = re.compile(r"^Camera\.type\s*:", re.M)
_CAMERA = re.compile(r"^Camera\.fx\s*:", re.M)


def _detect2(head: str, path: Path) -> bool:
    return _CAMERA.search(head) is not None and _TYPE.search(head) is None


def _detect3(head: str, path: Path) -> bool:
    return _TYPE.search(head) is not None


def _read2_sized(text: str, path: Path, size: tuple[int, int]) -> dict[str, Camera]:
    return _read2(text, path, size)


def _read3_sized(text: str, path: Path, size: tuple[int, int]) -> dict[str, Camera]:
    return _read3(text, path, size)


FORMATS: tuple[Format, ...] = (
    Format(
        name="orbslam2",
        tool="ORB-SLAM2 settings YAML",
        extensions=(".yaml",),
        detect=_detect2,
        read=_read2,
        sized_read=_read2_sized,
        write=_write2,
        represent=_represent("orbslam2", fisheye=False),
        multi=True,
        summary="Camera.fx … Camera.k1 k2 p1 p2 (k3), LEFT/RIGHT raw cameras; OpenCV's "
        "conventions: normalized, distortion direction, pixel centres at integers",
    ),
    Format(
        name="orbslam3",
        tool="ORB-SLAM3 settings YAML",
        extensions=(".yaml",),
        detect=_detect3,
        read=_read3,
        sized_read=_read3_sized,
        write=_write3,
        represent=_represent("orbslam3", fisheye=True),
        multi=True,
        summary='Camera.type "PinHole"|"Rectified"|"KannalaBrandt8", Camera1.*/Camera2.* '
        "(1.0) or Camera.*; OpenCV's conventions and fisheye k1..k4",
    ),
)

__all__ = ["FORMATS", "kept_entries", "load_settings"]
