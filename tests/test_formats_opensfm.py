"""OpenSfM / ODM cameras.json and reconstruction.json: the real sample, OpenSfM's own
projection (geometry.rst, features.denormalized_image_coordinates) in numpy, OpenCV as an
oracle, round trips and malformed files."""

from __future__ import annotations

import json
import math
from dataclasses import replace
from pathlib import Path

import cv2
import numpy as np
import pytest
from _fixtures import DATA_FORMATS
from hypothesis import given
from hypothesis import strategies as st

import lensdist as ld
from lensdist.formats import FormatError, NotRepresentable, get
from lensdist.formats._io import detect, dumps
from lensdist.formats.opensfm import TYPES, camera_from_opensfm, opensfm_object

DATA = DATA_FORMATS / "opensfm"
SAMPLE = DATA / "berlin_reconstruction_cameras.excerpt.json"
NAME = "apple iphone 4s back camera 4.28mm f/2.4"

#: Two float64 evaluations of one formula (lensdist's core and numpy or OpenCV) differ by
#: rounding: ~1e-15 relative on ≤ 10⁴ px, plus the inverse's Newton tolerance.
TOL_PX = 1e-7
#: ld.convert's default refusal threshold for a fitted conversion.
FIT_MAX_PX = 0.01


def read_obj(obj: object, tmp_path: Path, name: str = "cameras.json") -> dict[str, ld.Camera]:
    p = tmp_path / name
    p.write_text(json.dumps(obj))
    return ld.read_all(p)


# --- the sample -------------------------------------------------------------------------------


def test_sample_values() -> None:
    assert detect(SAMPLE).name == "opensfm"
    c = ld.read(SAMPLE)
    s = 3264  # max(width, height)
    assert c.name == NAME
    assert c.size == (3264, 2448)
    assert c.fx == c.fy == 0.9604884463403544 * s
    assert (c.cx, c.cy) == ((3264 - 1) / 2, (2448 - 1) / 2)  # the image centre, pixel centres
    assert c.model == ld.Brown(k=(0.013053492749756394, 0.000634069118971224))
    assert c.units == "normalized" and c.convention == "opensfm"


def test_sample_written_back_byte_for_byte(tmp_path: Path) -> None:
    cams = ld.read_all(SAMPLE)
    assert dumps(cams, "opensfm") == SAMPLE.read_text()
    out = tmp_path / "cameras.json"
    ld.write(cams, out)
    assert out.read_text() == SAMPLE.read_text()
    assert ld.read_all(out) == cams


def test_sample_without_source_round_trips(tmp_path: Path) -> None:
    cam = replace(ld.read(SAMPLE), source=None)
    out = tmp_path / "cameras.json"
    ld.write({NAME: cam}, out, "opensfm")
    assert ld.read(out) == cam
    assert json.loads(out.read_text()) == json.loads(SAMPLE.read_text())


# --- OpenSfM's projection in numpy -------------------------------------------------------------


def opensfm_pixels(obj: dict, X: np.ndarray) -> np.ndarray:
    """geometry.rst's camera models → normalized image coordinates → pixels with
    features.denormalized_image_coordinates (n · max(w, h) − 0.5 + w/2)."""
    pt = obj["projection_type"]
    w, h = obj["width"], obj["height"]
    g = lambda k: obj.get(k, 0.0)  # noqa: E731
    x, y, z = X.T
    if pt.startswith("fisheye"):
        r = np.hypot(x, y)
        theta = np.arctan2(r, z)
        r = np.where(r == 0, 1.0, r)  # θ/r·x is 0 on the axis
        t2 = theta**2
        if pt == "fisheye":
            d = 1 + g("k1") * t2 + g("k2") * t2**2
        else:
            d = 1 + g("k1") * t2 + g("k2") * t2**2 + g("k3") * t2**3 + g("k4") * t2**4
        xd, yd = d * theta * x / r, d * theta * y / r
    else:
        xn, yn = x / z, y / z
        r2 = xn**2 + yn**2
        d = 1 + g("k1") * r2 + g("k2") * r2**2 + g("k3") * r2**3
        p1, p2 = g("p1"), g("p2")
        xd = d * xn + 2 * p1 * xn * yn + p2 * (r2 + 2 * xn**2)
        yd = d * yn + 2 * p2 * xn * yn + p1 * (r2 + 2 * yn**2)
    if "focal" in obj:
        fx = fy = obj["focal"]
    else:
        fx, fy = obj["focal_x"], obj["focal_y"]
    u, v = fx * xd + g("c_x"), fy * yd + g("c_y")
    size = max(w, h)
    return np.stack([u * size - 0.5 + w / 2.0, v * size - 0.5 + h / 2.0], -1)


