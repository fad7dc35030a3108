"""OpenCV FileStorage camera files: YAML (``opencv-yaml``), XML (``opencv-xml``) and JSON
(``opencv-json``).

**What a camera is in these files.** OpenCV has no camera-file schema of its own: programs
store the matrices ``cv::calibrateCamera`` returns under names of their choosing. lensdist
reads the namings OpenCV's own samples and documentation use:

* ``camera_matrix`` / ``distortion_coefficients`` with ``image_width`` / ``image_height``:
  the calibration sample (``samples/cpp/calibration.cpp``, whose output
  ``samples/data/intrinsics.yml``-style files such as ``left_intrinsics.yml`` are in
  ``examples/``);
* ``Camera_Matrix`` / ``Distortion_Coefficients`` with ``image_Width`` / ``image_Height``:
  the camera calibration tutorial of OpenCV 2.4 and 3.x
  (``samples/cpp/tutorial_code/calib3d/camera_calibration/camera_calibration.cpp``,
  "Camera calibration With OpenCV"; its 4.x version writes the calibration sample's
  names, and ``fisheye_model``);
* ``K`` / ``D``;
* several cameras, ``M1`` / ``D1``, ``M2`` / ``D2`` … (or ``K1`` / ``D1`` …): the stereo
  sample's ``intrinsics.yml`` (``samples/cpp/stereo_calib.cpp``). Each camera is named by
  its matrix's key ("M1", "M2"); a ``camera_name`` (``camera_name1`` …) key names it
  otherwise. A single camera of the other namings is called "camera" unless the file has
  a ``camera_name``.

The image size comes from ``image_width`` / ``image_height`` (per camera:
``image_width1`` …), the tutorial's ``image_Width`` / ``image_Height``, or a two-value
``image_size`` / ``imageSize``. **A file without one** (the stereo sample's) takes the size
given to ``ld.read(..., image_size=(w, h))`` (the CLI's ``--image-size``); without it, the
size the principal point suggests, round(2·cx + 1) × round(2·cy + 1), marked
``source["size_estimated"]`` — such a camera is written back without a size. Give the
real size before measuring anything over the frame.

**Conventions.** OpenCV's pixel origin — the centre of the top-left pixel is (0, 0) — is
lensdist's own, so K is taken as it is: fx = K[0,0], skew = K[0,1], cx = K[0,2],
fy = K[1,1], cy = K[1,2] (the last row must be 0 0 1). The distortion vector is OpenCV's
``(k1, k2, p1, p2[, k3[, k4, k5, k6[, s1, s2, s3, s4[, τx, τy]]]])`` (4, 5, 8, 12 or 14
values; OpenCV's ``calib3d`` documentation, "Detailed description"), a distortion model
(ideal → distorted) in focal-normalized coordinates: ``ld.Brown.from_opencv``; k4..k6 are
lensdist's denominator d1..d3.

**Fisheye.** ``cv::fisheye::calibrate`` returns four coefficients k1..k4 (Kannala–Brandt,
θ_d = θ(1 + k1θ² + k2θ⁴ + k3θ⁶ + k4θ⁸); OpenCV's ``calib3d_fisheye`` documentation) and
stores them like any 4-vector, so the vector alone cannot tell them from the pinhole
k1 k2 p1 p2. OpenCV's own calibration tutorial (4.x ``camera_calibration.cpp``,
``saveCameraParams``) marks them with ``fisheye_model: 1``. lensdist reads a 4-vector as
the **pinhole** k1 k2 p1 p2 — OpenCV's default reading — unless the file says so:
``fisheye_model`` non-zero, or ``distortion_model`` (or ``model``) ``fisheye`` /
``equidistant`` / ``kannala_brandt`` (ROS's and Kalibr's names); per camera of several,
``fisheye_model1`` … / ``distortion_model1`` …. A fisheye camera is written with
``fisheye_model: 1``, a pinhole one read from a file with the key with
``fisheye_model: 0``.

**Numbers** are parsed from the file's text with Python's ``float`` (``dt: f`` matrices
rounded to float32, as ``cv::FileStorage`` reads them), so every value equals what
``cv2.FileStorage(...).getNode(...).mat()`` returns, bit for bit; they are written with
the shortest repr that reads back to the same double. XML is parsed with ``defusedxml``
(entity declarations are refused); YAML aliases are refused. A YAML file as
``cv::FileStorage`` writes it (top-level keys, matrices and plain scalars only) is read
without a YAML parser, and a file of indexed cameras only (``K1``/``D1``/``image_width1``…)
is made in arrays (``formats/_opencv_plain.py``: 60 MB, 202,471 cameras, in a fraction of
the parser's time and memory); any other text goes to libyaml. The tree, the cameras and
the errors are the parser's (tested on fixtures and mutated files).

**Written**: one camera in the calibration sample's naming (``image_width``,
``image_height``, ``camera_matrix``, ``distortion_coefficients``; ``camera_name`` when the
camera is not called "camera"), or the tutorial's or ``K`` / ``D`` naming when the camera
was read from such a file; several cameras as ``M1`` / ``D1`` … with ``image_width1`` …
and ``camera_name1`` … where the name is not "M1" …. A pinhole camera (no model) is
written without a distortion vector and read back as one. Everything else the file held
(per-view errors, extrinsics, board sizes) is not kept. YAML is written with OpenCV's
``%YAML:1.0`` header and ``!!opencv-matrix`` tags, XML as ``<opencv_storage>`` with
``type_id="opencv-matrix"``, JSON as OpenCV's JSON FileStorage writes it; ``cv2.FileStorage``
reads all three.

**Represented** (``ld.convert``): a Brown distortion model in normalized units with at most
k1..k3, d1..d3, p1 p2, s1..s4 and the tilt exactly (trailing zero terms dropped); a
Kannala–Brandt model with at most four terms exactly, as fisheye. Anything else is fitted
over the frame: as fisheye k1..k4 when the source is a fisheye/wide model
(Kannala–Brandt with more terms, FOV, double sphere, EUCM, unified), as the rational
k1..k3 d1..d3 p1 p2 when the source has a denominator, otherwise as k1 k2 p1 p2 k3.
"""

