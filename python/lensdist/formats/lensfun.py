"""Lensfun's XML lens database (format "lensfun"): `<lensdatabase version="1">` and
`version="2"` files are read; version 2 is written.

**What a file holds.** `<lens>` entries (`<maker>`, `<model>`, `<mount>`, `<cropfactor>`,
`<aspect-ratio>`, `<center x= y=>`, `<type>`) with `<calibration>` blocks of
`<distortion model="poly3|poly5|ptlens" focal=… [real-focal=…] k1=… k2=… a=… b=… c=…/>`
per calibrated focal length; `<camera>` entries (maker, model, mount, crop factor) and
`<mount>` entries. `<tca>`, `<vignetting>`, `<crop>`, `<field_of_view>` are checked for
their context and ignored, as are `acm` and `none` distortion entries (lensdist has no ACM
model). An unknown element, an unknown attribute of `<distortion>`, an unknown distortion
model, a non-number or a missing `focal` is an error naming the file, the line and the
field (Lensfun's own parser refuses the same: `libs/lensfun/database.cpp`,
`_xml_start_element`). Version 2 adds the `<calibration cropfactor= aspect-ratio=>`
attributes and `real-focal` (version 1 writes `<real-focal-length focal= real-focal=>`
inside `<calibration>`; `tools/update_database/generate_database_tarballs.py`,
`From2To1`); both are read.

**The models** (registered as `poly3`, `poly5`, `ptlens`, direction "distortion":
undistorted → distorted radius; `lensfun.h.in`, `lfDistortionModel`):
poly3 r_d = r_u (1 − k1 + k1 r_u²); poly5 r_d = r_u (1 + k1 r_u² + k2 r_u⁴);
ptlens r_d = r_u (a r_u³ + b r_u² + c r_u + 1 − a − b − c).

**Normalization.** The polynomials work in Hugin's coordinates of the *calibration*
sensor: r = 1 at half its shorter side, the centre at the image centre plus the lens's
`<center>` offset (in the same unit). The calibration sensor is given by the lens's crop
factor and aspect ratio (`<cropfactor>`, `<aspect-ratio>` "3:2" or a number, default 1.5),
or by the `<calibration>`'s own attributes in version 2; an image of another camera
(crop factor `crop`) is mapped onto it through the sensor diagonal. Where the versions of
Lensfun differ is the extent of a w × h image, and ``semantics`` picks one:

- ``"master"``, Lensfun's development head as it is today (`libs/lensfun/modifier.cpp`,
  the `lfModifier` constructor, with `rescale_polynomial_coefficients` in
  `libs/lensfun/mod-coord.cpp`): `Width = w − 1`, `Height = h − 1` ("measured at the
  pixel centres") place the centre, and `NormScale = hypot(36, 24) / crop /
  hypot(Width + 1, Height + 1) / RealFocal` ("sensor size is given for the outer rim")
  sets the scale, so that in pixels the unit is

      U = crop · hypot(w, h) / (2 · cropfactor_calib · hypot(aspect_calib, 1))

  (`hugin_scale_in_millimeters` is the calibration sensor's half short side; the real
  focal length cancels). Its `tests/test_modifier_regression.cpp`, whose values changed
  on 2019-06-21 ("Adjusted unit tests to new mathematics"), is reproduced to 1e-4 px
  (the test suite holds it to 0.002 px); hypot(w − 1, h − 1), which this module used
  before, reproduces the pre-2019 values and misses today's by 0.02–0.05 px.
- ``"0.3"``: Lensfun 0.3.3 and 0.3.4, the release that Linux distributions, darktable
  builds and the lensfunpy wheel ship (`modifier.cpp` at v0.3.4, from commit 085aaeca
  "Fixed width and height of the image"): `Width = w − 1`, `Height = h − 1`,
  size = min(Width, Height), `NormScale = 2 / size · coordinate_correction` with
  coordinate_correction = cropfactor_calib / crop · hypot(aspect_calib, 1) /
  hypot(Width / Height, 1) (long over short side), and the centre
  (Width / size + center x) in normalized units: in pixels U = size / (2 ·
  coordinate_correction), centre ((w − 1)/2, (h − 1)/2) + size/2 · (center x, center y).
  Checked against Lensfun 0.3.4 itself (lensfunpy 1.18, every lens of its database with
  a distortion calibration, at a calibrated and an interpolated focal length): within
  0.0018 px, Lensfun's float32.
- ``"0.3.2"``: Lensfun 0.3.0 to 0.3.2: `Width = w`, `Height = h`, size = min(w, h),
  `NormScale = 2 / (size − 1) · coordinate_correction` and the centre
  (w / size + center x) · (size − 1)/2 — 2999.25 instead of 2999.5 on a 6000 px frame,
  a scale 5e-5 off, pixels at the corners of fisheyes (3.2 px for the Sigma 4.5mm
  circular fisheye on 6000 × 4000).

The centre is in OpenCV's pixel convention (centre of the top-left pixel = (0, 0)),
which is Lensfun's: `ApplyGeometryDistortion` takes pixel-centre coordinates.

**Master vs 0.3.x terms.** Lensfun master divides the PanoTools d = 1 − a − b − c
(poly3: d = 1 − k1) out of the terms — a' = a/d⁴, b' = b/d³, c' = c/d², k1' = k1/d³ — so
that the corrected image keeps the lens's real focal length (`mod-coord.cpp`, "Note about
PT-based distortion models"; pull request lensfun/lensfun#2639 calls this the scaling
difference to the legacy versions). Lensfun 0.3.x applies the file's terms as they are.
For ptlens the two differ by d at every radius: 16.5 px in x at the corner of a
1500 × 1000 image for the Pentax-F 28-80mm at 30.89 mm. poly5 has no d.

**Interpolation between calibrated focal lengths** (`lfLens::InterpolateDistortion`,
`libs/lensfun/lens.cpp`): the entries of the lens's first distortion model are taken; an
exact focal match is used as it is; with calibrations on one side only, the nearest one;
otherwise each term multiplied by its focal length is interpolated by `_lf_interpolate`
(`auxfun.cpp`): a cubic Hermite spline on the two neighbours f1 < f < f2 at
t = (f − f1)/(f2 − f1), with the tangents (y3 − y1)/2 and (y4 − y2)/2 of the next
neighbours (y3 − y2 where there is none), then divided by f. Lensfun 0.3.x keeps one
entry per focal length (a later `<distortion>` at the same focal replaces the earlier
one in its place: `AddCalibDistortion`, `_lf_addobj`); master keeps both, so that a
repeated focal is its own neighbour (4.4 px apart at 29 mm for the Sony FE 24-70mm
f/2.8 GM II, whose 24 and 70 mm entries are doubled). Master picks the calibration set
by crop factor (the camera's crop over the set's at least 0.96), and uses the lens's
crop factor and aspect ratio for an interpolated result and the entry's own ones for an
exact focal match; 0.3.x has one set, the lens's.

**Which lens** (`ld.lensfun_find_lens`, used by `ld.lensfun_camera`; Lensfun's
`lfDatabase::FindLenses` with a camera, `_lf_lens_compare_score` in 0.3.4 `lens.cpp`,
`MatchScore` in master). A lens's name is the name Lensfun reports: Lensfun keeps names
as multi-language strings whose untranslated part each untranslated `<model>` replaces,
so the *last* `<model>` without `lang` is it ("Nikon AF-P DX Nikkor 10-20mm f/4.5-5.6G
VR", not the "… VR 168" before it); the others and the translations select it too. Names
and makers are compared as `_lf_strcmp` does (case and runs of white space ignored).
Lensfun's database holds one lens name at several crop factors as several `<lens>`
entries (82 names in 0.3.4's, e.g. "Canon EF 24-105mm f/4L IS USM" at 1 and 1.611):
`crop_factor=` (the camera's) tells them apart as Lensfun does — an entry is offered
only to a camera of at least 0.96 × its crop factor, and the best of Lensfun's crop
scores wins (`CROP_SCORES`: 10 for a camera 1.01–1.11 × the lens's, 8, 6, 4, 2 above,
5 for equal up to 1.01, 3 for 0.96–1), ties going to the smaller crop factor as in
Lensfun's sorted list. So a 1.62 camera gets a Sigma lens's 1.534 calibration rather
than its 1.613 one, as in darktable. Without `crop_factor` such a name is refused with
the crop factors listed ("give crop_factor="); the same lens twice (two files of one
database) is refused too. Lensfun 0.3.4 drops, while loading, the earlier of two entries
with one name and crop factors within 0.01 (`AddLens`, `_lf_ptr_array_insert_unique`:
"smc Pentax-DA 55-300mm f/4-5.8 ED" at 1.53 in its database); lensdist keeps both, as
master does. `lensfun_camera` selects among all lenses and then needs a distortion
calibration: a database without any says "no lens with a distortion calibration" (with
what it holds), and a selected lens without one is named, with the crop factors of the
same lens that have one. `ld.lensfun_find_camera` finds a `<camera>` by maker and model
as `lfDatabase::FindCameras` does (EXIF Make and Model), for its crop factor;
`ld.lensfun_lenses` lists every lens. The database is parsed once per state of its
files.

**`ld.lensfun_camera`** returns the camera of one image: units "scaled" with unit_px = U
and the principal point at Lensfun's centre, whose `distort_pixels` of a pixel of the
corrected image is the source position `lfModifier::ApplyGeometryDistortion` computes.
With `semantics="master"` the model is the effective one: poly5 (k1/d³, 0) for poly3,
poly5 for poly5, and `radial` (1, c/d², b/d³, a/d⁴) for ptlens; with "0.3" and "0.3.2"
the file's model with the interpolated terms. fx = fy is the (real, in master) focal
length in pixels of that image and the pixel pitch follows from the crop factor
(diagonal 43.27 mm / crop over hypot(w, h)). The camera is named after the lens (see
below) and its focal length.

**`ld.read` / `ld.read_all`**: one camera per lens and calibrated focal length, named
"model @ focal mm" with Lensfun's model name, which selects the lens; the maker is put
in front only where the model does not contain it ("Canon EF 24-105mm f/4L IS USM @ 24
mm", "Samyang 8mm …"), " (cropfactor X)" is added where one name has several
calibration sets at one focal. Without an image size they are at a nominal image of the
calibration sensor: short side 2000 px, long side 2000 · aspect (rounded), unit_px =
1000 (half the short side), the centre at the image centre plus the `<center>` offset ×
1000, pixel pitch from the crop factor, fx = fy = real-focal (else focal) in pixels, and
the file's own model and terms (the PanoTools semantics, which 0.3.x applies). With
`image_size=(W, H)` (the CLI's `--image-size`) each is the W × H image of the
calibration camera (its crop factor) as Lensfun 0.3.4 corrects it — what
`lensfun_camera(..., crop_factor=the lens's, semantics="0.3")` gives at that focal. A
file without a lens with a distortion calibration is an error that says so. The file's
raw texts are kept in `camera.source`.

**Writing** (version 2): cameras whose model is poly3, poly5 or ptlens (distortion
direction, no centre of distortion, units "scaled", square pixels with a known pitch, no
skew). A camera read from Lensfun is written with its file's texts when it still equals
what they give; otherwise the crop factor (from pitch and unit), aspect ratio (long/short
side), focal length (fx × pitch) and centre offset are written as shortest round-trip
numbers, chosen so that reading them back gives the same floats. A Lensfun file stores no
image size: a camera of another size is read back at the nominal one. Cameras of one lens
(same maker, model, mount, crop factor, aspect ratio, centre and type) share a `<lens>`;
the name "X @ f mm" gives the maker (X's first word) and the model (X), which read back
as the same name. Other cameras are refused
(`NotRepresentable`); `ld.convert(camera, "lensfun")` fits a ptlens model to the camera
itself, over its frame: the ideal ray of each pixel as an ideal pixel of a square-pixel K
(fx = fy = √(fx·fy), the pitch √(pitch_x·pitch_y): the source's focal length in mm, its
crop factor from that pitch; a camera without a pitch is put on a full-frame sensor),
the principal point kept. The fit is of r (k0 + k1 r + k2 r² + k3 r³), which is ptlens
at the focal length that leaves r = 1 where it is: the focal length (and the `focal`
written) is the one the fit finds, as for a Lensfun calibration; a fit that has no such
focal length (a wide fisheye's) is ptlens at the square K.
"""

