"""Agisoft Metashape (formerly PhotoScan) camera calibrations.

Two kinds of file:

* **"metashape"** — the standalone `<calibration>` XML of *Tools > Camera Calibration >
  Export* (and of Agisoft Lens): read and written, one camera per file;
* **"metashape-project"** — the `cameras.xml` a project exports (*File > Export > Export
  Cameras*): every `<sensor>` of every `<chunk>` is a camera, read only. The image list of
  the same file (`<cameras><camera id label sensor_id>`) is read by
  `lensdist.formats.metashape.metashape_image_cameras(path)` → {image label: camera}.

**The camera model** (Agisoft Metashape Professional Edition User Manual, Appendix C
"Camera models", https://www.agisoft.com/pdf/metashape-pro_1_6_en.pdf; unchanged in 1.5 to
2.x; quoted with the same text by ezwelty/glimpse `src/glimpse/convert/cameras/agisoft.py`):

    x = X/Z, y = Y/Z, r² = x² + y²
    x' = x(1 + K1 r² + K2 r⁴ + K3 r⁶ + K4 r⁸) + (P1(r² + 2x²) + 2 P2 x y)(1 + P3 r² + P4 r⁴)
    y' = y(1 + K1 r² + K2 r⁴ + K3 r⁶ + K4 r⁸) + (P2(r² + 2y²) + 2 P1 x y)(1 + P3 r² + P4 r⁴)
    u = w/2 + cx + x'(f + B1) + y' B2
    v = h/2 + cy + y' f

"The image coordinate system has origin at the top left image pixel, with the center of
the top left pixel having coordinates (0.5, 0.5)" (same appendix): Metashape's pixel
origin is the corner of the image, half a pixel from OpenCV's.

**Conventions, as lensdist reads them:**

* a *distortion* model (ideal → distorted) on focal-normalized coordinates, units
  "normalized"; the model is `ld.Brown`;
* f, cx, cy, b1, b2 are in pixels; cx, cy are the principal point's offsets from the
  image centre. In lensdist's (OpenCV's) pixels: fx = f + b1, fy = f, skew = b2,
  cx = (w − 1)/2 + cx_file, cy = (h − 1)/2 + cy_file (one rounding);
* **p1/p2 trade places**: Metashape's P1 multiplies (r² + 2x²) in x', which OpenCV's p2
  does. So `Brown.p = (P2, P1)`, and with P3, P4 `(P2, P1, P3, P4)`: ld.Brown's p3, p4
  are exactly Metashape's (1 + P3 r² + P4 r⁴) multiplier of the decentering terms;
* K1..K4 map to `Brown.k` in order; absent terms are zero (a file with k1, k2, k4 reads
  as k = (k1, k2, 0, k4)).

**Legacy schema** (PhotoScan up to 1.1 and Agisoft Lens: `<fx>`, `<fy>`, `<cx>`, `<cy>`
absolute, `<skew>`, `<k1>`..`<k3>`, `<p1>`, `<p2>`): read and written back in the same
schema. Agisoft's support (forum topic 6437, 2017) gives the mapping to the current
model as F = Fy, B1 = Fx − Fy, B2 = skew, with the absolute cx, cy = w/2 + offset, so
lensdist reads cx = cx_file − 0.5 and the same P1/P2 meaning. (Agisoft Lens' 0.4 manual
printed its tangential terms in OpenCV's order; Agisoft points to the current appendix
for Lens as well, which lensdist follows.)

**Read:** `width`/`height` (or `<resolution width height/>`), f or fx/fy, cx, cy, b1,
b2 or skew, k1..k4, p1..p4; `projection`/`type` must be "frame". The file's text of
every field, its order, `date`, and in a project the sensor's id, label, calibration
class, `pixel_width`/`pixel_height` (the camera's `pixel_pitch_mm`), `focal_length` and
`<covariance>` are kept in `camera.source`.
In a project, each sensor's `class="adjusted"` calibration is preferred over the
`class="initial"` one; a sensor with no calibration but a `focal_length` and
`pixel_width` is read as the pinhole camera Metashape starts from (f = focal_length /
pixel_width, centred, no distortion; `source["calibration"] = "nominal"`). Sensors are
named by label; labels used more than once become "label (id)"; with several chunks the
chunk's label is prefixed ("Chunk 1/label").

**Written** (format "metashape"): the standalone `<calibration>`. A camera read from such
a file is written back with the file's own digits and order (read → write gives the same
text, less whitespace). Any other camera is written with `repr` floats, so that reading
it back gives the same camera to the last bit: f = fy, b1 = fx − fy, b2 = skew, cx, cy
offsets = cx − (w − 1)/2 (exact for a principal point within the middle half of the frame).
**Refused** (`NotRepresentable`; `ld.convert` fits instead): models other than a Brown
distortion model in normalized units with k ≤ 4 and p ≤ 4 terms (no rational, thin prism
or tilt terms). Non-frame sensors (fisheye, spherical, cylindrical, RPC) are refused when
read.

**Representation** (`ld.convert(camera, "metashape")`): exact when the camera is a Brown
distortion model with k ≤ 4, p ≤ 4 (any units one scale from normalized); otherwise a
fit of k1..k4, p1, p2 over the whole frame, with its fidelity: by its max error (the
least-squares fit refined), or by least squares with `criterion="lsq"` (`--criterion lsq`).
A Nikon D300's PhotoModeler report at 4288 × 2848 (Drap & Lefèvre's Sec. 5.1 bridge)
converts at 0.0052 px max (least squares: 0.0125 px, past `lensdist convert`'s default
`--max-error` 0.01).
"""