from __future__ import annotations

import json
import re
from collections.abc import Callable, Mapping, Sequence
from dataclasses import replace
from pathlib import Path
from typing import Any

import numpy as np
import yaml

from ..camera import Camera
from ..model.base import Model
from ..model.brown import OPENCV_LENGTHS, Brown
from ..model.family import names_where
from ..model.registry import model as build_model
from . import _opencv_plain
from ._base import Format, FormatError, NotRepresentable
from ._fields import shortest, value_integer, value_number, value_numbers
from ._gc import without_gc
from ._represent import FITTED, exactly, fit_camera

# --- parsed values that remember where they came from ---------------------------------


class Str(str):
    """A scalar from the file, as its text, with its line (1-based; None when unknown)."""

    line: int | None = None


class Map(dict[str, Any]):
    """A mapping from the file: ``tag`` (e.g. "opencv-matrix"), its line and each key's."""

    tag: str | None = None
    line: int | None = None
    key_lines: dict[str, int | None]

    def __init__(self) -> None:
        super().__init__()
        self.key_lines = {}

    def line_of(self, key: str) -> int | None:
        return self.key_lines.get(key, self.line)


class Seq(list[Any]):
    """A sequence from the file, with its line."""

    line: int | None = None


def _str(text: str, line: int | None) -> Str:
    s = Str(text)
    s.line = line
    return s


#: Deeper nesting than this is not a camera file (and would only feed a recursion).
MAX_DEPTH = 64

# --- YAML -----------------------------------------------------------------------------


class _Loader(yaml.BaseLoader):
    """PyYAML's composer without aliases (a YAML alias bomb expands on the walk)."""

    def compose_node(self, parent: Any, index: Any) -> Any:
        if self.check_event(yaml.AliasEvent):
            event = self.peek_event()
            raise yaml.MarkedYAMLError(
                None, None, "YAML aliases are not allowed in a camera file", event.start_mark
            )
        return super().compose_node(parent, index)


_YAML_HEADER = re.compile(r"\A(\ufeff)?%YAML[: ]?\s*1\.\d+[^\n]*")


#: Bytes per step of the bracket scan of :func:`_refuse_deep_flow` (its int32 depths take
#: four times as much memory).
_SCAN_CHUNK = 1 << 22
_OPEN, _CLOSE = (ord("["), ord("{")), (ord("]"), ord("}"))
#: The flow depth past which a text is refused before it is parsed: well past
#: ``MAX_DEPTH`` (a file nested more deeply than that but less than this is parsed, and
#: a YAML error later in it is reported first, as PyYAML reports it), where parsing still
#: takes milliseconds (1,000 levels: 12 ms; 20,000: 2.7 s).
_PARSE_DEPTH = 1000


def _refuse_deep_flow(text: str, path: Path) -> None:
    """Refuses flow collections (``[`` ``{``) nested past ``_PARSE_DEPTH`` before a YAML
    parser sees them: libyaml and PyYAML rescan every open level at each token, so their
    time grows with the square of the depth (200,000 nested "[" — 400 kB — take minutes).
    Brackets inside quoted text and comments count too: the depth is an upper bound, and
    no camera file has a thousand unmatched brackets in its strings."""
    data = text.encode("utf-8", "surrogateescape")
    if data.count(b"[") + data.count(b"{") <= _PARSE_DEPTH:
        return
    depth = 0
    for at in range(0, len(data), _SCAN_CHUNK):
        v = np.frombuffer(data, np.uint8, min(_SCAN_CHUNK, len(data) - at), at)
        step = (v == _OPEN[0]).astype(np.int32)
        step += v == _OPEN[1]
        step -= v == _CLOSE[0]
        step -= v == _CLOSE[1]
        d = np.cumsum(step, dtype=np.int32)
        d += depth
        past = np.flatnonzero(d > _PARSE_DEPTH)
        if past.size:
            line = data.count(b"\n", 0, at + int(past[0])) + 1
            raise FormatError(path, "nested too deeply for a camera file", line=line)
        depth = int(d[-1]) if d.size else depth


@without_gc
def load_yaml(text: str, path: Path) -> Any:
    """The YAML document of ``text`` as :class:`Map` / :class:`Seq` / :class:`Str` — every
    scalar kept as its text (PyYAML's own typing reads ``1e-5`` as a string and ``0.`` as
    a float; here nothing is typed until a field asks for a number). OpenCV's
    ``%YAML:1.0`` header (not valid YAML) is blanked first, keeping the line numbers."""
    text = _YAML_HEADER.sub("", text, count=1)
    # What cv::FileStorage writes, without a parser (formats/_opencv_plain.py); any other
    # text goes to libyaml.
    plain = _opencv_plain.entries(text)
    if plain is not None:
        return _opencv_plain.tree(plain, Map, Seq, _str)
    _refuse_deep_flow(text, path)
    if _CParser is not None:
        return _load_events(text, path)
    loader = _Loader(text)
    try:
        node = _yaml_errors(path, loader.get_single_node)
    finally:
        loader.dispose()
    if node is None:
        raise FormatError(path, "empty file")
    return _walk(node, path, 0)


#: libyaml's parser, where PyYAML has it: its events are built into the tree here, in one
#: pass without recursion. Its own composer (CParser.get_single_node) recurses in C without
#: a limit and crashes the interpreter on a file of 100,000 nested "[", and PyYAML's
#: Python parser reads ~0.2 MB/s (a 60 MB file in minutes).
_CParser: Any = getattr(yaml, "CBaseLoader", None) if yaml.__with_libyaml__ else None
_NODE_EVENTS = (yaml.ScalarEvent, yaml.SequenceStartEvent, yaml.MappingStartEvent)


