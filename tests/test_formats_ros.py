"""ROS camera_info YAML (lensdist.formats.ros)."""

from __future__ import annotations

from dataclasses import replace

import cv2
import numpy as np
import pytest
from _fixtures import DATA_FORMATS, LEFT_YML_DATA
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

import lensdist as ld
from lensdist.formats import FormatError
from lensdist.formats._io import detect, dumps

DATA = DATA_FORMATS / "ros"
SAMPLES = sorted(DATA.glob("*.yaml"))
AELLA = DATA / "aellaboudy_calibration-exercise_ost.yaml"
TUI = DATA / "tui-abdul_lidar_cam_calib_ost.yaml"

#: cv2.projectPoints and lensdist evaluate the same closed form in a different order of
#: operations: a few ulps of a ~1000 px coordinate.
PROJECT_TOL_PX = 1e-9
#: A fisheye fit of a five-term Kannala–Brandt lens with four terms over a 100° frame:
#: the fifth term's θ¹¹ is mostly absorbed by the others.
FIT_TOL_PX = 0.1


def _project_cv(cam: ld.Camera, ideal_px: np.ndarray) -> np.ndarray:
    xy = np.asarray(cam.to_normalized(ideal_px))
    pts = np.column_stack([xy, np.ones(len(xy))])
    K, D = cam.to_opencv()
    out, _ = cv2.projectPoints(pts, np.zeros(3), np.zeros(3), K, D)
    return out.reshape(-1, 2)


def test_samples_detected_and_values_as_printed():
    for p in SAMPLES:
        assert detect(p).name == "ros"
    cam = ld.read(AELLA)
    assert cam.name == "narrow_stereo" and cam.size == (964, 724) and cam.convention == "ros"
    assert (cam.fx, cam.fy, cam.cx, cam.cy) == (484.974479, 485.320127, 456.445639, 365.145596)
    assert cam.model.k == (-0.199337, 0.067532, 0.0) and cam.model.p == (0.003184, -0.000134)
    tui = ld.read(TUI)  # matrices over several lines, "1." style numbers
    assert (tui.fx, tui.cx, tui.fy, tui.cy) == (1774.69494, 1072.26205, 1792.67323, 509.99436)
    assert tui.model.k[:2] == (-0.034137, -0.380963) and tui.model.p == (0.000535, -0.007835)
    assert tui.size == (1920, 1080)
    assert tui.source["P"][:3] == ["1674.92403", "0.", "1083.16597"]


@pytest.mark.parametrize("path", SAMPLES, ids=lambda p: p.name)
def test_samples_written_and_read_back(tmp_path, path):
    cam = ld.read(path)
    out = tmp_path / "ost.yaml"
    ld.write(cam, out, format="ros")
    back = ld.read(out)
    assert back == cam
    assert dumps(back, "ros") == out.read_text()
    # R and P come back as the file printed them
    src = path.read_text()
    for v in ("1674.92403", "425.053711", "626.522156"):
        if v in src:
            assert v in out.read_text()


def test_new_camera_gets_identity_r_and_k0_p(tmp_path):
    cam = replace(ld.read(AELLA), fx=500.25, source=None)  # no longer the file's camera
    out = tmp_path / "new.yaml"
    ld.write(cam, out, format="ros")
    text = out.read_text()
    assert "data: [1.0, 0.0, 0.0, 0.0, 1.0, 0.0, 0.0, 0.0, 1.0]" in text
    p = [500.25, 0.0, 456.445639, 0.0, 0.0, 485.320127, 365.145596, 0.0, 0.0, 0.0, 1.0, 0.0]
    assert "data: [" + ", ".join(repr(v) for v in p) + "]" in text
    assert ld.read(out) == cam


def test_against_cv2_project_points():
    cam = ld.read(DATA / "enomoto-yohei_2_calibrationdata_ost.yaml")
    ideal = cam.frame_grid(81).reshape(-1, 2)
    dist = np.asarray(cam.distort_pixels(ideal))
    assert np.abs(dist - _project_cv(cam, ideal)).max() < PROJECT_TOL_PX


def _variant(model: str, coeffs: list[float]) -> str:
    text = AELLA.read_text().replace("plumb_bob", model)
    return text.replace(
        "  cols: 5\n  data: [-0.199337, 0.067532, 0.003184, -0.000134, 0.000000]",
        f"  cols: {len(coeffs)}\n  data: [{', '.join(map(str, coeffs))}]",
    )