from __future__ import annotations

import math
import re
from collections.abc import Mapping
from dataclasses import replace
from pathlib import Path
from typing import Any
from xml.etree.ElementTree import Element, ParseError, TreeBuilder

import defusedxml
import defusedxml.ElementTree as SafeET

from ..camera import Camera
from ..model.brown import Brown
from ._base import Format, FormatError, NotRepresentable, Project, distinct_cameras
from ._fields import shortest, text_number, text_positive_integer
from ._files import _text
from ._represent import exactly, fit_camera

CONVENTION = "metashape"

#: The calibration's numeric fields in Metashape's own export order.
OFFSET_FIELDS = ("f", "cx", "cy", "b1", "b2", "k1", "k2", "k3", "k4", "p1", "p2", "p3", "p4")
LEGACY_FIELDS = ("fx", "fy", "cx", "cy", "skew", "k1", "k2", "k3", "k4", "p1", "p2")
NUMERIC = frozenset(OFFSET_FIELDS) | frozenset(LEGACY_FIELDS) | {"width", "height"}
#: Non-numeric children of a standalone `<calibration>`.
TEXT_FIELDS = frozenset({"projection", "date"})

#: The layout Metashape holds exactly, and the one a fit uses.
EXACT_LAYOUT = {"k": 4, "p": 4}
FIT_LAYOUT = {"k": 4, "p": 2}


# --- shared helpers (photomodeler.py and pix4d.py use brown_of too) -------------------

#: The old names of the field parsers now in ``_fields`` (kept for one release, issue #22).
number = text_number
integer = text_positive_integer
fmt = shortest


def brown_of(camera: Camera, what: str, max_k: int, max_p: int) -> Brown | None:
    """The camera's model as an ``ld.Brown`` with at most ``max_k`` radial and ``max_p``
    decentering terms and nothing else, or ``NotRepresentable``."""
    m = camera.model
    if m is None:
        return None
    if m.registry_name != "brown":
        raise NotRepresentable(f"{what} holds Brown models only, not {m.registry_name}")
    b = m if isinstance(m, Brown) else Brown.from_params(m.params.tolist(), m.layout(), m.direction)
    lay = b.layout()
    if lay["d"] or lay["s"] or lay["tilt"] or m.center is not None:
        raise NotRepresentable(f"{what} has no rational, thin prism, tilt or centre terms")
    if lay["k"] > max_k or lay["p"] > max_p:
        raise NotRepresentable(
            f"{what} holds at most k{max_k} and {max_p} decentering terms; the model has "
            f"k={lay['k']}, p={lay['p']}"
        )
    return b


