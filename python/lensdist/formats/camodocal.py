"""camodocal camera YAML (``camodocal``): the camera files of camodocal and of the SLAM
systems built on its camera models — VINS-Mono's and VINS-Fusion's ``config/*.yaml`` (their
``camera_models`` package is camodocal's code).

**Schema** (hengli/camodocal ``src/camera_models/CameraFactory.cc``,
``generateCameraFromYamlFile``, and each model's ``Parameters::readFromYamlFile`` /
``writeToYamlFile``): OpenCV FileStorage YAML (``%YAML:1.0``) with ``model_type``,
``camera_name``, ``image_width``, ``image_height`` and the model's maps:

* ``PINHOLE`` (``PinholeCamera.cc``): ``distortion_parameters`` {k1, k2, p1, p2},
  ``projection_parameters`` {fx, fy, cx, cy}. ``spaceToPlane``: p_u = (X/Z, Y/Z), plus
  radial k1 r² + k2 r⁴ and tangential 2p1xy + p2(r² + 2x²), 2p2xy + p1(r² + 2y²), then
  u = fx·x_d + cx — OpenCV's k1 k2 p1 p2: ``ld.Brown``.
* ``KANNALA_BRANDT`` (``EquidistantCamera.cc``): ``projection_parameters`` {k2, k3, k4, k5,
  mu, mv, u0, v0}. θ = acos(Z/|P|), r(θ) = θ + k2θ³ + k3θ⁵ + k4θ⁷ + k5θ⁹, u = mu·r·cos φ + u0
  — OpenCV's fisheye with its k1..k4 = camodocal's k2..k5 and fx, fy = mu, mv:
  lensdist's ``kannala_brandt``.
* ``MEI`` (``CataCamera.cc``): ``mirror_parameters`` {xi}, ``distortion_parameters`` {k1,
  k2, p1, p2}, ``projection_parameters`` {gamma1, gamma2, u0, v0}. z = Z + ξ|P|,
  p_u = (X/z, Y/z), the pinhole's radial-tangential terms, u = γ1·x_d + u0 — Mei's unified
  model with radtan, which lensdist's zoo has: ``unified`` [ξ, k1, k2, p1, p2] (Kalibr's
  omni-radtan, the same formula) with fx, fy = γ1, γ2. lensdist's unified model maps the
  pinhole-normalized ray (X/Z, Y/Z), so it covers rays in front of the camera (Z > 0); a
  MEI lens seeing past 180° is held only there.
* ``SCARAMUZZA`` (``ScaramuzzaCamera.cc``, OCamCalib's polynomial in the angle with an
  affine sensor model): refused by name — lensdist's zoo has no model of it.

``model_type`` is matched as camodocal's readers match it: exactly ``PINHOLE``,
``KANNALA_BRANDT``, ``MEI`` (the factory ignores case, but each model's reader then refuses
any other spelling and leaves its defaults, so a lower-case name is refused here, by
name). A file without ``model_type`` is ``MEI``, as the factory reads it. Every parameter
is required (camodocal would read a missing one as 0).

**Conventions.** Pixels are OpenCV's (no half-pixel shift: camodocal undistorts OpenCV
images with ``cv::remap`` on these K values), normalized coordinates, distortion
direction; the numbers are doubles in camodocal, read as the file writes them.

**Kept.** A VINS config file holds much else (topics, IMU noise, ``extrinsicRotation``
…): every entry that is not the camera's is kept in ``source`` as its text and written
back after the camera.

**Written** as ``writeToYamlFile`` writes it: ``%YAML:1.0``, ``model_type``,
``camera_name`` (the camera's name), ``image_width``, ``image_height`` and the model's
maps in camodocal's key order, numbers in the shortest repr that reads back to the same
double. One camera per file; no skew; no centre of distortion.

**Represented** (``ld.convert``): Brown within k1 k2 p1 p2 (PINHOLE), Kannala–Brandt within
k1..k4 (KANNALA_BRANDT) and unified (MEI) exactly; anything else fitted over the frame with
K's skew 0 — to KANNALA_BRANDT from a fisheye/wide model, otherwise to PINHOLE.
"""

from __future__ import annotations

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
from ._fields import value_number as number
from .opencv import (
    WIDE,
    Map,
    canonical_brown,
    canonical_fisheye,
    exact_or_none,
    fitted,
    line_of,
    mark,
    no_skew,
    normalized,
    one_camera,
    opencv_vector,
    yaml_name,
)
from .orbslam import kept_entries, load_settings