def _yaml_errors(path: Path, run: Callable[[], Any]) -> Any:
    try:
        return run()
    except yaml.MarkedYAMLError as e:
        mark = e.problem_mark or e.context_mark
        line = mark.line + 1 if mark is not None else None
        raise FormatError(path, f"not valid YAML: {e.problem or e}", line=line) from None
    except yaml.YAMLError as e:
        raise FormatError(path, f"not valid YAML: {e}") from None


def _load_events(text: str, path: Path) -> Any:
    """What ``_Loader`` + :func:`_walk` give, from libyaml's events: the same tree, lines,
    tags and errors — a YAML error anywhere in the stream (an alias, a duplicate anchor, a
    second document) before the first of the walk's (a depth past ``MAX_DEPTH``, a key
    that is not a scalar), as there the whole stream is composed before the walk."""
    parser = _CParser(text)
    try:
        return _yaml_errors(path, lambda: _compose_events(parser, path))
    finally:
        parser.dispose()


def _compose_events(parser: Any, path: Path) -> Any:
    get = parser.get_event
    scalar, seq_start = yaml.ScalarEvent, yaml.SequenceStartEvent
    ends = (yaml.SequenceEndEvent, yaml.MappingEndEvent)
    anchors: dict[str, Any] = {}

    def node_start(ev: Any) -> None:
        # PyYAML's composer: no alias, no anchor twice.
        mark: Any = ev.start_mark  # libyaml's Mark, which PyYAML's stubs do not name
        if type(ev) is yaml.AliasEvent:
            raise yaml.MarkedYAMLError(
                None, None, "YAML aliases are not allowed in a camera file", mark
            )
        a = ev.anchor
        if a is not None:
            if a in anchors:
                raise yaml.composer.ComposerError(
                    f"found duplicate anchor {a!r}; first occurrence",
                    anchors[a],
                    "second occurrence",
                    ev.start_mark,
                )
            anchors[a] = ev.start_mark

    get()  # StreamStartEvent
    if type(parser.peek_event()) is yaml.StreamEndEvent:
        raise FormatError(path, "empty file")
    get()  # DocumentStartEvent
    error: FormatError | None = None
    # Open collections: [the Map or Seq, is a Map, its pending key, that key's line].
    stack: list[list[Any]] = []
    root: Any = None
    root_mark: Any = None
    while True:
        ev = get()
        t = type(ev)
        if t in ends:
            value = stack.pop()[0]
        else:
            node_start(ev)
            line = ev.start_mark.line + 1
            if root_mark is None:
                root_mark = ev.start_mark
            top = stack[-1] if stack else None
            if top is not None and top[1] and top[2] is None:
                if t is not scalar:
                    error = FormatError(path, "a key that is not a plain name", line=line)
                    break
                top[2], top[3] = ev.value, line
                continue
            if len(stack) > MAX_DEPTH:
                error = FormatError(path, "nested too deeply for a camera file", line=line)
                break
            if t is scalar:
                value = _str(ev.value, line)
            elif t is seq_start:
                seq = Seq()
                seq.line = line
                stack.append([seq, False, None, None])
                continue
            else:
                m = Map()
                m.line = line
                tag = ev.tag
                if tag is None or tag == "!":
                    tag = "tag:yaml.org,2002:map"
                m.tag = tag.rsplit(":", 1)[-1] if tag.startswith("tag:yaml.org,2002:") else tag
                stack.append([m, True, None, None])
                continue
        if not stack:
            root = value
            break
        top = stack[-1]
        if top[1]:
            top[0][top[2]] = value
            top[0].key_lines[top[2]] = top[3]
            top[2] = None
        else:
            top[0].append(value)
    # The rest of the stream: its YAML errors come first, as they do in PyYAML's composer.
    while True:
        ev = get()
        t = type(ev)
        if t is yaml.StreamEndEvent:
            break
        if t is yaml.DocumentStartEvent:
            raise yaml.composer.ComposerError(
                "expected a single document in the stream",
                root_mark,
                "but found another document",
                ev.start_mark,
            )
        if t in _NODE_EVENTS or t is yaml.AliasEvent:
            node_start(ev)
    if error is not None:
        raise error
    return root


def _walk(node: Any, path: Path, depth: int) -> Any:
    line = node.start_mark.line + 1
    if depth > MAX_DEPTH:
        raise FormatError(path, "nested too deeply for a camera file", line=line)
    if isinstance(node, yaml.ScalarNode):
        return _str(node.value, line)
    if isinstance(node, yaml.SequenceNode):
        seq = Seq(_walk(v, path, depth + 1) for v in node.value)
        seq.line = line
        return seq
    m = Map()
    m.line = line
    tag = node.tag or ""
    m.tag = tag.rsplit(":", 1)[-1] if tag.startswith("tag:yaml.org,2002:") else tag
    for k, v in node.value:
        if not isinstance(k, yaml.ScalarNode):
            raise FormatError(path, "a key that is not a plain name", line=k.start_mark.line + 1)
        m[k.value] = _walk(v, path, depth + 1)
        m.key_lines[k.value] = k.start_mark.line + 1
    return m


# --- numbers --------------------------------------------------------------------------

#: The value parsers, now in ``_fields`` (one place for every format's numbers); the old
#: names are kept for one release (issue #22) for the modules and users that import them.
number = value_number
integer = value_integer
numbers = value_numbers
fmt = shortest


def require(m: Mapping[str, Any], key: str, path: Path, what: str = "") -> Any:
    if not isinstance(m, Mapping) or key not in m:
        line = m.line if isinstance(m, Map) else None
        raise FormatError(path, f"missing{(' in ' + what) if what else ''}", field=key, line=line)
    return m[key]


def line_of(m: Any, key: str) -> int | None:
    return m.line_of(key) if isinstance(m, Map) else None


# --- shared camera pieces (used by ros, kalibr, mrcal) ---------------------------------