def nudge_sum(base: float, target: float, guess: float) -> float:
    """An ``x`` near ``guess`` with ``base + x == target`` in floating point (the nearest
    of a few ulps around ``guess``); ``guess`` itself when none is."""
    x = guess
    if base + x == target:
        return x
    for direction in (math.inf, -math.inf):
        x = guess
        for _ in range(4):
            x = math.nextafter(x, direction)
            if base + x == target:
                return x
    return guess


# --- XML --------------------------------------------------------------------------------


class _Lines(TreeBuilder):
    """A tree builder that remembers each element's line."""

    def __init__(self) -> None:
        super().__init__()
        self.lines: dict[int, int] = {}
        self.parser: Any = None

    def start(self, tag: str, attrs: dict[str, str]) -> Element:  # type: ignore[override]
        el = super().start(tag, attrs)
        self.lines[id(el)] = int(self.parser.parser.CurrentLineNumber)
        return el


class XmlDoc:
    """A parsed XML file: its root and each element's line, for error messages."""

    def __init__(self, text: str, path: Path | str) -> None:
        self.path = path
        builder = _Lines()
        parser = SafeET.DefusedXMLParser(target=builder)
        builder.parser = parser
        try:
            parser.feed(text)
            self.root: Element = parser.close()
        except defusedxml.DefusedXmlException as e:
            raise FormatError(
                path, f"refused: {type(e).__name__} (XML entities or DTDs are not read)"
            ) from None
        except ParseError as e:
            line = e.position[0] if getattr(e, "position", None) else None
            raise FormatError(path, f"malformed XML: {e}", line=line) from None
        self._lines = builder.lines

    def line(self, el: Element | None) -> int | None:
        return None if el is None else self._lines.get(id(el))

    def error(self, el: Element | None, message: str, field: str | None = None) -> FormatError:
        return FormatError(self.path, message, field=field, line=self.line(el))


# --- reading ----------------------------------------------------------------------------