#: Each model's maps and their keys, in camodocal's order (``writeToYamlFile``).
MODELS: dict[str, tuple[tuple[str, tuple[str, ...]], ...]] = {
    "PINHOLE": (
        ("distortion_parameters", ("k1", "k2", "p1", "p2")),
        ("projection_parameters", ("fx", "fy", "cx", "cy")),
    ),
    "KANNALA_BRANDT": (
        ("projection_parameters", ("k2", "k3", "k4", "k5", "mu", "mv", "u0", "v0")),
    ),
    "MEI": (
        ("mirror_parameters", ("xi",)),
        ("distortion_parameters", ("k1", "k2", "p1", "p2")),
        ("projection_parameters", ("gamma1", "gamma2", "u0", "v0")),
    ),
}
#: camodocal's model with no lensdist counterpart.
REFUSED = {
    "SCARAMUZZA": "SCARAMUZZA (OCamCalib's polynomial and affine sensor model, camodocal's "
    "OCAMCamera) is not a model lensdist has"
}
OWN_KEYS = (
    "model_type",
    "camera_name",
    "image_width",
    "image_height",
    "mirror_parameters",
    "distortion_parameters",
    "projection_parameters",
    "poly_parameters",
    "inv_poly_parameters",
    "affine_parameters",
)


def _values(root: Map, kind: str, path: Path) -> dict[str, float]:
    out = {}
    for block, keys in MODELS[kind]:
        if block not in root:
            raise FormatError(path, f"missing ({kind} needs {', '.join(keys)})", field=block)
        node = root[block]
        line = line_of(root, block)
        if not isinstance(node, Map):
            raise FormatError(path, f"expected a map of {', '.join(keys)}", field=block, line=line)
        for k in keys:
            if k not in node:
                raise FormatError(path, "missing", field=f"{block}.{k}", line=line)
            out[k] = number(node[k], path, f"{block}.{k}", line_of(node, k))
    return out


def _read(text: str, path: Path) -> dict[str, Camera]:
    root = load_settings(text, path)
    kind = "MEI"
    if "model_type" in root:
        v = root["model_type"]
        line = line_of(root, "model_type")
        if not isinstance(v, str):
            raise FormatError(path, "expected a model name", field="model_type", line=line)
        kind = str(v).strip()
        if kind.upper() in REFUSED:
            raise FormatError(path, REFUSED[kind.upper()], field="model_type", line=line)
        if kind not in MODELS:
            hint = (
                f" (camodocal's readers take only {kind.upper()!r}, in capitals)"
                if kind.upper() in MODELS
                else ""
            )
            raise FormatError(
                path,
                f"unknown model {kind!r}{hint}; camodocal's are {[*MODELS, *REFUSED]}",
                field="model_type",
                line=line,
            )
    v = _values(root, kind, path)
    model: Model | None
    if kind == "PINHOLE":
        fx, fy, cx, cy = v["fx"], v["fy"], v["cx"], v["cy"]
        model = Brown.from_opencv([v["k1"], v["k2"], v["p1"], v["p2"]])
    elif kind == "KANNALA_BRANDT":
        fx, fy, cx, cy = v["mu"], v["mv"], v["u0"], v["v0"]
        model = build_model("kannala_brandt", [v["k2"], v["k3"], v["k4"], v["k5"]], "distortion")
    else:
        fx, fy, cx, cy = v["gamma1"], v["gamma2"], v["u0"], v["v0"]
        params = [v["xi"], v["k1"], v["k2"], v["p1"], v["p2"]]
        model = build_model("unified", params, "distortion", None, {"k": 2, "p": 2})
    size = []
    for key in ("image_width", "image_height"):
        if key not in root:
            raise FormatError(path, "missing", field=key, line=root.line)
        size.append(integer(root[key], path, key, line_of(root, key)))
    name = str(root.get("camera_name", "camera")).strip() or "camera"
    kept = kept_entries(text, root, lambda k: k in OWN_KEYS)
    try:
        cam = Camera(
            size=(size[0], size[1]),
            fx=fx,
            fy=fy,
            cx=cx,
            cy=cy,
            model=model,
            name=name,
            convention="camodocal",
            source={"format": "camodocal", "model_type": kind, "kept": kept},
        )
    except ValueError as e:
        raise FormatError(path, str(e), field="projection_parameters") from None
    return {name: cam}


# --- writing -----------------------------------------------------------------------------


