"""Pix4D (PIX4Dmapper) camera parameters: the `.cam` file in millimetres and the
per-image `calibrated_camera_parameters.txt` in pixels.

* **"pix4d-cam"** — `<project>_pix4d_calibrated_internal_camera_parameters.cam`: read and
  written. Blocks of `Pix4D camera calibration file N`, a comment
  `#Focal Length mm assuming a sensor width of W x H mm`, then `F`, `Px`, `Py` (mm),
  `K1` `K2` `K3` (radial) and `T1` `T2` (tangential).
* **"pix4d-txt"** — `<project>_calibrated_camera_parameters.txt`: read. After a 7-line
  header, per image: `name width height`, the 3×3 K (pixels), the radial R1 R2 R3, the
  tangential T1 T2, then the pose t (1 line) and R (3 lines).

**Conventions** (Pix4D, *How are the Internal and External Camera Parameters defined?*,
https://support.pix4d.com/hc/en-us/articles/202559089, section 2.1.2 "Camera with
distortion model"; the implementations of UTokyo-FieldPhenomics-Lab/EasyIDP
`easyidp/reconstruct.py` `_calibrate_pix4d_frame` and of GRAPHOS' COLMAP → Pix4D
export, which writes COLMAP's principal point × pixel size as Px, Py):

* a **distortion** model (ideal → distorted) on the focal-normalized homogeneous point:
  x_d = x(1 + R1 r² + R2 r⁴ + R3 r⁶) + 2 T1 x y + T2 (r² + 2x²),
  y_d = y(1 + R1 r² + R2 r⁴ + R3 r⁶) + T1 (r² + 2y²) + 2 T2 x y — OpenCV's form and order,
  so `Brown(k=(R1, R2, R3), p=(T1, T2))`, units "normalized". The `.cam` file's K1..T2
  are the same dimensionless numbers as the pixel file's (the sample pair prints the same
  digits in both), although its F, Px, Py are in mm;
* **the principal point's origin is the image's corner** (x right, y down; EasyIDP and
  GRAPHOS use the K matrix with image pixels directly, GRAPHOS from COLMAP's corner origin):
  OpenCV's cx = Px·w/W − 0.5 (`.cam`) = K[0, 2] − 0.5 (`.txt`);
* `.cam`: fx = F·w/W, fy = F·h/H (pixel pitch W/w × H/h mm, kept as `pixel_pitch_mm`).
  **The `.cam` file does not give the image size in pixels**: lensdist reads it from a
  comment `#Image size w x h pixel` (which its writer adds; Pix4D skips `#` lines), else
  from the sibling `<project>_calibrated_camera_parameters*.txt` Pix4D writes next to it;
  without either, reading stops with a `FormatError` that says so.

**The `.txt` file**: cameras are named by image; when every image's camera is the same,
one camera is returned, named after the project (the file name less
`_calibrated_camera_parameters…`), with the image names in `source["images"]`.
`pix4d_image_cameras(path)` gives {image: camera} always. Only the intrinsic lines are
read as numbers (strictly: each must hold its count of numbers); the pose lines (t, R) are
not part of the camera and are only required to be there — so files whose pose lines
carry stray spaces inside numbers (as EasyIDP's docstring copy of this sample does) are
read, and their intrinsics are unaffected.

**Written** (pix4d-cam): `repr` floats, the file's own digits where they still give the
same camera. **Refused**: models other than Brown distortion with k ≤ 3, p ≤ 2 in
normalized units, skew, and cameras without a pixel pitch (the file is in mm).
`ld.convert(camera, "pix4d-cam")` fits R1..R3, T1, T2 otherwise (a skewed camera with
K's skew set to 0).
"""

from __future__ import annotations

import re
from collections.abc import Mapping
from dataclasses import replace
from pathlib import Path
from typing import Any

from ..camera import Camera
from ..model.brown import Brown
from ._base import Format, FormatError, NotRepresentable, Project, distinct_cameras
from ._fields import shortest, text_number, text_numbers, text_positive_integer
from ._files import _text, file_bytes, max_file_bytes
from ._represent import exactly, fit_camera
from .metashape import brown_of

CONVENTION = "pix4d"
LAYOUT = {"k": 3, "p": 2}
CAM_KEYS = ("F", "Px", "Py", "K1", "K2", "K3", "T1", "T2")

_BLOCK = re.compile(r"^\s*Pix4D camera calibration file\s+(\S+)\s*$")
_SENSOR = re.compile(r"sensor width of\s+(\S+?)\s*x\s*(\S+?)\s*mm\s*$")
_SIZE = re.compile(r"^#\s*Image size\s+(\d+)\s*x\s*(\d+)\s*pixels?\s*$", re.I)
CAM_SUFFIX = "_pix4d_calibrated_internal_camera_parameters"
TXT_SUFFIX = "_calibrated_camera_parameters"