from __future__ import annotations

import math
import os
import re
import struct
from collections.abc import Iterable, Mapping, Sequence
from dataclasses import dataclass, field, replace
from pathlib import Path
from typing import Any
from xml.etree import ElementTree as ET
from xml.sax.saxutils import escape, quoteattr

import numpy as np

from ..camera import Camera
from ..model.registry import model as build_model
from ._base import Format, FormatError, NotRepresentable
from ._fields import shortest, text_number
from ._files import _text
from ._gc import without_gc
from ._represent import _CRITERION, FIT_POINTS, _Fit, _lsq, _start, shared_fit

#: The 35 mm frame's diagonal (Lensfun's `hypot (36.0, 24.0)`): what crop factors divide.
DIAGONAL_35MM = math.hypot(36.0, 24.0)
#: The nominal image ``ld.read`` puts a database entry on: short side in pixels.
NOMINAL_SHORT_PX = 2000
#: Lensfun's default aspect ratio of a lens's calibration sensor (`database.cpp`).
DEFAULT_ASPECT = 1.5
#: Master's calibration-set rule: the camera's crop factor over the set's at least this.
CROP_RATIO_MIN = 0.96
#: Distortion terms per model, in Lensfun's order (Terms[0..]).
TERMS = {"poly3": ("k1",), "poly5": ("k1", "k2"), "ptlens": ("a", "b", "c")}
#: `<distortion>` attributes Lensfun knows besides the terms (`database.cpp`).
DISTORTION_ATTRS = {"model", "focal", "real-focal", "a", "b", "c", "k1", "k2", "k3", "k4", "k5"}
#: Elements read or checked and ignored, by their parent.
LENS_CHILDREN = {
    "maker", "model", "mount", "focal", "aperture", "center", "type", "cropfactor",
    "aspect-ratio", "calibration", "compat",
}  # fmt: skip
CALIB_CHILDREN = {
    "distortion", "tca", "vignetting", "crop", "field_of_view", "real-focal-length",
}  # fmt: skip
TOP_CHILDREN = {"mount", "camera", "lens"}
#: "master": Lensfun's development head; "0.3": 0.3.3/0.3.4 (the release); "0.3.2": 0.3.0-0.3.2.
SEMANTICS = ("master", "0.3", "0.3.2")
#: How many units in the last place the writer searches for a number that reads back to
#: the same float (the reader computes pitch and focal from the printed crop factor).
ULP_SEARCH = 64


# --- parsing ---------------------------------------------------------------------------


@dataclass
class _Entry:
    """One `<distortion>` entry."""

    model: str
    focal: float
    focal_text: str
    real_focal: float | None
    real_focal_text: str | None
    terms: tuple[float, ...]
    terms_text: tuple[str, ...]
    crop: float
    crop_text: str
    aspect: float
    aspect_text: str
    calib_attrs: tuple[str | None, str | None]
    line: int | None


@dataclass
class _Lens:
    maker: str
    model: str
    aliases: list[str]
    mounts: list[str]
    crop: float
    crop_text: str
    aspect: float
    aspect_text: str
    center: tuple[float, float]
    center_text: tuple[str, str] | None
    type: str | None
    entries: list[_Entry] = field(default_factory=list)
    line: int | None = None
    focal_range: tuple[float | None, float | None] = (None, None)
    maker_aliases: list[str] = field(default_factory=list)


@dataclass
class _Camera:
    """One `<camera>` entry."""

    maker: str
    model: str
    variant: str | None
    mounts: list[str]
    crop: float
    line: int | None


class _Builder(ET.TreeBuilder):
    """A tree builder that remembers each element's line."""

    def __init__(self) -> None:
        super().__init__()
        self.lines: dict[int, int] = {}
        self.expat: Any = None

    def start(self, tag: str, attrs: dict[str, str]) -> ET.Element:
        el = super().start(tag, attrs)
        if self.expat is not None:
            self.lines[id(el)] = self.expat.CurrentLineNumber
        return el


def _parse_xml(text: str, path: Path) -> tuple[ET.Element, dict[int, int]]:
    from defusedxml import DefusedXmlException
    from defusedxml.ElementTree import DefusedXMLParser

    builder = _Builder()
    parser = DefusedXMLParser(target=builder)
    builder.expat = parser.parser
    try:
        parser.feed(text)
        root = parser.close()
    except DefusedXmlException as e:
        raise FormatError(path, f"refused: {e}", field="xml") from None
    except ET.ParseError as e:
        line = e.position[0] if getattr(e, "position", None) else None
        raise FormatError(path, f"not well-formed XML ({e})", field="xml", line=line) from None
    return root, builder.lines


def _number(path: Path, raw: str | None, what: str, line: int | None) -> float:
    # An absent attribute or element is "missing"; a present one's text is parsed as
    # every format's field text is (``_fields``).
    if raw is None:
        raise FormatError(path, "missing", field=what, line=line)
    return text_number(raw, path, what, line)