def test_rational_polynomial(tmp_path):
    d = [-0.2, 0.05, 0.001, -0.0005, 0.01, 0.1, 0.02, 0.003]
    p = tmp_path / "rat.yaml"
    p.write_text(_variant("rational_polynomial", d))
    cam = ld.read(p)
    assert cam.model.denominator == (0.1, 0.02, 0.003) and cam.model.k == (-0.2, 0.05, 0.01)
    ideal = cam.frame_grid(81).reshape(-1, 2)
    assert np.abs(np.asarray(cam.distort_pixels(ideal)) - _project_cv(cam, ideal)).max() < (
        PROJECT_TOL_PX
    )
    out = tmp_path / "rat2.yaml"
    ld.write(cam, out, format="ros")
    assert "rational_polynomial" in out.read_text() and ld.read(out) == cam


@pytest.mark.parametrize("name", ["equidistant", "fisheye"])
def test_equidistant_against_cv2_fisheye(tmp_path, name):
    d = [0.01, -0.02, 0.003, -0.001]
    p = tmp_path / "fish.yaml"
    p.write_text(_variant(name, d))
    cam = ld.read(p)
    assert cam.model.registry_name == "kannala_brandt" and list(cam.model.params) == d
    ideal = cam.frame_grid(49).reshape(-1, 2)
    xy = np.asarray(cam.to_normalized(ideal)).reshape(-1, 1, 2)
    K, D = cam.to_opencv()
    ref = cv2.fisheye.distortPoints(xy, K, D).reshape(-1, 2)
    assert np.abs(np.asarray(cam.distort_pixels(ideal)) - ref).max() < PROJECT_TOL_PX
    out = tmp_path / "fish2.yaml"
    ld.write(cam, out, format="ros")
    assert f"distortion_model: {name}" in out.read_text() and ld.read(out) == cam


def test_defaults_and_empty_d(tmp_path):
    text = AELLA.read_text().replace("camera_name: narrow_stereo\n", "")
    text = text.replace("distortion_model: plumb_bob\n", "")
    p = tmp_path / "old.yaml"
    p.write_text(text)
    cam = ld.read(p)
    assert cam.name == "unknown" and isinstance(cam.model, ld.Brown)  # plumb_bob assumed
    pin = replace(cam, model=None, source=None)
    out = tmp_path / "pin.yaml"
    ld.write(pin, out, format="ros")
    assert "cols: 0\n  data: []" in out.read_text()
    assert ld.read(out) == pin


def test_convert():
    left = ld.read(LEFT_YML_DATA)
    conv = ld.convert(left, "ros")
    assert conv.exact and conv.camera.model == left.model and conv.camera.convention == "ros"
    fish = ld.Camera(
        (800, 800),
        500.0,
        500.0,
        399.5,
        399.5,
        name="f",
        model=ld.model("kannala_brandt", [0.01, -0.02, 0.003, -0.001, 0.0002]),
    )
    conv = ld.convert(fish, "ros")
    assert not conv.exact and conv.camera.model.registry_name == "kannala_brandt"
    assert conv.fidelity.max_px < FIT_TOL_PX
    assert "equidistant" in dumps(conv.camera, "ros")


@st.composite
def cameras(draw):
    w, h = draw(st.integers(64, 4000)), draw(st.integers(64, 3000))
    f = draw(st.floats(0.3, 3.0)) * max(w, h)
    small = st.floats(-0.01, 0.01, allow_subnormal=False)
    kind = draw(st.sampled_from(["none", "plumb_bob4", "plumb_bob", "rational", "equidistant"]))
    model = None
    if kind == "equidistant":
        model = ld.model("kannala_brandt", [draw(small) for _ in range(4)])
    elif kind != "none":
        n = {"plumb_bob4": 4, "plumb_bob": 5, "rational": 8}[kind]
        model = ld.Brown.from_opencv(
            [draw(st.floats(-0.3, 0.3)), draw(st.floats(-0.1, 0.1))]
            + [draw(small) for _ in range(n - 2)]
        )
    return ld.Camera(
        (w, h),
        f,
        f * draw(st.floats(0.95, 1.05)),
        draw(st.floats(0.25, 0.75)) * w,
        draw(st.floats(0.25, 0.75)) * h,
        draw(st.sampled_from([0.0, 0.25])),
        model=model,
        name=draw(st.sampled_from(["narrow_stereo", "cam 1", "1"])),
        convention="ros",
    )