def _calibration(
    doc: XmlDoc, cal: Element, where: str, standalone: bool, extra: Mapping[str, Any]
) -> Camera:
    """The camera of one `<calibration>` element."""
    raw: dict[str, str] = {}
    order: list[str] = []
    els: dict[str, Element] = {}
    size: tuple[int, int] | None = None
    projection = cal.get("type")
    for child in cal:
        tag = child.tag
        if tag in raw or tag in els:
            raise doc.error(child, "given twice", f"{where}{tag}")
        if tag == "resolution" and not standalone:
            size = (
                text_positive_integer(
                    child.get("width"), doc.path, f"{where}resolution width", doc.line(child)
                ),
                text_positive_integer(
                    child.get("height"), doc.path, f"{where}resolution height", doc.line(child)
                ),
            )
            els[tag] = child
            continue
        if tag in TEXT_FIELDS and standalone:
            raw[tag] = (child.text or "").strip()
            order.append(tag)
            els[tag] = child
            continue
        if tag not in NUMERIC or (tag in ("width", "height") and not standalone):
            raise doc.error(child, "unknown field of a Metashape calibration", f"{where}{tag}")
        raw[tag] = (child.text or "").strip()
        order.append(tag)
        els[tag] = child
    if standalone:
        projection = raw.get("projection", projection)
    if projection is not None and projection != "frame":
        raise doc.error(
            cal,
            f"a {projection!r} camera; lensdist reads Metashape's frame cameras only",
            f"{where}projection",
        )
    vals = {
        t: text_number(raw[t], doc.path, f"{where}{t}", doc.line(els[t]))
        for t in raw
        if t in NUMERIC
    }
    if standalone:
        for t in ("width", "height"):
            if t not in vals:
                raise doc.error(cal, "missing", f"{where}{t}")
        size = (
            text_positive_integer(raw["width"], doc.path, f"{where}width", doc.line(els["width"])),
            text_positive_integer(
                raw["height"], doc.path, f"{where}height", doc.line(els["height"])
            ),
        )
    if size is None:
        raise doc.error(cal, "missing", f"{where}resolution")
    w, h = size
    legacy = "fx" in vals or "fy" in vals
    if legacy:
        for t in ("f", "b1", "b2"):
            if t in vals:
                raise doc.error(
                    els[t], "mixes the legacy fx/fy schema with the f/b1/b2 one", f"{where}{t}"
                )
        if "fx" not in vals:
            raise doc.error(cal, "missing", f"{where}fx")
        fx = vals["fx"]
        fy = vals.get("fy", fx)
        skew = vals.get("skew", 0.0)
        for t in ("cx", "cy"):
            if t not in vals:
                raise doc.error(
                    cal, "missing (the legacy schema's principal point is absolute)", f"{where}{t}"
                )
        cx, cy = vals["cx"] - 0.5, vals["cy"] - 0.5
    else:
        if "skew" in vals:
            raise doc.error(
                els["skew"], "mixes the legacy skew with the f/b1/b2 schema", f"{where}skew"
            )
        if "f" not in vals:
            raise doc.error(cal, "missing", f"{where}f")
        f, b1, b2 = vals["f"], vals.get("b1", 0.0), vals.get("b2", 0.0)
        fx, fy, skew = f + b1, f, b2
        cx = (w - 1) / 2 + vals.get("cx", 0.0)
        cy = (h - 1) / 2 + vals.get("cy", 0.0)
    if fx == 0.0 or fy == 0.0:
        raise doc.error(cal, "a zero focal length", f"{where}f")
    ks = [i for i in range(1, 5) if f"k{i}" in vals]
    k = tuple(vals.get(f"k{i}", 0.0) for i in range(1, (max(ks) if ks else 0) + 1))
    p: tuple[float, ...]
    if any(f"p{i}" in vals for i in (3, 4)):
        p = (vals.get("p2", 0.0), vals.get("p1", 0.0), vals.get("p3", 0.0), vals.get("p4", 0.0))
    elif any(f"p{i}" in vals for i in (1, 2)):
        p = (vals.get("p2", 0.0), vals.get("p1", 0.0))
    else:
        p = ()
    model = Brown(k=k, p=p) if (k or p) else None
    source: dict[str, Any] = {
        "schema": "legacy" if legacy else "offset",
        "raw": raw,
        "order": order,
        **extra,
    }
    return Camera(
        size=(w, h),
        fx=fx,
        fy=fy,
        cx=cx,
        cy=cy,
        skew=skew,
        model=model,
        units="normalized",
        pixel_pitch_mm=extra.get("pixel_pitch_mm"),
        name=str(extra.get("name", "")),
        convention=CONVENTION,
        source=source,
    )


def _read_standalone(text: str, path: Path) -> dict[str, Camera]:
    doc = XmlDoc(text, path)
    if doc.root.tag != "calibration":
        raise doc.error(doc.root, f"expected a <calibration> root, found <{doc.root.tag}>")
    name = path.stem
    cam = _calibration(doc, doc.root, "", True, {"name": name})
    return {name: cam}


def _sensor_props(doc: XmlDoc, sensor: Element, where: str) -> dict[str, float]:
    props: dict[str, float] = {}
    for prop in sensor.findall("property"):
        n = prop.get("name", "")
        if n in ("pixel_width", "pixel_height", "focal_length"):
            props[n] = text_number(
                prop.get("value"), doc.path, f"{where}property {n}", doc.line(prop)
            )
    return props