def _aspect(path: Path, raw: str, line: int | None) -> float:
    """`3:2` or a number (`database.cpp`: atof(text) / atof(after the colon))."""
    if ":" in raw:
        a, _, b = raw.partition(":")
        num = _number(path, a, "aspect-ratio", line)
        den = _number(path, b, "aspect-ratio", line)
        v = num / den if den != 0 else math.inf
    else:
        v = _number(path, raw, "aspect-ratio", line)
    if not (math.isfinite(v) and v > 0):
        raise FormatError(path, f"must be positive, got {raw!r}", field="aspect-ratio", line=line)
    return v


def _text_of(el: ET.Element) -> str:
    return (el.text or "").strip()


def _parse(text: str, path: Path) -> tuple[str, list[_Lens]]:
    version, lenses, _ = _parse_all(text, path)
    return version, lenses


def _default_name(el: ET.Element, tag: str) -> tuple[str, list[str]]:
    """The name Lensfun reports for ``tag`` and the other names it is known by.

    Lensfun keeps names as a multi-language string whose untranslated part each
    untranslated element *replaces* (`lf_mlstr_add` with no language), so the last
    ``<model>`` without ``lang`` is the one `lfLens::Model` (and lensfunpy's ``model``)
    reports; the earlier ones and the translations are kept as other names."""
    els = el.findall(tag)
    base = [_text_of(m) for m in els if m.get("lang") is None and _text_of(m)]
    name = base[-1] if base else ""
    others = [t for t in base[:-1]]
    others += [_text_of(m) for m in els if m.get("lang") is not None and _text_of(m)]
    return name, others


def _parse_all(text: str, path: Path) -> tuple[str, list[_Lens], list[_Camera]]:
    root, lines = _parse_xml(text, path)

    def ln(el: ET.Element) -> int | None:
        return lines.get(id(el))

    if root.tag != "lensdatabase":
        raise FormatError(path, f"the root element is <{root.tag}>, not <lensdatabase>", line=1)
    version = root.get("version", "1").strip()
    if version not in ("1", "2"):
        raise FormatError(
            path, f"version {version!r}: lensdist reads versions 1 and 2", field="version", line=1
        )
    lenses: list[_Lens] = []
    cameras: list[_Camera] = []
    for child in root:
        if child.tag not in TOP_CHILDREN:
            raise FormatError(path, "unknown element", field=f"<{child.tag}>", line=ln(child))
        if child.tag == "camera":
            crop_el = child.find("cropfactor")
            crop = math.nan
            if crop_el is not None:
                crop = _number(path, _text_of(crop_el), "camera/cropfactor", ln(crop_el))
            maker, _ = _default_name(child, "maker")
            model, _ = _default_name(child, "model")
            variant, _ = _default_name(child, "variant")
            cameras.append(
                _Camera(
                    maker=maker,
                    model=model,
                    variant=variant or None,
                    mounts=[_text_of(m) for m in child.findall("mount")],
                    crop=crop,
                    line=ln(child),
                )
            )
        elif child.tag == "lens":
            lenses.append(_parse_lens(child, path, ln))
    return version, lenses, cameras


def _parse_lens(el: ET.Element, path: Path, ln: Any) -> _Lens:
    for c in el:
        if c.tag not in LENS_CHILDREN:
            raise FormatError(path, "unknown element in <lens>", field=f"<{c.tag}>", line=ln(c))
    model, aliases = _default_name(el, "model")
    if not model:
        raise FormatError(path, "a <lens> without a <model>", field="model", line=ln(el))
    maker, maker_aliases = _default_name(el, "maker")
    focal_range: tuple[float | None, float | None] = (None, None)
    focal_el = el.find("focal")
    if focal_el is not None:
        lo = hi = None
        for a, v in focal_el.attrib.items():
            if a not in ("min", "max", "value"):
                raise FormatError(path, "unknown attribute", field=f"focal/{a}", line=ln(focal_el))
            x = _number(path, v, f"focal/{a}", ln(focal_el))
            if a == "min":
                lo = x
            elif a == "max":
                hi = x
            else:
                lo = hi = x
        focal_range = (lo, hi)
    crop_el = el.find("cropfactor")
    crop_text = _text_of(crop_el) if crop_el is not None else "1"
    crop = _number(path, crop_text, "lens/cropfactor", ln(crop_el) if crop_el is not None else None)
    if crop <= 0:
        raise FormatError(path, f"must be positive, got {crop_text!r}", field="lens/cropfactor")
    ar_el = el.find("aspect-ratio")
    aspect_text = _text_of(ar_el) if ar_el is not None else repr(DEFAULT_ASPECT)
    aspect = _aspect(path, aspect_text, ln(ar_el) if ar_el is not None else None)
    center_el = el.find("center")
    center = (0.0, 0.0)
    center_text = None
    if center_el is not None:
        for a in center_el.attrib:
            if a not in ("x", "y"):
                raise FormatError(
                    path, "unknown attribute", field=f"center/{a}", line=ln(center_el)
                )
        cx_t, cy_t = center_el.get("x", "0"), center_el.get("y", "0")
        center = (
            _number(path, cx_t, "center/x", ln(center_el)),
            _number(path, cy_t, "center/y", ln(center_el)),
        )
        center_text = (cx_t, cy_t)
    type_el = el.find("type")
    lens = _Lens(
        maker=maker,
        model=model,
        aliases=aliases,
        mounts=[_text_of(m) for m in el.findall("mount")],
        crop=crop,
        crop_text=crop_text,
        aspect=aspect,
        aspect_text=aspect_text,
        center=center,
        center_text=center_text,
        type=_text_of(type_el) if type_el is not None else None,
        line=ln(el),
        focal_range=focal_range,
        maker_aliases=maker_aliases,
    )
    # The calibration attributes persist from one <calibration> to the next, as in
    # Lensfun's parser (pd->calib_attr is reset only at <lens>).
    calib_crop, calib_ar = (crop, crop_text), (aspect, aspect_text)
    for cal in el.findall("calibration"):
        attrs: list[str | None] = [None, None]
        for a, v in cal.attrib.items():
            if a == "cropfactor":
                calib_crop = (_number(path, v, "calibration/cropfactor", ln(cal)), v)
                attrs[0] = v
            elif a == "aspect-ratio":
                calib_ar = (_aspect(path, v, ln(cal)), v)
                attrs[1] = v
            else:
                raise FormatError(path, "unknown attribute", field=f"calibration/{a}", line=ln(cal))
        real_focals: dict[str, str] = {}
        for c in cal:
            if c.tag not in CALIB_CHILDREN:
                raise FormatError(
                    path, "unknown element in <calibration>", field=f"<{c.tag}>", line=ln(c)
                )
            if c.tag == "real-focal-length":
                f_t = c.get("focal")
                rf_t = c.get("real-focal")
                _number(path, f_t, "real-focal-length/focal", ln(c))
                _number(path, rf_t, "real-focal-length/real-focal", ln(c))
                assert f_t is not None and rf_t is not None
                real_focals[f_t.strip()] = rf_t
        for c in cal.findall("distortion"):
            e = _parse_distortion(c, path, ln(c), calib_crop, calib_ar, (attrs[0], attrs[1]))
            if e is None:
                continue
            if e.real_focal is None and e.focal_text.strip() in real_focals:
                rf_t = real_focals[e.focal_text.strip()]
                e.real_focal, e.real_focal_text = float(rf_t), rf_t
            lens.entries.append(e)
    return lens


def _parse_distortion(
    el: ET.Element,
    path: Path,
    line: int | None,
    crop: tuple[float, str],
    aspect: tuple[float, str],
    calib_attrs: tuple[str | None, str | None],
) -> _Entry | None:
    for a in el.attrib:
        if a not in DISTORTION_ATTRS:
            raise FormatError(path, "unknown attribute", field=f"distortion/{a}", line=line)
    model = el.get("model")
    if model is None:
        raise FormatError(path, "missing", field="distortion/model", line=line)
    if model in ("none", "acm"):
        return None
    if model not in TERMS:
        raise FormatError(
            path,
            f"unknown model {model!r}; Lensfun's are {sorted(TERMS)} (and acm, none)",
            field="distortion/model",
            line=line,
        )
    focal_text = el.get("focal")
    focal = _number(path, focal_text, "distortion/focal", line)
    if focal <= 0:
        raise FormatError(
            path, f"must be positive, got {focal_text!r}", field="distortion/focal", line=line
        )
    rf_text = el.get("real-focal")
    rf = None if rf_text is None else _number(path, rf_text, "distortion/real-focal", line)
    names = TERMS[model]
    extra = [a for a in el.attrib if a in DISTORTION_ATTRS - {"model", "focal", "real-focal"}]
    for a in extra:
        if a not in names:
            raise FormatError(
                path,
                f"not a {model} term (its terms are {list(names)})",
                field=f"distortion/{a}",
                line=line,
            )
    # A missing term is 0, as in Lensfun (memset).
    texts = tuple(el.get(n, "0") for n in names)
    terms = tuple(
        _number(path, t, f"distortion/{n}", line) for n, t in zip(names, texts, strict=True)
    )
    assert focal_text is not None
    return _Entry(
        model=model,
        focal=focal,
        focal_text=focal_text,
        real_focal=rf,
        real_focal_text=rf_text,
        terms=terms,
        terms_text=texts,
        crop=crop[0],
        crop_text=crop[1],
        aspect=aspect[0],
        aspect_text=aspect[1],
        calib_attrs=calib_attrs,
        line=line,
    )


