"""mrcal .cameramodel files (lensdist.formats.mrcal)."""

from __future__ import annotations

import ast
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

DATA = DATA_FORMATS / "mrcal"
CAM0 = DATA / "cam0.opencv8.cameramodel"
REF = DATA / "reference.opencv4.cameramodel"
FIG = DATA / "figueroa-opencv8-0.excerpt.cameramodel"
SAMPLES = [CAM0, REF, FIG]

#: cv2.projectPoints and lensdist evaluate the same closed form in a different order of
#: operations: a few ulps of a ~4000 px coordinate.
PROJECT_TOL_PX = 1e-8
#: A rational OPENCV8 fit of a Kannala–Brandt fisheye over an 800×800 frame, 109° across
#: its diagonal: the least-squares rational model follows it to a fraction of a pixel on
#: average (0.15 px; 6.6 px at the extreme corners). ``ld.convert``'s default minimax fit
#: trades that mean for its max (measured: mean 0.56 px, max 2.19 px).
FIT_MEAN_TOL_PX = 0.5


def test_samples_detected_and_values_as_printed():
    for p in SAMPLES:
        assert detect(p).name == "mrcal"
    c = ld.read(CAM0)  # the older 'lens_model' key
    assert c.size == (4000, 2200) and c.name == "camera" and c.convention == "mrcal"
    assert (c.fx, c.fy, c.cx, c.cy) == (1761.181055, 1761.250444, 1965.706996, 1087.518797)
    m = c.model
    assert m.k == (-0.01266096516, 0.03590794372, 0.01968883397)
    assert m.p == (-0.0002547045941, 0.0005275929652)
    assert m.denominator == (0.01482863541, -0.0562239888, 0.0500223357)
    assert c.source["extrinsics"] == [0.02, -0.3, -0.01, 1.0, 2.0, -3.0]
    r = ld.read(REF)  # the oldest 'distortion_model': DISTORTION_OPENCV4
    assert (
        r.model.k == (-0.01266096516, 0.03590794372)
        and r.source["lensmodel"] == "LENSMODEL_OPENCV4"
    )
    f = ld.read(FIG)  # the current 'lensmodel'
    assert (f.fx, f.cy) == (2073.872915, 1997.377253) and f.size == (6016, 4016)
    assert f.model.denominator == (0.7666912469, 0.09633561231, 0.001407513313)


@pytest.mark.parametrize("path", SAMPLES, ids=lambda p: p.name)
def test_samples_written_and_read_back(tmp_path, path):
    cam = ld.read(path)
    out = tmp_path / "out.cameramodel"
    ld.write(cam, out)
    back = ld.read(out)
    assert back == cam
    assert dumps(back, "mrcal") == out.read_text()
    d = ast.literal_eval(out.read_text())  # what mrcal itself does with the file
    assert set(d) == {"lensmodel", "intrinsics", "extrinsics", "imagersize"}
    assert d["lensmodel"] == cam.source["lensmodel"]
    assert d["extrinsics"] == cam.source["extrinsics"]


def test_opencv8_against_cv2():
    cam = ld.read(CAM0)
    ideal = cam.frame_grid(81).reshape(-1, 2)
    xy = np.asarray(cam.to_normalized(ideal))
    K, D = cam.to_opencv()
    assert len(D) == 8
    ref, _ = cv2.projectPoints(
        np.column_stack([xy, np.ones(len(xy))]), np.zeros(3), np.zeros(3), K, D
    )
    assert np.abs(np.asarray(cam.distort_pixels(ideal)) - ref.reshape(-1, 2)).max() < PROJECT_TOL_PX


EXTRA = """{
    'lensmodel':  'LENSMODEL_OPENCV4',
    'intrinsics': [ 1000.5, 1001.25, 639.5, 359.5, -0.1, 0.01, 1e-4, -2e-4,],
    'valid_intrinsics_region': [
    [ 10.5, 20 ],
    [ 1200, 20 ],
    [ 1200, 700 ],
    [ 10.5, 20 ],
],
    'extrinsics': [ 0, 0, 0, 0, 0, 0,],
    'imagersize': [ 1280, 720,],
    'icam_intrinsics': 0,
    'optimization_inputs': b'P)h>@6aWAK2mk;8Lb',
}
"""