@settings(
    max_examples=40, deadline=None, suppress_health_check=[HealthCheck.function_scoped_fixture]
)
@given(cam=cameras())
def test_property_round_trip(tmp_path, cam):
    out = tmp_path / "p.yaml"
    ld.write(cam, out, format="ros")
    assert ld.read(out) == cam


BAD = {
    "truncated": AELLA.read_text()[:250],
    "missing width": AELLA.read_text().replace("image_width: 964\n", ""),
    "unknown model": AELLA.read_text().replace("plumb_bob", "polynomial"),
    "non-number": AELLA.read_text().replace("484.974479", "4x4"),
    "wrong count": AELLA.read_text().replace("  cols: 5\n", "  cols: 6\n"),
    "plumb_bob with 6": _variant("plumb_bob", [0.1] * 6),
    "K not 3x3": AELLA.read_text().replace(
        "  rows: 3\n  cols: 3\n  data: [484", "  rows: 1\n  cols: 9\n  data: [484"
    ),
    "P count": AELLA.read_text().replace("1.000000, 0.000000]", "1.000000]"),
}


@pytest.mark.parametrize("what", list(BAD))
def test_malformed(tmp_path, what):
    p = tmp_path / "bad_file.yaml"
    p.write_text(BAD[what])
    with pytest.raises(FormatError) as e:
        ld.read(p, format="ros")
    assert "bad_file.yaml" in str(e.value)


ZENG = DATA / "zengletian1491_rgbd_tm_camera_info.yaml"


def test_rational_polynomial_with_five_coefficients_is_what_opencv_computes(tmp_path):
    # A real camera_info (an Asus ZenPhone's, from TangoRosStreamer) with
    # distortion_model rational_polynomial and 5 values: image_geometry hands D to OpenCV
    # as it is, so OpenCV's 5-coefficient model is what ROS computes with.
    with pytest.warns(UserWarning, match="rational_polynomial with 5 coefficients"):
        cam = ld.read(ZENG)
    assert "image_geometry" in cam.source["note"]
    assert cam.model.k == (0.09370951394834764, -0.1640721737187069, 0.1224192868301668)
    assert cam.model.p == (0.0, 0.0) and cam.model.denominator == ()
    K = np.array(
        [
            [1484.120151053405, 0.0, 982.1869163422028],
            [0, 1483.296808359715, 543.0569322723705],
            [0, 0, 1],
        ]
    )
    D = np.array([0.09370951394834764, -0.1640721737187069, 0.0, 0.0, 0.1224192868301668])
    ideal = cam.frame_grid(81).reshape(-1, 2)
    xy = np.asarray(cam.to_normalized(ideal))
    ref, _ = cv2.projectPoints(
        np.column_stack([xy, np.ones(len(xy))]), np.zeros(3), np.zeros(3), K, D
    )
    assert np.abs(np.asarray(cam.distort_pixels(ideal)) - ref.reshape(-1, 2)).max() < PROJECT_TOL_PX
    # written back as ROS wrote it: the same model name and count, digit for digit
    out = tmp_path / "back.yaml"
    ld.write(cam, out, format="ros")
    assert out.read_text() == ZENG.read_text()


def test_d_of_a_length_opencv_does_not_take_is_still_refused(tmp_path):
    p = tmp_path / "rat6.yaml"
    p.write_text(_variant("rational_polynomial", [0.1, 0.01, 0.0, 0.0, 0.001, 0.02]))
    with pytest.raises(FormatError, match=r"OpenCV's 4, 5, 8, 12 or 14\), got 6"):
        ld.read(p)


def test_plumb_bob_with_eight_is_read_as_opencv_reads_it_too(tmp_path):
    # The same cause: image_geometry passes D to OpenCV for plumb_bob as well.
    d = [-0.2, 0.05, 0.001, -0.0005, 0.01, 0.1, 0.02, 0.003]
    p = tmp_path / "pb8.yaml"
    p.write_text(_variant("plumb_bob", d))
    with pytest.warns(UserWarning, match="plumb_bob with 8 coefficients"):
        cam = ld.read(p)
    assert cam.model == ld.Brown.from_opencv(d)
    out = tmp_path / "back.yaml"
    ld.write(cam, out, format="ros")
    assert "distortion_model: plumb_bob" in out.read_text() and "cols: 8" in out.read_text()