def pinhole_k(k: Sequence[float], path: Path, field: str, line: int | None) -> tuple[float, ...]:
    """fx, skew, cx, fy, cy from a row-major 3×3 K (its second row starts 0, its last row
    is 0 0 1)."""
    if len(k) != 9:
        raise FormatError(path, f"expected 9 values (3×3), got {len(k)}", field=field, line=line)
    if k[3] != 0.0 or k[6] != 0.0 or k[7] != 0.0 or k[8] != 1.0:
        raise FormatError(
            path,
            f"not a camera matrix: expected [[fx, s, cx], [0, fy, cy], [0, 0, 1]], got {k}",
            field=field,
            line=line,
        )
    if k[0] == 0.0 or k[4] == 0.0:
        raise FormatError(path, "a focal length is zero", field=field, line=line)
    return (k[0], k[1], k[2], k[4], k[5])


def brown_from_opencv(d: Sequence[float], path: Path, field: str, line: int | None) -> Brown:
    if len(d) not in OPENCV_LENGTHS:
        raise FormatError(
            path,
            f"expected 4, 5, 8, 12 or 14 coefficients, got {len(d)}",
            field=field,
            line=line,
        )
    try:
        return Brown.from_opencv(list(d))
    except ValueError as e:
        raise FormatError(path, str(e), field=field, line=line) from None


def kannala_brandt(d: Sequence[float], path: Path, field: str, line: int | None) -> Model:
    if len(d) != 4:
        raise FormatError(
            path, f"a fisheye model has 4 coefficients, got {len(d)}", field=field, line=line
        )
    try:
        return build_model("kannala_brandt", list(d), "distortion")
    except ValueError as e:
        raise FormatError(path, str(e), field=field, line=line) from None


def opencv_vector(m: Brown, lengths: Sequence[int] = OPENCV_LENGTHS) -> tuple[float, ...]:
    """OpenCV's vector for ``m``: the shortest of ``lengths`` that reads back (with
    ``Brown.from_opencv``) to ``m`` itself, else the shortest that gives the same map.
    ``NotRepresentable`` when OpenCV's terms cannot hold it."""
    if len(m.k) > 3 or len(m.denominator) > 3 or len(m.s) > 4:
        raise NotRepresentable(
            f"OpenCV's vector holds k1..k3, k4..k6, s1..s4: this model has k={len(m.k)}, "
            f"d={len(m.denominator)}, s={len(m.s)}"
        )
    if len(m.p) == 4 and (m.p[2] != 0.0 or m.p[3] != 0.0):
        raise NotRepresentable("OpenCV has no p3, p4 (Metashape's decentering multiplier)")
    if m.direction != "distortion":
        raise NotRepresentable("OpenCV's models map ideal → distorted; this is a correction")
    k = (*m.k, 0.0, 0.0, 0.0)[:3]
    p = (*m.p, 0.0, 0.0)[:2]
    d = (*m.denominator, 0.0, 0.0, 0.0)[:3]
    s = (*m.s, 0.0, 0.0, 0.0, 0.0)[:4]
    t = (*m.tilt, 0.0, 0.0)[:2]
    full = (k[0], k[1], p[0], p[1], k[2], *d, *s, *t)
    fallback = None
    for n in lengths:
        if any(full[n:]):
            continue
        if Brown.from_opencv(full[:n]) == m:
            return full[:n]
        if fallback is None:
            fallback = full[:n]
    if fallback is None:
        raise NotRepresentable(f"needs {len(full)} coefficients; this file holds {list(lengths)}")
    return fallback


def trimmed(m: Model | None) -> Model | None:
    """``m`` with the terms that are zero and last in their group dropped (the same map):
    so a k3 = 0 from a 5-vector fits a 4-coefficient target exactly."""
    if m is None:
        return None
    if isinstance(m, Brown) or (m.registry_name == "brown" and m.center is None):
        b = m if isinstance(m, Brown) else Brown.from_params(m.params.tolist(), m.layout())
        k = list(b.k)
        while k and k[-1] == 0.0:
            k.pop()
        p = list(b.p)
        if len(p) == 4 and p[2] == 0.0 and p[3] == 0.0:
            p = p[:2]
        if p and not any(p):
            p = []
        d = list(b.denominator)
        while d and d[-1] == 0.0:
            d.pop()
        s = [] if not any(b.s) else list(b.s)
        t = [] if not any(b.tilt) else list(b.tilt)
        return Brown(k=k, p=p, denominator=d, s=s, tilt=t, direction=b.direction)
    if m.registry_name == "kannala_brandt" and m.center is None:
        k = list(m.params)
        while k and k[-1] == 0.0:
            k.pop()
        return build_model("kannala_brandt", k, m.direction, None, {"k": len(k)})
    return m


#: Models whose field of view a polynomial in r (Brown) does not follow: their fits go
#: to a fisheye target where the format has one.
WIDE = names_where("wide")  # the family table's ``Family.wide``


def exact_or_none(
    camera: Camera,
    family: str,
    layout: Mapping[str, int],
    direction: str = "distortion",
    skew: bool = True,
) -> Camera | None:
    """``camera`` in normalized units with its model (zero tail dropped) of ``family``
    within ``layout``, or ``None`` (always for a skewed camera when ``skew=False``: a
    format without skew can only hold it fitted)."""
    if not skew and camera.skew != 0.0:
        return None
    c = replace(camera, model=trimmed(camera.model))
    return exactly(c, family, direction, "normalized", layout)


def fitted(camera: Camera, family: str, layout: Mapping[str, int], skew: bool = True) -> Camera:
    """A fit of ``family`` at ``layout`` (distortion direction, normalized units); with
    ``skew=False`` K's skew is set to 0 and the fit absorbs what it can of the shear."""
    c = replace(camera, model=trimmed(camera.model))
    try:
        return fit_camera(
            c, family, "distortion", "normalized", layout, new_skew=None if skew else 0.0
        )
    except ValueError as e:
        raise NotRepresentable(str(e)) from None


def mark(camera: Camera, base: Camera, convention: str, **source: Any) -> Camera:
    """``camera`` named and labelled like ``base`` in ``convention``, its ``source`` the
    fit marker (if any) and ``source``."""
    src: dict[str, Any] = {}
    if (camera.source or {}).get(FITTED):
        src[FITTED] = True
    src.update(source)
    return replace(camera, name=base.name, convention=convention, source=src or None)


