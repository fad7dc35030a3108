"""camodocal / VINS-Mono / VINS-Fusion camera YAML (lensdist.formats.camodocal): VINS-Mono's
own config files, read as cv::FileStorage reads them (cv2.FileStorage is the oracle),
camodocal's spaceToPlane for each model written in numpy, round trips and refusals."""

from __future__ import annotations

import math
from dataclasses import replace
from pathlib import Path

import cv2
import numpy as np
import pytest
from _fixtures import DATA_FORMATS
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

import lensdist as ld
from lensdist.formats import FormatError, NotRepresentable
from lensdist.formats._io import detect, dumps

DATA = DATA_FORMATS / "camodocal"
PINHOLE = DATA / "VINS-Mono_euroc_config.yaml"
KB = DATA / "VINS-Mono_realsense_fisheye_config.yaml"
MEI = DATA / "VINS-Mono_3dm_config.yaml"
SAMPLES = {PINHOLE: "PINHOLE", KB: "KANNALA_BRANDT", MEI: "MEI"}

#: numpy and lensdist's core evaluate one closed form in a different order of operations
#: (and lensdist's unified model goes through the pinhole-normalized ray): a few ulps of a
#: ≤ 2000 px coordinate.
PROJECT_TOL_PX = 1e-9
#: ld.convert measures an exact conversion through the target's inverse (Newton to
#: round-off) over the frame: ~1e-12 px on a 1115 px focal.
FIDELITY_TOL_PX = 1e-9
#: Rays this far off the axis: inside every sample's frame, and in front of the camera
#: (z > 0), where lensdist's models are defined.
MAX_ANGLE = {PINHOLE: 35.0, KB: 80.0, MEI: 60.0}


def _fs(path: Path) -> cv2.FileStorage:
    fs = cv2.FileStorage(str(path), cv2.FILE_STORAGE_READ)
    assert fs.isOpened()
    return fs


def _params(fs: cv2.FileStorage) -> dict[str, float]:
    """Every camodocal parameter, as the model's readFromYamlFile reads it."""
    out = {}
    for block in ("mirror_parameters", "distortion_parameters", "projection_parameters"):
        node = fs.getNode(block)
        if not node.empty():
            out.update({k: node.getNode(k).real() for k in node.keys()})
    return out


# --- camodocal's own projections (src/camera_models/*.cc, spaceToPlane) --------------------