OBJECTS = {
    "perspective": {
        "projection_type": "perspective",
        "width": 3264,
        "height": 2448,
        "focal": 0.9604884463403544,
        "k1": 0.013053492749756394,
        "k2": 0.000634069118971224,
    },
    "brown": {
        "projection_type": "brown",
        "width": 4000,
        "height": 3000,
        "focal_x": 0.8513,
        "focal_y": 0.8521,
        "c_x": 0.0031,
        "c_y": -0.0042,
        "k1": -0.11,
        "k2": 0.021,
        "p1": 0.0013,
        "p2": -0.0007,
        "k3": 0.004,
    },
    "radial": {
        "projection_type": "radial",
        "width": 1920,
        "height": 1080,
        "focal_x": 0.81,
        "focal_y": 0.8102,
        "c_x": -0.002,
        "c_y": 0.001,
        "k1": -0.09,
        "k2": 0.01,
    },
    "simple_radial": {
        "projection_type": "simple_radial",
        "width": 1920,
        "height": 1080,
        "focal_x": 0.81,
        "focal_y": 0.81,
        "c_x": -0.002,
        "c_y": 0.001,
        "k1": -0.09,
    },
    "fisheye": {
        "projection_type": "fisheye",
        "width": 2048,
        "height": 1536,
        "focal": 0.32,
        "k1": 0.021,
        "k2": -0.004,
    },
    "fisheye_opencv": {
        "projection_type": "fisheye_opencv",
        "width": 2048,
        "height": 1536,
        "focal_x": 0.32,
        "focal_y": 0.3205,
        "c_x": 0.004,
        "c_y": -0.003,
        "k1": 0.021,
        "k2": -0.004,
        "k3": 0.0011,
        "k4": -0.0002,
    },
}


def points3d(cam: ld.Camera, shrink: float = 0.8) -> np.ndarray:
    x = np.linspace(-0.5, cam.width - 0.5, 7)
    y = np.linspace(-0.5, cam.height - 0.5, 7)
    px = np.stack(np.meshgrid(x, y), -1).reshape(-1, 2)
    xy = np.asarray(cam.to_normalized(px)) * shrink
    z = np.linspace(1.0, 5.0, len(xy))
    return np.column_stack([xy * z[:, None], z])


@pytest.mark.parametrize("pt", sorted(OBJECTS))
def test_distort_pixels_is_opensfms_projection(pt: str, tmp_path: Path) -> None:
    obj = OBJECTS[pt]
    cam = read_obj({"c": obj}, tmp_path)["c"]
    shrink = 0.5 if pt.startswith("fisheye") else 0.8
    X = points3d(cam, shrink)
    want = opensfm_pixels(obj, X)
    ideal = np.asarray(cam.from_normalized(X[:, :2] / X[:, 2:]))
    np.testing.assert_allclose(cam.distort_pixels(ideal), want, rtol=0, atol=TOL_PX)
    np.testing.assert_allclose(cam.undistort_pixels(want), ideal, rtol=0, atol=TOL_PX)


def test_brown_against_cv2(tmp_path: Path) -> None:
    o = OBJECTS["brown"]
    cam = read_obj({"c": o}, tmp_path)["c"]
    s = 4000
    K = np.array(
        [
            [o["focal_x"] * s, 0, 1999.5 + o["c_x"] * s],
            [0, o["focal_y"] * s, 1499.5 + o["c_y"] * s],
            [0, 0, 1],
        ]
    )
    D = np.array([o["k1"], o["k2"], o["p1"], o["p2"], o["k3"]])  # OpenCV's order
    np.testing.assert_array_equal(cam.K, K)
    X = points3d(cam)
    proj, _ = cv2.projectPoints(X, np.zeros(3), np.zeros(3), K, D)
    ideal = np.asarray(cam.from_normalized(X[:, :2] / X[:, 2:]))
    np.testing.assert_allclose(cam.distort_pixels(ideal), proj.reshape(-1, 2), atol=TOL_PX)
    np.testing.assert_array_equal(cam.to_opencv()[1], D)


