"""Kalibr camchain YAML (lensdist.formats.kalibr): pinhole with radtan, equidistant, fov and
none. The omni / ds / eucm projections need zoo models: tests/test_formats_kalibr_models.py."""

from __future__ import annotations

from dataclasses import replace

import cv2
import numpy as np
import pytest
from _fixtures import DATA_FORMATS, LEFT_YML_DATA
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

import lensdist as ld
from lensdist.formats import FormatError, NotRepresentable
from lensdist.formats._io import detect, dumps

DATA = DATA_FORMATS / "kalibr"
SAMPLES = sorted(DATA.glob("*.yaml"))
EUROC = DATA / "open_vins_euroc_mav_kalibr_imucam_chain.yaml"
T265 = DATA / "open_vins_rs_t265_kalibr_imucam_chain.yaml"
STEREO = DATA_FORMATS / "opencv" / "stereo_intrinsics.yml"

#: The same closed form evaluated in another order of operations (numpy, cv2): a few
#: ulps of a ~1000 px coordinate.
FORMULA_TOL_PX = 1e-9
#: A least-squares fit of k1 k2 p1 p2 to OpenCV's left camera (k3 = 0.24): the r⁶ term
#: cannot be matched; over the frame the fit stays within half a pixel on average (7 px at
#: the extreme corner, where k3 dominates). ``ld.convert``'s default minimax fit trades
#: that mean for its max (measured: mean 0.87 px, max 1.45 px).
FIT_MEAN_TOL_PX = 0.5


def _kalibr_radtan(cam: ld.Camera, xy: np.ndarray, k: list[float]) -> np.ndarray:
    """Kalibr's RadialTangentialDistortion::distort and PinholeProjection, in numpy."""
    k1, k2, p1, p2 = k
    x, y = xy[:, 0], xy[:, 1]
    mx2, my2, mxy = x * x, y * y, x * y
    rho2 = mx2 + my2
    rad = k1 * rho2 + k2 * rho2 * rho2
    xd = x + x * rad + 2 * p1 * mxy + p2 * (rho2 + 2 * mx2)
    yd = y + y * rad + 2 * p2 * mxy + p1 * (rho2 + 2 * my2)
    return np.column_stack([cam.fx * xd + cam.cx, cam.fy * yd + cam.cy])


def _kalibr_fov_distort(r_u: np.ndarray, w: float) -> np.ndarray:
    """Kalibr's FovDistortion::distort: r_d = atan(2 tan(w/2) r_u) / w."""
    return np.arctan(2 * np.tan(w / 2) * r_u) / w


def test_samples_detected_and_values_as_printed():
    for p in SAMPLES:
        assert detect(p).name == "kalibr"
        assert list(ld.read_all(p)) == ["cam0", "cam1"]
    euroc = ld.read_all(EUROC)
    c0 = euroc["cam0"]
    assert (c0.fx, c0.fy, c0.cx, c0.cy) == (458.654, 457.296, 367.215, 248.375)
    assert c0.size == (752, 480) and c0.convention == "kalibr"
    assert c0.model.k == (-0.28340811, 0.07395907) and c0.model.p == (0.00019359, 1.76187114e-05)
    assert euroc["cam1"].model.p == (-0.00010473, -3.55590700e-05)
    assert str(c0.source["extras"]["rostopic"]) == "/cam0/image_raw"
    t = ld.read_all(T265)["cam1"]
    assert t.model.registry_name == "kannala_brandt"
    assert tuple(t.model.params) == (
        -0.0028480208540388407,
        0.05429895807264252,
        -0.0516469474707301,
        0.010954064142332987,
    )
    assert (t.fx, t.cy) == (281.49219856329046, 406.02198481912353)
    assert "T_cn_cnm1" in t.source["extras"]