# --- the cameras of a file --------------------------------------------------------------


def _nominal(aspect: float) -> tuple[int, int]:
    return (max(1, round(NOMINAL_SHORT_PX * aspect)), NOMINAL_SHORT_PX)


def _entry_camera(
    maker: str,
    model: str,
    name: str,
    crop: float,
    aspect: float,
    center: tuple[float, float],
    focal: float,
    family: str,
    terms: Sequence[float],
    source: Mapping[str, Any] | None,
) -> Camera:
    """The camera ``ld.read`` gives for one entry (see the module's documentation)."""
    size = _nominal(aspect)
    unit = NOMINAL_SHORT_PX / 2
    pitch = _pitch(crop, aspect, unit)
    w, h = size
    return Camera(
        size=size,
        fx=focal / pitch,
        fy=focal / pitch,
        cx=(w - 1) / 2 + center[0] * unit,
        cy=(h - 1) / 2 + center[1] * unit,
        model=build_model(family, list(terms), "distortion"),
        units="scaled",
        unit_px=unit,
        pixel_pitch_mm=(pitch, pitch),
        name=name,
        convention="lensfun",
        source=source,
    )


def _pitch(crop: float, aspect: float, unit_px: float) -> float:
    """mm per pixel when the calibration sensor's half short side is ``unit_px``."""
    half_short_mm = DIAGONAL_35MM / crop / math.hypot(aspect, 1.0) / 2.0
    return half_short_mm / unit_px


def _lens_name(maker: str, model: str) -> str:
    """A lens's name in lensdist: Lensfun's model name, which selects it, with the maker
    in front only where the model does not already contain it: "Canon EF 24-105mm …",
    not "Canon Canon EF 24-105mm …"; "smc Pentax-DA …" (maker Pentax) as it is; a model
    "8mm f/3.5 Fish-Eye CS" of maker Samyang as "Samyang 8mm f/3.5 Fish-Eye CS"."""
    if not maker or _norm(maker) in _norm(model):
        return model
    return f"{maker} {model}"


@without_gc
def _read(text: str, path: Path, size: tuple[int, int] | None = None) -> dict[str, Camera]:
    version, lenses, cameras = _parse_all(text, path)
    _no_distortion_at_all(_Db([(path, x) for x in lenses], [(path, c) for c in cameras]), path)
    out: dict[str, Camera] = {}
    # The last "#k" given to each "NAME @ F mm": names are only added, so every "#j" below
    # it is taken and the search for the next free one starts past it (a file repeating
    # one lens n times took n²/2 lookups).
    last_k: dict[str, int] = {}
    for lens in lenses:
        base = _lens_name(lens.maker, lens.model)
        for e in lens.entries:
            name = f"{base} @ {e.focal_text.strip()} mm"
            if name in out:
                name += f" (cropfactor {e.crop_text.strip()})"
            if name in out:
                stem = f"{base} @ {e.focal_text.strip()} mm"
                k = last_k.get(stem, 1) + 1
                name = f"{stem} #{k}"
                while name in out:
                    k += 1
                    name = f"{stem} #{k}"
                last_k[stem] = k
            source = {
                "version": version,
                "maker": lens.maker,
                "model": lens.model,
                "mounts": tuple(lens.mounts),
                "lens_crop": lens.crop_text,
                "lens_aspect": lens.aspect_text,
                "center": lens.center_text,
                "type": lens.type,
                "calib_attrs": e.calib_attrs,
                "focal": e.focal_text,
                "real_focal": e.real_focal_text,
                "terms": e.terms_text,
            }
            focal = e.real_focal if e.real_focal is not None else e.focal
            try:
                if size is None:
                    out[name] = _entry_camera(
                        lens.maker, lens.model, name, e.crop, e.aspect, lens.center, focal,
                        e.model, e.terms, source,
                    )  # fmt: skip
                else:
                    # The image of the calibration camera (the entry's crop factor) at this
                    # size, as Lensfun 0.3.4 corrects it with the file's terms.
                    out[name] = _camera_at(
                        lens.center, e.model, e.terms, focal, e.crop, e.aspect, size, e.crop,
                        "0.3", name=name, source=source,
                    )  # fmt: skip
            except ValueError as err:
                raise FormatError(path, str(err), field="distortion", line=e.line) from None
    return out


def _read_sized(text: str, path: Path, size: tuple[int, int]) -> dict[str, Camera]:
    if min(size) < 2:
        raise FormatError(path, f"an image of {size[0]} × {size[1]} pixels is too small")
    return _read(text, path, size)


# --- writing ----------------------------------------------------------------------------


def _camera_from_source(
    src: Mapping[str, Any], name: str, size: tuple[int, int] | None = None
) -> Camera:
    """The camera ``ld.read`` gives for these file texts (at ``size``, as its sized
    reader does, else at the nominal image)."""
    crop_t = src["calib_attrs"][0] or src["lens_crop"]
    aspect_t = src["calib_attrs"][1] or src["lens_aspect"]
    p = Path("<source>")
    center = src["center"]
    c = (0.0, 0.0) if center is None else (float(center[0]), float(center[1]))
    focal = float(src["real_focal"] if src["real_focal"] is not None else src["focal"])
    terms = [float(t) for t in src["terms"]]
    family = {1: "poly3", 2: "poly5", 3: "ptlens"}[len(terms)]
    crop, aspect = float(crop_t), _aspect(p, aspect_t, None)
    if size is not None:
        return _camera_at(
            c, family, terms, focal, crop, aspect, size, crop, "0.3", name=name, source=src
        )
    return _entry_camera(
        src["maker"], src["model"], name, crop, aspect, c, focal, family, terms, src
    )


def _steps(x: float) -> Iterable[float]:
    """x, then the floats next to it, outwards."""
    yield x
    up = down = x
    for _ in range(ULP_SEARCH):
        up, down = math.nextafter(up, math.inf), math.nextafter(down, -math.inf)
        yield up
        yield down


def _solve(x0: float, target: float, forward: Any) -> float:
    """A float near ``x0`` whose ``forward`` is ``target`` exactly (else ``x0``)."""
    for x in _steps(x0):
        if forward(x) == target:
            return x
    return x0


def _check_writable(cam: Camera) -> None:
    m = cam.model
    why = None
    if m is None or m.registry_name not in TERMS:
        why = f"its model is {m.registry_name if m else 'none'}, not one of {sorted(TERMS)}"
    elif m.direction != "distortion":
        why = "its model is a correction model (Lensfun's map undistorted → distorted)"
    elif m.center is not None:
        why = "it has a centre of distortion (Lensfun's centre is the principal point)"
    elif cam.units != "scaled":
        why = f'its units are {cam.units!r}, not "scaled" (Lensfun\'s normalized radius)'
    elif cam.pixel_pitch_mm is None or cam.pixel_pitch_mm[0] != cam.pixel_pitch_mm[1]:
        why = "it has no square pixel pitch (Lensfun needs the crop factor)"
    elif cam.skew != 0.0 or cam.fx != cam.fy:
        why = "it has skew or non-square focal lengths"
    if why:
        raise NotRepresentable(f"Lensfun cannot hold camera {cam.name!r}: {why}; use ld.convert")


_fmt = shortest  # the shortest text that reads back exactly (``_fields``)