@pytest.mark.parametrize("pt", ["fisheye", "fisheye_opencv"])
def test_fisheyes_against_cv2(pt: str, tmp_path: Path) -> None:
    o = OBJECTS[pt]
    cam = read_obj({"c": o}, tmp_path)["c"]
    K, D = cam.to_opencv()
    want_d = [o.get(f"k{i}", 0.0) for i in range(1, 5)]
    np.testing.assert_array_equal(D, want_d)
    X = points3d(cam, 0.5)
    proj, _ = cv2.fisheye.projectPoints(X.reshape(-1, 1, 3), np.zeros(3), np.zeros(3), K, D)
    ideal = np.asarray(cam.from_normalized(X[:, :2] / X[:, 2:]))
    np.testing.assert_allclose(cam.distort_pixels(ideal), proj.reshape(-1, 2), atol=TOL_PX)


@pytest.mark.parametrize("pt", sorted(OBJECTS))
def test_each_type_round_trips(pt: str, tmp_path: Path) -> None:
    cam = read_obj({"c": OBJECTS[pt]}, tmp_path)["c"]
    assert json.loads(dumps({"c": cam}, "opensfm"))["c"] == OBJECTS[pt]
    bare = replace(cam, source=None)
    assert opensfm_object(bare)["projection_type"] == pt
    out = tmp_path / "out.json"
    ld.write({"c": bare}, out, "opensfm")
    assert ld.read(out) == cam


# --- reconstruction.json ------------------------------------------------------------------------


def test_reconstruction_list(tmp_path: Path) -> None:
    a = OBJECTS["perspective"]
    b = {**a, "k1": 0.02}
    recs = [
        {"cameras": {"a": a, "f": OBJECTS["fisheye"]}, "shots": {}, "points": {}},
        {"cameras": {"a": a}, "shots": {}},
        {"cameras": {"a": b}, "shots": {}},
    ]
    cams = read_obj(recs, tmp_path, "reconstruction.json")
    assert list(cams) == ["a", "f", "a (reconstruction 2)"]
    assert cams["a"].model == ld.Brown(k=(a["k1"], a["k2"]))
    assert cams["a (reconstruction 2)"].model == ld.Brown(k=(0.02, a["k2"]))
    assert cams["a (reconstruction 2)"].name == "a (reconstruction 2)"
    one = read_obj({"cameras": {"a": a}, "shots": {}}, tmp_path, "one.json")
    assert one == {"a": cams["a"]}


# --- writing other cameras ----------------------------------------------------------------------


def cam_with(model: ld.Model | None, fy: float = 1500.0, cx: float = 959.5) -> ld.Camera:
    return ld.Camera((1920, 1080), 1500.0, fy, cx, 539.5, model=model, name="n")


@pytest.mark.parametrize(
    ("camera", "want"),
    [
        (cam_with(ld.Brown(k=(-0.1, 0.02))), "perspective"),
        (cam_with(None), "perspective"),
        (cam_with(ld.Brown(k=(-0.1, 0.02)), cx=955.25), "radial"),
        (cam_with(ld.Brown(k=(-0.1,))), "simple_radial"),
        (cam_with(ld.Brown.from_opencv([-0.1, 0.02, 1e-3, -2e-3, 0.01]), fy=1501.0), "brown"),
        (cam_with(ld.Brown.from_opencv([-0.1, 0.02, 1e-3, -2e-3])), "brown"),
        (cam_with(ld.model("kannala_brandt", [0.02, -0.001])), "fisheye"),
        (cam_with(ld.model("kannala_brandt", [0.02, -0.001]), fy=1501.0), "fisheye_opencv"),
        (cam_with(ld.model("kannala_brandt", [0.02, -0.001, 1e-4, 2e-5])), "fisheye_opencv"),
    ],
)
def test_smallest_exact_type(camera: ld.Camera, want: str, tmp_path: Path) -> None:
    assert opensfm_object(camera)["projection_type"] == want
    conv = ld.convert(camera, "opensfm")
    assert conv.exact and conv.fidelity.max_px < 1e-9
    out = tmp_path / "cameras.json"
    ld.write(camera, out)
    back = ld.read(out)
    assert back == conv.camera
    # Focal lengths and principal points come back to the last bit here (s = 1920).
    assert (back.fx, back.fy, back.cx, back.cy) == (camera.fx, camera.fy, camera.cx, camera.cy)