def no_skew(camera: Camera, tool: str) -> None:
    if camera.skew != 0.0:
        raise NotRepresentable(f"{tool} has no skew; camera {camera.name!r} has {camera.skew!r}")


def size_from_principal_point(cx: float, cy: float) -> tuple[int, int]:
    return (max(1, round(2 * cx + 1)), max(1, round(2 * cy + 1)))


def source_unchanged(camera: Camera, rebuild: Callable[[], Camera | None]) -> bool:
    """Whether ``camera`` still equals what its ``source`` gives (then its raw values can be
    written back)."""
    try:
        return rebuild() == camera
    except (FormatError, ValueError, KeyError, TypeError):
        return False


# --- OpenCV FileStorage: the three syntaxes into one tree ------------------------------


def _load_xml(text: str, path: Path) -> Map:
    from defusedxml import DefusedXmlException
    from defusedxml.ElementTree import ParseError, fromstring

    try:
        root = fromstring(text)
    except DefusedXmlException as e:
        raise FormatError(path, f"refused: {type(e).__name__} ({e})") from None
    except ParseError as e:
        pos = getattr(e, "position", None)
        raise FormatError(path, f"not valid XML: {e}", line=pos[0] if pos else None) from None
    if root.tag != "opencv_storage":
        raise FormatError(path, f"expected <opencv_storage>, got <{root.tag}>")
    return _xml_map(root, path, 0)


def _xml_map(el: Any, path: Path, depth: int) -> Map:
    if depth > MAX_DEPTH:
        raise FormatError(path, "nested too deeply for a camera file")
    m = Map()
    m.tag = el.get("type_id")
    for child in el:
        if len(child) or child.get("type_id"):
            v: Any = _xml_map(child, path, depth + 1)
        else:
            t = (child.text or "").strip()
            if child.tag == "data" or (" " in t and not t.startswith('"')) or "\n" in t:
                v = Seq(_str(x, None) for x in t.split())
            else:
                v = _str(t[1:-1] if len(t) >= 2 and t[0] == t[-1] == '"' else t, None)
        m[child.tag] = v
        m.key_lines[child.tag] = None
    return m


def _load_json(text: str, path: Path) -> Map:
    def pairs(items: list[tuple[str, Any]]) -> Map:
        m = Map()
        for k, v in items:
            m[k] = v
        tid = m.get("type_id")
        m.tag = tid if isinstance(tid, str) else None
        return m

    def bad_constant(name: str) -> Any:
        raise ValueError(f"{name} is not a number a camera file may hold")

    try:
        root = json.loads(
            text,
            object_pairs_hook=pairs,
            parse_float=lambda s: _str(s, None),
            parse_int=lambda s: _str(s, None),
            parse_constant=bad_constant,
        )
    except json.JSONDecodeError as e:
        raise FormatError(path, f"not valid JSON: {e.msg}", line=e.lineno) from None
    except (ValueError, RecursionError) as e:
        raise FormatError(path, f"not valid JSON: {e}") from None
    if not isinstance(root, Map):
        raise FormatError(path, "expected a JSON object at the top")
    return root


def _convert_lists(v: Any) -> Any:
    """JSON lists come back as plain lists: make them :class:`Seq`."""
    if isinstance(v, Map):
        for k in list(v):
            v[k] = _convert_lists(v[k])
        return v
    if isinstance(v, list) and not isinstance(v, Seq):
        s = Seq(_convert_lists(x) for x in v)
        return s
    return v


#: The FileStorage tags of a matrix (OpenCV 5 writes a 1-D array as an nd-matrix).
MATRIX_TAGS = ("opencv-matrix", "opencv-nd-matrix")


def matrix(v: Any, path: Path, field: str, line: int | None = None) -> tuple[int, int, list[float]]:
    """(rows, cols, data) of an ``opencv-matrix`` node."""
    line = getattr(v, "line", None) or line
    if not isinstance(v, Map) or v.tag not in MATRIX_TAGS:
        raise FormatError(path, "expected an opencv-matrix", field=field, line=line)
    if v.tag == "opencv-nd-matrix":  # OpenCV 5 stores a 1-D array so: sizes [n]
        sizes = numbers(require(v, "sizes", path, field), path, f"{field}.sizes", line)
        dims = [integer(x, path, f"{field}.sizes") for x in sizes]
        if not 1 <= len(dims) <= 2:
            raise FormatError(
                path, f"expected 1 or 2 dimensions, got {dims}", field=field, line=line
            )
        rows, cols = dims[0], (dims[1] if len(dims) == 2 else 1)
    else:
        rows = integer(require(v, "rows", path, field), path, f"{field}.rows")
        cols = integer(require(v, "cols", path, field), path, f"{field}.cols")
    dt = str(v.get("dt", "d")).strip()
    if dt not in ("d", "f", "i", "u", "s", "c", "w"):
        raise FormatError(path, f"unsupported element type {dt!r}", field=f"{field}.dt", line=line)
    data = numbers(require(v, "data", path, field), path, f"{field}.data", line)
    if rows < 0 or cols < 0 or rows * cols != len(data):
        raise FormatError(
            path,
            f"{rows}×{cols} needs {rows * cols} values, got {len(data)}",
            field=f"{field}.data",
            line=line,
        )
    if dt == "f":  # float32 storage: the value OpenCV holds is the float32 nearest the text
        data = [float(np.float32(x)) for x in data]
    return rows, cols, data


# --- OpenCV: finding the cameras --------------------------------------------------------

