"""Pix4D's .cam (mm) and calibrated_camera_parameters.txt (pixels) (lensdist.formats.pix4d)."""

from __future__ import annotations

import shutil
import tempfile
from dataclasses import replace
from pathlib import Path

import cv2
import numpy as np
import pytest
from _fixtures import DATA_FORMATS
from hypothesis import given
from hypothesis import strategies as st

import lensdist as ld
from lensdist.formats import _io
from lensdist.formats.pix4d import camera_from_cam_values, pix4d_image_cameras

DATA = DATA_FORMATS / "pix4d"
CAM = DATA / "easyidp_maize_pix4d_calibrated_internal_camera_parameters.cam"
TXT = DATA / "easyidp_maize_calibrated_camera_parameters_EXCERPT.txt"

#: The two files print 20 significant digits; in doubles the .cam's fy = F·h/H lands one
#: ulp from the .txt's fy (1e-16 relative), which moves a corner pixel by ~1e-12 px.
SAME_CAMERA_TOL_PX = 1e-9
#: numpy and the core evaluate the same polynomial: rounding only.
FORMULA_TOL_PX = 1e-9
#: A 0.5 px skew over 3456 rows shears the top and bottom edges ±0.4 px; the fitted
#: R1..T2 with K's skew 0 absorb about half of it.
SKEW_FIT_TOL_PX = 0.5


def test_cam_sample_values() -> None:
    assert _io.detect(CAM).name == "pix4d-cam"
    cam = ld.read(CAM)  # the image size comes from the .txt beside it
    W, H = 17.49998592000000030566, 13.12498944000000200560
    assert cam.name == "easyidp_maize" and cam.size == (4608, 3456)
    assert cam.fx == 15.01175404934517487732 * 4608 / W
    assert cam.fy == 15.01175404934517487732 * 3456 / H
    assert cam.cx == 8.48210511970419922534 * 4608 / W - 0.5
    assert cam.cy == 6.33434629978042273990 * 3456 / H - 0.5
    assert cam.pixel_pitch_mm == (W / 4608, H / 3456)
    assert cam.model.k == (0.03833474118270804865, -0.01750917966495743258, 0.02049798716391852335)
    assert cam.model.p == (0.00240851666319534747, 0.00292562392135245920)
    assert cam.model.direction == "distortion" and cam.units == "normalized"


def test_txt_sample_values() -> None:
    assert _io.detect(TXT).name == "pix4d-txt"
    cam = ld.read(TXT)
    assert cam.name == "easyidp_maize" and cam.source["images"] == ["DJI_0954.JPG"]
    assert cam.size == (4608, 3456)
    assert cam.fx == cam.fy == 3952.81247514184087776812
    assert cam.cx == 2233.46124792750424603582 - 0.5
    assert cam.cy == 1667.92521335858214115433 - 0.5
    assert cam.model.k == (0.03833474118270804865, -0.01750917966495743258, 0.02049798716391852335)
    assert cam.model.p == (0.00240851666319534747, 0.00292562392135245920)
    images = pix4d_image_cameras(TXT)
    assert list(images) == ["DJI_0954.JPG"] and images["DJI_0954.JPG"].fx == cam.fx


def test_mm_and_pixel_files_give_the_same_camera() -> None:
    a, b = ld.read(CAM), ld.read(TXT)
    assert (a.size, a.fx, a.cx, a.cy, a.model) == (b.size, b.fx, b.cx, b.cy, b.model)
    assert ld.fidelity(b, a).max_px < SAME_CAMERA_TOL_PX
    assert ld.fidelity(a, b).max_px < SAME_CAMERA_TOL_PX


def pix4d_project(
    K: np.ndarray, k: tuple[float, ...], t: tuple[float, ...], xy: np.ndarray
) -> np.ndarray:
    """Pix4D's section 2.1.2 as EasyIDP implements it, in Pix4D's pixels."""
    x, y = xy[:, 0], xy[:, 1]
    r2 = x * x + y * y
    a = 1 + k[0] * r2 + k[1] * r2**2 + k[2] * r2**3
    xd = a * x + 2 * t[0] * x * y + t[1] * (r2 + 2 * x * x)
    yd = a * y + 2 * t[1] * x * y + t[0] * (r2 + 2 * y * y)
    return np.stack([K[0, 0] * xd + K[0, 2], K[1, 1] * yd + K[1, 2]], axis=-1)