def camera_from_cam_values(
    v: Mapping[str, float], size: tuple[int, int], name: str = "", source: Any = None
) -> Camera:
    """The camera of a `.cam` block's values (F, Px, Py, W, H in mm; K1..K3, T1, T2) for
    an image of ``size`` pixels. The values are kept in ``source["raw"]`` unless given."""
    w, h = size
    if source is None:
        source = {"raw": {k: shortest(v[k]) for k in (*CAM_KEYS, "W", "H")}}
    return Camera(
        size=(w, h),
        fx=v["F"] * w / v["W"],
        fy=v["F"] * h / v["H"],
        cx=v["Px"] * w / v["W"] - 0.5,
        cy=v["Py"] * h / v["H"] - 0.5,
        model=Brown(k=(v["K1"], v["K2"], v["K3"]), p=(v["T1"], v["T2"])),
        units="normalized",
        pixel_pitch_mm=(v["W"] / w, v["H"] / h),
        name=name,
        convention=CONVENTION,
        source=source,
    )


def _sibling_size(path: Path) -> tuple[int, int] | None:
    stem = path.name
    if CAM_SUFFIX not in stem:
        return None
    prefix = stem[: stem.index(CAM_SUFFIX)]
    for sib in sorted(path.parent.glob(f"{prefix}{TXT_SUFFIX}*.txt")):
        try:
            # The same guard as the file read: a regular file within the size limit.
            text = file_bytes(sib, max_file_bytes()).decode("utf-8", errors="replace")
        except FormatError:
            continue
        images = _txt_images(text, sib)
        sizes = {cam.size for _, cam in images}
        if len(sizes) == 1:
            return next(iter(sizes))
    return None


def _read_cam(text: str, path: Path) -> dict[str, Camera]:
    lines = text.splitlines()
    blocks: list[tuple[str, int, dict[str, tuple[str, int]], tuple[str, str, int] | None]] = []
    size: tuple[int, int] | None = None
    for i, line in enumerate(lines, 1):
        s = line.strip()
        if not s:
            continue
        m = _BLOCK.match(s)
        if m:
            blocks.append((m.group(1), i, {}, None))
            continue
        if not blocks:
            raise FormatError(path, "expected 'Pix4D camera calibration file N' first", line=i)
        cid, start, fields, sensor = blocks[-1]
        if s.startswith("#"):
            sm = _SENSOR.search(s)
            if sm:
                blocks[-1] = (cid, start, fields, (sm.group(1), sm.group(2), i))
            zm = _SIZE.match(s)
            if zm:
                size = (int(zm.group(1)), int(zm.group(2)))
            continue
        parts = s.split()
        if len(parts) != 2 or parts[0] not in CAM_KEYS:
            key = parts[0]
            if key in CAM_KEYS:
                raise FormatError(path, f"expected one number, got {s!r}", field=key, line=i)
            raise FormatError(path, "unknown field of a Pix4D .cam file", field=key, line=i)
        if parts[0] in fields:
            raise FormatError(path, "given twice", field=parts[0], line=i)
        fields[parts[0]] = (parts[1], i)
    if not blocks:
        raise FormatError(path, "no 'Pix4D camera calibration file' block")
    if size is None:
        size = _sibling_size(path)
    out: dict[str, Camera] = {}
    for cid, start, fields, sensor in blocks:
        for k in CAM_KEYS:
            if k not in fields:
                raise FormatError(path, f"missing in camera block {cid}", field=k, line=start)
        if sensor is None:
            raise FormatError(
                path,
                "missing the '#Focal Length mm assuming a sensor width of WxHmm' line",
                field="sensor width",
                line=start,
            )
        vals = {k: text_number(t, path, k, ln) for k, (t, ln) in fields.items()}
        vals["W"] = text_number(sensor[0], path, "sensor width", sensor[2])
        vals["H"] = text_number(sensor[1], path, "sensor height", sensor[2])
        for k in ("F", "W", "H"):
            if vals[k] <= 0:
                raise FormatError(path, "must be positive", field=k)
        if size is None:
            raise FormatError(
                path,
                "the .cam file does not give the image size in pixels: add a line "
                "'#Image size WxH pixel', or keep Pix4D's <project>_calibrated_camera_parameters"
                ".txt beside it",
                field="image size",
            )
        name = f"camera {cid}" if len(blocks) > 1 else _project_name(path, CAM_SUFFIX)
        raw = {k: t for k, (t, _) in fields.items()} | {"W": sensor[0], "H": sensor[1]}
        out[name] = camera_from_cam_values(vals, size, name, {"raw": raw, "block": cid})
    return out