#: (style, matrix key, distortion key, width key, height key).
STYLES = (
    ("sample", "camera_matrix", "distortion_coefficients", "image_width", "image_height"),
    ("tutorial", "Camera_Matrix", "Distortion_Coefficients", "image_Width", "image_Height"),
    ("KD", "K", "D", "image_width", "image_height"),
)
_INDEXED = re.compile(r"([MK])(\d+)")
#: The keys a camera is read from (with a camera's index where there are several); the
#: file's other keys (board, nframes, per-view errors, extrinsics, a stereo pair's R, T)
#: are no camera's: kept as ``source["extras"]`` (formats/_extras.py), not written back.
CAMERA_KEYS = re.compile(
    r"(camera_matrix|Camera_Matrix|distortion_coefficients|Distortion_Coefficients|[MKD]\d*"
    r"|image_[wW]idth|image_[hH]eight|image_size|imageSize|camera_name|fisheye_model"
    r"|distortion_model|model)\d*"
)
FISHEYE_NAMES = ("fisheye", "equidistant", "kannala_brandt", "kannala-brandt")
PINHOLE_NAMES = ("pinhole", "plumb_bob", "radtan", "rational_polynomial", "brown", "opencv")


def _size(root: Map, wkey: str, hkey: str, suffix: str, path: Path) -> tuple[int, int] | None:
    for w, h in ((wkey + suffix, hkey + suffix), ("image_width" + suffix, "image_height" + suffix)):
        if w in root or h in root:
            width = integer(require(root, w, path), path, w, line_of(root, w))
            height = integer(require(root, h, path), path, h, line_of(root, h))
            return (width, height)
    for key in ("image_size" + suffix, "imageSize" + suffix):
        if key in root:
            v = root[key]
            vals = numbers(v, path, key, line_of(root, key))
            if len(vals) != 2:
                raise FormatError(
                    path, "expected [width, height]", field=key, line=line_of(root, key)
                )
            return (integer(vals[0], path, key), integer(vals[1], path, key))
    return None


def _is_fisheye(root: Map, suffix: str, path: Path) -> bool:
    for key in ("fisheye_model" + suffix, "fisheye_model"):
        if key in root:
            return integer(root[key], path, key, line_of(root, key)) != 0
    for key in ("distortion_model" + suffix, "model" + suffix, "distortion_model", "model"):
        if key in root:
            v = root[key]
            if not isinstance(v, str):
                raise FormatError(path, "expected a name", field=key, line=line_of(root, key))
            name = v.strip().lower()
            if name in FISHEYE_NAMES:
                return True
            if name in PINHOLE_NAMES:
                return False
            if key.startswith("model"):
                continue  # "model" may name the camera's make: only a model name counts
            raise FormatError(
                path,
                f"unknown distortion model {str(v)!r}; expected one of "
                f"{list(FISHEYE_NAMES + PINHOLE_NAMES)}",
                field=key,
                line=line_of(root, key),
            )
    return False


def _camera(
    root: Map,
    path: Path,
    fmt_name: str,
    style: str,
    mkey: str,
    dkey: str,
    wkey: str,
    hkey: str,
    suffix: str,
    default_name: str,
    image_size: tuple[int, int] | None = None,
) -> Camera:
    _, _, kdata = matrix(root[mkey], path, mkey, line_of(root, mkey))
    fx, skew, cx, fy, cy = pinhole_k(kdata, path, mkey, line_of(root, mkey))
    model: Model | None = None
    n_coeffs = 0
    if dkey in root:
        _, _, d = matrix(root[dkey], path, dkey, line_of(root, dkey))
        n_coeffs = len(d)
        if _is_fisheye(root, suffix, path):
            model = kannala_brandt(d, path, dkey, line_of(root, dkey))
        else:
            model = brown_from_opencv(d, path, dkey, line_of(root, dkey))
    size = _size(root, wkey, hkey, suffix, path) or image_size
    estimated = size is None
    if size is None:
        size = size_from_principal_point(cx, cy)
    name_key = "camera_name" + suffix
    name = default_name
    if name_key in root:
        v = root[name_key]
        if not isinstance(v, str):
            raise FormatError(path, "expected a name", field=name_key, line=line_of(root, name_key))
        name = str(v)
    try:
        return Camera(
            size=size,
            fx=fx,
            fy=fy,
            cx=cx,
            cy=cy,
            skew=skew,
            model=model,
            name=name,
            convention="opencv",
            source={
                "format": fmt_name,
                "style": style,
                "n_coeffs": n_coeffs,
                "size_estimated": estimated,
                "fisheye_key": _root_facts(root)[0],
                "extras": _root_facts(root)[1],
            },
        )
    except ValueError as e:
        raise FormatError(path, str(e), field=mkey, line=line_of(root, mkey)) from None


def _root_facts(root: Map) -> tuple[bool, dict[str, Any]]:
    """(whether a key names a fisheye model, the keys no camera is read from): the same for
    every camera of the file, so found once per file — a file of n indexed cameras has ~4n
    keys, and a scan per camera made reading it quadratic. The dict is shared by the
    cameras, read-only like the rest of ``source``."""
    facts: tuple[bool, dict[str, Any]] | None = root.__dict__.get("_camera_facts")
    if facts is None:
        facts = (
            any(k.startswith("fisheye_model") for k in root),
            {k: v for k, v in root.items() if not CAMERA_KEYS.fullmatch(k)},
        )
        root.__dict__["_camera_facts"] = facts
    return facts


@without_gc
def cameras_from_storage(
    root: Map, path: Path, fmt_name: str, image_size: tuple[int, int] | None = None
) -> dict[str, Camera]:
    """Every camera of an OpenCV FileStorage tree (see the module's documentation);
    ``image_size`` for the cameras whose size the file does not state."""
    if not isinstance(root, Map):
        raise FormatError(path, "expected a mapping of names at the top of the file")
    out: dict[str, Camera] = {}
    for style, mkey, dkey, wkey, hkey in STYLES:
        if mkey in root:
            cam = _camera(
                root, path, fmt_name, style, mkey, dkey, wkey, hkey, "", "camera", image_size
            )
            out[cam.name] = cam
            return out
        if dkey in root and style != "KD":
            raise FormatError(path, f"{dkey} without {mkey}", field=mkey)
    for key in root:
        m = _INDEXED.fullmatch(key)
        if m is None or not isinstance(root[key], Map) or root[key].tag not in MATRIX_TAGS:
            continue
        n = m.group(2)
        cam = _camera(
            root,
            path,
            fmt_name,
            "indexed",
            key,
            "D" + n,
            "image_width",
            "image_height",
            n,
            key,
            image_size,
        )
        if cam.name in out:
            raise FormatError(path, f"two cameras named {cam.name!r}", field=key)
        out[cam.name] = cam
    if not out:
        keys = [k for k, v in root.items() if isinstance(v, Map) and v.tag in MATRIX_TAGS]
        raise FormatError(
            path,
            "no camera matrix: expected camera_matrix, Camera_Matrix, K or M1/D1… "
            f"(the file's matrices are {keys})",
            field="camera_matrix",
        )
    return out