def _entry_texts(cam: Camera) -> dict[str, Any]:
    """The file values of a camera, from its source when it still gives the camera."""
    src = cam.source
    if src is not None and {"terms", "maker", "model", "focal"} <= set(src):
        try:
            # At the nominal image, or at the size ld.read(..., image_size=) gave it.
            if cam in (
                _camera_from_source(src, cam.name),
                _camera_from_source(src, cam.name, cam.size),
            ):
                return dict(src)
        except (ValueError, KeyError, TypeError, IndexError):
            pass
    _check_writable(cam)
    assert cam.model is not None and cam.unit_px is not None and cam.pixel_pitch_mm is not None
    w, h = cam.size
    aspect = max(w, h) / min(w, h)
    aspect = _solve(aspect, aspect, lambda a: a)
    unit, pitch = cam.unit_px, cam.pixel_pitch_mm[0]
    nominal_unit = NOMINAL_SHORT_PX / 2
    # The reader's pitch is that of the nominal image: the same sensor, unit 1000 px.
    target_pitch = pitch * unit / nominal_unit
    crop0 = DIAGONAL_35MM / math.hypot(aspect, 1.0) / 2.0 / (pitch * unit)
    crop = _solve(crop0, target_pitch, lambda c: _pitch(c, aspect, nominal_unit))
    read_pitch = _pitch(crop, aspect, nominal_unit)
    fx_nominal = cam.fx * unit / nominal_unit
    focal = _solve(cam.fx * pitch, fx_nominal, lambda f: f / read_pitch)
    named = re.fullmatch(r".* @ (\S+) mm", cam.name)
    if named:
        # The focal length the name prints, when it reads back to the same fx.
        try:
            if float(named.group(1)) / read_pitch == fx_nominal:
                focal_text = named.group(1)
            else:
                focal_text = _fmt(focal)
        except ValueError:
            focal_text = _fmt(focal)
    else:
        focal_text = _fmt(focal)
    cx_off = (cam.cx - (w - 1) / 2) / unit
    cy_off = (cam.cy - (h - 1) / 2) / unit
    nw, nh = _nominal(aspect)
    cx_off = _solve(
        cx_off, (nw - 1) / 2 + cx_off * nominal_unit, lambda v: (nw - 1) / 2 + v * nominal_unit
    )
    cy_off = _solve(
        cy_off, (nh - 1) / 2 + cy_off * nominal_unit, lambda v: (nh - 1) / 2 + v * nominal_unit
    )
    maker, model = _split_name(cam.name)
    return {
        "version": "2",
        "maker": maker,
        "model": model,
        "mounts": (),
        "lens_crop": _fmt(crop),
        "lens_aspect": _fmt(aspect),
        "center": None if (cx_off, cy_off) == (0.0, 0.0) else (_fmt(cx_off), _fmt(cy_off)),
        "type": None,
        "calib_attrs": (None, None),
        "focal": focal_text,
        "real_focal": None,
        "terms": tuple(_fmt(v) for v in cam.model.params),
    }


def _split_name(name: str) -> tuple[str, str]:
    """Maker (the first word) and model (the whole name, as Lensfun's models name their
    maker) of a camera named "X @ f mm"; reading them back gives the same name."""
    base = name.split(" @ ", 1)[0].strip() or "lensdist camera"
    return base.split(" ", 1)[0], base


def _write(cameras: Mapping[str, Camera]) -> str:
    groups: dict[tuple[Any, ...], list[dict[str, Any]]] = {}
    for cam in cameras.values():
        t = _entry_texts(cam)
        key = (
            t["maker"], t["model"], tuple(t["mounts"]), t["lens_crop"], t["lens_aspect"],
            t["center"], t["type"],
        )  # fmt: skip
        groups.setdefault(key, []).append(t)
    out = ['<lensdatabase version="2">', ""]
    for (maker, model, mounts, crop, aspect, center, typ), entries in groups.items():
        out.append("    <lens>")
        out.append(f"        <maker>{escape(maker)}</maker>")
        out.append(f"        <model>{escape(model)}</model>")
        out.extend(f"        <mount>{escape(m)}</mount>" for m in mounts)
        if typ:
            out.append(f"        <type>{escape(typ)}</type>")
        if center is not None:
            out.append(f"        <center x={quoteattr(center[0])} y={quoteattr(center[1])}/>")
        out.append(f"        <cropfactor>{escape(crop)}</cropfactor>")
        out.append(f"        <aspect-ratio>{escape(aspect)}</aspect-ratio>")
        # Entries sharing calibration attributes share a <calibration>; Lensfun carries the
        # attributes over to later blocks, so every block states both.
        by_attrs: dict[tuple[str | None, str | None], list[dict[str, Any]]] = {}
        for t in entries:
            by_attrs.setdefault(tuple(t["calib_attrs"]), []).append(t)
        for (c_crop, c_ar), ts in by_attrs.items():
            attrs = ""
            if c_crop is not None or c_ar is not None:
                attrs = (
                    f" cropfactor={quoteattr(c_crop or crop)}"
                    f" aspect-ratio={quoteattr(c_ar or aspect)}"
                )
            out.append(f"        <calibration{attrs}>")
            for t in ts:
                names = TERMS[{1: "poly3", 2: "poly5", 3: "ptlens"}[len(t["terms"])]]
                model_name = {1: "poly3", 2: "poly5", 3: "ptlens"}[len(t["terms"])]
                a = f'model="{model_name}" focal={quoteattr(t["focal"])}'
                if t["real_focal"] is not None:
                    a += f" real-focal={quoteattr(t['real_focal'])}"
                a += "".join(f" {n}={quoteattr(v)}" for n, v in zip(names, t["terms"], strict=True))
                out.append(f"            <distortion {a}/>")
            out.append("        </calibration>")
        out.append("    </lens>")
        out.append("")
    out.append("</lensdatabase>")
    return "\n".join(out) + "\n"


def _represent(camera: Camera) -> Camera:
    m = camera.model
    if m is not None and m.registry_name in TERMS and camera.units == "scaled":
        try:
            _check_writable(camera)
            return camera
        except NotRepresentable:
            pass
    target = _target(camera)
    # The source camera itself is fitted, into the target's pixel grid and units: a camera
    # given a square pitch or fy = fx before the fit would be another lens (a model in mm
    # means other mm at another pitch), and the fit would reproduce that one. The fit is of
    # `radial` r (k0 + k1 r + k2 r² + k3 r³), which is ptlens with a free focal length.
    minimax = _CRITERION.get() == "minimax"
    fit = _fit_into(camera, target, "radial", {"k": 4})
    fitted = _as_ptlens(fit.refined()) if minimax else None
    if fitted is None:
        fitted = _as_ptlens(fit.camera(fit.lsq))
    if fitted is None:
        # No focal length makes the fitted map a ptlens one (a wide fisheye's fit): ptlens
        # at the target's focal length.
        fit = _fit_into(camera, target, "ptlens", {"k": 3})
        fitted = fit.refined() if minimax else fit.camera(fit.lsq)
    return replace(fitted, convention="lensfun")


def _as_ptlens(cam: Camera) -> Camera | None:
    """A `radial` (k0, k1, k2, k3) camera as the same map in ptlens at fx = fy = s · f:
    with r' = s r the ideal radius at that focal length, r (k0 + k1 r + k2 r² + k3 r³) =
    r' (k0/s + k1/s² r' + k2/s³ r'² + k3/s⁴ r'³), ptlens when the four sum to 1 (r' = 1 is
    left where it is): s⁴ = k0 s³ + k1 s² + k2 s + k3, its positive root nearest 1, and
    c = k1/s², b = k2/s³, a = k3/s⁴. ``None`` when there is no such root."""
    assert cam.model is not None
    k = [float(v) for v in cam.model.params]
    roots = np.roots([1.0, -k[0], -k[1], -k[2], -k[3]])
    real = [float(r.real) for r in roots if abs(r.imag) <= 1e-9 * abs(r) and r.real > 0]
    if not real:
        return None
    s = min(real, key=lambda r: abs(math.log(r)))
    for _ in range(8):  # Newton on the root, to the last digits
        g = s**4 - k[0] * s**3 - k[1] * s**2 - k[2] * s - k[3]
        dg = 4 * s**3 - 3 * k[0] * s**2 - 2 * k[1] * s - k[2]
        if dg == 0.0:
            break
        s -= g / dg
    if not (math.isfinite(s) and s > 0):
        return None
    terms = [k[3] / s**4, k[2] / s**3, k[1] / s**2]
    if not all(math.isfinite(t) for t in terms):
        return None
    model = build_model("ptlens", terms, "distortion")
    return replace(cam, fx=cam.fx * s, fy=cam.fy * s, model=model)


def _fit_into(camera: Camera, target: Camera, family: str, layout: Mapping[str, int]) -> _Fit:
    """The least-squares fit of a distortion model of ``family`` at ``layout``, in
    ``target``'s K and units, to ``camera`` over its frame (``_represent.fit_camera``'s
    fit, for a target whose K is not the source's): each grid pixel's distorted position
    and the exact ideal position of its ray as an ideal pixel of ``target`` (made once in
    ``ld.convert``: ``target`` is ``_target(camera)``)."""
    key = ("lensfun", family, tuple(sorted(layout.items())))
    return shared_fit(camera, key, lambda: _fit_into_now(camera, target, family, layout))


def _fit_into_now(camera: Camera, target: Camera, family: str, layout: Mapping[str, int]) -> _Fit:
    p = camera.frame_grid(FIT_POINTS).reshape(-1, 2)
    ideal_px = np.asarray(camera.undistort_pixels(p, target))
    ok = np.isfinite(ideal_px).all(axis=1)
    if ok.sum() < 10:
        raise ValueError(
            f"Camera {camera.name!r}: too few pixels of the frame have an ideal position "
            f"to fit a {family} model"
        )
    src = np.asarray(target.to_model(ideal_px[ok]))
    dst = np.asarray(target.to_model(p[ok]))
    scale = np.array(target.model_scale())
    lsq = _lsq(_start(family, layout, "distortion"), src, dst, scale)
    return _Fit(target, src, dst, scale, "distortion", lsq)