@pytest.mark.parametrize("path", SAMPLES, ids=lambda p: p.name)
def test_samples_written_and_read_back(tmp_path, path):
    cams = ld.read_all(path)
    out = tmp_path / "camchain.yaml"
    ld.write(cams, out, format="kalibr")
    back = ld.read_all(out)
    assert back == cams
    assert dumps(back, "kalibr") == out.read_text()
    text = out.read_text()
    # the rig's keys come back with the file's digits
    for key in ("T_cam_imu", "T_imu_cam", "rostopic", "timeshift_cam_imu", "T_cn_cnm1"):
        assert (key in text) == (key in path.read_text())
    assert "-0.999880929698" in text or "-0.999880929698" not in path.read_text()
    for k, c in back.items():
        assert c.source["extras"].keys() == cams[k].source["extras"].keys()


def test_radtan_against_kalibr_formula_and_cv2():
    cam = ld.read_all(EUROC)["cam0"]
    ideal = cam.frame_grid(81).reshape(-1, 2)
    xy = np.asarray(cam.to_normalized(ideal))
    got = np.asarray(cam.distort_pixels(ideal))
    ref = _kalibr_radtan(cam, xy, [-0.28340811, 0.07395907, 0.00019359, 1.76187114e-05])
    assert np.abs(got - ref).max() < FORMULA_TOL_PX
    K, D = cam.to_opencv()
    pts = np.column_stack([xy, np.ones(len(xy))])
    cvp, _ = cv2.projectPoints(pts, np.zeros(3), np.zeros(3), K, D)
    assert np.abs(got - cvp.reshape(-1, 2)).max() < FORMULA_TOL_PX


def test_equidistant_against_cv2_fisheye():
    cam = ld.read_all(T265)["cam0"]
    ideal = cam.frame_grid(49).reshape(-1, 2) * 0.5 + np.array([cam.cx, cam.cy]) * 0.5
    xy = np.asarray(cam.to_normalized(ideal)).reshape(-1, 1, 2)
    K, D = cam.to_opencv()
    ref = cv2.fisheye.distortPoints(xy, K, D).reshape(-1, 2)
    assert np.abs(np.asarray(cam.distort_pixels(ideal)) - ref).max() < FORMULA_TOL_PX


FOV_CHAIN = """cam0:
  camera_model: pinhole
  distortion_coeffs: [0.9270533]
  distortion_model: fov
  intrinsics: [281.5, 281.25, 320.5, 240.25]
  resolution: [640, 480]
  rostopic: /cam0/image_raw
"""


def test_fov_is_lensdist_fov_in_the_correction_direction(tmp_path):
    p = tmp_path / "fov-camchain.yaml"
    p.write_text(FOV_CHAIN)
    cam = ld.read(p)
    m = cam.model
    assert m.registry_name == "fov" and m.direction == "correction"
    assert list(m.params) == [0.0, 0.9270533]
    w = 0.9270533
    ideal = cam.frame_grid(81).reshape(-1, 2)
    xy = np.asarray(cam.to_normalized(ideal))
    r_u = np.hypot(xy[:, 0], xy[:, 1])
    scale = np.where(
        r_u > 0, _kalibr_fov_distort(r_u, w) / np.where(r_u > 0, r_u, 1), 2 * np.tan(w / 2) / w
    )
    ref = np.asarray(cam.from_normalized(xy * scale[:, None]))
    assert np.abs(np.asarray(cam.distort_pixels(ideal)) - ref).max() < FORMULA_TOL_PX
    # and back: Kalibr's undistort r_u = tan(w r_d) / (2 tan(w/2))
    dist = np.asarray(cam.distort_pixels(ideal))
    assert np.abs(np.asarray(cam.undistort_pixels(dist)) - ideal).max() < FORMULA_TOL_PX
    out = tmp_path / "back-camchain.yaml"
    ld.write(cam, out)
    assert "distortion_model: fov" in out.read_text() and ld.read(out) == cam