def _read_yaml(text: str, path: Path, size: tuple[int, int] | None = None) -> dict[str, Camera]:
    items = _opencv_plain.entries(_YAML_HEADER.sub("", text, count=1))
    if items is not None:
        # A file of indexed cameras only, in arrays (formats/_opencv_plain.py); any other
        # is read from its tree.
        def make(own: list[_opencv_plain.Entry], key: str, n: str) -> Camera:
            root = _opencv_plain.tree(own, Map, Seq, _str)
            d = "D" + n
            return _camera(
                root,
                path,
                "opencv-yaml",
                "indexed",
                key,
                d,
                "image_width",
                "image_height",
                n,
                key,
                size,
            )

        cams = _opencv_plain.indexed_cameras(items, make)
        if cams is not None:
            return cams
        # Another plain file: its tree from the entries already scanned (load_yaml would
        # scan the text again).
        root = _opencv_plain.tree(items, Map, Seq, _str)
        return cameras_from_storage(root, path, "opencv-yaml", size)
    return cameras_from_storage(load_yaml(text, path), path, "opencv-yaml", size)


def _read_xml(text: str, path: Path, size: tuple[int, int] | None = None) -> dict[str, Camera]:
    return cameras_from_storage(_load_xml(text, path), path, "opencv-xml", size)


def _read_json(text: str, path: Path, size: tuple[int, int] | None = None) -> dict[str, Camera]:
    tree = _convert_lists(_load_json(text, path))
    return cameras_from_storage(tree, path, "opencv-json", size)


# --- OpenCV: writing ------------------------------------------------------------------


def _distortion(camera: Camera) -> tuple[tuple[float, ...] | None, bool]:
    """(OpenCV's vector or None, fisheye?) for a camera in normalized units."""
    m = camera.model
    if m is None:
        return None, False
    if m.center is not None:
        raise NotRepresentable(f"camera {camera.name!r}: OpenCV has no centre of distortion")
    if m.registry_name == "kannala_brandt":
        if m.direction != "distortion" or len(m.params) > 4:
            raise NotRepresentable(
                f"camera {camera.name!r}: OpenCV's fisheye holds k1..k4 in the distortion direction"
            )
        return tuple([*m.params.tolist(), 0.0, 0.0, 0.0, 0.0][:4]), True
    if m.registry_name != "brown":
        raise NotRepresentable(
            f"camera {camera.name!r}: OpenCV has no {m.registry_name} model (ld.convert fits one)"
        )
    b = m if isinstance(m, Brown) else Brown.from_params(m.params.tolist(), m.layout())
    return opencv_vector(b), False


def normalized(camera: Camera) -> Camera:
    """``camera`` in focal-normalized units, which the YAML tools' files hold (OpenCV, ROS,
    ORB-SLAM, camodocal, mrcal); a model that cannot be put there is NotRepresentable."""
    if camera.units == "normalized":
        return camera
    try:
        return camera.with_units("normalized")
    except ValueError as e:
        raise NotRepresentable(str(e)) from None


def one_camera(cameras: Mapping[str, Camera], what: str) -> tuple[str, Camera]:
    """The one (name, camera) a single-camera file holds (``what`` names the file)."""
    if len(cameras) != 1:
        raise ValueError(f"{what} holds one camera; got {len(cameras)}")
    ((name, cam),) = cameras.items()
    return name, cam


#: A name YAML reads back as the same string without quotes.
_PLAIN_NAME = re.compile(r"[A-Za-z_][A-Za-z0-9_./-]*")


def yaml_name(name: str) -> str:
    """``name`` as a YAML scalar: bare where that reads back as the same string, else
    JSON-quoted (JSON strings are YAML)."""
    return name if _PLAIN_NAME.fullmatch(name) else json.dumps(name)


#: (name, value) where value is int, str, or ("matrix", rows, cols, data).
Entry = tuple[str, Any]


def _entries(cameras: Mapping[str, Camera]) -> list[Entry]:
    out: list[Entry] = []
    items = list(cameras.items())
    for i, (name, cam0) in enumerate(items, start=1):
        cam = normalized(cam0)
        d, fisheye = _distortion(cam)
        src = cam0.source or {}
        estimated = bool(src.get("size_estimated")) and cam.size == size_from_principal_point(
            cam.cx, cam.cy
        )
        k = (cam.fx, cam.skew, cam.cx, 0.0, cam.fy, cam.cy, 0.0, 0.0, 1.0)
        if len(items) == 1:
            style = src.get("style", "sample")
            row = {s[0]: s for s in STYLES}.get(style, STYLES[0])
            _, mkey, dkey, wkey, hkey = row
            suffix = ""
            default = "camera"
        else:
            mkey, dkey, wkey, hkey, suffix = f"M{i}", f"D{i}", "image_width", "image_height", str(i)
            default = mkey
        if not estimated:
            out += [(wkey + suffix, cam.width), (hkey + suffix, cam.height)]
        if name != default:
            out.append(("camera_name" + suffix, name))
        if fisheye or (src.get("fisheye_key") and d is not None):
            out.append(("fisheye_model" + suffix, 1 if fisheye else 0))
        out.append((mkey, ("matrix", 3, 3, k)))
        if d is not None:
            out.append((dkey, ("matrix", len(d), 1, d)))
    return out