def test_region_kept_while_unchanged_optimization_inputs_dropped(tmp_path):
    p = tmp_path / "x.cameramodel"
    p.write_text(EXTRA)
    cam = ld.read(p)
    assert cam.model.p == (1e-4, -2e-4)
    text = dumps(cam, "mrcal")
    d = ast.literal_eval(text)
    assert d["valid_intrinsics_region"][0] == [10.5, 20.0]
    assert "optimization_inputs" not in d and "icam_intrinsics" not in d
    moved = replace(cam, cx=640.0)
    assert "valid_intrinsics_region" not in dumps(moved, "mrcal")


def test_smallest_model_written(tmp_path):
    left = ld.read(LEFT_YML_DATA)
    conv = ld.convert(left, "mrcal")
    assert conv.exact
    assert "'LENSMODEL_OPENCV5'" in dumps(conv.camera, "mrcal")
    pin = ld.Camera((640, 480), 500.0, 500.0, 319.5, 239.5, name="camera", convention="mrcal")
    out = tmp_path / "pin.cameramodel"
    ld.write(pin, out)
    assert "'LENSMODEL_PINHOLE'" in out.read_text() and ld.read(out) == pin
    with pytest.raises(NotRepresentable, match="skew"):
        dumps(replace(pin, skew=0.1), "mrcal")
    fish = ld.Camera(
        (800, 800),
        400.0,
        400.0,
        399.5,
        399.5,
        name="camera",
        model=ld.model("kannala_brandt", [0.01, -0.02, 0.003, -0.001]),
    )
    fit = ld.convert(fish, "mrcal")
    assert not fit.exact and "'LENSMODEL_OPENCV8'" in dumps(fit.camera, "mrcal")
    assert fit.lsq is not None and fit.lsq.mean_px < FIT_MEAN_TOL_PX
    assert fit.fidelity.max_px < fit.lsq.max_px


@st.composite
def cameras(draw):
    w, h = draw(st.integers(64, 6000)), draw(st.integers(64, 4000))
    f = draw(st.floats(0.3, 3.0)) * max(w, h)
    n = draw(st.sampled_from([0, 4, 5, 8, 12]))
    small = st.floats(-0.01, 0.01, allow_subnormal=False)
    model = None
    if n:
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
        model=model,
        name="camera",
        convention="mrcal",
    )


@settings(
    max_examples=40, deadline=None, suppress_health_check=[HealthCheck.function_scoped_fixture]
)
@given(cam=cameras())
def test_property_round_trip(tmp_path, cam):
    out = tmp_path / "p.cameramodel"
    ld.write(cam, out)
    assert ld.read(out) == cam


BAD = {
    "truncated": CAM0.read_text()[:150],
    "code, not a literal": CAM0.read_text().replace("[ 4000, 2200 ]", "__import__('os').getcwd()"),
    "splined": FIG.read_text().replace(
        "LENSMODEL_OPENCV8", "LENSMODEL_SPLINED_STEREOGRAPHIC_order=3_Nx=30_Ny=20_fov_x_deg=170"
    ),
    "cahvor": CAM0.read_text().replace("LENSMODEL_OPENCV8", "LENSMODEL_CAHVOR"),
    "wrong count": CAM0.read_text().replace("LENSMODEL_OPENCV8", "LENSMODEL_OPENCV5"),
    "non-number": CAM0.read_text().replace("1761.181055", "'1761.181055'"),
    "missing imagersize": CAM0.read_text().replace("'imagersize': [ 4000, 2200 ]", "'x': 1"),
    "no model": CAM0.read_text().replace("'lens_model'", "'model'"),
    "not a dict": "[1, 2, 3]\n",
    "deep": "{'lensmodel': " + "[" * 100_000 + "]" * 100_000 + "}\n",
}


@pytest.mark.parametrize("what", list(BAD))
def test_malformed(tmp_path, what):
    p = tmp_path / "bad_file.cameramodel"
    p.write_text(BAD[what])
    with pytest.raises(FormatError) as e:
        ld.read(p, format="mrcal")
    assert "bad_file.cameramodel" in str(e.value)
