"""ORB-SLAM2 / ORB-SLAM3 settings YAML (lensdist.formats.orbslam): the systems' own example
files, read as cv::FileStorage reads them (cv2.FileStorage is the oracle), their
projections (OpenCV's for PinHole, KannalaBrandt8.cpp's for KannalaBrandt8), round trips,
and the detection message for files no format knows."""

from __future__ import annotations

import math
import warnings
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

DATA = DATA_FORMATS / "orbslam"
TUM1 = DATA / "ORB_SLAM2_Monocular_TUM1.yaml"
EUROC2 = DATA / "ORB_SLAM2_Stereo_EuRoC.yaml"
EUROC3_OLD = DATA / "ORB_SLAM3_Monocular_EuRoC_old.yaml"
TUMVI = DATA / "ORB_SLAM3_Stereo_TUM-VI.yaml"
SAMPLES = {TUM1: "orbslam2", EUROC2: "orbslam2", EUROC3_OLD: "orbslam3", TUMVI: "orbslam3"}

#: cv2.projectPoints / numpy and lensdist's core evaluate one closed form in a different
#: order of operations: a few ulps of a ≤ 1000 px coordinate.
PROJECT_TOL_PX = 1e-9
#: KannalaBrandt8::project takes θ and ψ through atan2f / sqrtf (float32) even in its
#: double overload; the test below evaluates the formula in float64, as lensdist does.
KB_TOL_PX = 1e-9


def _read(path: Path) -> dict[str, ld.Camera]:
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")  # TUM-VI's camera-2 note: tested on its own
        return ld.read_all(path)


def _fs(path: Path) -> cv2.FileStorage:
    fs = cv2.FileStorage(str(path), cv2.FILE_STORAGE_READ)
    assert fs.isOpened()
    return fs


# --- the example files, as cv::FileStorage reads them ------------------------------------


def test_samples_are_detected() -> None:
    for path, name in SAMPLES.items():
        assert detect(path).name == name, path.name


def test_tum1_values_as_printed() -> None:
    cams = _read(TUM1)
    assert list(cams) == ["Camera"]
    cam = cams["Camera"]
    assert (cam.fx, cam.fy, cam.cx, cam.cy) == (517.306408, 516.469215, 318.643040, 255.313989)
    assert cam.model.k == (0.262383, -0.953104, 1.163314)
    assert cam.model.p == (-0.005358, 0.002628)
    # No Camera.width/height in the file: the size the principal point suggests, marked.
    assert cam.size == (638, 512) and cam.source["size_estimated"]


def test_size_given_for_a_file_without_one() -> None:
    cam = ld.read(TUM1, image_size=(640, 480))
    assert cam.size == (640, 480) and not cam.source["size_estimated"]


def test_stereo_file_has_the_rectified_and_both_raw_cameras() -> None:
    cams = _read(EUROC2)
    assert list(cams) == ["Camera", "LEFT", "RIGHT"]
    left = cams["LEFT"]
    assert (left.fx, left.fy, left.cx, left.cy, left.size) == (
        458.654,
        457.296,
        367.215,
        248.375,
        (752, 480),
    )
    assert left.model.k == (-0.28340811, 0.07395907, 0.0)
    assert left.model.p == (0.00019359, 1.76187114e-05)
    assert cams["Camera"].fx == 435.2046959714599 and cams["Camera"].size == (752, 480)


@pytest.mark.parametrize("path", list(SAMPLES), ids=lambda p: p.name)
def test_every_number_is_what_cv_filestorage_reads(path: Path) -> None:
    fs = _fs(path)
    for name, cam in _read(path).items():
        if name in ("LEFT", "RIGHT"):
            k = fs.getNode(f"{name}.K").mat()
            d = fs.getNode(f"{name}.D").mat().ravel()
            assert (cam.fx, cam.fy, cam.cx, cam.cy) == (k[0, 0], k[1, 1], k[0, 2], k[1, 2])
            assert np.array_equal(ld.Brown.from_opencv(d.tolist()).params, cam.model.params)
            continue
        pre = name + "."
        got = [fs.getNode(pre + k).real() for k in ("fx", "fy", "cx", "cy")]
        assert got == [cam.fx, cam.fy, cam.cx, cam.cy]
        if cam.model.registry_name == "kannala_brandt":
            want = [fs.getNode(pre + k).real() for k in ("k1", "k2", "k3", "k4")]
            assert list(cam.model.params) == want
        else:
            b = cam.model
            assert b.k[:2] == (fs.getNode(pre + "k1").real(), fs.getNode(pre + "k2").real())
            assert b.p == (fs.getNode(pre + "p1").real(), fs.getNode(pre + "p2").real())


