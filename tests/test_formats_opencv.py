"""OpenCV FileStorage YAML / XML / JSON camera files (lensdist.formats.opencv)."""

from __future__ import annotations

from dataclasses import replace
from pathlib import Path

import cv2
import numpy as np
import pytest
from _fixtures import DATA_FORMATS, LEFT_YML
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

import lensdist as ld
from lensdist.formats import FormatError, NotRepresentable
from lensdist.formats._io import detect, dumps

DATA = DATA_FORMATS / "opencv"
LEFT = DATA / "left_intrinsics.yml"
STEREO = DATA / "stereo_intrinsics.yml"
EXAMPLE = LEFT_YML
EXT = {"opencv-yaml": ".yml", "opencv-xml": ".xml", "opencv-json": ".json"}

#: cv2.projectPoints and lensdist evaluate the same closed form in a different order of
#: operations: a few ulps of a ~1000 px coordinate.
PROJECT_TOL_PX = 1e-9
#: cv2.undistortPoints run to convergence (1e-14, 200 steps) against lensdist's exact
#: inverse: both converge to the same fixed point to well below a micro-pixel.
UNDISTORT_TOL_PX = 1e-6
#: An exact conversion measured by ld.fidelity: undistorted by one camera's exact inverse
#: (converged to ~1e-15 of a normalized radius) and distorted by the other's formula.
EXACT_TOL_PX = 1e-9
#: A fit of OpenCV's k3 p2 to a correction-direction Brown model of a mild lens: the
#: inverse of a cubic radial model is not itself a polynomial of that degree, so a small
#: residual remains (well under a tenth of a pixel for this lens).
FIT_TOL_PX = 0.1


def _write(
    tmp_path: Path, cams: ld.Camera | dict[str, ld.Camera], fmt: str, stem: str = "c"
) -> Path:
    p = tmp_path / (stem + EXT[fmt])
    ld.write(cams, p, format=fmt)
    return p


def _grid(cam: ld.Camera, n: int = 9) -> np.ndarray:
    return cam.frame_grid(n * n).reshape(-1, 2)


def _project_cv(cam: ld.Camera, ideal_px: np.ndarray) -> np.ndarray:
    """cv2.projectPoints of the rays of ideal pixels (K⁻¹ uv, 1)."""
    xy = np.asarray(cam.to_normalized(ideal_px))
    pts = np.column_stack([xy, np.ones(len(xy))])
    K, D = cam.to_opencv()
    out, _ = cv2.projectPoints(pts, np.zeros(3), np.zeros(3), K, D)
    return out.reshape(-1, 2)


# --- the real samples ------------------------------------------------------------------


def test_left_intrinsics_values_as_printed():
    cam = ld.read(LEFT)
    assert cam.name == "camera" and cam.convention == "opencv" and cam.size == (640, 480)
    assert cam.fx == 5.3591573396163199e02 and cam.fy == 5.3591573396163199e02
    assert cam.cx == 3.4228315473308373e02 and cam.cy == 2.3557082909788173e02
    assert cam.skew == 0.0
    m = cam.model
    assert isinstance(m, ld.Brown) and m.direction == "distortion"
    assert m.k == (-2.6637260909660682e-01, -3.8588898922304653e-02, 2.3839153080878486e-01)
    assert m.p == (1.7831947042852964e-03, -2.8122100441115472e-04)
    assert detect(LEFT).name == "opencv-yaml"


def test_example_is_the_sample():
    assert EXAMPLE.read_bytes() == LEFT.read_bytes()
    assert ld.read(EXAMPLE) == ld.read(LEFT)


@pytest.mark.parametrize("path", [LEFT, STEREO])
def test_same_numbers_as_cv2_filestorage(path):
    fs = cv2.FileStorage(str(path), cv2.FILE_STORAGE_READ)
    for name, cam in ld.read_all(path).items():
        mkey, dkey = (
            ("camera_matrix", "distortion_coefficients")
            if name == "camera"
            else (
                name,
                "D" + name[1:],
            )
        )
        assert np.array_equal(fs.getNode(mkey).mat(), cam.K)
        assert ld.Brown.from_opencv(fs.getNode(dkey).mat()) == cam.model
    fs.release()