def _cv_num(x: float) -> str:
    return fmt(x)


def _write_yaml(cameras: Mapping[str, Camera]) -> str:
    lines = ["%YAML:1.0", "---"]
    for key, v in _entries(cameras):
        if isinstance(v, tuple):
            _, rows, cols, data = v
            lines += [
                f"{key}: !!opencv-matrix",
                f"   rows: {rows}",
                f"   cols: {cols}",
                "   dt: d",
                "   data: [ " + ", ".join(_cv_num(x) for x in data) + " ]",
            ]
        elif isinstance(v, str):
            lines.append(f"{key}: {json.dumps(v)}")
        else:
            lines.append(f"{key}: {v}")
    return "\n".join(lines) + "\n"


def _xml_text(s: str) -> str:
    return s.replace("&", "&amp;").replace("<", "&lt;").replace(">", "&gt;")


def _write_xml(cameras: Mapping[str, Camera]) -> str:
    lines = ['<?xml version="1.0"?>', "<opencv_storage>"]
    for key, v in _entries(cameras):
        if isinstance(v, tuple):
            _, rows, cols, data = v
            lines += [
                f'<{key} type_id="opencv-matrix">',
                f"  <rows>{rows}</rows>",
                f"  <cols>{cols}</cols>",
                "  <dt>d</dt>",
                "  <data>",
                "    " + " ".join(_cv_num(x) for x in data) + f"</data></{key}>",
            ]
        elif isinstance(v, str):
            lines.append(f'<{key}>"{_xml_text(v)}"</{key}>')
        else:
            lines.append(f"<{key}>{v}</{key}>")
    lines.append("</opencv_storage>")
    return "\n".join(lines) + "\n"


def _write_json(cameras: Mapping[str, Camera]) -> str:
    parts = []
    for key, v in _entries(cameras):
        if isinstance(v, tuple):
            _, rows, cols, data = v
            body = ",\n".join(
                [
                    '        "type_id": "opencv-matrix"',
                    f'        "rows": {rows}',
                    f'        "cols": {cols}',
                    '        "dt": "d"',
                    '        "data": [ ' + ", ".join(_cv_num(x) for x in data) + " ]",
                ]
            )
            parts.append(f"    {json.dumps(key)}: {{\n{body}\n    }}")
        else:
            parts.append(f"    {json.dumps(key)}: {json.dumps(v)}")
    return "{\n" + ",\n".join(parts) + "\n}\n"


# --- OpenCV: representing -------------------------------------------------------------

OPENCV_BROWN = {"k": 3, "d": 3, "p": 2, "s": 4, "tilt": 2}


def canonical_brown(camera: Camera, lengths: Sequence[int] = OPENCV_LENGTHS) -> Camera:
    """``camera``'s Brown model as the file's vector reads back."""
    m = camera.model
    if m is None or m.registry_name != "brown":
        return camera
    b = m if isinstance(m, Brown) else Brown.from_params(m.params.tolist(), m.layout())
    return replace(camera, model=Brown.from_opencv(opencv_vector(b, lengths)))


def canonical_fisheye(camera: Camera) -> Camera:
    m = camera.model
    if m is None or m.registry_name != "kannala_brandt":
        return camera
    k = [*m.params.tolist(), 0.0, 0.0, 0.0, 0.0][:4]
    return replace(camera, model=build_model("kannala_brandt", k, "distortion"))


def _represent(camera: Camera) -> Camera:
    exact = exact_or_none(camera, "brown", OPENCV_BROWN)
    if exact is not None:
        return mark(canonical_brown(exact), camera, "opencv")
    exact = exact_or_none(camera, "kannala_brandt", {"k": 4})
    if exact is not None:
        return mark(canonical_fisheye(exact), camera, "opencv")
    m = camera.model
    assert m is not None
    if m.registry_name in WIDE:
        return mark(canonical_fisheye(fitted(camera, "kannala_brandt", {"k": 4})), camera, "opencv")
    if m.layout().get("d", 0) > 0:
        fit = fitted(camera, "brown", {"k": 3, "d": 3, "p": 2})
    else:
        fit = fitted(camera, "brown", {"k": 3, "p": 2})
    return mark(canonical_brown(fit), camera, "opencv")


# --- detection ------------------------------------------------------------------------


def _detect_yaml(head: str, path: Path) -> bool:
    return re.search(r"opencv-(nd-)?matrix", head) is not None and not head.lstrip().startswith(
        ("<", "{")
    )


def _detect_xml(head: str, path: Path) -> bool:
    return "<opencv_storage" in head


def _detect_json(head: str, path: Path) -> bool:
    return (
        head.lstrip().startswith("{")
        and re.search(r'"type_id"\s*:\s*"opencv-(nd-)?matrix"', head) is not None
    )


FORMATS: tuple[Format, ...] = (
    Format(
        name="opencv-yaml",
        tool="OpenCV FileStorage YAML",
        extensions=(".yml", ".yaml"),
        detect=_detect_yaml,
        read=_read_yaml,
        sized_read=_read_yaml,
        write=_write_yaml,
        represent=_represent,
        multi=True,
        summary="K and OpenCV's 4/5/8/12/14 coefficients or fisheye k1..k4; normalized, "
        "distortion direction, pixel centres at integers",
    ),
    Format(
        name="opencv-xml",
        tool="OpenCV FileStorage XML",
        extensions=(".xml",),
        detect=_detect_xml,
        read=_read_xml,
        sized_read=_read_xml,
        write=_write_xml,
        represent=_represent,
        multi=True,
        summary="as opencv-yaml, in <opencv_storage> XML",
    ),
    Format(
        name="opencv-json",
        tool="OpenCV FileStorage JSON",
        extensions=(".json",),
        detect=_detect_json,
        read=_read_json,
        sized_read=_read_json,
        write=_write_json,
        represent=_represent,
        multi=True,
        summary="as opencv-yaml, in OpenCV's JSON FileStorage",
    ),
)