def _project(text: str, path: Path) -> tuple[XmlDoc, dict[str, Camera], dict[tuple[int, str], str]]:
    """The project's cameras by name, and (chunk index, sensor id) → name."""
    doc = XmlDoc(text, path)
    root = doc.root
    if root.tag != "document":
        raise doc.error(root, f"expected a <document> root, found <{root.tag}>")
    chunks = root.findall("chunk")
    if not chunks:
        raise doc.error(root, "no <chunk>", "chunk")
    cams: dict[str, Camera] = {}
    ids: dict[tuple[int, str], str] = {}
    for ci, chunk in enumerate(chunks):
        prefix = f"{chunk.get('label') or f'chunk {ci}'}/" if len(chunks) > 1 else ""
        sensors = chunk.findall("sensors/sensor")
        labels = [s.get("label") or f"sensor {s.get('id')}" for s in sensors]
        for sensor, label in zip(sensors, labels, strict=True):
            sid = sensor.get("id")
            if sid is None:
                raise doc.error(sensor, "a sensor without an id", "sensor id")
            name = prefix + (f"{label} ({sid})" if labels.count(label) > 1 else label)
            where = f"sensor {sid}: "
            stype = sensor.get("type", "frame")
            if stype != "frame":
                raise doc.error(
                    sensor,
                    f"a {stype!r} sensor; lensdist reads Metashape's frame cameras only",
                    f"{where}type",
                )
            props = _sensor_props(doc, sensor, where)
            pitch = None
            if "pixel_width" in props:
                pw = props["pixel_width"]
                pitch = (pw, props.get("pixel_height", pw))
                if not all(v > 0 for v in pitch):
                    raise doc.error(
                        sensor, "pixel size must be positive", f"{where}property pixel_width"
                    )
            cals = sensor.findall("calibration")
            by_class = {c.get("class", "adjusted"): c for c in cals}
            cal = by_class.get("adjusted", by_class.get("initial"))
            cov = sensor.find("covariance")
            covariance = None
            if cov is not None:
                covariance = {
                    "params": (cov.findtext("params") or "").split(),
                    "coeffs": (cov.findtext("coeffs") or "").split(),
                }
            extra: dict[str, Any] = {
                "name": name,
                "sensor_id": sid,
                "label": sensor.get("label"),
                "pixel_pitch_mm": pitch,
                "properties": props,
                "covariance": covariance,
            }
            if covariance is not None:
                # The calibration's uncertainty: no format lensdist writes holds it, so a
                # conversion lists it as dropped (formats/_extras.py).
                extra["extras"] = {"covariance": covariance}
            if cal is not None:
                extra["class"] = cal.get("class", "adjusted")
                cam = _calibration(doc, cal, where, False, extra)
            else:
                res = sensor.find("resolution")
                if res is None or "focal_length" not in props or pitch is None:
                    continue  # nothing to say about this sensor's lens
                w = text_positive_integer(
                    res.get("width"), doc.path, f"{where}resolution width", doc.line(res)
                )
                h = text_positive_integer(
                    res.get("height"), doc.path, f"{where}resolution height", doc.line(res)
                )
                f = props["focal_length"] / pitch[0]
                cam = Camera(
                    size=(w, h),
                    fx=f,
                    fy=f,
                    cx=(w - 1) / 2,
                    cy=(h - 1) / 2,
                    pixel_pitch_mm=pitch,
                    name=name,
                    convention=CONVENTION,
                    source={**extra, "calibration": "nominal"},
                )
            cams[name] = cam
            ids[(ci, sid)] = name
    return doc, cams, ids


def _read_project(text: str, path: Path) -> dict[str, Camera]:
    return _project(text, path)[1]


def metashape_image_cameras(path: str | Path) -> dict[str, Camera]:
    """Every image of a Metashape project's `cameras.xml` → its sensor's camera (images
    whose sensor has no readable calibration are left out). Labels used by more than one
    image become "label (id)"."""

    p = Path(path)
    doc, cams, ids = _project(_text(p), p)
    images: list[tuple[str, str, Camera]] = []
    for ci, chunk in enumerate(doc.root.findall("chunk")):
        for cam_el in chunk.iter("camera"):
            sid = cam_el.get("sensor_id")
            if sid is None:
                continue
            if (ci, sid) not in ids:
                if not any(s.get("id") == sid for s in chunk.findall("sensors/sensor")):
                    raise doc.error(
                        cam_el, f"refers to sensor {sid}, which the file lacks", "camera sensor_id"
                    )
                continue
            label = cam_el.get("label") or f"camera {cam_el.get('id')}"
            images.append((label, str(cam_el.get("id")), cams[ids[(ci, sid)]]))
    labels = [lab for lab, _, _ in images]
    return {(f"{lab} ({cid})" if labels.count(lab) > 1 else lab): cam for lab, cid, cam in images}