def test_stereo_cameras_named_by_their_keys_size_estimated():
    cams = ld.read_all(STEREO)
    assert list(cams) == ["M1", "M2"]
    m1, m2 = cams["M1"], cams["M2"]
    assert m1.fx == 5.3480326845051309e02 and m1.cx == 3.3568643204394891e02
    assert m2.cx == 3.3455744527912015e02 and m2.cy == 2.4205324573376600e02
    assert m1.model.k == (2.9589439552724328e-01, -1.0354662043042675e00, 0.0)
    assert m2.model.k[:2] == (-1.6916358306948096e-01, -1.1214173641213163e-01)
    # no size in the file: round(2 c + 1)
    assert m1.size == (672, 482) and m1.source["size_estimated"]
    with pytest.raises(FormatError, match="holds 2 cameras"):
        ld.read(STEREO)
    assert ld.read(f"{STEREO}#M2") == m2
    # the real size, when given, replaces the estimate (and is written)
    sized = ld.read_all(STEREO, image_size=(640, 480))
    assert sized == {k: replace(c, size=(640, 480)) for k, c in cams.items()}
    assert not sized["M1"].source["size_estimated"]
    assert "image_width1: 640" in dumps(sized, "opencv-yaml")
    assert ld.read(LEFT, image_size=(10, 10)).size == (640, 480)  # the file's own wins


@pytest.mark.parametrize("fmt", list(EXT))
@pytest.mark.parametrize("path", [LEFT, STEREO])
def test_samples_written_and_read_back(tmp_path, fmt, path):
    cams = ld.read_all(path)
    out = _write(tmp_path, cams, fmt)
    back = ld.read_all(out)
    assert back == cams
    assert detect(out).name == fmt
    # the written text read again writes the same text
    assert dumps(back, fmt) == out.read_text()
    if path == STEREO:
        assert "image_width" not in out.read_text()  # the estimate is not written as data


@pytest.mark.parametrize("fmt", list(EXT))
def test_cv2_reads_our_output_bit_for_bit(tmp_path, fmt):
    cam = replace(ld.read(LEFT), name="left cam")
    out = _write(tmp_path, cam, fmt)
    fs = cv2.FileStorage(str(out), cv2.FILE_STORAGE_READ)
    assert np.array_equal(fs.getNode("camera_matrix").mat(), cam.K)
    assert ld.Brown.from_opencv(fs.getNode("distortion_coefficients").mat()) == cam.model
    assert fs.getNode("image_width").real() == 640 and fs.getNode("image_height").real() == 480
    assert fs.getNode("camera_name").string() == "left cam"
    fs.release()
    assert ld.read(out) == cam


def test_project_and_undistort_against_cv2():
    cam = ld.read(LEFT)
    ideal = _grid(cam)
    dist = np.asarray(cam.distort_pixels(ideal))
    assert np.abs(dist - _project_cv(cam, ideal)).max() < PROJECT_TOL_PX
    K, D = cam.to_opencv()
    crit = (cv2.TERM_CRITERIA_COUNT | cv2.TERM_CRITERIA_EPS, 200, 1e-14)
    und = cv2.undistortPoints(dist.reshape(-1, 1, 2), K, D, P=K, criteria=crit).reshape(-1, 2)
    assert np.abs(np.asarray(cam.undistort_pixels(dist)) - und).max() < UNDISTORT_TOL_PX
    # the pixel origin is OpenCV's: the principal point is undistorted onto itself
    c = np.asarray(cam.undistort_pixels([[cam.cx, cam.cy]]))
    assert np.allclose(c, [[cam.cx, cam.cy]], rtol=0, atol=1e-12)


@pytest.mark.parametrize("n", [4, 5, 8, 12, 14])
def test_coefficient_counts_written_by_cv2(tmp_path, n):
    rng = np.random.default_rng(n)
    d = rng.uniform(-0.05, 0.05, n)
    d[:2] = (-0.2, 0.05)
    K = np.array([[800.5, 0.0, 321.25], [0.0, 801.75, 242.5], [0.0, 0.0, 1.0]])
    p = tmp_path / f"d{n}.yml"
    fs = cv2.FileStorage(str(p), cv2.FILE_STORAGE_WRITE)
    fs.write("image_width", 640)
    fs.write("image_height", 480)
    fs.write("camera_matrix", K)
    fs.write("distortion_coefficients", d.reshape(-1, 1))
    fs.release()
    cam = ld.read(p)
    assert np.array_equal(cam.K, K)
    assert np.array_equal(cam.to_opencv()[1], d)
    ideal = _grid(cam)
    assert np.abs(np.asarray(cam.distort_pixels(ideal)) - _project_cv(cam, ideal)).max() < (
        PROJECT_TOL_PX
    )
    for fmt in EXT:
        assert ld.read(_write(tmp_path, cam, fmt, f"w{n}")) == cam