def test_formula_and_opencv_oracle() -> None:
    cam = ld.read(TXT)
    K = np.array(
        [
            [3952.81247514184087776812, 0, 2233.46124792750424603582],
            [0, 3952.81247514184087776812, 1667.92521335858214115433],
            [0, 0, 1],
        ]
    )
    xy = np.random.default_rng(3).uniform(-0.6, 0.6, (300, 2))
    expect = pix4d_project(K, cam.model.k, cam.model.p, xy) - 0.5  # corner origin → OpenCV's
    got = np.asarray(cam.distort_pixels(cam.from_normalized(xy)))
    assert np.abs(got - expect).max() < FORMULA_TOL_PX
    Kcv, D = cam.to_opencv()
    proj, _ = cv2.projectPoints(
        np.column_stack([xy, np.ones(len(xy))]), np.zeros(3), np.zeros(3), Kcv, D
    )
    assert np.abs(proj.reshape(-1, 2) - expect).max() < FORMULA_TOL_PX


def test_cam_write_back(tmp_path: Path) -> None:
    cam = ld.read(CAM)
    out = tmp_path / "x_pix4d_calibrated_internal_camera_parameters.cam"
    ld.write(cam, out)  # the file name picks the format
    text = out.read_text()
    sample = [ln for ln in CAM.read_text().splitlines() if ln.strip()]
    written = [ln for ln in text.splitlines() if ln.strip()]
    assert [ln for ln in written if not ln.startswith("#Image size")] == sample  # same digits
    back = ld.read(out)  # alone in its folder: the size comes from the written comment
    assert back.name == "x" and replace(back, name=cam.name) == cam
    assert _io.dumps(back, "pix4d-cam") == text


def test_cam_alone_without_size(tmp_path: Path) -> None:
    p = tmp_path / CAM.name
    shutil.copy(CAM, p)
    with pytest.raises(ld.FormatError) as e:
        ld.read(p)
    assert CAM.name in str(e.value) and "image size" in str(e.value)


def test_txt_several_images(tmp_path: Path) -> None:
    lines = TXT.read_text().splitlines()
    second = [ln.replace("DJI_0954", "DJI_0955") for ln in lines[8:18]]
    second[1] = second[1].replace("3952.81247514184087776812", "3950.5", 1)
    p = tmp_path / "two_calibrated_camera_parameters.txt"
    p.write_text("\n".join([*lines, *second]) + "\n")
    cams = ld.read_all(p)
    assert list(cams) == ["DJI_0954.JPG", "DJI_0955.JPG"]
    assert (
        cams["DJI_0955.JPG"].fx == 3950.5 and cams["DJI_0954.JPG"].fx == 3952.81247514184087776812
    )


def test_stray_spaces_in_pose_are_tolerated_not_in_intrinsics(tmp_path: Path) -> None:
    text = TXT.read_text()
    assert "30.        85702810138878149360" in text  # the upstream excerpt's stray spaces
    ld.read(TXT)
    p = tmp_path / "bad_calibrated_camera_parameters.txt"
    p.write_text(text.replace("0.03833474118270804865", "0.03833  474118270804865"))
    with pytest.raises(ld.FormatError) as e:
        ld.read(p)
    assert p.name in str(e.value) and "radial distortion: expected 3 numbers" in str(e.value)
    assert e.value.line == 13


# --- property: read(write(camera)) == camera ------------------------------------------