def project_of(path: Path) -> Project:
    """The registry's project hook (``Format.image_cameras``): the images of a project's
    ``cameras.xml`` by label → their sensors' cameras (:func:`metashape_image_cameras`)."""
    images = metashape_image_cameras(path)
    return Project(
        tool="metashape", path=path, images=images, cameras=distinct_cameras(images), files=(path,)
    )


# --- writing ----------------------------------------------------------------------------


def _field_values(camera: Camera) -> tuple[str, dict[str, float]]:
    """The schema and the numeric fields that read back as ``camera``."""
    cam = exactly(camera, "brown", "distortion", "normalized", EXACT_LAYOUT)
    if cam is None:
        raise NotRepresentable(
            f"Metashape holds a Brown distortion model in normalized units with k ≤ 4, "
            f"p ≤ 4; camera {camera.name!r} is not one (use ld.convert(camera, 'metashape'))"
        )
    b = brown_of(cam, "Metashape's calibration", 4, 4)
    w, h = cam.size
    src = camera.source or {}
    legacy = src.get("schema") == "legacy"
    out: dict[str, float] = {}
    if legacy:
        out["fx"], out["fy"] = cam.fx, cam.fy
        out["cx"] = nudge_sum(-0.5, cam.cx, cam.cx + 0.5)
        out["cy"] = nudge_sum(-0.5, cam.cy, cam.cy + 0.5)
        if cam.skew:
            out["skew"] = cam.skew
    else:
        out["f"] = cam.fy
        out["cx"] = nudge_sum((w - 1) / 2, cam.cx, cam.cx - (w - 1) / 2)
        out["cy"] = nudge_sum((h - 1) / 2, cam.cy, cam.cy - (h - 1) / 2)
        b1 = nudge_sum(cam.fy, cam.fx, cam.fx - cam.fy)
        if b1 or "b1" in src.get("raw", {}):
            out["b1"] = b1
        if cam.skew or "b2" in src.get("raw", {}):
            out["b2"] = cam.skew
    if b is not None:
        for i, v in enumerate(b.k, 1):
            out[f"k{i}"] = v
        if b.p:
            out["p1"], out["p2"] = b.p[1], b.p[0]
            if len(b.p) == 4:
                out["p3"], out["p4"] = b.p[2], b.p[3]
    return ("legacy" if legacy else "offset"), out


def _texts(camera: Camera, values: Mapping[str, float]) -> dict[str, str]:
    """Each field's text: the file's own where it reads back as the same camera."""
    src = camera.source or {}
    raw: Mapping[str, str] = src.get("raw", {}) or {}
    out = {t: shortest(v) for t, v in values.items()}
    if src.get("schema") not in (None, "legacy", "offset"):
        return out

    def raw_float(t: str) -> float | None:
        try:
            return float(raw[t]) if t in raw else None
        except ValueError:
            return None

    # The principal point and focal terms: the file's text when it gives the same K.
    w, h = camera.size
    for t, base, target in (("cx", (w - 1) / 2, camera.cx), ("cy", (h - 1) / 2, camera.cy)):
        rv = raw_float(t)
        if t in values and rv is not None:
            got = rv - 0.5 if "fx" in values else base + rv
            if got == target:
                out[t] = raw[t]
    f, b1 = raw_float("f"), raw_float("b1")
    if "f" in values and f is not None and f == camera.fy and f + (b1 or 0.0) == camera.fx:
        out["f"] = raw["f"]
        if "b1" in values and b1 is not None:
            out["b1"] = raw["b1"]
    for t in values:
        if t in ("cx", "cy", "f", "b1"):
            continue
        rv = raw_float(t)
        if rv is not None and rv == values[t]:
            out[t] = raw[t]
    return out