# --- the systems' own projections ----------------------------------------------------------


def _tracking_distcoef(fs: cv2.FileStorage, pre: str) -> np.ndarray:
    """ORB-SLAM2's Tracking::Tracking: k1 k2 p1 p2, and k3 only when it is non-zero."""
    d = [fs.getNode(pre + k).real() for k in ("k1", "k2", "p1", "p2")]
    k3 = fs.getNode(pre + "k3").real()
    return np.array(d + ([k3] if k3 != 0 else []))


@pytest.mark.parametrize("path", [TUM1, EUROC3_OLD], ids=lambda p: p.name)
def test_pinhole_is_what_orbslam_hands_opencv(path: Path) -> None:
    fs = _fs(path)
    cam = _read(path)["Camera"]
    K = np.array([[cam.fx, 0, cam.cx], [0, cam.fy, cam.cy], [0, 0, 1.0]])
    ideal = cam.frame_grid(81).reshape(-1, 2)
    xy = np.asarray(cam.to_normalized(ideal))
    pts = np.column_stack([xy, np.ones(len(xy))])
    ref, _ = cv2.projectPoints(pts, np.zeros(3), np.zeros(3), K, _tracking_distcoef(fs, "Camera."))
    got = np.asarray(cam.distort_pixels(ideal))
    assert np.abs(got - ref.reshape(-1, 2)).max() < PROJECT_TOL_PX


def _kb8_project(params: list[float], P: np.ndarray) -> np.ndarray:
    """KannalaBrandt8::project (ORB-SLAM3 src/CameraModels/KannalaBrandt8.cpp): θ from the
    ray, r = θ + k1θ³ + k2θ⁵ + k3θ⁷ + k4θ⁹, (fx r cos ψ + cx, fy r sin ψ + cy)."""
    fx, fy, cx, cy, k1, k2, k3, k4 = params
    theta = np.arctan2(np.hypot(P[:, 0], P[:, 1]), P[:, 2])
    psi = np.arctan2(P[:, 1], P[:, 0])
    r = theta + k1 * theta**3 + k2 * theta**5 + k3 * theta**7 + k4 * theta**9
    return np.column_stack([fx * r * np.cos(psi) + cx, fy * r * np.sin(psi) + cy])


@pytest.mark.parametrize("name", ["Camera1", "Camera2"])
def test_kannala_brandt8_is_orbslam3s_projection(name: str) -> None:
    cam = _read(TUMVI)[name]
    rng = np.random.default_rng(3)
    # Rays up to 85° off the axis (TUM-VI's lens sees 195°; lensdist holds z > 0).
    theta = rng.uniform(0.0, math.radians(85), 500)
    phi = rng.uniform(-math.pi, math.pi, 500)
    P = np.column_stack([np.sin(theta) * np.cos(phi), np.sin(theta) * np.sin(phi), np.cos(theta)])
    want = _kb8_project([cam.fx, cam.fy, cam.cx, cam.cy, *cam.model.params], P)
    ideal = np.column_stack(
        [cam.fx * P[:, 0] / P[:, 2] + cam.cx, cam.fy * P[:, 1] / P[:, 2] + cam.cy]
    )
    got = np.asarray(cam.distort_pixels(ideal))
    assert np.abs(got - want).max() < KB_TOL_PX


def test_camera2_coefficients_note() -> None:
    with pytest.warns(UserWarning, match=r"camera 2 with Camera1\.k1\.\.k4"):
        cams = ld.read_all(TUMVI)
    assert cams["Camera2"].model.params[0] == 0.0034003170790442797  # the file's own


# --- writing ----------------------------------------------------------------------------