def _target(camera: Camera) -> Camera:
    """The pinhole camera a fit to ``camera`` is made in: units "scaled" with r = 1 at half
    the short side, the principal point kept, no skew, square pixels and a square pitch
    (Lensfun's crop factor). fx = fy is the geometric mean of fx and fy at the geometric
    mean of the pitches, which keeps the focal length in mm (f = fx·pitch_x = fy·pitch_y);
    each is kept when square. A camera without a pitch is on a full-frame (crop factor 1)
    sensor of its aspect ratio (the pitch does not enter its pixel mapping)."""
    w, h = camera.size
    fx, fy = camera.fx, camera.fy
    f = fx if fx == fy else math.copysign(math.sqrt(abs(fx * fy)), fx)
    pitch = camera.pixel_pitch_mm
    if pitch is None:
        p = DIAGONAL_35MM / math.hypot(w, h)
    elif pitch[0] == pitch[1]:
        p = pitch[0]
    else:
        # The same focal length in mm: f_mm = fx · pitch_x = fy · pitch_y for a camera in mm.
        p = math.sqrt(pitch[0] * pitch[1])
    return replace(
        camera, fx=f, fy=f, skew=0.0, model=None, units="scaled", unit_px=min(w, h) / 2,
        pixel_pitch_mm=(p, p), source=None,
    )  # fmt: skip


def _detect(head: str, path: Path) -> bool:
    return "<lensdatabase" in head


FORMATS: tuple[Format, ...] = (
    Format(
        name="lensfun",
        tool="Lensfun XML lens database (versions 1 and 2; writes 2)",
        extensions=(".xml",),
        detect=_detect,
        read=_read,
        write=_write,
        represent=_represent,
        multi=True,
        sized_read=_read_sized,
        summary=(
            "poly3/poly5/ptlens, distortion direction, r = 1 at half the short side of the "
            "calibration sensor (crop factor, aspect ratio), pixel centres from (0, 0)"
        ),
    ),
)


# --- ld.lensfun_camera -----------------------------------------------------------------


def _norm(s: str) -> str:
    """Lensfun's `_lf_strcmp` equality: case and runs of white space ignored."""
    return " ".join(s.casefold().split())


def _f32(x: float) -> float:
    """``x`` as the C ``float`` Lensfun stores it in."""
    return float(struct.unpack("f", struct.pack("f", x))[0])


@dataclass(frozen=True)
class LensfunLens:
    """One ``<lens>`` of a Lensfun database, as ``lensfun_find_lens`` selects it."""

    maker: str
    """The maker Lensfun reports (the last untranslated ``<maker>``)."""
    model: str
    """The name Lensfun reports (the last untranslated ``<model>``): what selects it."""
    crop_factor: float
    """The calibration sensor's crop factor (``<cropfactor>``, default 1)."""
    aspect: float
    """The calibration sensor's aspect ratio, long over short side (default 1.5)."""
    focal_range: tuple[float, float] | None
    """(min, max) focal length in mm, for display: ``<focal>``, else the widest of the
    name's "A-Bmm" or "Amm" and the distortion calibrations' focal lengths, after
    `lfLens::GuessParameters` (which also counts the other calibrations and reads
    teleconverter names: it differs for 3 of 1304 lenses of Lensfun 0.3.4's database);
    None if there is nothing to go by."""
    calibrated_focals: tuple[float, ...]
    """The focal lengths (mm, ascending, each once) of the distortion entries Lensfun
    interpolates between (those of the lens's first distortion model)."""
    distortion_model: str | None
    """"poly3", "poly5" or "ptlens" (the first model in the file), None without one."""
    mounts: tuple[str, ...]
    type: str | None
    """``<type>`` (e.g. "fisheye"); None where the file gives none (rectilinear)."""
    other_names: tuple[str, ...]
    """Earlier untranslated and translated ``<model>`` names, which select it too."""
    file: str
    line: int | None


@dataclass(frozen=True)
class LensfunCamera:
    """One ``<camera>`` of a Lensfun database, as ``lensfun_find_camera`` selects it."""

    maker: str
    """The maker as the file writes it (EXIF ``Make``, e.g. "NIKON CORPORATION")."""
    model: str
    """The model as the file writes it (EXIF ``Model``)."""
    variant: str | None
    mounts: tuple[str, ...]
    crop_factor: float
    file: str
    line: int | None


@dataclass
class _Db:
    lenses: list[tuple[Path, _Lens]]
    cameras: list[tuple[Path, _Camera]]
    by_place: dict[tuple[str, int | None], _Lens] = field(default_factory=dict)


def _db_files(db: str | Path) -> list[Path]:
    p = Path(db)
    if p.is_dir():
        files = sorted(f for f in p.glob("*.xml") if f.is_file())
        if not files:
            raise FormatError(p, "no Lensfun *.xml file in this folder")
        return files
    if not p.exists():
        raise FormatError(p, "no such file or folder")
    return [p]


def _load(db: str | Path) -> _Db:
    # A database is parsed once per state of its files (a batch looks up every photo;
    # the key costs one scandir, not a parse).
    key = _stamp(Path(db))
    hit = _LOADED.get(key)
    if hit is None:
        hit = _load_files(db, _db_files(db))
        if len(_LOADED) >= LOAD_CACHE_SIZE:
            _LOADED.pop(next(iter(_LOADED)))
        _LOADED[key] = hit
    return hit


def _stamp(p: Path) -> tuple[Any, ...]:
    """The path and every file's size and modification time, or () if it is missing."""
    try:
        if p.is_dir():
            with os.scandir(p) as it:
                files = sorted(
                    (e.name, e.stat().st_mtime_ns, e.stat().st_size)
                    for e in it
                    if e.name.endswith(".xml")
                )
            return (str(p.absolute()), True, *files)
        st = p.stat()
    except OSError:
        return ()
    return (str(p.absolute()), False, st.st_mtime_ns, st.st_size)


#: How many databases (file sets) stay parsed.
LOAD_CACHE_SIZE = 4
_LOADED: dict[tuple[Any, ...], _Db] = {}


def _load_files(db: str | Path, files: list[Path]) -> _Db:

    out = _Db([], [])
    for f in files:
        text = _text(f)
        if "<lensdatabase" not in text[:65536]:
            if Path(db).is_dir():
                continue
            raise FormatError(f, "not a Lensfun database (no <lensdatabase>)")
        _, lenses, cameras = _parse_all(text, f)
        out.lenses.extend((f, lens) for lens in lenses)
        out.cameras.extend((f, cam) for cam in cameras)
        out.by_place.update(((str(f), lens.line), lens) for lens in lenses)
    return out


#: Lensfun's crop-factor score of a lens for a camera (`_lf_lens_compare_score` in 0.3.4
#: lens.cpp, `lfDatabase::MatchScore` in master): (the camera's crop over the lens's at
#: least, score), first match wins; below 0.96 the lens is not offered at all.
CROP_SCORES = ((1.41, 2), (1.31, 4), (1.21, 6), (1.11, 8), (1.01, 10), (1.0, 5), (0.96, 3))


def _crop_score(camera_crop: float, lens_crop: float) -> int:
    """Lensfun's score, in its float32 crop factors; 0: the lens is not for this camera."""
    cam, lens = _f32(camera_crop), _f32(lens_crop)
    for ratio, score in CROP_SCORES:
        if cam >= lens * ratio:
            return score
    return 0


def _guess_focal_range(lens: _Lens) -> tuple[float, float] | None:
    lo, hi = lens.focal_range
    if lo is not None and hi is not None and lo > 0 and hi > 0:
        return (lo, hi)
    found: list[float] = [e.focal for e in lens.entries]
    m = re.search(r"(\d+(?:\.\d+)?)(?:\s*-\s*(\d+(?:\.\d+)?))?\s*mm", lens.model)
    if m and not re.search("adapter|reducer|booster|extender|converter", lens.model):
        found.append(float(m.group(1)))
        found.append(float(m.group(2) or m.group(1)))
    if not found:
        return None
    return (lo if lo else min(found), hi if hi else max(found))


def _public_lens(f: Path, x: _Lens) -> LensfunLens:
    family = x.entries[0].model if x.entries else None
    focals = sorted({e.focal for e in x.entries if e.model == family})
    return LensfunLens(
        maker=x.maker,
        model=x.model,
        crop_factor=x.crop,
        aspect=x.aspect,
        focal_range=_guess_focal_range(x),
        calibrated_focals=tuple(focals),
        distortion_model=family,
        mounts=tuple(x.mounts),
        type=x.type,
        other_names=tuple(x.aliases),
        file=str(f),
        line=x.line,
    )