def _write_standalone(cameras: Mapping[str, Camera]) -> str:
    if len(cameras) != 1:
        raise ValueError(f"a Metashape <calibration> file holds one camera; got {len(cameras)}")
    camera = next(iter(cameras.values()))
    schema, values = _field_values(camera)
    texts = _texts(camera, values)
    src = camera.source or {}
    raw = src.get("raw", {}) or {}
    canonical = (
        "projection",
        "width",
        "height",
        *(LEGACY_FIELDS if schema == "legacy" else OFFSET_FIELDS),
        "date",
    )
    order = [
        t
        for t in src.get("order", [])
        if t in texts or t in ("projection", "width", "height", "date")
    ]
    for t in canonical:
        if t not in order and (t in texts or t in ("projection", "width", "height")):
            order.append(t)
    lines = ['<?xml version="1.0" encoding="UTF-8"?>', "<calibration>"]
    w, h = camera.size
    for t in order:
        if t == "projection":
            v = "frame"
        elif t == "width":
            v = raw["width"] if raw.get("width") and _same_int(raw["width"], w) else str(w)
        elif t == "height":
            v = raw["height"] if raw.get("height") and _same_int(raw["height"], h) else str(h)
        elif t == "date":
            if not raw.get("date"):
                continue
            v = _xml_text(raw["date"])
        else:
            v = texts[t]
        lines.append(f"  <{t}>{v}</{t}>")
    lines.append("</calibration>")
    return "\n".join(lines) + "\n"


def _same_int(text: str, n: int) -> bool:
    try:
        return float(text) == n
    except ValueError:
        return False


def _xml_text(s: str) -> str:
    return s.replace("&", "&amp;").replace("<", "&lt;").replace(">", "&gt;")


def represent(camera: Camera) -> Camera:
    """``camera`` as a Metashape calibration: exact for a Brown distortion model with
    k ≤ 4, p ≤ 4, else fitted (k1..k4, p1, p2)."""
    ex = exactly(camera, "brown", "distortion", "normalized", EXACT_LAYOUT)
    if ex is None:
        ex = fit_camera(camera, "brown", "distortion", "normalized", FIT_LAYOUT)
    src = dict(ex.source or {})
    src.pop("extras", None)  # the writer writes no covariance: a conversion drops it
    return replace(ex, convention=CONVENTION, source=src or None)


# --- detection --------------------------------------------------------------------------

_CAL_ROOT = re.compile(r"^\s*(<\?xml[^>]*>\s*)?(<!--.*?-->\s*)*<calibration[\s>]", re.S)


def _detect_standalone(head: str, path: Path) -> bool:
    return bool(_CAL_ROOT.match(head)) and ("<f>" in head or "<fx>" in head or "<width>" in head)


def _detect_project(head: str, path: Path) -> bool:
    return "<document" in head and ("<sensors" in head or "<chunk" in head)


FORMATS: tuple[Format, ...] = (
    Format(
        name="metashape",
        tool="Agisoft Metashape calibration XML (<calibration>)",
        extensions=(".xml",),
        detect=_detect_standalone,
        read=_read_standalone,
        write=_write_standalone,
        represent=represent,
        multi=False,
        summary="Brown distortion, normalized; f, cx/cy offsets from the centre, b1, b2 in px; "
        "pixel corner origin; p1/p2 swapped vs OpenCV",
    ),
    Format(
        name="metashape-project",
        tool="Agisoft Metashape project cameras.xml (sensors)",
        extensions=("cameras.xml",),
        detect=_detect_project,
        read=_read_project,
        multi=True,
        image_cameras=project_of,
        summary="every sensor's adjusted (else initial) calibration, as the standalone form",
    ),
)

__all__ = ["FORMATS", "metashape_image_cameras", "represent"]