def _own(cam: Camera) -> tuple[str, dict[str, float]]:
    """(model_type, its values by key) for a camera in normalized units."""
    no_skew(cam, "camodocal")
    m = cam.model
    k = {"fx": cam.fx, "fy": cam.fy, "cx": cam.cx, "cy": cam.cy}
    if m is None:
        return "PINHOLE", {"k1": 0.0, "k2": 0.0, "p1": 0.0, "p2": 0.0, **k}
    if m.center is not None:
        raise NotRepresentable(f"camera {cam.name!r}: camodocal has no centre of distortion")
    name, p = m.registry_name, m.params.tolist()
    if name == "brown" and m.direction == "distortion":
        b = m if isinstance(m, Brown) else Brown.from_params(p, m.layout())
        if not (b.denominator or b.s or b.tilt) and len(b.k) <= 2 and len(b.p) in (0, 2):
            d = opencv_vector(b, (4,))
            return "PINHOLE", {"k1": d[0], "k2": d[1], "p1": d[2], "p2": d[3], **k}
    if name == "kannala_brandt" and m.direction == "distortion" and len(p) <= 4:
        ks = [*p, 0.0, 0.0, 0.0, 0.0][:4]
        return "KANNALA_BRANDT", {
            **dict(zip(("k2", "k3", "k4", "k5"), ks, strict=True)),
            "mu": cam.fx,
            "mv": cam.fy,
            "u0": cam.cx,
            "v0": cam.cy,
        }
    if name == "unified" and m.direction == "distortion" and len(p) == 5:
        return "MEI", {
            "xi": p[0],
            **dict(zip(("k1", "k2", "p1", "p2"), p[1:], strict=True)),
            "gamma1": cam.fx,
            "gamma2": cam.fy,
            "u0": cam.cx,
            "v0": cam.cy,
        }
    raise NotRepresentable(
        f"camera {cam.name!r}: camodocal has no {name} model with these terms (ld.convert fits one)"
    )


def _write(cameras: Mapping[str, Camera]) -> str:
    name, cam0 = one_camera(cameras, "a camodocal file")
    cam = normalized(cam0)
    kind, values = _own(cam)
    shown = yaml_name(name)
    lines = [
        "%YAML:1.0",
        "---",
        f"model_type: {kind}",
        f"camera_name: {shown}",
        f"image_width: {cam.width}",
        f"image_height: {cam.height}",
    ]
    for block, keys in MODELS[kind]:
        lines.append(f"{block}:")
        lines += [f"   {k}: {fmt(values[k])}" for k in keys]
    src = cam0.source or {}
    kept: list[Any] = list(src.get("kept") or []) if src.get("format") == "camodocal" else []
    return "\n".join([*lines, *kept]) + "\n"


def _represent(camera: Camera) -> Camera:
    src = camera.source or {}
    keep = {"kept": src["kept"]} if src.get("format") == "camodocal" and "kept" in src else {}
    exact = exact_or_none(camera, "brown", {"k": 2, "p": 2}, skew=False)
    if exact is not None:
        return mark(canonical_brown(exact, (4,)), camera, "camodocal", format="camodocal", **keep)
    exact = exact_or_none(camera, "kannala_brandt", {"k": 4}, skew=False)
    if exact is not None:
        return mark(canonical_fisheye(exact), camera, "camodocal", format="camodocal", **keep)
    m = camera.model
    if m is not None and m.registry_name == "unified" and m.direction == "distortion":
        c = exact_or_none(camera, "unified", m.layout(), skew=False)
        if c is not None and len(m.params) == 5:
            return mark(c, camera, "camodocal", format="camodocal", **keep)
    if m is not None and m.registry_name in WIDE:
        fit = canonical_fisheye(fitted(camera, "kannala_brandt", {"k": 4}, skew=False))
    else:
        fit = canonical_brown(fitted(camera, "brown", {"k": 2, "p": 2}, skew=False), (4,))
    return mark(fit, camera, "camodocal", format="camodocal", **keep)


_MODEL_TYPE = re.compile(r"^model_type\s*:\s*\"?(\w+)", re.M)


def _detect(head: str, path: Path) -> bool:
    m = _MODEL_TYPE.search(head)
    if m is not None:
        return m.group(1).upper() in (*MODELS, *REFUSED)
    return (
        re.search(r"^mirror_parameters\s*:", head, re.M) is not None
        and re.search(r"^projection_parameters\s*:", head, re.M) is not None
    )


FORMATS: tuple[Format, ...] = (
    Format(
        name="camodocal",
        tool="camodocal / VINS-Mono / VINS-Fusion camera YAML",
        extensions=(".yaml",),
        detect=_detect,
        read=_read,
        write=_write,
        represent=_represent,
        multi=False,
        summary="model_type PINHOLE (k1 k2 p1 p2), KANNALA_BRANDT (k2..k5, mu mv u0 v0), "
        "MEI (xi + radtan: unified); OpenCV's pixel centres, normalized, distortion direction",
    ),
)