@pytest.mark.parametrize("path", list(SAMPLES), ids=lambda p: p.name)
def test_samples_written_and_read_back_with_everything_else_kept(
    path: Path, tmp_path: Path
) -> None:
    cams = _read(path)
    out = tmp_path / "settings.yaml"
    ld.write(cams, out, format=SAMPLES[path])
    assert _read(out) == cams
    assert detect(out).name == SAMPLES[path]
    fs, fs0 = _fs(out), _fs(path)
    # ORB-SLAM's other settings come back as its FileStorage reads them.
    for key in ("ORBextractor.nFeatures", "ORBextractor.scaleFactor", "Viewer.ViewpointF"):
        assert fs.getNode(key).real() == fs0.getNode(key).real(), key
    if path == TUMVI:
        assert np.array_equal(
            fs.getNode("Stereo.T_c1_c2").mat(), fs0.getNode("Stereo.T_c1_c2").mat()
        )
        assert fs.getNode("File.version").string() == "1.0"
        assert fs.getNode("Camera.width").isInt() and fs.getNode("Camera1.fx").isReal()
    if path == TUM1:  # the file had no size: none is invented
        assert fs.getNode("Camera.width").empty()


def test_new_cameras_as_orbslam3_reads_them(tmp_path: Path) -> None:
    pin = ld.Camera(
        size=(640, 480),
        fx=500.5,
        fy=501.25,
        cx=319.5,
        cy=239.5,
        model=ld.Brown(k=[-0.2, 0.05, 0.001], p=[1e-4, -2e-4]),
        name="cam",
    )
    out = tmp_path / "pin.yaml"
    ld.write(pin, out, format="orbslam3")
    fs = _fs(out)
    assert fs.getNode("Camera.type").string() == "PinHole"
    assert fs.getNode("Camera1.k3").real() == 0.001 and fs.getNode("Camera.height").real() == 480
    assert ld.read(out) == replace(pin, name="Camera1")
    fish = replace(pin, model=ld.model("kannala_brandt", [0.01, -0.002, 3e-4, -4e-5]))
    ld.write(fish, out, format="orbslam3")
    assert _fs(out).getNode("Camera.type").string() == "KannalaBrandt8"
    assert ld.read(out) == replace(fish, name="Camera1")
    ld.write(pin, out, format="orbslam2")
    assert ld.read(out) == replace(pin, name="Camera")


@pytest.mark.parametrize(
    ("fmt", "change", "match"),
    [
        ("orbslam3", {"skew": 0.5}, "no skew"),
        ("orbslam2", {"model": ld.model("kannala_brandt", [0.01])}, "no kannala_brandt"),
        ("orbslam3", {"model": ld.Brown(k=[0.1], denominator=[0.01], p=[0, 0])}, "denominator"),
    ],
)
def test_what_orbslam_cannot_hold_is_refused_and_fitted_by_convert(
    fmt: str, change: dict, match: str
) -> None:
    cam = replace(ld.read(EUROC3_OLD), source=None, **change)
    with pytest.raises(NotRepresentable, match=match):
        dumps(cam, fmt)
    conv = ld.convert(cam, fmt)
    assert not conv.exact and conv.camera.skew == 0.0
    dumps(conv.camera, fmt)  # and the fit is writable


def test_two_cameras_of_different_types_are_refused() -> None:
    cams = _read(TUMVI)
    cams["Camera2"] = replace(cams["Camera2"], model=ld.Brown(k=[0.1], p=[0, 0]))
    with pytest.raises(NotRepresentable, match=r"one Camera\.type"):
        dumps(cams, "orbslam3")


# --- malformed files ---------------------------------------------------------------------


@pytest.mark.parametrize(
    ("old", "new", "match", "line"),
    [
        ('Camera.type: "KannalaBrandt8"', 'Camera.type: "Fisheye"', "unknown camera type", 8),
        ("Camera1.fx: 190.97847715128717\n", "", "Camera1.fx: missing", None),
        ("Camera1.k2: 0.0007150348452162257", "Camera1.k2: x", "Camera1.k2: expected a number", 18),
    ],
)
def test_malformed(old: str, new: str, match: str, line: int | None, tmp_path: Path) -> None:
    p = tmp_path / "bad.yaml"
    text = TUMVI.read_text()
    assert old in text
    p.write_text(text.replace(old, new))
    with pytest.raises(FormatError, match=match) as e:
        _read(p)
    if line is not None:
        assert f"{p}:{line}:" in str(e.value)


# --- detection: say format= only where a format reads the file ------------------------------


