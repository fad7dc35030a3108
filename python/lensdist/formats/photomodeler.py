"""EOS Systems PhotoModeler calibration reports (format "photomodeler").

PhotoModeler's *Status Report Tree* / calibration report is a text file; under
"Camera Calibration Standard Deviations" each calibrated camera (`Camera1: NIKON D300
[28.00]`) lists its parameters, each followed by a `Value:` line:

    Focal Length            Value: 29.414069 mm
    Xp - principal point x  Value: 12.009446 mm
    Yp - principal point y  Value: 8.105847 mm
    Fw - format width       Value: 24.001371 mm
    Fh - format height      Value: 15.940299 mm
    K1 - radial distortion 1 ... P2 - decentering distortion 2   Value: 1.423e-004

**Conventions** (PhotoModeler help, *Lens Distortion Formulation*, *Radial lens
distortion* and *Decentering lens distortion*,
https://photomodeler.com/downloads/OnlineHelp/pages/lens-distortion-formulation.html;
the same reading in ezwelty/glimpse `src/glimpse/convert/cameras/photomodeler.py`, which
reads this very report; Drap & Lefèvre 2016, Sec. 5.1):

* a **correction** model: it maps a marked (distorted) point to the ideal one,
  xc = x + x·dr + dpx, yc = y + y·dr + dpy with dr = K1 r² + K2 r⁴ + K3 r⁶,
  dpx = P1 (r² + 2x²) + 2 P2 x y, dpy = P2 (r² + 2y²) + 2 P1 x y;
* x, y, r in **millimetres** on the sensor from the principal point (K1 in mm⁻², K2 mm⁻⁴,
  K3 mm⁻⁶, P1, P2 mm⁻¹ per the formula's dimensions), units "mm", pixel pitch = format size /
  image size;
* **y up**: PhotoModeler's photo space has +y up while image rows go down (glimpse flips y
  before applying the formula). The principal point Xp, Yp is measured in mm from the
  top-left corner of the format, x right and y down (glimpse: x = u·Fw/W − Xp with u from
  the image's corner). So OpenCV's cx = Xp·W/Fw − 0.5, cy = Yp·H/Fh − 0.5, fx = f·W/Fw,
  fy = f·H/Fh;
* with y flipped, the radial terms are unchanged and the decentering terms map to
  lensdist's (OpenCV's order, y down) as `Brown.p = (−P2, P1)`: x gains P1 (r² + 2x²) −
  2 P2 x y, y gains −P2 (r² + 2y²) + 2 P1 x y.

**The image size in pixels is not part of PhotoModeler's report.** lensdist reads it from
a line `Image size: W x H pixels` (which lensdist's writer adds), or from
`read_report(path, image_size=(W, H))`; without either, reading stops with a
`FormatError` that says so. (The sample report of ezwelty/glimpse is a Nikon D300's,
4288 × 2848 pixels.)

**Fit quality**: the report's "Point Marking Residuals" (Overall RMS, Maximum, in pixels)
and "Total Error" (Last Error) are kept in `camera.source["residuals_px"]` /
`["total_error"]`, so a conversion can be judged against the fidelity the calibration
itself has.

**Written**: lensdist's rendering of these report fields (the camera header, the ten
parameters with their `Value:` lines, the image size, the residuals when known) — not a
full PhotoModeler report, but what this reader reads back exactly. A camera read from a
report is written with the report's own digits. **Refused** (`NotRepresentable`):
anything but a Brown correction model with k ≤ 3 and p ≤ 2 in mm, skew, or a camera
without a pixel pitch. `ld.convert(camera, "photomodeler")` re-expresses a camera exactly
where it can, and otherwise fits K1..K3, P1, P2 of a correction model over the whole
frame: the Sec. 5.1 bridge between Metashape's distortion model and PhotoModeler's
correction model. A skewed camera is fitted with K's skew set to 0; a camera whose
fx·pitch_x and fy·pitch_y differ (not in mm units) gets its y pitch adjusted so that one
focal length in mm holds both.
"""

from __future__ import annotations

import re
from collections.abc import Mapping
from dataclasses import replace
from pathlib import Path
from typing import Any

from ..camera import Camera
from ..model.brown import Brown
from ._base import Format, FormatError, NotRepresentable
from ._fields import shortest as fmt
from ._fields import text_number as number
from ._files import _text
from ._represent import exactly, fit_camera
from .metashape import brown_of