@pytest.mark.parametrize(
    "model",
    [
        ld.Brown.from_opencv([-0.28, 0.07, 1e-3, -2e-4, 0.01, 0.01, 0.0, 0.0]),
        ld.Brown(k=(-0.05, 0.01), direction="correction"),
        ld.model("kannala_brandt", [0.02, -0.004, 1e-3, -2e-4, 3e-5]),
    ],
    ids=["rational", "correction", "kb5"],
)
def test_other_models_refused_by_write_fitted_by_convert(model: ld.Model, tmp_path: Path) -> None:
    cam = ld.Camera((1280, 960), 1000.0, 1000.0, 639.5, 479.5, model=model, name="x")
    with pytest.raises(NotRepresentable, match=r"ld\.convert"):
        dumps({"x": cam}, "opensfm")
    conv = ld.convert(cam, "opensfm")
    assert not conv.exact
    assert conv.fidelity.max_px < FIT_MAX_PX
    out = tmp_path / "cameras.json"
    ld.write(conv.camera, out)
    assert ld.read(out) == conv.camera


def test_skew_refused(tmp_path: Path) -> None:
    cam = replace(cam_with(None), skew=0.3)
    with pytest.raises(NotRepresentable, match="skew"):
        dumps({"n": cam}, "opensfm")
    conv = ld.convert(cam, "opensfm")
    assert not conv.exact and conv.camera.skew == 0.0


# --- property tests -----------------------------------------------------------------------------


def _u(a: float, b: float) -> st.SearchStrategy[float]:
    return st.floats(a, b, allow_nan=False, allow_infinity=False)


@st.composite
def opensfm_objects(draw: st.DrawFn) -> dict:
    pt = draw(st.sampled_from(sorted(TYPES)))
    w, h = draw(st.integers(64, 8000)), draw(st.integers(64, 8000))
    obj: dict = {"projection_type": pt, "width": w, "height": h}
    ranges = {
        "focal": _u(0.3, 3.0),
        "focal_x": _u(0.3, 3.0),
        "focal_y": _u(0.3, 3.0),
        "c_x": _u(-0.25 * w / max(w, h), 0.25 * w / max(w, h)),  # the middle half
        "c_y": _u(-0.25 * h / max(w, h), 0.25 * h / max(w, h)),
        "k1": _u(-0.3, 0.3),
        "k2": _u(-0.1, 0.1),
        "k3": _u(-0.05, 0.05),
        "k4": _u(-0.01, 0.01),
        "p1": _u(-0.01, 0.01),
        "p2": _u(-0.01, 0.01),
    }
    for k in TYPES[pt]:
        obj[k] = draw(ranges[k])
    return obj


@given(opensfm_objects())
def test_property_read_write_read(obj: dict) -> None:
    fmt = get("opensfm")
    text = json.dumps({"c": obj})
    cams = fmt.read(text, Path("cameras.json"))
    again = fmt.read(dumps(cams, "opensfm"), Path("cameras.json"))
    assert again == cams
    assert json.loads(dumps(cams, "opensfm")) == {"c": obj}
    # Without the file's values: the camera still comes back to the last bit.
    bare = {"c": replace(cams["c"], source=None)}
    assert fmt.read(dumps(bare, "opensfm"), Path("cameras.json")) == bare