FISHEYE_YAML = """%YAML:1.0
---
image_width: 848
image_height: 800
fisheye_model: 1
camera_matrix: !!opencv-matrix
   rows: 3
   cols: 3
   dt: d
   data: [ 2.8501996325934800e+02, 0., 4.1595581377535080e+02, 0.,
       2.8571451531263850e+02, 3.9666137719753390e+02, 0., 0., 1. ]
distortion_coefficients: !!opencv-matrix
   rows: 4
   cols: 1
   dt: d
   data: [ -3.2690032299497380e-03, 5.4052581442046820e-02,
       -5.1594095638989410e-02, 1.0749180190267004e-02 ]
"""


def test_fisheye_needs_a_key_and_matches_cv2_fisheye(tmp_path):
    p = tmp_path / "fish.yml"
    p.write_text(FISHEYE_YAML)
    cam = ld.read(p)
    assert cam.model.registry_name == "kannala_brandt"
    assert tuple(cam.model.params) == (
        -3.2690032299497380e-03,
        5.4052581442046820e-02,
        -5.1594095638989410e-02,
        1.0749180190267004e-02,
    )
    K, D = cam.to_opencv()
    ideal = _grid(cam, 7) * 0.5 + np.array([cam.cx, cam.cy]) * 0.5  # within ~80°
    xy = np.asarray(cam.to_normalized(ideal)).reshape(-1, 1, 2)
    ref = cv2.fisheye.distortPoints(xy, K, D).reshape(-1, 2)
    assert np.abs(np.asarray(cam.distort_pixels(ideal)) - ref).max() < PROJECT_TOL_PX
    for fmt in EXT:
        out = _write(tmp_path, cam, fmt)
        assert "fisheye_model" in out.read_text()
        assert ld.read(out) == cam
    # ROS's and Kalibr's names mark it too
    for key in ("distortion_model: fisheye", "model: equidistant"):
        p.write_text(FISHEYE_YAML.replace("fisheye_model: 1", key))
        assert ld.read(p) == cam
    # the same 4-vector without a key, or with fisheye_model: 0, is OpenCV's pinhole
    # k1 k2 p1 p2
    for text in (
        FISHEYE_YAML.replace("fisheye_model: 1\n", ""),
        FISHEYE_YAML.replace("fisheye_model: 1", "fisheye_model: 0"),
    ):
        p.write_text(text)
        pin = ld.read(p)
        assert isinstance(pin.model, ld.Brown)
        assert pin.model.k == (-3.2690032299497380e-03, 5.4052581442046820e-02)
        assert pin.model.p == (-5.1594095638989410e-02, 1.0749180190267004e-02)
        assert ld.read(_write(tmp_path, pin, "opencv-yaml")) == pin


TUTORIAL_XML = """<?xml version="1.0"?>
<opencv_storage>
<calibration_time>"Wed 08 Dec 2010 05:56:57 PM CET"</calibration_time>
<image_Width>640</image_Width>
<image_Height>480</image_Height>
<board_Width>9</board_Width>
<board_Height>6</board_Height>
<square_Size>50.</square_Size>
<FixAspectRatio>1.</FixAspectRatio>
<flagValue>2</flagValue>
<Camera_Matrix type_id="opencv-matrix">
  <rows>3</rows>
  <cols>3</cols>
  <dt>d</dt>
  <data>
    6.5746697944293521e+002 0. 3.1950000000000000e+002 0.
    6.5746697944293521e+002 2.3950000000000000e+002 0. 0. 1.</data></Camera_Matrix>
<Distortion_Coefficients type_id="opencv-matrix">
  <rows>5</rows>
  <cols>1</cols>
  <dt>d</dt>
  <data>
    -4.1802327176423804e-001 5.0715244063187526e-001 0. 0.
    -5.7843597214487474e-001</data></Distortion_Coefficients>
<Avg_Reprojection_Error>3.9259098975581364e-001</Avg_Reprojection_Error>
</opencv_storage>
"""


def test_tutorial_naming_xml(tmp_path):
    p = tmp_path / "out_camera_data.xml"
    p.write_text(TUTORIAL_XML)
    cam = ld.read(p)
    assert cam.size == (640, 480) and cam.fx == 6.5746697944293521e002
    assert cam.cx == 3.1950000000000000e002
    assert cam.model.k == (
        -4.1802327176423804e-001,
        5.0715244063187526e-001,
        -5.7843597214487474e-001,
    )
    fs = cv2.FileStorage(str(p), cv2.FILE_STORAGE_READ)
    assert np.array_equal(fs.getNode("Camera_Matrix").mat(), cam.K)
    fs.release()
    out = tmp_path / "back.xml"
    ld.write(cam, out, format="opencv-xml")
    assert "<Camera_Matrix" in out.read_text() and "<image_Width>640" in out.read_text()
    assert ld.read(out) == cam