CONVENTION = "photomodeler"

#: (key, the report's label) in the report's order.
FIELDS = (
    ("focal", "Focal Length"),
    ("xp", "Xp - principal point x"),
    ("yp", "Yp - principal point y"),
    ("fw", "Fw - format width"),
    ("fh", "Fh - format height"),
    ("k1", "K1 - radial distortion 1"),
    ("k2", "K2 - radial distortion 2"),
    ("k3", "K3 - radial distortion 3"),
    ("p1", "P1 - decentering distortion 1"),
    ("p2", "P2 - decentering distortion 2"),
)
MM_FIELDS = frozenset({"focal", "xp", "yp", "fw", "fh"})
LAYOUT = {"k": 3, "p": 2}

_CAMERA = re.compile(r"^\s*(Camera\d+):\s*(.*?)\s*$")
_VALUE = re.compile(r"^\s*Value:\s*(\S+)\s*(mm)?\s*$")
_SIZE = re.compile(r"^\s*Image size:\s*(\d+)\s*x\s*(\d+)\s*pixels\s*$", re.I)
_LABELS = {label.split(" - ")[0]: key for key, label in FIELDS}


def camera_from_values(
    values: Mapping[str, float], size: tuple[int, int], name: str = "", source: Any = None
) -> Camera:
    """The lensdist camera of PhotoModeler's parameters (focal, xp, yp, fw, fh in mm;
    k1..k3, p1, p2) for an image of ``size`` pixels. The values are kept in
    ``source["raw"]`` (unless ``source`` is given), so the writer gives them back."""
    w, h = size
    v = values
    if source is None:
        source = {"raw": {key: fmt(v[key]) for key, _ in FIELDS}}
    model = Brown(k=(v["k1"], v["k2"], v["k3"]), p=(0.0 - v["p2"], v["p1"]), direction="correction")
    return Camera(
        size=(w, h),
        fx=v["focal"] * w / v["fw"],
        fy=v["focal"] * h / v["fh"],
        cx=v["xp"] * w / v["fw"] - 0.5,
        cy=v["yp"] * h / v["fh"] - 0.5,
        model=model,
        units="mm",
        pixel_pitch_mm=(v["fw"] / w, v["fh"] / h),
        name=name,
        convention=CONVENTION,
        source=source,
    )