@given(
    st.integers(64, 8000),
    st.integers(64, 8000),
    _u(200.0, 9000.0),
    _u(0.25, 0.75),
    _u(0.25, 0.75),
)
def test_property_pixel_cameras_within_an_ulp(
    w: int, h: int, f: float, ax: float, ay: float
) -> None:
    """A camera made in pixels: OpenSfM stores focal / max(w, h); where no float gives f
    back exactly, the writer's is the nearest — at most one unit in the last place off."""
    cam = ld.Camera(
        (w, h),
        f,
        f * 1.001,
        ax * w - 0.5,
        ay * h - 0.5,
        model=ld.Brown(k=(-0.1,), p=(1e-3, 0.0)),
        name="c",
    )
    back = get("opensfm").read(dumps({"c": cam}, "opensfm"), Path("c.json"))["c"]
    for a, b in ((cam.fx, back.fx), (cam.fy, back.fy), (cam.cx, back.cx), (cam.cy, back.cy)):
        assert abs(a - b) <= math.ulp(a)
    assert back.model == ld.Brown(k=(-0.1, 0.0, 0.0), p=(1e-3, 0.0))


# --- malformed files ------------------------------------------------------------------------------

BASE = OBJECTS["brown"]


@pytest.mark.parametrize(
    ("data", "match"),
    [
        ({"c": {k: v for k, v in BASE.items() if k != "focal_x"}}, r"c\.focal_x: missing"),
        ({"c": {k: v for k, v in BASE.items() if k != "width"}}, r"c\.width: missing"),
        ({"c": {**BASE, "height": 10.5}}, r"c\.height: expected a positive whole number"),
        ({"c": {**BASE, "width": 0}}, r"c\.width"),
        ({"c": {**BASE, "k1": "0.1"}}, r"c\.k1: expected a finite number"),
        ({"c": {**BASE, "k1": True}}, r"c\.k1: expected a finite number"),
        ({"c": {**BASE, "k1": None}}, r"c\.k1: expected a finite number"),
        ({"c": {**BASE, "foo": 1.0}}, r"c\.foo: not a parameter"),
        (
            {"c": {**OBJECTS["perspective"], "k3": 0.01}},
            r"c\.k3: not a parameter of projection type perspective",
        ),
        ({"c": {**BASE, "projection_type": "spherical"}}, "spherical panorama"),
        ({"c": {**BASE, "projection_type": "equirectangular"}}, "spherical panorama"),
        ({"c": {**BASE, "projection_type": "dual"}}, "blend"),
        ({"c": {**BASE, "projection_type": "fisheye62"}}, "no model"),
        ({"c": {**BASE, "projection_type": "fisheye624"}}, "no model"),
        ({"c": {**BASE, "projection_type": "orthographic"}}, "unknown projection type"),
        ({"c": {**BASE, "projection_type": 3}}, r"c\.projection_type: expected a string"),
        ({"c": {**BASE, "focal_x": 0.0}}, "fx"),
        ({"c": [1, 2]}, "expected a JSON object"),
        ([{"shots": {}}], r"\[0\]\.cameras"),
        ([{"cameras": [1]}], "expected an object of cameras"),
    ],
)
def test_malformed(data: object, match: str, tmp_path: Path) -> None:
    p = tmp_path / "cameras.json"
    p.write_text(json.dumps(data))
    with pytest.raises(FormatError, match=match) as e:
        ld.read_all(p, "opensfm")
    assert str(p) in str(e.value)


def test_nan_and_truncated(tmp_path: Path) -> None:
    p = tmp_path / "cameras.json"
    p.write_text(
        '{"c": {"projection_type": "perspective", "width": 10, "height": 10, "focal": NaN}}'
    )
    with pytest.raises(FormatError, match="NaN") as e:
        ld.read_all(p, "opensfm")
    assert str(p) in str(e.value)
    text = SAMPLE.read_text()
    p.write_text(text[: len(text) // 2])
    with pytest.raises(FormatError, match="not valid JSON") as e:
        ld.read_all(p)  # still detected from its head
    assert f"{p}:" in str(e.value)


def test_priors_are_kept(tmp_path: Path) -> None:
    obj = {**OBJECTS["perspective"], "focal_prior": 0.96, "k1_prior": 0.0}
    cam = read_obj({"c": obj}, tmp_path)["c"]
    assert json.loads(dumps({"c": cam}, "opensfm"))["c"] == obj


def test_formats_table() -> None:
    row = {f.name: f for f in ld.formats()}["opensfm"]
    assert row.read and row.write and row.multi
    assert camera_from_opensfm(OBJECTS["fisheye"]).model == ld.model(
        "kannala_brandt", [0.021, -0.004]
    )