def test_names_skew_and_convert(tmp_path):
    stereo = ld.read_all(STEREO)  # named M1, M2; k3 = 0: exact as radtan
    conv = {k: ld.convert(c, "kalibr") for k, c in stereo.items()}
    assert all(c.exact for c in conv.values())
    out = tmp_path / "camchain.yaml"
    ld.write({k: c.camera for k, c in conv.items()}, out, format="kalibr")
    back = ld.read_all(out)
    assert list(back) == ["cam0", "cam1"]
    assert back["cam1"].model.k == stereo["M2"].model.k[:2]
    assert back["cam1"].model == conv["M2"].camera.model
    with pytest.raises(NotRepresentable, match="skew"):
        dumps(replace(stereo["M1"], skew=0.5, model=None), "kalibr")
    left = ld.read(LEFT_YML_DATA)
    fit = ld.convert(left, "kalibr")  # k3 ≠ 0: fitted, better than dropping k3
    assert not fit.exact and len(fit.camera.model.k) == 2
    dropped = replace(left, model=ld.Brown(k=left.model.k[:2], p=left.model.p))
    assert fit.fidelity.max_px < ld.fidelity(left, dropped).max_px / 2
    assert fit.lsq is not None and fit.lsq.mean_px < FIT_MEAN_TOL_PX


@st.composite
def cameras(draw, name):
    w, h = draw(st.integers(64, 2000)), draw(st.integers(64, 2000))
    f = draw(st.floats(0.3, 3.0)) * max(w, h)
    small = st.floats(-0.01, 0.01, allow_subnormal=False)
    kind = draw(st.sampled_from(["none", "radtan", "equidistant", "fov"]))
    model = None
    if kind == "radtan":
        model = ld.Brown.from_opencv(
            [draw(st.floats(-0.3, 0.3)), draw(st.floats(-0.1, 0.1)), draw(small), draw(small)]
        )
    elif kind == "equidistant":
        model = ld.model("kannala_brandt", [draw(small) for _ in range(4)])
    elif kind == "fov":
        model = ld.model("fov", [0.0, draw(st.floats(0.1, 1.2))], "correction", None, {"k": 2})
    return ld.Camera(
        (w, h),
        f,
        f * draw(st.floats(0.95, 1.05)),
        draw(st.floats(0.25, 0.75)) * w,
        draw(st.floats(0.25, 0.75)) * h,
        model=model,
        name=name,
        convention="kalibr",
    )


@settings(
    max_examples=30, deadline=None, suppress_health_check=[HealthCheck.function_scoped_fixture]
)
@given(data=st.data(), n=st.integers(1, 3))
def test_property_round_trip(tmp_path, data, n):
    cams = {f"cam{i}": data.draw(cameras(f"cam{i}")) for i in range(n)}
    out = tmp_path / "camchain.yaml"
    ld.write(cams, out, format="kalibr")
    assert ld.read_all(out) == cams


BAD = {
    "truncated": EUROC.read_text()[:700],
    "unknown camera model": EUROC.read_text().replace(
        "camera_model: pinhole", "camera_model: scaramuzza", 1
    ),
    "unknown distortion": EUROC.read_text().replace(
        "distortion_model: radtan", "distortion_model: radial", 1
    ),
    "intrinsics count": EUROC.read_text().replace("367.215, 248.375]", "367.215]"),
    "coefficient count": EUROC.read_text().replace("0.07395907, ", ""),
    "non-number": EUROC.read_text().replace("458.654", "458,654"),
    "missing resolution": EUROC.read_text().replace("  resolution: [752, 480]\n", "", 1),
    "omni with equidistant": FOV_CHAIN.replace("pinhole", "omni")
    .replace("[281.5,", "[0.9, 281.5,")
    .replace("fov", "equidistant")
    .replace("[0.9270533]", "[0, 0, 0, 0]"),
    "no camera": "foo:\n  camera_model: pinhole\n",
}


@pytest.mark.parametrize("what", list(BAD))
def test_malformed(tmp_path, what):
    p = tmp_path / "bad_file.yaml"
    p.write_text(BAD[what])
    with pytest.raises(FormatError) as e:
        ld.read_all(p, format="kalibr")
    assert "bad_file.yaml" in str(e.value)