def _radtan(p: dict[str, float], x: np.ndarray, y: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """PinholeCamera::distortion / CataCamera::distortion: p_u + d_u."""
    r2 = x * x + y * y
    rad = p["k1"] * r2 + p["k2"] * r2 * r2
    dx = x * rad + 2 * p["p1"] * x * y + p["p2"] * (r2 + 2 * x * x)
    dy = y * rad + 2 * p["p2"] * x * y + p["p1"] * (r2 + 2 * y * y)
    return x + dx, y + dy


def _space_to_plane(kind: str, p: dict[str, float], P: np.ndarray) -> np.ndarray:
    X, Y, Z = P.T
    if kind == "PINHOLE":
        xd, yd = _radtan(p, X / Z, Y / Z)
        return np.column_stack([p["fx"] * xd + p["cx"], p["fy"] * yd + p["cy"]])
    if kind == "KANNALA_BRANDT":
        theta = np.arccos(Z / np.linalg.norm(P, axis=1))
        phi = np.arctan2(Y, X)
        r = theta + p["k2"] * theta**3 + p["k3"] * theta**5 + p["k4"] * theta**7
        r = r + p["k5"] * theta**9
        return np.column_stack(
            [p["mu"] * r * np.cos(phi) + p["u0"], p["mv"] * r * np.sin(phi) + p["v0"]]
        )
    z = Z + p["xi"] * np.linalg.norm(P, axis=1)
    xd, yd = _radtan(p, X / z, Y / z)
    return np.column_stack([p["gamma1"] * xd + p["u0"], p["gamma2"] * yd + p["v0"]])


@pytest.mark.parametrize("path", list(SAMPLES), ids=lambda p: p.name)
def test_projection_is_camodocals_space_to_plane(path: Path) -> None:
    cam = ld.read(path)
    p = _params(_fs(path))
    rng = np.random.default_rng(7)
    theta = rng.uniform(0.0, math.radians(MAX_ANGLE[path]), 400)
    phi = rng.uniform(-math.pi, math.pi, 400)
    P = np.column_stack([np.sin(theta) * np.cos(phi), np.sin(theta) * np.sin(phi), np.cos(theta)])
    want = _space_to_plane(SAMPLES[path], p, P)
    ideal = np.column_stack(
        [cam.fx * P[:, 0] / P[:, 2] + cam.cx, cam.fy * P[:, 1] / P[:, 2] + cam.cy]
    )
    got = np.asarray(cam.distort_pixels(ideal))
    assert np.abs(got - want).max() < PROJECT_TOL_PX


# --- the files ------------------------------------------------------------------------------


@pytest.mark.parametrize("path", list(SAMPLES), ids=lambda p: p.name)
def test_samples_detected_and_read_as_cv_filestorage_reads_them(path: Path) -> None:
    # VINS configs hold opencv-matrix extrinsics: OpenCV's detector claims them too.
    assert detect(path).name == "camodocal"
    fs = _fs(path)
    cam = ld.read(path)
    assert cam.name == fs.getNode("camera_name").string() == "camera"
    assert cam.size == (
        int(fs.getNode("image_width").real()),
        int(fs.getNode("image_height").real()),
    )
    p = _params(fs)
    kind = SAMPLES[path]
    m = cam.model
    if kind == "PINHOLE":
        assert (cam.fx, cam.fy, cam.cx, cam.cy) == (p["fx"], p["fy"], p["cx"], p["cy"])
        assert m.k == (p["k1"], p["k2"]) and m.p == (p["p1"], p["p2"])
        assert (cam.fx, m.k[0]) == (461.6, -0.2917)  # as printed: 4.616e+02, -2.917e-01
    elif kind == "KANNALA_BRANDT":
        assert (cam.fx, cam.fy, cam.cx, cam.cy) == (p["mu"], p["mv"], p["u0"], p["v0"])
        assert m.registry_name == "kannala_brandt"
        assert list(m.params) == [p["k2"], p["k3"], p["k4"], p["k5"]]
    else:
        assert (cam.fx, cam.fy, cam.cx, cam.cy) == (p["gamma1"], p["gamma2"], p["u0"], p["v0"])
        assert m.registry_name == "unified"
        assert (
            list(m.params)
            == [p["xi"], p["k1"], p["k2"], p["p1"], p["p2"]]
            == [
                2.057,
                0.07145,
                0.5059,
                4.727e-05,
                -0.0005492,
            ]
        )


@pytest.mark.parametrize("path", list(SAMPLES), ids=lambda p: p.name)
def test_written_as_camodocal_writes_and_the_vins_settings_kept(path: Path, tmp_path: Path) -> None:
    cam = ld.read(path)
    out = tmp_path / "config.yaml"
    ld.write(cam, out, format="camodocal")
    assert ld.read(out) == cam and detect(out).name == "camodocal"
    fs, fs0 = _fs(out), _fs(path)
    assert fs.getNode("model_type").string() == SAMPLES[path]
    assert _params(fs) == _params(fs0)
    # camodocal's writeToYamlFile order: model_type, camera_name, size, then the maps
    keys = list(fs.root().keys())
    assert keys[:4] == ["model_type", "camera_name", "image_width", "image_height"]
    for key in ("imu_topic", "acc_n", "gyr_w", "estimate_extrinsic", "freq"):
        if not fs0.getNode(key).empty():
            assert fs.getNode(key).real() == fs0.getNode(key).real() or (
                fs.getNode(key).string() == fs0.getNode(key).string()
            ), key
    r, r0 = fs.getNode("extrinsicRotation").mat(), fs0.getNode("extrinsicRotation").mat()
    assert np.array_equal(r, r0)


def test_new_camera_is_written_pinhole(tmp_path: Path) -> None:
    cam = ld.Camera(
        size=(752, 480),
        fx=460.0,
        fy=459.5,
        cx=376.25,
        cy=240.5,
        model=ld.Brown(k=[-0.28, 0.07], p=[1e-4, 2e-5]),
        name="cam0",
    )
    text = dumps(cam, "camodocal")
    assert text.startswith("%YAML:1.0\n---\nmodel_type: PINHOLE\ncamera_name: cam0\n")
    out = tmp_path / "cam0_pinhole.yaml"
    out.write_text(text)
    assert ld.read(out) == cam


def test_kalibr_omni_radtan_is_camodocals_mei_exactly(tmp_path: Path) -> None:
    # The same Mei model in Kalibr's words (camera_model omni, radtan) and camodocal's.
    p = tmp_path / "camchain.yaml"
    p.write_text(
        "cam0:\n  camera_model: omni\n  intrinsics: [2.057, 1115.0, 1114.0, 367.2, 238.5]\n"
        "  distortion_model: radtan\n  distortion_coeffs: [0.07145, 0.5059, 4.727e-05, "
        "-0.0005492]\n  resolution: [752, 480]\n"
    )
    kalibr = ld.read(p)
    conv = ld.convert(kalibr, "camodocal")
    assert conv.exact and conv.fidelity.max_px < FIDELITY_TOL_PX
    assert replace(conv.camera, name="camera") == ld.read(MEI)


@pytest.mark.parametrize(
    ("change", "match"),
    [
        ({"skew": 0.25}, "no skew"),
        ({"model": ld.Brown(k=[-0.28, 0.07, 0.01], p=[0, 0])}, "no brown model"),
    ],
)
def test_what_camodocal_cannot_hold_is_refused_and_fitted(change: dict, match: str) -> None:
    cam = replace(ld.read(PINHOLE), source=None, **change)
    with pytest.raises(NotRepresentable, match=match):
        dumps(cam, "camodocal")
    conv = ld.convert(cam, "camodocal")
    assert not conv.exact
    dumps(conv.camera, "camodocal")


# --- refusals ---------------------------------------------------------------------------

SCARAMUZZA = """%YAML:1.0
---
model_type: SCARAMUZZA
camera_name: camera
image_width: 1280
image_height: 1024
poly_parameters:
   p0: -2.5e+02
   p1: 0.
   p2: 1.5e-03
inv_poly_parameters:
   p0: 3.6e+02
affine_parameters:
   ac: 1.0
   ad: 0.
   ae: 0.
   cx: 640.
   cy: 512.
"""


def test_scaramuzza_is_refused_by_name(tmp_path: Path) -> None:
    p = tmp_path / "ocam.yaml"
    p.write_text(SCARAMUZZA)
    assert detect(p).name == "camodocal"
    with pytest.raises(FormatError, match=r"SCARAMUZZA .* is not a model lensdist has") as e:
        ld.read(p)
    assert f"{p}:3:" in str(e.value) and "format=" not in str(e.value)


def test_lower_case_model_name_is_refused_as_camodocal_refuses_it(tmp_path: Path) -> None:
    p = tmp_path / "cam.yaml"
    p.write_text(PINHOLE.read_text().replace("model_type: PINHOLE", "model_type: pinhole"))
    with pytest.raises(FormatError, match="only 'PINHOLE', in capitals"):
        ld.read(p)


def test_no_model_type_is_mei_as_camodocals_factory_reads_it(tmp_path: Path) -> None:
    p = tmp_path / "mei.yaml"
    p.write_text(MEI.read_text().replace("model_type: MEI\n", ""))
    assert ld.read(p) == ld.read(MEI)


@pytest.mark.parametrize(
    ("old", "new", "match"),
    [
        ("   fx: 4.616e+02\n", "", r"projection_parameters\.fx: missing"),
        ("   k1: -2.917e-01", "   k1: x", r"distortion_parameters\.k1: expected a number"),
        ("image_width: 752\n", "", "image_width: missing"),
    ],
)
def test_malformed(old: str, new: str, match: str, tmp_path: Path) -> None:
    p = tmp_path / "bad.yaml"
    text = PINHOLE.read_text()
    assert old in text
    p.write_text(text.replace(old, new))
    with pytest.raises(FormatError, match=match):
        ld.read(p)


# --- property: whatever camodocal holds reads back identical ----------------------------------

_coef = st.floats(-0.5, 0.5, allow_nan=False, allow_subnormal=False)


@st.composite
def _camodocal_cameras(draw: st.DrawFn) -> ld.Camera:
    kind = draw(st.sampled_from(["PINHOLE", "KANNALA_BRANDT", "MEI"]))
    if kind == "PINHOLE":
        model = ld.Brown(k=[draw(_coef), draw(_coef)], p=[draw(_coef), draw(_coef)])
    elif kind == "KANNALA_BRANDT":
        model = ld.model("kannala_brandt", [draw(_coef) for _ in range(4)])
    else:
        xi = draw(st.floats(0.0, 3.0))
        model = ld.model("unified", [xi, *(draw(_coef) for _ in range(4))])
    f = draw(st.floats(50, 5000))
    return ld.Camera(
        size=(draw(st.integers(16, 8000)), draw(st.integers(16, 8000))),
        fx=f,
        fy=f * draw(st.floats(0.5, 2.0)),
        cx=draw(st.floats(-100, 4000)),
        cy=draw(st.floats(-100, 4000)),
        model=model,
        name=draw(st.sampled_from(["camera", "cam0", "left camera"])),
    )


@settings(
    max_examples=60, deadline=None, suppress_health_check=[HealthCheck.function_scoped_fixture]
)
@given(_camodocal_cameras())
def test_property_write_read_is_identical(tmp_path: Path, cam: ld.Camera) -> None:
    p = tmp_path / "c.yaml"
    p.write_text(dumps(cam, "camodocal"))
    assert detect(p).name == "camodocal"
    assert ld.read(p) == cam