def _parse(text: str, path: Path, image_size: tuple[int, int] | None) -> dict[str, Camera]:
    lines = text.splitlines()
    blocks: list[tuple[str, str, dict[str, tuple[str, int]]]] = []  # (id, name, key → (text, line))
    current: tuple[str, str] | None = None
    size = image_size
    residuals: dict[str, float] = {}
    total_error: float | None = None
    section = ""
    i = 0
    while i < len(lines):
        line = lines[i]
        stripped = line.strip()
        m = _CAMERA.match(line)
        if m:
            current = (m.group(1), m.group(2))
        elif stripped in (
            "Point Marking Residuals",
            "Total Error",
            "Point Tightness",
            "Point Precisions",
        ):
            section = stripped
        elif section == "Point Marking Residuals" and ":" in stripped:
            key, _, rest = stripped.partition(":")
            if key in ("Overall RMS", "Maximum", "Minimum", "Maximum RMS", "Minimum RMS"):
                residuals[key] = number(rest.replace("pixels", ""), path, f"residuals {key}", i + 1)
        elif section == "Total Error" and stripped.startswith("Last Error:"):
            total_error = number(stripped.partition(":")[2], path, "Last Error", i + 1)
        elif (sm := _SIZE.match(line)) and image_size is None:
            size = (int(sm.group(1)), int(sm.group(2)))
            if min(size) <= 0:
                raise FormatError(path, "must be positive", field="Image size", line=i + 1)
        else:
            head = stripped.split(" - ")[0] if " - " in stripped else stripped
            pkey = _LABELS.get(head)
            if pkey is not None and (" - " in stripped or head == "Focal Length"):
                if current is None:
                    raise FormatError(
                        path, "a parameter before any CameraN: line", field=pkey, line=i + 1
                    )
                if not blocks or blocks[-1][0] != current[0]:
                    blocks.append((current[0], current[1], {}))
                fields = blocks[-1][2]
                if pkey in fields:
                    raise FormatError(path, f"given twice for {current[0]}", field=head, line=i + 1)
                j = i + 1
                while j < len(lines) and not lines[j].strip():
                    j += 1
                vm = _VALUE.match(lines[j]) if j < len(lines) else None
                if vm is None:
                    raise FormatError(
                        path, "expected a 'Value:' line after it", field=head, line=i + 1
                    )
                fields[pkey] = (vm.group(1), j + 1)
                i = j
        i += 1
    if not blocks:
        raise FormatError(
            path, "no camera calibration values (Focal Length, Xp, …, P2) in this report"
        )
    for cid, _, fields in blocks:
        for key, label in FIELDS:
            if key not in fields:
                raise FormatError(path, f"missing for {cid}", field=label.split(" - ")[0])
    if size is None:
        raise FormatError(
            path,
            "PhotoModeler's report does not give the image size in pixels: add a line "
            "'Image size: W x H pixels', or read it with "
            "lensdist.formats.photomodeler.read_report(path, image_size=(W, H))",
            field="Image size",
        )
    names = [n or cid for cid, n, _ in blocks]
    out: dict[str, Camera] = {}
    for (cid, _, fields), name in zip(blocks, names, strict=True):
        values = {
            key: number(t, path, dict(FIELDS)[key].split(" - ")[0], ln)
            for key, (t, ln) in fields.items()
        }
        for key in ("focal", "fw", "fh"):
            if values[key] <= 0:
                raise FormatError(
                    path, "must be positive", field=dict(FIELDS)[key], line=fields[key][1]
                )
        label = f"{name} ({cid})" if names.count(name) > 1 else name
        source = {
            "camera_id": cid,
            "raw": {k: t for k, (t, _) in fields.items()},
            "residuals_px": dict(residuals),
            "total_error": total_error,
        }
        out[label] = camera_from_values(values, size, label, source)
    return out


def _read(text: str, path: Path) -> dict[str, Camera]:
    return _parse(text, path, None)


def _sized_read(text: str, path: Path, size: tuple[int, int]) -> dict[str, Camera]:
    return _parse(text, path, size)


def read_report(path: str | Path, image_size: tuple[int, int] | None = None) -> dict[str, Camera]:
    """Every camera of a PhotoModeler report; ``image_size`` = (W, H) pixels supplies what
    PhotoModeler's report leaves out (it overrides an `Image size:` line)."""

    p = Path(path)
    if image_size is not None:
        image_size = (int(image_size[0]), int(image_size[1]))
    return _parse(_text(p), p, image_size)


# --- writing ----------------------------------------------------------------------------


def _values(camera: Camera) -> dict[str, float]:
    """The report's parameters that read back as ``camera``."""
    cam = exactly(camera, "brown", "correction", "mm", LAYOUT) if camera.pixel_pitch_mm else None
    if cam is None:
        raise NotRepresentable(
            "PhotoModeler holds a Brown correction model in mm (k1..k3, p1, p2) with a pixel "
            f"pitch; camera {camera.name!r} is not one (use ld.convert(camera, 'photomodeler'))"
        )
    if cam.skew:
        raise NotRepresentable("PhotoModeler has no skew")
    b = brown_of(cam, "PhotoModeler's report", 3, 2)
    k = (*(b.k if b else ()), 0.0, 0.0, 0.0)[:3]
    p = b.p if b and b.p else (0.0, 0.0)
    w, h = cam.size
    px, py = cam.pixel_pitch_mm  # type: ignore[misc]
    fw, fh = w * px, h * py
    focal = cam.fx * fw / w
    if abs(cam.fy * fh / h - focal) > 1e-12 * abs(focal):
        raise NotRepresentable(
            f"PhotoModeler has one focal length: fx·pitch_x = {focal!r} mm but fy·pitch_y = "
            f"{cam.fy * fh / h!r} mm"
        )
    out = {
        "focal": focal,
        "xp": (cam.cx + 0.5) * fw / w,
        "yp": (cam.cy + 0.5) * fh / h,
        "fw": fw,
        "fh": fh,
        "k1": k[0],
        "k2": k[1],
        "k3": k[2],
        "p1": p[1],
        "p2": 0.0 - p[0],
    }
    # The report's own digits where they give the same camera.
    raw = (camera.source or {}).get("raw") or {}
    try:
        rv = {key: float(t) for key, t in raw.items()}
    except ValueError:
        rv = {}
    if set(rv) == set(out):
        if camera_from_values(rv, cam.size, cam.name) == replace(cam, source=None):
            return rv
    return out