def _where(f: Path, x: _Lens) -> str:
    return f"{x.maker} / {x.model} (crop factor {x.crop_text}, {f.name}:{x.line})"


def _find(
    db: _Db,
    name: str,
    maker: str | None,
    crop_factor: float | None,
    where: Any,
) -> tuple[Path, _Lens]:
    """The lens Lensfun's `FindLenses` ranks first for ``name`` (see lensfun_find_lens)."""
    lenses = db.lenses
    if maker is not None:
        # Lensfun compares the maker with each of its names (`_lf_mlstrcmp`).
        lenses = [
            (f, x) for f, x in lenses if _norm(maker) in map(_norm, [x.maker, *x.maker_aliases])
        ]
    exact = [(f, x) for f, x in lenses if x.model == name]
    hits = exact or [(f, x) for f, x in lenses if _norm(x.model) == _norm(name)]
    hits = hits or [(f, x) for f, x in lenses if _norm(name) in map(_norm, x.aliases)]
    by = f" by {maker!r}" if maker else ""
    if not hits:
        raise FormatError(str(where), f"no lens named {name!r}{by}", field="lens")
    if crop_factor is not None:
        scored = [(_crop_score(crop_factor, x.crop), f, x) for f, x in hits]
        fits = [t for t in scored if t[0] > 0]
        if not fits:
            crops = ", ".join(sorted({x.crop_text for _, x in hits}))
            raise ValueError(
                f"{name!r}{by} was calibrated at crop factor {crops}: Lensfun offers no "
                f"calibration to a camera of a smaller crop factor {crop_factor:g} "
                f"(it needs at least {CROP_SCORES[-1][0]} × the lens's)"
            )
        best = max(t[0] for t in fits)
        hits = [(f, x) for s, f, x in fits if s == best]
        # On equal scores Lensfun's list keeps its database order, which sorts one name by
        # crop factor (`_lf_lens_compare`, to 0.01): the smallest crop factor comes first.
        low = min(_f32(x.crop) for _, x in hits)
        hits = [(f, x) for f, x in hits if int((_f32(x.crop) - low) * 100) == 0]
    if len(hits) > 1:
        listed = "; ".join(_where(f, x) for f, x in hits[:20])
        makers = {_norm(x.maker) for _, x in hits}
        if len({_f32(x.crop) for _, x in hits}) > 1:
            hint = "give crop_factor= (the camera's)"
        elif len(makers) > 1 and maker is None:
            hint = "give maker="
        else:
            hint = "the database holds this lens twice: point db at one file"
        raise FormatError(
            str(where), f"{len(hits)} lenses match {name!r}{by}: {listed}; {hint}", field="lens"
        )
    return hits[0]


def _no_distortion_at_all(db: _Db, where: Any) -> None:
    if any(x.entries for _, x in db.lenses):
        return
    files = sorted({f.name for f, _ in db.lenses} | {f.name for f, _ in db.cameras})
    held = f"{len(db.cameras)} cameras and {len(db.lenses)} lenses"
    raise FormatError(
        str(where),
        f"no lens with a distortion calibration (it holds {held}"
        + (f": {', '.join(files[:5])}{' …' if len(files) > 5 else ''})" if files else ")"),
        field="lens",
    )


def lensfun_find_lens(
    db: str | Path,
    lens: str,
    *,
    maker: str | None = None,
    crop_factor: float | None = None,
) -> LensfunLens:
    """The ``<lens>`` of a Lensfun database (a file or a folder of them) that Lensfun
    selects for ``lens``.

    ``lens`` is the name Lensfun reports (the last untranslated ``<model>``), matched
    exactly, then ignoring case and runs of spaces (Lensfun's `_lf_strcmp`), then among
    the lens's other names; ``maker`` narrows the search (case ignored). A lens name
    calibrated at several crop factors (several ``<lens>`` entries, e.g. for full frame
    and APS-C) is told apart by ``crop_factor``, the camera's, as Lensfun's `FindLenses`
    does for a camera: a calibration is offered only to a camera of at least 0.96 × its
    crop factor, and among those the best score of `CROP_SCORES` wins. Without
    ``crop_factor`` such a name is ambiguous and the error lists the crop factors.
    Errors: ``FormatError`` (no such lens, several) or ``ValueError`` (no calibration
    for that crop factor)."""
    if crop_factor is not None and not (math.isfinite(crop_factor) and crop_factor > 0):
        raise ValueError(f"lensfun_find_lens: crop_factor must be positive, got {crop_factor!r}")
    return _public_lens(*_find(_load(db), lens, maker, crop_factor, db))


def lensfun_lenses(db: str | Path) -> tuple[LensfunLens, ...]:
    """Every ``<lens>`` of a Lensfun database (a file or a folder of them), in file order;
    each can be given to ``lensfun_camera`` as ``lens`` to use exactly that entry."""
    return tuple(_public_lens(f, x) for f, x in _load(db).lenses)


def lensfun_find_camera(db: str | Path, maker: str, model: str) -> LensfunCamera:
    """The ``<camera>`` of a Lensfun database with this ``maker`` and ``model``, compared
    as Lensfun's `lfDatabase::FindCameras` compares them (case and runs of white space
    ignored), so that EXIF ``Make`` and ``Model`` find it. Several entries with one crop
    factor give the first; different crop factors, or none, are a ``FormatError``."""
    cams = _load(db).cameras
    hits = [
        (f, c) for f, c in cams if _norm(c.maker) == _norm(maker) and _norm(c.model) == _norm(model)
    ]
    if not hits:
        raise FormatError(str(db), f"no camera {maker!r} {model!r}", field="camera")
    crops = {_f32(c.crop) for _, c in hits}
    if len(crops) > 1:
        listed = "; ".join(
            f"{c.maker} / {c.model} {c.variant or ''} (crop factor {c.crop:g}, {f.name}:{c.line})"
            for f, c in hits[:20]
        )
        raise FormatError(
            str(db), f"{len(hits)} cameras {maker!r} {model!r} differ: {listed}", field="camera"
        )
    f, c = hits[0]
    if not math.isfinite(c.crop):
        raise FormatError(f, f"camera {c.maker!r} {c.model!r} has no <cropfactor>", line=c.line)
    return LensfunCamera(
        maker=c.maker,
        model=c.model,
        variant=c.variant,
        mounts=tuple(c.mounts),
        crop_factor=c.crop,
        file=str(f),
        line=c.line,
    )


def _hermite(y1: float | None, y2: float, y3: float, y4: float | None, t: float) -> float:
    """`_lf_interpolate` (auxfun.cpp): Hermite with Catmull-Rom tangents."""
    tg2 = y3 - y2 if y1 is None else (y3 - y1) * 0.5
    tg3 = y3 - y2 if y4 is None else (y4 - y2) * 0.5
    t2 = t * t
    t3 = t2 * t
    return (
        (2 * t3 - 3 * t2 + 1) * y2
        + (t3 - 2 * t2 + t) * tg2
        + (-2 * t3 + 3 * t2) * y3
        + (t3 - t2) * tg3
    )


def _real_focal_default(e: _Entry) -> float:
    """Master's RealFocal of an entry (`database.cpp`): the given one, else the focal
    length times Hugin's d (poly3 1 − k1, ptlens 1 − a − b − c), else the focal length."""
    if e.real_focal is not None:
        return e.real_focal
    if e.model == "ptlens":
        return e.focal * (1 - sum(e.terms))
    if e.model == "poly3":
        return e.focal * (1 - e.terms[0])
    return e.focal


def _one_per_focal(entries: Sequence[_Entry]) -> list[_Entry]:
    """The entries Lensfun 0.3.x keeps: `lfLens::AddCalibDistortion` (`_lf_addobj` with
    `cmp_distortion`) lets a later entry at the same (float) focal length replace the
    earlier one in its place; master keeps both."""
    out: list[_Entry] = []
    at: dict[float, int] = {}
    for e in entries:
        key = _f32(e.focal)
        if key in at:
            out[at[key]] = e
        else:
            at[key] = len(out)
            out.append(e)
    return out