def _project_name(path: Path, suffix: str) -> str:
    stem = path.stem
    return stem[: stem.index(suffix)] if suffix in stem and stem.index(suffix) > 0 else stem


# --- the pixel file ---------------------------------------------------------------------

HEADER_LINES = 7


def _txt_images(text: str, path: Path) -> list[tuple[str, Camera]]:
    lines = text.splitlines()
    if len(lines) < HEADER_LINES or not lines[0].strip().startswith("fileName"):
        raise FormatError(path, "expected Pix4D's header 'fileName imageWidth imageHeight'", line=1)
    body = [(i, ln) for i, ln in enumerate(lines[HEADER_LINES:], HEADER_LINES + 1) if ln.strip()]
    if len(body) % 10:
        i = body[-1][0] if body else len(lines)
        raise FormatError(path, f"truncated: {len(body) % 10} of an image's 10 lines", line=i)
    out = []
    for b in range(0, len(body), 10):
        rows = body[b : b + 10]
        (i0, head) = rows[0]
        parts = head.split()
        if len(parts) != 3:
            raise FormatError(
                path,
                f"expected 'name width height', got {head.strip()!r}",
                field="fileName",
                line=i0,
            )
        name = parts[0]
        w = text_positive_integer(parts[1], path, "imageWidth", i0)
        h = text_positive_integer(parts[2], path, "imageHeight", i0)
        K = [
            text_numbers(rows[1 + r][1], 3, path, f"{name}: K row {r + 1}", rows[1 + r][0])
            for r in range(3)
        ]
        if K[1][0] != 0 or K[2] != [0.0, 0.0, 1.0]:
            raise FormatError(
                path,
                "K is not upper triangular with a last row 0 0 1",
                field=f"{name}: K",
                line=rows[1][0],
            )
        radial = text_numbers(rows[4][1], 3, path, f"{name}: radial distortion", rows[4][0])
        tangential = text_numbers(rows[5][1], 2, path, f"{name}: tangential distortion", rows[5][0])
        if K[0][0] == 0 or K[1][1] == 0:
            raise FormatError(path, "a zero focal length", field=f"{name}: K", line=rows[1][0])
        cam = Camera(
            size=(w, h),
            fx=K[0][0],
            fy=K[1][1],
            cx=K[0][2] - 0.5,
            cy=K[1][2] - 0.5,
            skew=K[0][1],
            model=Brown(k=tuple(radial), p=tuple(tangential)),
            name=name,
            convention=CONVENTION,
            source={"image": name},
        )
        out.append((name, cam))
    return out


def _read_txt(text: str, path: Path) -> dict[str, Camera]:
    images = _txt_images(text, path)
    if not images:
        raise FormatError(path, "no image in this Pix4D file")
    first = images[0][1]
    if all(replace(c, name=first.name) == first for _, c in images):
        name = _project_name(path, TXT_SUFFIX)
        return {name: replace(first, name=name, source={"images": [n for n, _ in images]})}
    return dict(images)


def pix4d_image_cameras(path: str | Path) -> dict[str, Camera]:
    """Every image of a `calibrated_camera_parameters.txt` → its camera."""

    p = Path(path)
    return dict(_txt_images(_text(p), p))


def project_of(path: Path) -> Project:
    """The registry's project hook (``Format.image_cameras``): every image of a
    ``calibrated_camera_parameters.txt`` → its camera (:func:`pix4d_image_cameras`)."""
    images = pix4d_image_cameras(path)
    return Project(
        tool="pix4d", path=path, images=images, cameras=distinct_cameras(images), files=(path,)
    )


# --- writing ----------------------------------------------------------------------------


def _cam_values(camera: Camera) -> dict[str, float]:
    cam = exactly(camera, "brown", "distortion", "normalized", LAYOUT)
    if cam is None:
        raise NotRepresentable(
            "Pix4D's .cam holds a Brown distortion model in normalized units (R1..R3, T1, T2); "
            f"camera {camera.name!r} is not one (use ld.convert(camera, 'pix4d-cam'))"
        )
    if cam.skew:
        raise NotRepresentable("Pix4D's .cam has no skew")
    if cam.pixel_pitch_mm is None:
        raise NotRepresentable(
            f"Pix4D's .cam is in mm: camera {camera.name!r} has no pixel pitch "
            "(give it: --pixel-pitch MM on the command line, "
            "dataclasses.replace(camera, pixel_pitch_mm=(px, py)) in Python)"
        )
    b = brown_of(cam, "Pix4D's .cam", 3, 2)
    k = (*(b.k if b else ()), 0.0, 0.0, 0.0)[:3]
    p = b.p if b and b.p else (0.0, 0.0)
    raw = (camera.source or {}).get("raw") or {}
    try:
        rv = {key: float(t) for key, t in raw.items()}
    except ValueError:
        rv = {}
    if set(rv) == {*CAM_KEYS, "W", "H"}:
        if camera_from_cam_values(rv, cam.size, cam.name) == replace(cam, source=None):
            return rv
    w, h = cam.size
    px, py = cam.pixel_pitch_mm
    W, H = w * px, h * py
    return {
        "F": cam.fx * W / w,
        "Px": (cam.cx + 0.5) * W / w,
        "Py": (cam.cy + 0.5) * H / h,
        "K1": k[0],
        "K2": k[1],
        "K3": k[2],
        "T1": p[0],
        "T2": p[1],
        "W": W,
        "H": H,
    }