def _texts(camera: Camera, values: Mapping[str, float]) -> dict[str, str]:
    raw = (camera.source or {}).get("raw") or {}
    out = {}
    for key, v in values.items():
        t = raw.get(key)
        try:
            same = t is not None and float(t) == v
        except ValueError:
            same = False
        out[key] = str(t) if same else fmt(v)
    return out


def _write(cameras: Mapping[str, Camera]) -> str:
    lines = [
        "PhotoModeler calibration report fields (written by lensdist: the values a",
        "PhotoModeler report gives, not a full PhotoModeler report)",
        "",
        "Camera Calibration Standard Deviations",
    ]
    tail: list[str] = []
    sizes = {c.size for c in cameras.values()}
    if len(sizes) > 1:
        raise ValueError(
            f"a PhotoModeler report holds cameras of one image size; got {sorted(sizes)}"
        )
    for n, (name, camera) in enumerate(cameras.items(), 1):
        values = _values(camera)
        texts = _texts(camera, values)
        lines.append(f"   Camera{n}: {camera.name or name}")
        for key, label in FIELDS:
            lines.append(f"      {label}")
            unit = " mm" if key in MM_FIELDS else ""
            lines.append(f"         Value: {texts[key]}{unit}")
        res = (camera.source or {}).get("residuals_px") or {}
        if res and not tail:
            tail = ["", "Point Marking Residuals"]
            tail += [f"   {key}: {fmt(v)} pixels" for key, v in res.items()]
    w, h = next(iter(cameras.values())).size
    lines += ["", f"Image size: {w} x {h} pixels", *tail]
    return "\n".join(lines) + "\n"


def represent(camera: Camera) -> Camera:
    """``camera`` as PhotoModeler can hold it: exact where it is a Brown correction model
    (k ≤ 3, p ≤ 2) one scale from mm, else fitted (K1..K3, P1, P2, correction, mm) over the
    frame; the pixel pitch is the camera's (y's adjusted to one focal length)."""
    if camera.pixel_pitch_mm is None:
        raise NotRepresentable(
            f"PhotoModeler works in mm: camera {camera.name!r} has no pixel pitch "
            "(give it: --pixel-pitch MM on the command line, "
            "dataclasses.replace(camera, pixel_pitch_mm=(px, py)) in Python)"
        )
    px, py = camera.pixel_pitch_mm
    want_py = px * camera.fx / camera.fy
    if abs(want_py - py) > 1e-12 * py:
        if camera.units == "mm":
            raise NotRepresentable(
                "PhotoModeler has one focal length in mm: fx·pitch_x ≠ fy·pitch_y"
            )
        camera = replace(camera, pixel_pitch_mm=(px, want_py))
    ex = exactly(camera, "brown", "correction", "mm", LAYOUT) if not camera.skew else None
    if ex is None:  # no skew term: a skewed camera is fitted with K's skew 0
        ex = fit_camera(camera, "brown", "correction", "mm", LAYOUT, new_skew=0.0)
    # The camera of the report's parameters, so that what is written reads back as it.
    values = _values(replace(ex, source=None))
    source = {**(ex.source or {}), "raw": {key: fmt(values[key]) for key, _ in FIELDS}}
    return camera_from_values(values, ex.size, ex.name, source)


def _detect(head: str, path: Path) -> bool:
    return ("Camera Calibration Standard Deviations" in head or "PhotoModeler" in head) and (
        "Xp - principal point x" in head
    )


FORMATS: tuple[Format, ...] = (
    Format(
        name="photomodeler",
        tool="PhotoModeler calibration report (text)",
        extensions=(".txt",),
        detect=_detect,
        read=_read,
        sized_read=_sized_read,
        write=_write,
        represent=represent,
        multi=True,
        summary="Brown correction (distorted → ideal) in mm, y up, Xp/Yp from the format's "
        "corner; K1..K3, P1, P2",
    ),
)

__all__ = ["FORMATS", "camera_from_values", "read_report", "represent"]
