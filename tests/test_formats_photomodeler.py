"""PhotoModeler calibration reports (lensdist.formats.photomodeler) and the Drap & Lefèvre
Sec. 5.1 bridge to Metashape."""

from __future__ import annotations

import tempfile
from pathlib import Path

import numpy as np
import pytest
from _fixtures import DATA_FORMATS
from hypothesis import given
from hypothesis import strategies as st

import lensdist as ld
from lensdist.formats import _io
from lensdist.formats.photomodeler import camera_from_values, read_report

DATA = DATA_FORMATS / "photomodeler"
REPORT = DATA / "glimpse_tests_CalibrationReport.txt"
#: The report's Nikon D300 images (ezwelty/glimpse's tests read the report with this size).
D300 = (4288, 2848)
#: The correction formula in numpy and the core's evaluation agree to rounding.
FORMULA_TOL_PX = 1e-9
#: PhotoModeler's three radial terms cannot follow this 8 mm lens (Metashape k1 −0.18,
#: k2 0.16, k3 −0.08 in normalized units) to the frame's corners better than ~0.2 px: the
#: inverse of a k3 polynomial needs more terms (Drap & Lefèvre Sec. 4, Figs. 4–5).
BRIDGE_FIT_TOL_PX = 0.5


def d300() -> ld.Camera:
    cams = read_report(REPORT, image_size=D300)
    assert list(cams) == ["NIKON D300 [28.00]"]
    return cams["NIKON D300 [28.00]"]


def test_sample_values() -> None:
    cam = d300()
    assert cam.size == D300 and cam.units == "mm" and cam.convention == "photomodeler"
    assert cam.fx == 29.414069 * 4288 / 24.001371
    assert cam.fy == 29.414069 * 2848 / 15.940299
    assert cam.cx == 12.009446 * 4288 / 24.001371 - 0.5
    assert cam.cy == 8.105847 * 2848 / 15.940299 - 0.5
    assert cam.pixel_pitch_mm == (24.001371 / 4288, 15.940299 / 2848)
    assert cam.model.direction == "correction"
    assert cam.model.k == (1.423e-004, -1.576e-007, 0.0)
    assert cam.model.p == (0.0, 3.703e-006)  # (−P2, P1)
    assert cam.source["residuals_px"]["Overall RMS"] == 0.081
    assert cam.source["residuals_px"]["Maximum"] == 0.340
    assert cam.source["total_error"] == 0.635


def test_report_without_image_size_says_so() -> None:
    assert _io.detect(REPORT).name == "photomodeler"
    with pytest.raises(ld.FormatError) as e:
        ld.read(REPORT)
    assert REPORT.name in str(e.value) and "image size" in str(e.value)


def test_write_read_back(tmp_path: Path) -> None:
    cam = d300()
    out = tmp_path / "d300.txt"
    ld.write(cam, out, "photomodeler")
    text = out.read_text()
    for digits in ("29.414069 mm", "12.009446 mm", "1.423e-004", "-1.576e-007", "3.703e-006"):
        assert digits in text  # the report's own digits
    back = ld.read(out)
    assert back == cam
    assert back.source["residuals_px"] == cam.source["residuals_px"]
    assert _io.dumps(back, "photomodeler") == text


def pm_correct(cam: ld.Camera, uv: np.ndarray, v: dict[str, float]) -> np.ndarray:
    """PhotoModeler's correction (help page formulas) on OpenCV pixels, with glimpse's axis
    handling: mm from the format's corner, y flipped to PhotoModeler's y-up photo space."""
    w, h = cam.size
    x = (uv[:, 0] + 0.5) * v["fw"] / w - v["xp"]
    y = -((uv[:, 1] + 0.5) * v["fh"] / h - v["yp"])
    r2 = x * x + y * y
    dr = v["k1"] * r2 + v["k2"] * r2**2 + v["k3"] * r2**3
    xc = x + x * dr + v["p1"] * (r2 + 2 * x * x) + 2 * v["p2"] * x * y
    yc = y + y * dr + v["p2"] * (r2 + 2 * y * y) + 2 * v["p1"] * x * y
    u = (xc + v["xp"]) * w / v["fw"] - 0.5
    vv = (-yc + v["yp"]) * h / v["fh"] - 0.5
    return np.stack([u, vv], axis=-1)


def test_correction_direction_and_axes() -> None:
    # The sample's P2 is zero: give both decentering terms a value, so that a wrong sign
    # or order of either shows.
    vals = dict(
        focal=29.414069,
        xp=12.009446,
        yp=8.105847,
        fw=24.001371,
        fh=15.940299,
        k1=1.423e-4,
        k2=-1.576e-7,
        k3=2e-10,
        p1=3.703e-6,
        p2=-5.1e-6,
    )
    cam = camera_from_values(vals, D300)
    uv = np.asarray(cam.frame_grid(2000)).reshape(-1, 2)
    expect = pm_correct(cam, uv, vals)
    got = np.asarray(cam.undistort_pixels(uv))
    assert np.abs(got - expect).max() < FORMULA_TOL_PX
    # And distort_pixels is its inverse.
    assert np.abs(np.asarray(cam.distort_pixels(expect)) - uv).max() < 1e-6