def _write_cam(cameras: Mapping[str, Camera]) -> str:
    out: list[str] = []
    sizes = {c.size for c in cameras.values()}
    if len(sizes) > 1:
        raise ValueError(f"a Pix4D .cam file holds cameras of one image size; got {sorted(sizes)}")
    for n, camera in enumerate(cameras.values()):
        v = _cam_values(camera)
        raw = (camera.source or {}).get("raw") or {}

        def t(key: str, v: Mapping[str, float] = v, raw: Mapping[str, str] = raw) -> str:
            try:
                if key in raw and float(raw[key]) == v[key]:
                    return str(raw[key])
            except ValueError:
                pass
            return shortest(v[key])

        w, h = camera.size
        out += [
            f"Pix4D camera calibration file {n}",
            f"#Focal Length mm assuming a sensor width of {t('W')}x{t('H')}mm",
            f"#Image size {w}x{h} pixel",
            f"F {t('F')}",
            "#Principal Point mm",
            f"Px {t('Px')}",
            f"Py {t('Py')}",
            "#Symmetrical Lens Distortion Coeffs",
            f"K1 {t('K1')}",
            f"K2 {t('K2')}",
            f"K3 {t('K3')}",
            "#Tangential Lens Distortion Coeffs",
            f"T1 {t('T1')}",
            f"T2 {t('T2')}",
            "",
        ]
    return "\n".join(out)


def represent(camera: Camera) -> Camera:
    """``camera`` as a Pix4D .cam holds it: exact for a Brown distortion model with k ≤ 3,
    p ≤ 2, else fitted (R1..R3, T1, T2); K round-tripped through the file's values."""
    if camera.pixel_pitch_mm is None:
        raise NotRepresentable(
            f"Pix4D's .cam is in mm: camera {camera.name!r} has no pixel pitch "
            "(give it: --pixel-pitch MM on the command line, "
            "dataclasses.replace(camera, pixel_pitch_mm=(px, py)) in Python)"
        )
    ex = exactly(camera, "brown", "distortion", "normalized", LAYOUT) if not camera.skew else None
    if ex is None:  # no skew term: a skewed camera is fitted with K's skew 0
        ex = fit_camera(camera, "brown", "distortion", "normalized", LAYOUT, new_skew=0.0)
    values = _cam_values(replace(ex, source=None))
    source = {**(ex.source or {}), "raw": {k: shortest(values[k]) for k in (*CAM_KEYS, "W", "H")}}
    return camera_from_cam_values(values, ex.size, ex.name, source)


def _detect_cam(head: str, path: Path) -> bool:
    return "Pix4D camera calibration file" in head


def _detect_txt(head: str, path: Path) -> bool:
    return head.lstrip().startswith("fileName imageWidth imageHeight") and "camera matrix K" in head


FORMATS: tuple[Format, ...] = (
    Format(
        name="pix4d-cam",
        tool="Pix4D calibrated internal camera parameters (.cam, mm)",
        extensions=("_pix4d_calibrated_internal_camera_parameters.cam", ".cam"),
        detect=_detect_cam,
        read=_read_cam,
        write=_write_cam,
        represent=represent,
        multi=True,
        summary="Brown distortion on normalized points (R1..R3, T1, T2 in OpenCV's order); "
        "F, Px, Py in mm from the image corner",
    ),
    Format(
        name="pix4d-txt",
        tool="Pix4D calibrated camera parameters (.txt, pixels, per image)",
        extensions=("_calibrated_camera_parameters.txt",),
        detect=_detect_txt,
        read=_read_txt,
        multi=True,
        image_cameras=project_of,
        summary="per image K (pixels, corner origin), radial R1..R3, tangential T1 T2",
    ),
)

__all__ = ["FORMATS", "camera_from_cam_values", "pix4d_image_cameras", "represent"]