def test_unknown_file_does_not_suggest_naming_a_format(tmp_path: Path) -> None:
    p = tmp_path / "other.yaml"
    p.write_text("%YAML:1.0\nimu_topic: /imu0\nacc_n: 0.08\n")
    with pytest.raises(FormatError, match="no format reads it") as e:
        ld.read(p)
    assert "format=" not in str(e.value)


def test_a_file_only_a_reader_knows_names_that_format(tmp_path: Path) -> None:
    # Kalibr's camchain in YAML flow style: its detector looks for block style, its
    # reader takes any YAML.
    p = tmp_path / "flow.yaml"
    p.write_text(
        "cam0: {camera_model: pinhole, intrinsics: [500, 500, 320, 240], "
        "distortion_model: none, distortion_coeffs: [], resolution: [640, 480]}\n"
    )
    with pytest.raises(FormatError, match="'kalibr' reads it") as e:
        ld.read(p)
    assert "format=" in str(e.value)
    assert ld.read(p, format="kalibr").fx == 500.0


# --- property: whatever ORB-SLAM holds reads back identical -----------------------------------

_coef = st.floats(-0.5, 0.5, allow_nan=False, allow_subnormal=False)


@st.composite
def _orbslam_cameras(draw: st.DrawFn) -> tuple[str, ld.Camera]:
    fmt = draw(st.sampled_from(["orbslam2", "orbslam3"]))
    kind = draw(
        st.sampled_from(["none", "brown4", "brown5"] + (["kb"] if fmt == "orbslam3" else []))
    )
    f = draw(st.floats(50, 5000))
    model = None
    if kind == "kb":
        model = ld.model("kannala_brandt", [draw(_coef) for _ in range(4)])
    elif kind != "none":
        n = 4 if kind == "brown4" else 5
        d = [draw(_coef) for _ in range(n)]
        if n == 5 and d[4] == 0.0:
            d[4] = 0.125  # ORB-SLAM2 drops a zero k3: a 4-vector, tested as brown4
        model = ld.Brown.from_opencv(d)
    cam = ld.Camera(
        size=(draw(st.integers(16, 8000)), draw(st.integers(16, 8000))),
        fx=f,
        fy=f * draw(st.floats(0.5, 2.0)),
        cx=draw(st.floats(-100, 4000)),
        cy=draw(st.floats(-100, 4000)),
        model=model,
        name="Camera" if fmt == "orbslam2" else "Camera1",
    )
    return fmt, cam


@settings(
    max_examples=60, deadline=None, suppress_health_check=[HealthCheck.function_scoped_fixture]
)
@given(_orbslam_cameras())
def test_property_write_read_is_identical(tmp_path: Path, case: tuple[str, ld.Camera]) -> None:
    fmt, cam = case
    p = tmp_path / "s.yaml"
    p.write_text(dumps(cam, fmt))
    assert detect(p).name == fmt
    assert ld.read(p) == cam


def test_older_orbslam3_layout_is_read_and_written_in_it(tmp_path: Path) -> None:
    # Before settings version 1.0 (Tracking::ParseCamParamFile): Camera.* and Camera2.*.
    old = TUMVI.read_text().replace('File.version: "1.0"\n', "").replace("Camera1.", "Camera.")
    p = tmp_path / "old.yaml"
    p.write_text(old)
    new = _read(TUMVI)
    cams = ld.read_all(p)  # no camera-2 note: the older reader takes Camera2.k1..k4
    assert list(cams) == ["Camera", "Camera2"]
    assert cams["Camera"] == replace(new["Camera1"], name="Camera")
    assert cams["Camera2"] == new["Camera2"]
    out = tmp_path / "back.yaml"
    ld.write(cams, out, format="orbslam3")
    text = out.read_text()
    assert "File.version" not in text and "Camera.fx: 190.97847715128717" in text
    assert ld.read_all(out) == cams


def test_the_command_line_names_its_flag(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    from lensdist.cli import main

    p = tmp_path / "flow.yaml"
    p.write_text(
        "cam0: {camera_model: pinhole, intrinsics: [500, 500, 320, 240], resolution: [64, 48]}\n"
    )
    assert main(["info", str(p)]) == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and "'kalibr' reads it: name it with --format" in err
    q = tmp_path / "other.yaml"
    q.write_text("acc_n: 0.08\n")
    assert main(["convert", str(q), "--to", "colmap"]) == 2
    err = capsys.readouterr().err
    assert "no format reads it" in err and "--from" not in err and "format=" not in err