def test_bridge_d300_metashape_opencv_photomodeler() -> None:
    start = d300()
    ms = ld.convert(start, "metashape")
    assert ms.camera.model.direction == "distortion" and ms.camera.units == "normalized"
    cv = ld.convert(ms.camera, "opencv-yaml")
    end = ld.convert(cv.camera, "photomodeler")
    assert end.camera.model.direction == "correction" and end.camera.units == "mm"
    fid = ld.fidelity(start, end.camera)
    # Within the fidelity the calibration itself states (its overall RMS residual).
    assert fid.max_px < start.source["residuals_px"]["Overall RMS"]
    for step in (ms, cv, end):
        assert step.fidelity.max_px < start.source["residuals_px"]["Overall RMS"]
    with tempfile.TemporaryDirectory() as d:
        p = Path(d) / "end.txt"
        ld.write(end.camera, p, "photomodeler")
        assert ld.read(p) == end.camera


def test_bridge_metashape_to_photomodeler_and_back() -> None:
    cams = ld.read_all(DATA_FORMATS / "metashape" / "hwiyoung_MappingLocalization_cameras.xml")
    ms = cams["train_L"]  # has a pixel pitch (pixel_width 0.00645 mm)
    pm = ld.convert(ms, "photomodeler")
    assert not pm.exact and pm.camera.model.direction == "correction"
    assert pm.fidelity.max_px < BRIDGE_FIT_TOL_PX
    assert pm.fidelity == ld.fidelity(ms, pm.camera)
    back = ld.convert(pm.camera, "metashape")
    assert ld.fidelity(ms, back.camera).max_px < BRIDGE_FIT_TOL_PX


def test_refusals() -> None:
    opencv = ld.Camera(size=(100, 80), fx=90.0, fy=90.0, cx=50.0, cy=40.0, model=ld.Brown(k=(0.1,)))
    with pytest.raises(ld.NotRepresentable):
        _io.dumps(opencv, "photomodeler")  # a distortion model, and no pitch
    with pytest.raises(ld.NotRepresentable, match="pixel pitch"):
        ld.convert(opencv, "photomodeler")


# --- property: read(write(camera)) == camera ------------------------------------------


@st.composite
def cameras(draw: st.DrawFn) -> ld.Camera:
    w, h = draw(st.integers(200, 8000)), draw(st.integers(200, 8000))
    pitch = draw(st.floats(0.001, 0.01))
    fw, fh = w * pitch, h * pitch * draw(st.floats(0.999, 1.001))
    vals = dict(
        focal=draw(st.floats(0.5, 3.0)) * fw,
        xp=draw(st.floats(0.25, 0.75)) * fw,
        yp=draw(st.floats(0.25, 0.75)) * fh,
        fw=fw,
        fh=fh,
        k1=draw(st.floats(-1e-3, 1e-3)),
        k2=draw(st.floats(-1e-6, 1e-6)),
        k3=draw(st.floats(-1e-9, 1e-9)),
        p1=draw(st.floats(-1e-5, 1e-5)),
        p2=draw(st.floats(-1e-5, 1e-5)),
    )
    return camera_from_values(vals, (w, h), "prop")


@given(cameras())
def test_property_roundtrip(cam: ld.Camera) -> None:
    with tempfile.TemporaryDirectory() as d:
        p = Path(d) / "prop.txt"
        ld.write(cam, p, "photomodeler")
        back = ld.read(p)
        assert back == cam
        assert _io.dumps(back, "photomodeler") == p.read_text()


# --- malformed files -------------------------------------------------------------------


def _good() -> str:
    return _io.dumps(d300(), "photomodeler")


BAD = {
    "no_value": (
        lambda t: t.replace("         Value: 1.423e-004\n", ""),
        "K1: expected a 'Value:'",
    ),
    "not_number": (lambda t: t.replace("Value: 29.414069 mm", "Value: twenty mm"), "Focal Length"),
    "missing": (
        lambda t: t.replace("      K2 - radial distortion 2\n         Value: -1.576e-007\n", ""),
        "K2: missing",
    ),
    "truncated": (lambda t: t[: t.index("K1 -")], "K1: missing"),
    "no_size": (lambda t: t.replace("Image size: 4288 x 2848 pixels", ""), "image size"),
    "no_camera": (
        lambda t: (
            "Camera Calibration Standard Deviations\nImage size: 10 x 10 pixels\n"
            "Xp - principal point x\n"
        ),
        "a parameter before any CameraN: line",
    ),
    "negative": (
        lambda t: t.replace("Value: 24.001371 mm", "Value: -24.001371 mm"),
        "must be positive",
    ),
    "twice": (
        lambda t: t.replace(
            "      K3 - radial",
            "      K1 - radial distortion 1\n         Value: 1\n      K3 - radial",
        ),
        "given twice",
    ),
}


@pytest.mark.parametrize("case", sorted(BAD))
def test_malformed(case: str, tmp_path: Path) -> None:
    edit, message = BAD[case]
    p = tmp_path / f"bad_{case}.txt"
    p.write_text(edit(_good()))
    with pytest.raises(ld.FormatError) as e:
        ld.read_all(p, format="photomodeler")
    assert p.name in str(e.value) and message in str(e.value)