@st.composite
def cameras(draw: st.DrawFn) -> ld.Camera:
    w, h = draw(st.integers(200, 8000)), draw(st.integers(200, 8000))
    pitch = draw(st.floats(0.001, 0.01))
    W, H = w * pitch, h * pitch * draw(st.floats(0.999, 1.001))
    v = dict(
        F=draw(st.floats(0.5, 3.0)) * W,
        Px=draw(st.floats(0.25, 0.75)) * W,
        Py=draw(st.floats(0.25, 0.75)) * H,
        W=W,
        H=H,
        K1=draw(st.floats(-0.5, 0.5)),
        K2=draw(st.floats(-0.2, 0.2)),
        K3=draw(st.floats(-0.1, 0.1)),
        T1=draw(st.floats(-1e-3, 1e-3)),
        T2=draw(st.floats(-1e-3, 1e-3)),
    )
    return camera_from_cam_values(v, (w, h), "prop")


@given(cameras())
def test_property_roundtrip(cam: ld.Camera) -> None:
    with tempfile.TemporaryDirectory() as d:
        p = Path(d) / "prop_pix4d_calibrated_internal_camera_parameters.cam"
        ld.write(cam, p, "pix4d-cam")
        back = ld.read(p)
        assert back == cam
        assert _io.dumps(back, "pix4d-cam") == p.read_text()


def test_represent() -> None:
    cam = ld.read(CAM)
    conv = ld.convert(cam, "pix4d-cam")
    assert conv.exact and conv.camera == cam
    skewed = ld.convert(replace(cam, skew=0.5, source=None), "pix4d-cam")
    assert not skewed.exact and skewed.camera.skew == 0.0
    assert skewed.fidelity.max_px < SKEW_FIT_TOL_PX
    txt = ld.read(TXT)
    with pytest.raises(ld.NotRepresentable, match="pixel pitch"):
        ld.convert(txt, "pix4d-cam")


# --- malformed files -------------------------------------------------------------------

CAM_BAD = {
    "missing": (lambda t: t.replace("F 15.01175404934517487732\n", ""), "F: missing"),
    "unknown": (lambda t: t.replace("T2 ", "T3 0\nT2 "), "T3: unknown field"),
    "number": (lambda t: t.replace("K2 -0.01750917966495743258", "K2 minus"), "K2: not a number"),
    "count": (
        lambda t: t.replace("K2 -0.01750917966495743258", "K2 1 2"),
        "K2: expected one number",
    ),
    "twice": (lambda t: t.replace("K3 ", "K1 0\nK3 "), "K1: given twice"),
    "sensor": (lambda t: t.replace("sensor width of", "sensor of"), "sensor width"),
    "no_block": (
        lambda t: t.replace("Pix4D camera calibration file 0", ""),
        "expected 'Pix4D camera",
    ),
}


@pytest.mark.parametrize("case", sorted(CAM_BAD))
def test_malformed_cam(case: str, tmp_path: Path) -> None:
    edit, message = CAM_BAD[case]
    p = tmp_path / f"bad_{case}.cam"
    # With the size line, so that each file fails for its own defect only.
    text = CAM.read_text().replace("#Principal", "#Image size 4608x3456 pixel\n#Principal")
    p.write_text(edit(text))
    with pytest.raises(ld.FormatError) as e:
        ld.read_all(p, format="pix4d-cam")
    assert p.name in str(e.value) and message in str(e.value)


TXT_BAD = {
    "truncated": (lambda t: "\n".join(t.splitlines()[:14]), "truncated"),
    "k_count": (lambda t: t.replace("0 0 1\n", "0 0\n"), "K row 3: expected 3 numbers"),
    "tangential": (
        lambda t: t.replace("0.00240851666319534747", "x"),
        "tangential distortion: not a number",
    ),
    "size": (
        lambda t: t.replace("DJI_0954.JPG 4608 3456", "DJI_0954.JPG 4608.5 3456"),
        "imageWidth",
    ),
    "header": (lambda t: t.replace("fileName", "file"), "header"),
}


@pytest.mark.parametrize("case", sorted(TXT_BAD))
def test_malformed_txt(case: str, tmp_path: Path) -> None:
    edit, message = TXT_BAD[case]
    p = tmp_path / f"bad_{case}_calibrated_camera_parameters.txt"
    p.write_text(edit(TXT.read_text()))
    with pytest.raises(ld.FormatError) as e:
        ld.read_all(p, format="pix4d-txt")
    assert p.name in str(e.value) and message in str(e.value)