def test_k_d_naming_and_dt_f_as_cv2(tmp_path):
    p = tmp_path / "kd.yml"
    K = np.array([[700.1, 0.5, 330.3], [0.0, 702.2, 250.7], [0.0, 0.0, 1.0]], np.float32)
    fs = cv2.FileStorage(str(p), cv2.FILE_STORAGE_WRITE)
    fs.write("image_width", 640)
    fs.write("image_height", 512)
    fs.write("K", K)
    fs.write("D", np.array([0.1, -0.01, 0.001, 0.0005], np.float32))
    fs.release()
    assert "dt: f" in p.read_text()
    cam = ld.read(p)
    fs = cv2.FileStorage(str(p), cv2.FILE_STORAGE_READ)
    Kcv = fs.getNode("K").mat().astype(np.float64)
    Dcv = fs.getNode("D").mat().astype(np.float64).ravel()
    fs.release()
    assert np.array_equal(cam.K, Kcv) and cam.skew == float(np.float32(0.5))
    assert np.array_equal(cam.to_opencv()[1], Dcv)
    out = tmp_path / "kd2.yml"
    ld.write(cam, out)
    assert "\nK: !!opencv-matrix" in out.read_text()
    assert ld.read(out) == cam


def test_pinhole_written_without_distortion(tmp_path):
    cam = ld.Camera((640, 480), 500.0, 500.0, 319.5, 239.5, name="camera", convention="opencv")
    for fmt in EXT:
        out = _write(tmp_path, cam, fmt)
        assert "distortion_coefficients" not in out.read_text()
        assert ld.read(out) == cam


# --- represent / convert ---------------------------------------------------------------


def test_convert_exact_and_fitted():
    cam = ld.read(LEFT)
    conv = ld.convert(cam, "opencv-xml")
    assert conv.exact and conv.camera == cam and conv.fidelity.max_px < EXACT_TOL_PX
    # a trailing k3 = 0 is dropped: stereo's 5-vectors are exact 4-vectors for Kalibr-like
    # targets; here the same layout comes back
    m1 = ld.read_all(STEREO)["M1"]
    assert ld.convert(m1, "opencv-yaml").exact
    # a correction model is fitted as k1 k2 p1 p2 k3
    corr = replace(cam, model=ld.Brown(k=(0.05, -0.01), direction="correction"))
    conv = ld.convert(corr, "opencv-yaml")
    assert not conv.exact and conv.fidelity.max_px < FIT_TOL_PX
    assert isinstance(conv.camera.model, ld.Brown) and conv.camera.model.direction == "distortion"
    # Metashape's p3 p4 cannot be written
    with pytest.raises(NotRepresentable):
        dumps(replace(cam, model=ld.Brown(k=(0.1,), p=(0.0, 0.0, 0.1, 0.0))), "opencv-yaml")


def test_convert_wide_models_to_fisheye():
    def fish(k):
        return ld.Camera(
            (800, 800), 500.0, 500.0, 399.5, 399.5, model=ld.model("kannala_brandt", k), name="f"
        )

    # a zero fifth term is dropped: exact
    conv = ld.convert(fish([0.01, -0.02, 0.003, -0.001, 0.0]), "opencv-json")
    assert conv.exact and len(conv.camera.model.params) == 4
    # a real fifth term is fitted with four (a fisheye target, not Brown)
    conv = ld.convert(fish([0.01, -0.02, 0.003, -0.001, 0.0002]), "opencv-json")
    assert not conv.exact and conv.camera.model.registry_name == "kannala_brandt"
    assert conv.fidelity.max_px < FIT_TOL_PX


# --- property: read(write(camera)) == camera --------------------------------------------