def interpolate_distortion(
    entries: Sequence[_Entry], focal: float, *, one_per_focal: bool = False
) -> tuple[str, tuple[float, ...], float, _Entry | None]:
    """Lensfun's `InterpolateDistortion`: (model, terms, real focal, the exact entry or
    None) at ``focal``; ``one_per_focal``: first drop the entries Lensfun 0.3.x replaces
    (`_one_per_focal`)."""
    usable = _one_per_focal(entries) if one_per_focal else list(entries)
    if not usable:
        raise ValueError("the lens has no poly3/poly5/ptlens distortion calibration")
    family = usable[0].model
    usable = [e for e in usable if e.model == family]
    # spline[0..3]: the two nearest below (1 nearest) and above (2 nearest), as
    # __insert_spline keeps them (first of equal distances wins).
    below: list[_Entry] = []
    above: list[_Entry] = []
    for e in usable:
        df = focal - e.focal
        if df == 0.0:
            return family, e.terms, _real_focal_default(e), e
        if df > 0:
            below.append(e)
        else:
            above.append(e)
    below.sort(key=lambda e: focal - e.focal)  # stable: file order among ties
    above.sort(key=lambda e: e.focal - focal)
    s1 = below[0] if below else None
    s0 = below[1] if len(below) > 1 else None
    s2 = above[0] if above else None
    s3 = above[1] if len(above) > 1 else None
    if s1 is None or s2 is None:
        side = s1 or s2
        assert side is not None
        return family, side.terms, _real_focal_default(side), None
    t = (focal - s1.focal) / (s2.focal - s1.focal)
    rf = _hermite(
        None if s0 is None else _real_focal_default(s0),
        _real_focal_default(s1),
        _real_focal_default(s2),
        None if s3 is None else _real_focal_default(s3),
        t,
    )
    terms = []
    for i in range(len(s1.terms)):
        # Each term is interpolated as term × focal (__parameter_scales keeps the focal
        # lengths as the scales of poly3/poly5/ptlens) and divided by the focal after.
        terms.append(
            _hermite(
                None if s0 is None else s0.terms[i] * s0.focal,
                s1.terms[i] * s1.focal,
                s2.terms[i] * s2.focal,
                None if s3 is None else s3.terms[i] * s3.focal,
                t,
            )
            / focal
        )
    return family, tuple(terms), rf, None


def lensfun_camera(
    db: str | Path,
    lens: str | LensfunLens,
    focal: float,
    image_size: tuple[int, int],
    crop_factor: float,
    maker: str | None = None,
    semantics: str = "master",
) -> Camera:
    """The camera of a ``image_size`` (w, h) image taken with ``lens`` at ``focal`` mm on
    a camera of ``crop_factor``, as Lensfun corrects it: ``distort_pixels`` of a pixel of
    the corrected image is the source position `lfModifier::ApplyGeometryDistortion`
    gives. ``semantics``: "master" (Lensfun's development head), "0.3" (Lensfun 0.3.3 and
    0.3.4, the release distributions and lensfunpy ship) or "0.3.2" (0.3.0 to 0.3.2); see
    ``lensdist.formats.lensfun``. ``db`` is a database file or a folder of them; the lens
    is selected as ``lensfun_find_lens(db, lens, maker=maker, crop_factor=crop_factor)``
    selects it among the lenses with a distortion calibration, or ``lens`` is a
    ``LensfunLens`` of ``db`` (from ``lensfun_find_lens`` or ``lensfun_lenses``), used as
    it is."""
    if semantics not in SEMANTICS:
        raise ValueError(f"lensfun_camera: semantics must be one of {SEMANTICS}, got {semantics!r}")
    w, h = (int(v) for v in image_size)
    if w < 2 or h < 2:
        raise ValueError(f"lensfun_camera: image_size must be at least 2 × 2, got {image_size!r}")
    if not (math.isfinite(focal) and focal > 0 and math.isfinite(crop_factor) and crop_factor > 0):
        raise ValueError("lensfun_camera: focal and crop_factor must be positive numbers")
    loaded = _load(db)
    if isinstance(lens, LensfunLens):
        picked = loaded.by_place.get((lens.file, lens.line))
        if picked is None or picked.model != lens.model:
            raise FormatError(str(db), f"{lens.model!r} ({lens.file}:{lens.line}) is not in it")
        found = picked
        if not found.entries:
            raise FormatError(
                lens.file, f"{lens.model!r} has no distortion calibration", line=lens.line
            )
        if semantics == "master" and crop_factor / found.crop < CROP_RATIO_MIN:
            # lfLens::InterpolateDistortion: no calibration set for a smaller crop factor.
            raise ValueError(
                f"lensfun_camera: {found.model!r} was calibrated at crop factor "
                f"{found.crop:g}; Lensfun master uses no calibration for a smaller crop "
                f"factor {crop_factor:g}"
            )
    else:
        _no_distortion_at_all(loaded, db)
        f, found = _find(loaded, lens, maker, crop_factor, db)
        if not found.entries:
            # Lensfun selects it all the same (and then corrects nothing); say which one
            # would have a calibration.
            others = [
                x.crop_text
                for _, x in loaded.lenses
                if x.entries and _norm(x.model) == _norm(found.model) and x.maker == found.maker
            ]
            hint = (
                f"; the same lens at crop factor {', '.join(others)} has one (pass "
                "lens=ld.lensfun_find_lens(db, ..., crop_factor=that))"
                if others
                else ""
            )
            raise FormatError(
                f,
                f"{found.model!r} (crop factor {found.crop_text}), which Lensfun selects for "
                f"crop factor {crop_factor:g}, has no distortion calibration{hint}",
                field="lens",
                line=found.line,
            )
    family, terms, real_focal, exact = interpolate_distortion(
        found.entries, float(focal), one_per_focal=semantics != "master"
    )
    cal_crop, cal_aspect = found.crop, found.aspect
    if semantics == "master" and exact is not None:
        # An exact focal match keeps its own calibration attributes (lens.cpp).
        cal_crop, cal_aspect = exact.crop, exact.aspect
    return _camera_at(
        found.center, family, terms, real_focal if semantics == "master" else float(focal),
        cal_crop, cal_aspect, (w, h), crop_factor, semantics,
        name=f"{_lens_name(found.maker, found.model)} @ {focal:g} mm",
        source={
            "semantics": semantics,
            "maker": found.maker,
            "model": found.model,
            "family": family,
            "terms": terms,
            "real_focal": real_focal,
        },
    )  # fmt: skip


def _camera_at(
    center: tuple[float, float],
    family: str,
    terms: Sequence[float],
    f_mm: float,
    cal_crop: float,
    cal_aspect: float,
    size_wh: tuple[int, int],
    crop_factor: float,
    semantics: str,
    *,
    name: str,
    source: Mapping[str, Any] | None,
) -> Camera:
    """The camera of a ``size_wh`` image of a camera of ``crop_factor`` with these
    calibration terms and sensor, as Lensfun ``semantics`` applies them."""
    w, h = size_wh
    cxo, cyo = center
    if semantics == "master":
        # modifier.cpp: Width = w − 1 (pixel centres) for the centre, hypot(Width + 1,
        # Height + 1) = hypot(w, h) (the outer rim) for the scale.
        extent = math.hypot(w, h)
        unit = crop_factor * extent / (2 * cal_crop * math.hypot(cal_aspect, 1.0))
        half = min(w - 1, h - 1) / 2
        cx, cy = (w - 1) / 2 + half * cxo, (h - 1) / 2 + half * cyo
        if family == "poly3":
            d = 1 - terms[0]
            mdl = build_model("poly5", [terms[0] / d**3, 0.0], "distortion")
        elif family == "poly5":
            mdl = build_model("poly5", list(terms), "distortion")
        else:
            a, b, c = terms
            d = 1 - a - b - c
            mdl = build_model("radial", [1.0, c / d**2, b / d**3, a / d**4], "distortion")
    else:
        if semantics == "0.3":
            # 0.3.3+ (commit 085aaeca): Width = w − 1, Height = h − 1, size = min of them,
            # NormScale = 2 / size · coordinate_correction, centre Width / size + x.
            ew, eh = w - 1, h - 1
            size = min(ew, eh)
            span = size
        else:
            # 0.3.0-0.3.2: Width = w, size = min(w, h), NormScale = 2 / (size − 1) · cc,
            # centre (w / size + x) in units of (size − 1) / 2.
            ew, eh = w, h
            size = min(w, h)
            span = size - 1
        ar = max(ew, eh) / size
        cc = cal_crop / crop_factor * math.hypot(cal_aspect, 1.0) / math.hypot(ar, 1.0)
        unit = span / (2 * cc)
        cx = (ew / size + cxo) * span / 2
        cy = (eh / size + cyo) * span / 2
        extent = math.hypot(w, h)
        mdl = build_model(family, list(terms), "distortion")
    pitch = DIAGONAL_35MM / crop_factor / extent
    return Camera(
        size=(w, h),
        fx=f_mm / pitch,
        fy=f_mm / pitch,
        cx=cx,
        cy=cy,
        model=mdl,
        units="scaled",
        unit_px=unit,
        pixel_pitch_mm=(pitch, pitch),
        name=name,
        convention="lensfun",
        source=source,
    )


__all__ = [
    "FORMATS",
    "LensfunCamera",
    "LensfunLens",
    "interpolate_distortion",
    "lensfun_camera",
    "lensfun_find_camera",
    "lensfun_find_lens",
    "lensfun_lenses",
]