@st.composite
def cameras(draw, name: str = "camera"):
    w = draw(st.integers(64, 4000))
    h = draw(st.integers(64, 3000))
    f = draw(st.floats(0.3, 3.0)) * max(w, h)
    fy = f * draw(st.floats(0.95, 1.05))
    cx = draw(st.floats(0.25, 0.75)) * w
    cy = draw(st.floats(0.25, 0.75)) * h
    skew = draw(st.sampled_from([0.0, draw(st.floats(-2.0, 2.0))]))
    kind = draw(st.sampled_from(["none", "fisheye", 4, 5, 8, 12, 14]))
    small = st.floats(-0.01, 0.01, allow_subnormal=False)
    model = None
    if kind == "fisheye":
        model = ld.model("kannala_brandt", [draw(small) for _ in range(4)])
    elif kind != "none":
        d = [draw(st.floats(-0.3, 0.3)), draw(st.floats(-0.1, 0.1))]
        d += [draw(small) for _ in range(kind - 2)]
        model = ld.Brown.from_opencv(d)
    return ld.Camera((w, h), f, fy, cx, cy, skew, model=model, name=name, convention="opencv")


@pytest.mark.parametrize("fmt", list(EXT))
@settings(
    max_examples=20, deadline=None, suppress_health_check=[HealthCheck.function_scoped_fixture]
)
@given(cam=cameras(), other=cameras(name="M2"), name=st.sampled_from(["camera", "left", "a b"]))
def test_property_round_trip(tmp_path, fmt, cam, other, name):
    cam = replace(cam, name=name)
    one = _write(tmp_path, cam, fmt, "one")
    assert ld.read(one) == cam
    two = {"M1": replace(cam, name="M1"), "M2": other}
    assert ld.read_all(_write(tmp_path, two, fmt, "two")) == two


# --- malformed files ---------------------------------------------------------------------

BAD_YAML = {
    "truncated": LEFT.read_text()[:420],
    "non-number": LEFT.read_text().replace("5.3591573396163199e+02, 0.,", "abc, 0.,", 1),
    "wrong count": LEFT.read_text().replace("   rows: 5\n", "   rows: 6\n"),
    "unknown model": "distortion_model: polynomial\n" + LEFT.read_text().split("---\n", 1)[1],
    "missing matrix": (
        "%YAML:1.0\nfoo: !!opencv-matrix\n   rows: 1\n   cols: 1\n   dt: d\n   data: [ 1. ]\n"
    ),
    "not a camera matrix": LEFT.read_text().replace("0., 0., 1. ]", "0., 1., 1. ]"),
    "bad D length": LEFT.read_text()
    .replace("   rows: 5\n   cols: 1", "   rows: 3\n   cols: 1")
    .replace("       1.7831947042852964e-03, -2.8122100441115472e-04,\n", ""),
    "alias bomb": (
        "%YAML:1.0\na: &a [1, 1]\nb: &b [*a, *a]\nc: [*b, *b]\ncamera_matrix: !!opencv-matrix\n"
    ),
    "not yaml": "%YAML:1.0\ncamera_matrix: !!opencv-matrix\n  rows: [\n",
}


@pytest.mark.parametrize("what", list(BAD_YAML))
def test_malformed_yaml(tmp_path, what):
    p = tmp_path / "bad_file.yml"
    p.write_text(BAD_YAML[what])
    with pytest.raises(FormatError) as e:
        ld.read_all(p, format="opencv-yaml")
    assert "bad_file.yml" in str(e.value)


BOMB = """<?xml version="1.0"?>
<!DOCTYPE lolz [<!ENTITY lol "lol"><!ENTITY lol2 "&lol;&lol;&lol;&lol;&lol;">]>
<opencv_storage><image_width>&lol2;</image_width></opencv_storage>
"""


@pytest.mark.parametrize(
    "text,field",
    [
        (BOMB, None),
        (TUTORIAL_XML[:300], None),
        (TUTORIAL_XML.replace("<rows>5</rows>", "<rows>x</rows>"), "Distortion_Coefficients.rows"),
        (TUTORIAL_XML.replace("<image_Width>640</image_Width>", ""), "image_Width"),
    ],
)
def test_malformed_xml(tmp_path, text, field):
    p = tmp_path / "bad_file.xml"
    p.write_text(text)
    with pytest.raises(FormatError) as e:
        ld.read_all(p, format="opencv-xml")
    assert "bad_file.xml" in str(e.value)
    if field:
        assert field in str(e.value)


def test_malformed_json(tmp_path):
    good = dumps(ld.read(LEFT), "opencv-json")
    for text in (
        good[:200],
        good.replace('"rows": 3', '"rows": NaN', 1),
        good.replace("[", "{", 1),
    ):
        p = tmp_path / "bad_file.json"
        p.write_text(text)
        with pytest.raises(FormatError, match=r"bad_file\.json"):
            ld.read_all(p, format="opencv-json")
