"""COLMAP cameras.txt / cameras.bin / images.txt: the real samples, COLMAP's own formulas
(src/colmap/sensor/models.h) written in numpy with COLMAP's pixel origin, OpenCV as an
oracle for its models, round trips and malformed files."""

from __future__ import annotations

import struct
from dataclasses import replace
from pathlib import Path

import cv2
import numpy as np
import pycolmap
import pytest
from _fixtures import DATA_FORMATS
from hypothesis import given
from hypothesis import strategies as st

import lensdist as ld
from lensdist.formats import FormatError, NotRepresentable, get
from lensdist.formats._io import detect, dumps
from lensdist.formats.colmap import (
    MODELS,
    camera_from_colmap,
    colmap_cameras_file,
    colmap_image_cameras,
    colmap_image_files,
    colmap_images_file,
    colmap_params,
    read_cameras_text,
    read_colmap_images,
    read_images_binary,
    represent,
    write_images_binary,
)

DATA = DATA_FORMATS / "colmap"
SAMPLES = sorted(DATA.glob("*_cameras.txt"))

#: Two float64 evaluations of one formula (lensdist's core and numpy here, or OpenCV)
#: differ by rounding: ~1e-15 relative on coordinates of ≤ 10⁴ px, plus the inverse's
#: Newton tolerance; 1e-7 px is far below anything a pixel can show and far above that.
TOL_PX = 1e-7
#: OpenCV's iterative cv2.undistortPoints stops on its own criteria (here 100 iterations,
#: eps 1e-14 in normalized units): a few 1e-9 px after multiplying by f.
CV_UNDISTORT_TOL_PX = 1e-6
#: ld.convert's default refusal threshold for a fitted conversion.
FIT_MAX_PX = 0.01


def line_camera(line: str, tmp_path: Path, name: str = "cameras.txt") -> dict[str, ld.Camera]:
    p = tmp_path / name
    p.write_text(line + "\n")
    return ld.read_all(p, "colmap")


def one(line: str, tmp_path: Path) -> ld.Camera:
    return next(iter(line_camera(line, tmp_path).values()))


def grid(cam: ld.Camera, n: int = 9) -> np.ndarray:
    """Pixels over the whole frame (OpenCV's origin), edges included."""
    x = np.linspace(-0.5, cam.width - 0.5, n)
    y = np.linspace(-0.5, cam.height - 0.5, n)
    return np.stack(np.meshgrid(x, y), -1).reshape(-1, 2)


def ideal_normalized(cam: ld.Camera, n: int = 9, shrink: float = 1.0) -> np.ndarray:
    """Ideal focal-normalized points spread over the frame (approximately)."""
    return np.asarray(cam.to_normalized(grid(cam, n))) * shrink


# --- the real samples ---------------------------------------------------------------------


def test_every_sample_is_detected_and_read() -> None:
    assert len(SAMPLES) == 5
    for p in SAMPLES:
        assert detect(p).name == "colmap"
        cams = ld.read_all(p)
        assert cams and all(c.convention == "colmap" for c in cams.values())


def test_simple_radial_sample_values() -> None:
    c = ld.read(DATA / "vork_StatueOfLiberty_cameras.txt")
    # "1 SIMPLE_RADIAL 800 1200 2468.36 400 600 -0.556541"
    assert c.name == "1"
    assert c.size == (800, 1200)
    assert c.fx == c.fy == 2468.36
    assert (c.cx, c.cy) == (399.5, 599.5)  # COLMAP's corner origin → OpenCV's centres
    assert c.model == ld.Brown(k=(-0.556541,))
    b = ld.read(DATA / "vork_blowtorch_cameras.txt")
    # "1 SIMPLE_RADIAL 4240 2830 6876.88 2120 1415 0.206773"
    assert (b.size, b.fx, b.cx, b.cy) == ((4240, 2830), 6876.88, 2119.5, 1414.5)
    assert b.model == ld.Brown(k=(0.206773,))


def test_pinhole_samples_values() -> None:
    c = ld.read(DATA / "plaxxma_Incremental-SfM_cameras.txt")
    # "1 PINHOLE 1920 1080 1919.9957997476665 1920.005627162577 959.9999998077274 539.9999996802204"
    assert c.size == (1920, 1080)
    assert (c.fx, c.fy) == (1919.9957997476665, 1920.005627162577)
    assert c.cx == 959.9999998077274 - 0.5 and c.cy == 539.9999996802204 - 0.5
    assert c.model is None
    d = ld.read(DATA / "yDing121_video_sfm_mvs_cameras.txt")
    assert (d.fx, d.fy, d.cx, d.cy) == (1201.4540592991229, 1200.5395799766175, 639.5, 359.5)


def test_many_cameras_sample() -> None:
    p = DATA / "5697526_NeRF-TensoRF_cameras.txt"
    cams = ld.read_all(p)
    assert list(cams) == [str(i) for i in range(1, 81)]
    assert cams["1"].fx == cams["23"].fx == 1889.8619251224218
    assert cams["2"].fx == 1820.2353739631228
    assert all(c.size == (1080, 1920) and (c.cx, c.cy) == (539.5, 959.5) for c in cams.values())
    with pytest.raises(FormatError, match="holds 80 cameras"):
        ld.read(p)
    assert ld.read(p, name="2") == cams["2"]
    assert ld.read(f"{p}#2") == cams["2"]


@pytest.mark.parametrize("path", SAMPLES, ids=lambda p: p.name)
def test_sample_written_back_digit_for_digit(path: Path, tmp_path: Path) -> None:
    cams = ld.read_all(path)
    assert dumps(cams, "colmap") == path.read_text()
    out = tmp_path / "cameras.txt"
    ld.write(cams, out)  # the format from the file name
    assert out.read_text() == path.read_text()
    assert ld.read_all(out) == cams


@pytest.mark.parametrize("path", SAMPLES, ids=lambda p: p.name)
def test_sample_without_its_source_still_round_trips(path: Path, tmp_path: Path) -> None:
    cams = {k: replace(c, source=None) for k, c in ld.read_all(path).items()}
    out = tmp_path / "cameras.txt"
    ld.write(cams, out, "colmap")
    assert ld.read_all(out) == cams


@pytest.mark.parametrize("path", SAMPLES, ids=lambda p: p.name)
def test_sample_binary_round_trip(path: Path, tmp_path: Path) -> None:
    cams = ld.read_all(path)
    out = tmp_path / "cameras.bin"
    ld.write(cams, out)
    assert detect(out).name == "colmap-bin"
    back = ld.read_all(out)
    assert back == cams
    # Written back to text from the binary: the same numbers.
    assert [ld.read_all(path)[k].fx for k in cams] == [back[k].fx for k in cams]


# --- COLMAP's formulas, in numpy, with COLMAP's pixel origin --------------------------------


def colmap_image_from_cam(name: str, params: list[float], xy: np.ndarray) -> np.ndarray:
    """COLMAP's ImgFromCam on normalized ideal points (u/w, v/w) → COLMAP pixels."""
    cm = MODELS[name]
    if cm.single_focal:
        fx = fy = params[0]
        cx, cy = params[1:3]
    else:
        fx, fy, cx, cy = params[:4]
    e = params[cm.n_pinhole :]
    x, y = xy[:, 0], xy[:, 1]
    r2 = x * x + y * y
    if name in ("SIMPLE_RADIAL", "RADIAL", "OPENCV", "FULL_OPENCV"):
        if name == "FULL_OPENCV":
            k1, k2, p1, p2, k3, k4, k5, k6 = e
            rad = (1 + k1 * r2 + k2 * r2**2 + k3 * r2**3) / (1 + k4 * r2 + k5 * r2**2 + k6 * r2**3)
        else:
            k = [*e[:2], 0.0][:2] if name != "OPENCV" else e[:2]
            if name == "SIMPLE_RADIAL":
                k = [e[0], 0.0]
            rad = 1 + k[0] * r2 + k[1] * r2**2
            p1, p2 = (e[2], e[3]) if name == "OPENCV" else (0.0, 0.0)
        xd = x * rad + 2 * p1 * x * y + p2 * (r2 + 2 * x * x)
        yd = y * rad + 2 * p2 * x * y + p1 * (r2 + 2 * y * y)
    elif name in ("SIMPLE_RADIAL_FISHEYE", "RADIAL_FISHEYE", "OPENCV_FISHEYE", "FISHEYE"):
        r = np.sqrt(r2)
        theta = np.arctan(r)
        uu, vv = x * theta / r, y * theta / r
        t2 = uu * uu + vv * vv
        k = [*e, 0.0, 0.0, 0.0, 0.0][:4]
        rad = 1 + k[0] * t2 + k[1] * t2**2 + k[2] * t2**3 + k[3] * t2**4
        xd, yd = uu * rad, vv * rad
    elif name == "FOV":
        (omega,) = e
        r = np.sqrt(r2)
        factor = np.arctan(r * 2 * np.tan(omega / 2)) / (r * omega)
        xd, yd = x * factor, y * factor
    elif name in ("SIMPLE_DIVISION", "DIVISION"):
        (k,) = e
        rho = np.sqrt(r2)
        s = 2 / (1 + np.sqrt(1 - 4 * rho * rho * k))
        xd, yd = x * s, y * s
    else:
        raise AssertionError(name)
    return np.stack([fx * xd + cx, fy * yd + cy], -1)


def colmap_cam_from_image_closed(name: str, params: list[float], uv: np.ndarray) -> np.ndarray:
    """COLMAP's closed-form CamFromImg (FOV's Undistortion, DIVISION's 1/(1 + k r²))."""
    cm = MODELS[name]
    if cm.single_focal:
        fx = fy = params[0]
        cx, cy = params[1:3]
    else:
        fx, fy, cx, cy = params[:4]
    e = params[cm.n_pinhole :]
    x, y = (uv[:, 0] - cx) / fx, (uv[:, 1] - cy) / fy
    r2 = x * x + y * y
    if name == "FOV":
        (omega,) = e
        r = np.sqrt(r2)
        factor = np.tan(r * omega) / (r * 2 * np.tan(omega / 2))
    else:
        factor = 1 / (1 + e[0] * r2)
    return np.stack([x * factor, y * factor], -1)


CASES = {
    "SIMPLE_RADIAL": "1 SIMPLE_RADIAL 800 1200 2468.36 400 600 -0.556541",
    "RADIAL": "1 RADIAL 1920 1080 1500.5 955.25 541.75 -0.12 0.034",
    "OPENCV": "1 OPENCV 1920 1080 1500.5 1502.25 955.25 541.75 -0.21 0.045 0.0012 -0.0007",
    "FULL_OPENCV": (
        "1 FULL_OPENCV 1920 1080 1500.5 1502.25 955.25 541.75 "
        "-0.21 0.045 0.0012 -0.0007 0.011 0.05 -0.02 0.004"
    ),
    "OPENCV_FISHEYE": (
        "1 OPENCV_FISHEYE 1280 1024 420.5 421.25 641.5 509.75 0.021 -0.0043 0.0011 -0.0002"
    ),
    "SIMPLE_RADIAL_FISHEYE": "1 SIMPLE_RADIAL_FISHEYE 1280 1024 420.5 641.5 509.75 0.031",
    "RADIAL_FISHEYE": "1 RADIAL_FISHEYE 1280 1024 420.5 641.5 509.75 0.031 -0.006",
    "FISHEYE": "1 FISHEYE 1280 1024 420.5 421.25 641.5 509.75",
    "FOV": "1 FOV 752 480 455.5 456.25 370.5 242.75 0.9",
    "SIMPLE_DIVISION": "1 SIMPLE_DIVISION 1600 1200 1100.5 801.5 598.25 -0.18",
    "DIVISION": "1 DIVISION 1600 1200 1100.5 1101.25 801.5 598.25 -0.18",
}


def case_params(name: str) -> tuple[tuple[int, int], list[float]]:
    tok = CASES[name].split()
    return (int(tok[2]), int(tok[3])), [float(t) for t in tok[4:]]


@pytest.mark.parametrize("name", sorted(CASES))
def test_distort_pixels_is_colmaps_img_from_cam(name: str, tmp_path: Path) -> None:
    cam = one(CASES[name], tmp_path)
    _, params = case_params(name)
    # Ideal points inside COLMAP's domain (DIVISION needs 4 k r² < 1 when k > 0).
    xy = ideal_normalized(cam, shrink=0.8)
    want_colmap = colmap_image_from_cam(name, params, xy)
    ideal_px = np.asarray(cam.from_normalized(xy))
    got = np.asarray(cam.distort_pixels(ideal_px))
    np.testing.assert_allclose(got + 0.5, want_colmap, rtol=0, atol=TOL_PX)
    # ... and undistort_pixels takes COLMAP's distorted pixels (− 0.5) back to the ideal.
    back = np.asarray(cam.undistort_pixels(want_colmap - 0.5))
    np.testing.assert_allclose(back, ideal_px, rtol=0, atol=TOL_PX)


@pytest.mark.parametrize("name", ["FOV", "SIMPLE_DIVISION", "DIVISION"])
def test_closed_form_undistortion_is_colmaps_cam_from_img(name: str, tmp_path: Path) -> None:
    cam = one(CASES[name], tmp_path)
    _, params = case_params(name)
    px = grid(cam)
    want = colmap_cam_from_image_closed(name, params, px + 0.5)
    got = np.asarray(cam.to_normalized(cam.undistort_pixels(px)))
    np.testing.assert_allclose(got, want, rtol=0, atol=TOL_PX / cam.fx)


@pytest.mark.parametrize("name", ["FOV", "DIVISION"])
def test_the_other_direction_would_be_far_off(name: str, tmp_path: Path) -> None:
    """The trap: read as a distortion model with the same parameter, FOV / DIVISION land
    tens of pixels away at the frame's corners."""
    cam = one(CASES[name], tmp_path)
    m = cam.model
    assert m is not None and m.direction == "correction"
    wrong = replace(cam, model=ld.model(m.name, m.params, "distortion"))
    px = np.array([[-0.5, -0.5], [cam.width - 0.5, cam.height - 0.5]])
    err = np.hypot(*(np.asarray(wrong.undistort_pixels(px)) - cam.undistort_pixels(px)).T)
    assert err.min() > 10.0


def test_simple_radial_sample_against_colmaps_formula() -> None:
    cam = ld.read(DATA / "vork_StatueOfLiberty_cameras.txt")
    f, cx, cy, k = 2468.36, 400.0, 600.0, -0.556541
    # An ideal pixel in COLMAP's origin, its normalized point and COLMAP's projection.
    ideal_colmap = np.array([[10.0, 20.0], [790.0, 1190.0], [400.0, 600.0], [123.4, 987.6]])
    x, y = (ideal_colmap[:, 0] - cx) / f, (ideal_colmap[:, 1] - cy) / f
    s = 1 + k * (x * x + y * y)
    dist_colmap = np.stack([f * x * s + cx, f * y * s + cy], -1)
    np.testing.assert_allclose(
        cam.distort_pixels(ideal_colmap - 0.5), dist_colmap - 0.5, rtol=0, atol=TOL_PX
    )
    np.testing.assert_allclose(
        cam.undistort_pixels(dist_colmap - 0.5), ideal_colmap - 0.5, rtol=0, atol=TOL_PX
    )
    # The principal point is a fixed point in both origins.
    np.testing.assert_allclose(cam.distort_pixels([[399.5, 599.5]]), [[399.5, 599.5]], atol=1e-12)


# --- OpenCV as the oracle ---------------------------------------------------------------------


def points3d(cam: ld.Camera, shrink: float = 0.9) -> np.ndarray:
    xy = ideal_normalized(cam, 7, shrink)
    z = np.linspace(1.0, 7.0, len(xy))
    return np.column_stack([xy * z[:, None], z])


@pytest.mark.parametrize("name", ["OPENCV", "FULL_OPENCV"])
def test_opencv_models_against_cv2(name: str, tmp_path: Path) -> None:
    cam = one(CASES[name], tmp_path)
    _, p = case_params(name)
    fx, fy, cx, cy = p[:4]
    K = np.array([[fx, 0, cx - 0.5], [0, fy, cy - 0.5], [0, 0, 1.0]])  # OpenCV's origin
    D = np.array(p[4:])  # COLMAP's order is OpenCV's: k1 k2 p1 p2 [k3 k4 k5 k6]
    X = points3d(cam)
    proj, _ = cv2.projectPoints(X, np.zeros(3), np.zeros(3), K, D)
    ideal_px = np.asarray(cam.from_normalized(X[:, :2] / X[:, 2:]))
    np.testing.assert_allclose(cam.distort_pixels(ideal_px), proj.reshape(-1, 2), atol=TOL_PX)
    crit = (cv2.TERM_CRITERIA_COUNT | cv2.TERM_CRITERIA_EPS, 100, 1e-14)
    und = cv2.undistortPoints(proj.reshape(-1, 1, 2), K, D, None, None, K, crit).reshape(-1, 2)
    np.testing.assert_allclose(
        cam.undistort_pixels(proj.reshape(-1, 2)), und, atol=CV_UNDISTORT_TOL_PX
    )
    assert np.allclose(cam.to_opencv()[0], K) and np.allclose(cam.to_opencv()[1][: len(D)], D)


def test_opencv_fisheye_against_cv2(tmp_path: Path) -> None:
    cam = one(CASES["OPENCV_FISHEYE"], tmp_path)
    _, p = case_params("OPENCV_FISHEYE")
    fx, fy, cx, cy = p[:4]
    K = np.array([[fx, 0, cx - 0.5], [0, fy, cy - 0.5], [0, 0, 1.0]])
    D = np.array(p[4:])
    X = points3d(cam, 0.7)
    proj, _ = cv2.fisheye.projectPoints(X.reshape(-1, 1, 3), np.zeros(3), np.zeros(3), K, D)
    ideal_px = np.asarray(cam.from_normalized(X[:, :2] / X[:, 2:]))
    np.testing.assert_allclose(cam.distort_pixels(ideal_px), proj.reshape(-1, 2), atol=TOL_PX)
    K2, D2 = cam.to_opencv()
    np.testing.assert_array_equal(K2, K)
    np.testing.assert_array_equal(D2, D)


def test_brown_conrady_against_cv2(tmp_path: Path) -> None:
    cam = one(
        "1 BROWN_CONRADY 1920 1080 1500.5 955.25 541.75 -0.21 0.045 0.011 0.0012 -0.0007", tmp_path
    )
    K = np.array([[1500.5, 0, 954.75], [0, 1500.5, 541.25], [0, 0, 1.0]])
    D = np.array([-0.21, 0.045, 0.0012, -0.0007, 0.011])  # COLMAP k1 k2 k3 p1 p2 → OpenCV order
    X = points3d(cam)
    proj, _ = cv2.projectPoints(X, np.zeros(3), np.zeros(3), K, D)
    ideal_px = np.asarray(cam.from_normalized(X[:, :2] / X[:, 2:]))
    np.testing.assert_allclose(cam.distort_pixels(ideal_px), proj.reshape(-1, 2), atol=TOL_PX)
    # Written back as the same model (its source), or as FULL_OPENCV without it.
    assert "BROWN_CONRADY" in dumps({"1": cam}, "colmap")
    bare = replace(cam, source=None)
    assert colmap_params(bare)[0] == "FULL_OPENCV"
    with pytest.raises(NotRepresentable, match=r"cameras\.bin"):
        dumps({"1": cam}, "colmap-bin")


# --- writing other cameras: the smallest exact model, else a fit ----------------------------


def cam_with(model: ld.Model | None, fy: float = 1500.0) -> ld.Camera:
    return ld.Camera((1920, 1080), 1500.0, fy, 959.5, 539.5, model=model, name="7")


@pytest.mark.parametrize(
    ("model", "fy", "want"),
    [
        (None, 1500.0, "SIMPLE_PINHOLE"),
        (None, 1501.0, "PINHOLE"),
        (ld.Brown(k=(-0.1,)), 1500.0, "SIMPLE_RADIAL"),
        (ld.Brown(k=(-0.1,)), 1501.0, "OPENCV"),
        (ld.Brown(k=(-0.1, 0.02)), 1500.0, "RADIAL"),
        (ld.Brown(k=(-0.1, 0.02), p=(1e-3, -2e-3)), 1500.0, "OPENCV"),
        (ld.Brown.from_opencv([-0.1, 0.02, 1e-3, -2e-3, 0.01]), 1500.0, "FULL_OPENCV"),
        (
            ld.Brown.from_opencv([-0.1, 0.02, 1e-3, -2e-3, 0.01, 0.1, 0.0, 0.01]),
            1501.0,
            "FULL_OPENCV",
        ),
        (ld.model("kannala_brandt", [0.02]), 1500.0, "SIMPLE_RADIAL_FISHEYE"),
        (ld.model("kannala_brandt", [0.02, -0.001]), 1500.0, "RADIAL_FISHEYE"),
        (ld.model("kannala_brandt", [0.02, -0.001, 3e-4]), 1500.0, "OPENCV_FISHEYE"),
        (ld.model("kannala_brandt", []), 1501.0, "FISHEYE"),
        (ld.model("fitzgibbon", [-0.1]), 1500.0, "SIMPLE_DIVISION"),
        (ld.model("fitzgibbon", [-0.1]), 1501.0, "DIVISION"),
        (ld.model("fov", [0.0, 0.8], "correction"), 1501.0, "FOV"),
    ],
)
def test_smallest_exact_model(model: ld.Model | None, fy: float, want: str, tmp_path: Path) -> None:
    cam = cam_with(model, fy)
    name, _ = colmap_params(cam)
    assert name == want
    conv = ld.convert(cam, "colmap")
    assert conv.exact
    assert conv.fidelity.max_px < 1e-9
    out = tmp_path / "cameras.txt"
    ld.write(cam, out, "colmap")
    assert out.read_text().splitlines()[3].split()[1] == want
    back = ld.read(out)
    assert back == conv.camera
    assert ld.fidelity(cam, back).max_px < 1e-9


@pytest.mark.parametrize(
    "model",
    [
        ld.Brown(k=(-0.2, 0.05), p=(1e-3, -5e-4, 0.002, 0.0)),  # Metashape's p3
        ld.Brown(k=(-0.2, 0.05), direction="correction"),
        ld.model("kannala_brandt", [0.02, -0.004, 1e-3, -2e-4, 3e-5]),
        ld.model("division", [1.0, 0.0, 0.1]),
    ],
    ids=["p3", "correction", "kb5", "division"],
)
def test_other_models_are_refused_by_write_and_fitted_by_convert(model: ld.Model) -> None:
    cam = ld.Camera((1280, 960), 1000.0, 1000.0, 639.5, 479.5, model=model, name="3")
    with pytest.raises(NotRepresentable, match=r"ld\.convert"):
        dumps({"3": cam}, "colmap")
    conv = ld.convert(cam, "colmap")
    assert not conv.exact
    assert conv.fidelity.max_px < FIT_MAX_PX
    # The fitted camera is exactly what the file gives back.
    text = dumps({"3": conv.camera}, "colmap")
    assert text.splitlines()[3].split()[1] in ("OPENCV", "FULL_OPENCV", "OPENCV_FISHEYE")


def test_thin_prism_has_no_colmap_pinhole_model() -> None:
    """COLMAP's thin prism exists only for fisheyes: a fit cannot reach 0.01 px, and the
    fidelity says so (ld.convert's CLI then refuses without --force)."""
    model = ld.Brown(k=(-0.2, 0.05, 0.01), p=(1e-3, -5e-4), s=(1e-4, 0.0, -1e-4, 0.0))
    cam = ld.Camera((1280, 960), 1000.0, 1000.0, 639.5, 479.5, model=model, name="3")
    conv = ld.convert(cam, "colmap")
    assert not conv.exact
    assert conv.fidelity.max_px > FIT_MAX_PX
    assert conv.camera.source is not None
    assert conv.camera.source["colmap_model"] == "FULL_OPENCV"  # the best candidate


def test_opencv5_camera_converts_to_full_opencv_and_back_identical(tmp_path: Path) -> None:
    b = ld.Brown.from_opencv([-0.28, 0.07, 1e-3, -2e-4, 0.01])
    cam = ld.Camera((640, 480), 535.9, 536.1, 342.3, 235.6, model=b, name="1")
    conv = ld.convert(cam, "colmap")
    assert conv.exact and conv.fidelity.max_px < 1e-9
    out = tmp_path / "cameras.txt"
    ld.write(cam, out)
    assert "FULL_OPENCV" in out.read_text()
    assert replace(ld.read(out), convention="lensdist") == cam


def test_fitted_conversion_reads_back_identical(tmp_path: Path) -> None:
    model = ld.Brown(k=(-0.2, 0.05), p=(1e-3, -5e-4, 0.002, 0.0))
    cam = ld.Camera((1280, 960), 1000.0, 1000.0, 639.5, 479.5, model=model, name="3")
    conv = ld.convert(cam, "colmap")
    out = tmp_path / "cameras.txt"
    ld.write(conv.camera, out)
    assert ld.read(out) == conv.camera


def test_mm_camera_is_written_exactly() -> None:
    """A camera in mm with square pixels is one rescaling away from normalized units."""
    norm = cam_with(ld.Brown(k=(-0.1, 0.02), p=(1e-3, -2e-3)))
    mm = replace(norm, pixel_pitch_mm=(0.004, 0.004)).with_units("mm")
    rep = represent(mm)
    assert rep.units == "normalized"
    assert ld.fidelity(mm, rep).max_px < 1e-9


def test_skew_is_refused_by_write_and_fitted_by_convert() -> None:
    cam = replace(cam_with(None), skew=0.5)
    with pytest.raises(NotRepresentable, match="skew"):
        dumps({"1": cam}, "colmap")
    conv = ld.convert(cam, "colmap")  # fitted with skew 0
    assert not conv.exact and conv.camera.skew == 0.0
    # A shear is not radial: a least-squares fit does little better than dropping it
    # (0.18 px at the corners here, 1e-3 for the fit's grid being coarser than
    # fidelity's), and the fidelity says so.
    dropped = ld.fidelity(cam, replace(cam, skew=0.0))
    assert conv.fidelity.max_px > 0.1
    assert conv.fidelity.rms_px <= dropped.rms_px * (1 + 1e-3)


def test_names_become_ids() -> None:
    cams = {"cam_a": cam_with(None), "4": cam_with(None), "x": cam_with(None)}
    ids = [ln.split()[0] for ln in dumps(cams, "colmap").splitlines()[3:]]
    assert ids == ["1", "4", "2"]


def test_fov_with_zero_omega_is_colmaps_identity(tmp_path: Path) -> None:
    cam = one("5 FOV 640 480 500 500 320 240 0", tmp_path)
    assert cam.model is None
    assert dumps({"5": cam}, "colmap").splitlines()[3] == "5 FOV 640 480 500 500 320 240 0"


# --- property tests: read(write(camera)) == camera -------------------------------------------


def _extra(name: str) -> st.SearchStrategy[list[float]]:
    def u(a: float, b: float) -> st.SearchStrategy[float]:
        return st.floats(a, b, allow_nan=False, allow_infinity=False)

    ranges = {
        "SIMPLE_PINHOLE": [],
        "PINHOLE": [],
        "SIMPLE_RADIAL": [u(-0.5, 0.5)],
        "RADIAL": [u(-0.3, 0.3), u(-0.1, 0.1)],
        "OPENCV": [u(-0.3, 0.3), u(-0.1, 0.1), u(-0.01, 0.01), u(-0.01, 0.01)],
        "FULL_OPENCV": [u(-0.3, 0.3), u(-0.1, 0.1), u(-0.01, 0.01), u(-0.01, 0.01)]
        + [u(-0.05, 0.05)] * 4,
        "OPENCV_FISHEYE": [u(-0.05, 0.05)] * 4,
        "FOV": [u(0.2, 1.5)],
        "SIMPLE_RADIAL_FISHEYE": [u(-0.05, 0.05)],
        "RADIAL_FISHEYE": [u(-0.05, 0.05)] * 2,
        "SIMPLE_DIVISION": [u(-0.3, 0.3)],
        "DIVISION": [u(-0.3, 0.3)],
        "SIMPLE_FISHEYE": [],
        "FISHEYE": [],
        "BROWN_CONRADY": [
            u(-0.3, 0.3),
            u(-0.1, 0.1),
            u(-0.05, 0.05),
            u(-0.01, 0.01),
            u(-0.01, 0.01),
        ],
    }[name]
    return st.tuples(*ranges).map(list)


@st.composite
def colmap_lines(draw: st.DrawFn) -> tuple[str, list[float], tuple[int, int]]:
    name = draw(
        st.sampled_from(
            sorted(
                set(MODELS)
                - {"EQUIRECTANGULAR", "THIN_PRISM_FISHEYE", "RAD_TAN_THIN_PRISM_FISHEYE", "EUCM"}
            )
        )
    )
    w = draw(st.integers(64, 8000))
    h = draw(st.integers(64, 8000))
    f = draw(st.floats(0.3 * max(w, h), 3.0 * max(w, h)))
    fy = f * draw(st.floats(0.99, 1.01))
    cx = draw(st.floats(w / 4, 3 * w / 4))  # the middle half of the frame
    cy = draw(st.floats(h / 4, 3 * h / 4))
    cm = MODELS[name]
    pin = [f, cx, cy] if cm.single_focal else [f, fy, cx, cy]
    params = pin + draw(_extra(name))
    return name, params, (w, h)


@given(colmap_lines())
def test_property_read_write_read(case: tuple[str, list[float], tuple[int, int]]) -> None:
    name, params, size = case
    cam = camera_from_colmap(name, size, params, "9")
    # Through the encoder (no source): text and binary.
    for fmt in ("colmap", "colmap-bin"):
        if fmt == "colmap-bin" and name == "BROWN_CONRADY":
            continue  # text-only model; BROWN_CONRADY is written as FULL_OPENCV below
        text = dumps({"9": cam}, fmt)
        back = get(fmt).read(text, Path("cameras.txt" if fmt == "colmap" else "cameras.bin"))
        assert back["9"] == cam
        again = get(fmt).read(dumps(back, fmt), Path("x"))
        assert again == back


@given(colmap_lines())
def test_property_repr_tokens_round_trip(case: tuple[str, list[float], tuple[int, int]]) -> None:
    name, params, (w, h) = case
    line = f"9 {name} {w} {h} " + " ".join(repr(v) for v in params)
    cams = read_cameras_text(line + "\n", Path("cameras.txt"))
    assert dumps(cams, "colmap").splitlines()[3] == line
    assert cams["9"] == camera_from_colmap(name, (w, h), params, "9")


# --- cameras.bin -------------------------------------------------------------------------------


def test_binary_layout(tmp_path: Path) -> None:
    cam = one(CASES["OPENCV"], tmp_path)
    data = dumps({"1": cam}, "colmap-bin").encode("latin-1")
    _, p = case_params("OPENCV")
    want = struct.pack("<Q", 1) + struct.pack("<iiQQ", 1, 4, 1920, 1080) + struct.pack("<8d", *p)
    assert data == want
    out = tmp_path / "cameras.bin"
    out.write_bytes(want)
    assert ld.read(out) == cam


@pytest.mark.parametrize(
    ("data", "match"),
    [
        (b"\x01\x00", "truncated"),
        (struct.pack("<Q", 1) + struct.pack("<iiQQ", 1, 4, 10, 10), "truncated"),
        (struct.pack("<Q", 1) + struct.pack("<iiQQ", 1, 99, 10, 10), "unknown model id 99"),
        (struct.pack("<Q", 10**15), "claims"),
        (
            struct.pack("<Q", 1)
            + struct.pack("<iiQQ", 1, 0, 10, 10)
            + struct.pack("<3d", 5, 5, 5)
            + b"x",
            "after the last",
        ),
        (
            struct.pack("<Q", 1) + struct.pack("<iiQQ", 1, 0, 10, 10) + struct.pack("<3d", 0, 5, 5),
            "fx",
        ),
        (
            struct.pack("<Q", 1) + struct.pack("<iiQQ", 1, 0, 0, 10) + struct.pack("<3d", 5, 5, 5),
            "size",
        ),
        (
            struct.pack("<Q", 1)
            + struct.pack("<iiQQ", 1, 0, 10, 10)
            + struct.pack("<3d", float("nan"), 5, 5),
            "non-finite",
        ),
        (
            struct.pack("<Q", 1) + struct.pack("<iiQQ", 1, 17, 10, 10) + struct.pack("<2d", 10, 10),
            "spherical",
        ),
    ],
)
def test_malformed_binary(data: bytes, match: str, tmp_path: Path) -> None:
    p = tmp_path / "cameras.bin"
    p.write_bytes(data)
    with pytest.raises(FormatError, match=match) as e:
        ld.read_all(p)
    assert str(p) in str(e.value)


# --- malformed text -----------------------------------------------------------------------------


@pytest.mark.parametrize(
    ("text", "match", "line"),
    [
        ("1 SIMPLE_RADIAL 800 1200 2468.36 400 600\n", "expected 4 parameters", 1),
        ("# c\n1 SIMPLE_RADIAL 800 1200 2468.36 400 600 -0.5 7\n", "expected 4 parameters", 2),
        ("1 SIMPLE_RADIAL 800\n", "CAMERA_ID MODEL WIDTH HEIGHT", 1),
        ("1 PINHOLE_X 800 1200 1 2 3\n", "unknown camera model 'PINHOLE_X'", 1),
        ("1 SIMPLE_PINHOLE 800 1200 2468.36 4o0 600\n", "SIMPLE_PINHOLE cx: expected a number", 1),
        ("1 SIMPLE_PINHOLE 800 1200 nan 400 600\n", "expected a number", 1),
        ("1 SIMPLE_PINHOLE 800 1200 1e999 400 600\n", "not a finite number", 1),
        ("1 SIMPLE_PINHOLE 800 1200 1_000 400 600\n", "expected a number", 1),
        ("1 SIMPLE_PINHOLE 800.5 1200 1000 400 600\n", "WIDTH: expected a whole number", 1),
        ("x SIMPLE_PINHOLE 800 1200 1000 400 600\n", "CAMERA_ID", 1),
        (
            "1 SIMPLE_PINHOLE 800 1200 1000 400 600\n1 SIMPLE_PINHOLE 8 12 10 4 6\n",
            "defined twice",
            2,
        ),
        ("1 SIMPLE_PINHOLE 0 1200 1000 400 600\n", "size", 1),
        ("1 SIMPLE_PINHOLE 800 1200 0 400 600\n", "fx", 1),
        ("1 EQUIRECTANGULAR 4000 2000 4000 2000\n", "spherical panorama", 1),
        ("1 FOV 752 480 455.5 456.25 370.5 242.75\n", "omega", 1),
    ],
)
def test_malformed_text(text: str, match: str, line: int, tmp_path: Path) -> None:
    p = tmp_path / "cameras.txt"
    p.write_text(text)
    with pytest.raises(FormatError, match=match) as e:
        ld.read_all(p, "colmap")
    assert f"{p}:{line}:" in str(e.value)


def test_empty_file_has_no_camera(tmp_path: Path) -> None:
    p = tmp_path / "cameras.txt"
    p.write_text(
        "# Camera list with one line of data per camera:\n"
        "#   CAMERA_ID, MODEL, WIDTH, HEIGHT, PARAMS[]\n"
    )
    assert detect(p).name == "colmap"
    with pytest.raises(FormatError, match="no camera") as e:
        ld.read_all(p)
    assert str(p) in str(e.value)


def test_truncated_sample(tmp_path: Path) -> None:
    text = (DATA / "vork_blowtorch_cameras.txt").read_text()
    p = tmp_path / "cameras.txt"
    p.write_text(text[: text.index("0.206773")])
    with pytest.raises(FormatError, match="expected 4 parameters") as e:
        ld.read_all(p)
    assert f"{p}:4:" in str(e.value)


# --- images.txt ---------------------------------------------------------------------------------

IMAGES = """# Image list with two lines of data per image:
#   IMAGE_ID, QW, QX, QY, QZ, TX, TY, TZ, CAMERA_ID, NAME
#   POINTS2D[] as (X, Y, POINT3D_ID)
# Number of images: 3, mean observations per image: 1
1 0.851773 0.0165051 0.503764 -0.142941 -0.737434 1.02973 3.74354 1 P1180141.JPG
2362.39 248.498 58396 1784.7 268.254 59027
2 0.851773 0.0165051 0.503764 -0.142941 -0.737434 1.02973 3.74354 2 sub dir/P1180142.JPG

3 1 0 0 0 0 0 0 1 P1180143.JPG
1.5 2.5 -1
"""


def model_dir(tmp_path: Path) -> Path:
    d = tmp_path / "sparse"
    d.mkdir()
    cams = {"1": one(CASES["SIMPLE_RADIAL"], tmp_path), "2": one(CASES["OPENCV"], tmp_path)}
    ld.write(cams, d / "cameras.txt")
    (d / "images.txt").write_text(IMAGES)
    return d


def test_read_colmap_images(tmp_path: Path) -> None:
    d = model_dir(tmp_path)
    assert read_colmap_images(d / "images.txt") == {
        "P1180141.JPG": "1",
        "sub dir/P1180142.JPG": "2",
        "P1180143.JPG": "1",
    }


def test_colmap_image_cameras(tmp_path: Path) -> None:
    d = model_dir(tmp_path)
    cams = ld.read_all(d / "cameras.txt")
    by_image = ld.colmap_image_cameras(d)
    assert by_image["P1180141.JPG"] == cams["1"] == by_image["P1180143.JPG"]
    assert by_image["sub dir/P1180142.JPG"] == cams["2"]
    # The binary cameras file serves as well.
    (d / "cameras.txt").unlink()
    ld.write(cams, d / "cameras.bin")
    assert ld.colmap_image_cameras(d) == by_image


def test_cameras_txt_is_read_without_images(tmp_path: Path) -> None:
    d = model_dir(tmp_path)
    (d / "images.txt").unlink()
    assert len(ld.read_all(d / "cameras.txt")) == 2
    with pytest.raises(FormatError, match=r"no images\.txt"):
        ld.colmap_image_cameras(d)


@pytest.mark.parametrize(
    ("text", "match", "line"),
    [
        ("1 0.8 0.01 0.5 -0.1 -0.7 1.0 3.7 1\n\n", "IMAGE_ID QW", 1),
        ("1 0.8 0.01 0.5 -0.1 -0.7 1.0 x 1 a.jpg\n\n", "TZ: expected a number", 1),
        ("1 0.8 0.01 0.5 -0.1 -0.7 1.0 3.7 one a.jpg\n\n", "CAMERA_ID", 1),
        ("1 1 0 0 0 0 0 0 1 a.jpg\n\n2 1 0 0 0 0 0 0 1 a.jpg\n\n", "listed twice", 3),
    ],
)
def test_malformed_images(text: str, match: str, line: int, tmp_path: Path) -> None:
    p = tmp_path / "images.txt"
    p.write_text(text)
    with pytest.raises(FormatError, match=match) as e:
        read_colmap_images(p)
    assert f"{p}:{line}:" in str(e.value)


def test_image_with_unknown_camera(tmp_path: Path) -> None:
    d = model_dir(tmp_path)
    (d / "images.txt").write_text("1 1 0 0 0 0 0 0 5 a.jpg\n\n")
    with pytest.raises(FormatError, match="camera 5") as e:
        ld.colmap_image_cameras(d)
    assert "images.txt" in str(e.value)


def test_formats_table() -> None:
    rows = {f.name: f for f in ld.formats()}
    assert rows["colmap"].read and rows["colmap"].write and rows["colmap"].multi
    assert rows["colmap-bin"].read and rows["colmap-bin"].write


# --- camera ids as COLMAP has them -----------------------------------------------------------

#: Camera ids COLMAP accepts: 0 (legal, though read_write_model.py's examples start at 1),
#: an ordinary one, and one past int32 (COLMAP's camera_t is uint32).
IDS_AS_READ = (0, 7, 3_000_000_000)
IDS_CAMERAS = "".join(
    f"{cid} PINHOLE 800 600 {700 + i} {710 + i} 400 300\n" for i, cid in enumerate(IDS_AS_READ)
)
IDS_IMAGES = "".join(
    f"{i + 1} 1 0 0 0 0 0 0 {cid} img{i}.png\n\n" for i, cid in enumerate(IDS_AS_READ)
)


def _pycolmap_model(d: Path) -> dict[int, tuple[str, list[float]]]:
    rec = pycolmap.Reconstruction(str(d))
    images = {im.name: im.camera_id for im in rec.images.values()}
    return {
        cid: (name, rec.cameras[cid].params.tolist())
        for name, cid in sorted(images.items(), key=lambda kv: kv[0])
    }


@pytest.mark.parametrize("fmt", ["colmap", "colmap-bin"])
def test_camera_ids_are_kept_as_read_pycolmap_oracle(fmt: str, tmp_path: Path) -> None:
    src = tmp_path / "src"
    src.mkdir()
    (src / "cameras.txt").write_text(IDS_CAMERAS)
    (src / "images.txt").write_text(IDS_IMAGES)
    (src / "points3D.txt").write_text("")
    want = _pycolmap_model(src)  # COLMAP's own reading: image → camera id → params
    assert sorted(want) == sorted(IDS_AS_READ)
    cams = ld.read_all(src / "cameras.txt")
    assert list(cams) == [str(c) for c in IDS_AS_READ]
    out = tmp_path / "out"
    out.mkdir()
    if fmt == "colmap":
        (out / "images.txt").write_text(IDS_IMAGES)
        (out / "points3D.txt").write_text("")
        ld.write(cams, out / "cameras.txt", format=fmt)
        assert ld.colmap_image_cameras(out)["img0.png"] == cams["0"]
    else:  # a binary model: COLMAP's own images.bin etc., lensdist's cameras.bin
        pycolmap.Reconstruction(str(src)).write_binary(str(out))
        ld.write(cams, out / "cameras.bin", format=fmt)
    # pycolmap reads what lensdist wrote with every image still on its own camera.
    assert _pycolmap_model(out) == want


def test_camera_ids_from_pycolmaps_binary(tmp_path: Path) -> None:
    src = tmp_path / "src"
    src.mkdir()
    (src / "cameras.txt").write_text(IDS_CAMERAS)
    (src / "images.txt").write_text(IDS_IMAGES)
    (src / "points3D.txt").write_text("")
    out = tmp_path / "bin"
    out.mkdir()
    pycolmap.Reconstruction(str(src)).write_binary(str(out))
    cams = ld.read_all(out / "cameras.bin")
    assert sorted(cams, key=int) == [str(c) for c in IDS_AS_READ]
    assert cams["3000000000"].fx == 702.0 and cams["0"].fx == 700.0
    # written back, the bytes are COLMAP's own, ids included
    again = tmp_path / "again.bin"
    ld.write(cams, again, format="colmap-bin")
    assert again.read_bytes() == (out / "cameras.bin").read_bytes()


def test_zero_id_name_is_kept_and_others_fill_from_one() -> None:
    cams = {"x": cam_with(None), "0": cam_with(None), "y": cam_with(None)}
    ids = [ln.split()[0] for ln in dumps(cams, "colmap").splitlines()[3:]]
    assert ids == ["1", "0", "2"]


def test_undistorted_model_with_camera_zero_still_points_at_its_camera(tmp_path: Path) -> None:
    # The case of the issue: a model whose camera id is 0, undistorted; the written
    # cameras.txt must keep id 0, or the written images.txt points nowhere.
    sparse, images, out = tmp_path / "sparse", tmp_path / "images", tmp_path / "out"
    sparse.mkdir()
    images.mkdir()
    (sparse / "cameras.txt").write_text("0 OPENCV 64 48 50 50 32 24 -0.1 0.01 0 0\n")
    (sparse / "images.txt").write_text("1 1 0 0 0 0 0 0 0 a.png\n10 10 -1\n")
    rng = np.random.default_rng(0)
    cv2.imwrite(str(images / "a.png"), (rng.random((48, 64, 3)) * 255).astype(np.uint8))
    ld.undistort_images(images, sparse, out)
    assert list(ld.read_all(out / "cameras.txt")) == ["0"]
    assert ld.colmap_image_cameras(out)["a.png"].model is None  # undistorted: a pinhole


# --- images.bin ---------------------------------------------------------------------------------

#: (image id, camera id, name) of the binary model: camera 0 is legal and kept.
BIN_IMAGES = ((1, 0, "left/0001.png"), (2, 7, "right/0001.png"), (5, 0, "left/0002.png"))


def pycolmap_binary_model(d: Path) -> pycolmap.Reconstruction:
    """A model as COLMAP's mapper writes it (binary, rigs and frames included): cameras 0
    and 7, three images in left/ and right/ with a few 2-D points, one 3-D point."""
    rec = pycolmap.Reconstruction()
    rec.add_camera_with_trivial_rig(
        pycolmap.Camera(
            model="OPENCV",
            width=64,
            height=48,
            params=[50.0, 52.0, 32.0, 24.0, -0.1, 0.02, 0.001, -0.001],
            camera_id=0,
        )
    )
    rec.add_camera_with_trivial_rig(
        pycolmap.Camera(
            model="SIMPLE_RADIAL", width=64, height=48, params=[55.0, 31.0, 23.5, 0.05], camera_id=7
        )
    )
    for iid, cid, name in BIN_IMAGES:
        pts = [
            pycolmap.Point2D(np.array(xy, float)) for xy in ((10 + iid, 20.5), (40.25, 30 + iid))
        ]
        image = pycolmap.Image(
            name=name, camera_id=cid, image_id=iid, points2D=pycolmap.Point2DList(pts)
        )
        q = np.array([0.1 * iid, 0.2, -0.3, 1.0])
        pose = pycolmap.Rigid3d(
            pycolmap.Rotation3d(q / np.linalg.norm(q)), np.array([iid, 2.0, 3.5])
        )
        rec.add_image_with_trivial_frame(image, pose)
    pid = rec.add_point3D(np.array([0.0, 0.0, 5.0]), pycolmap.Track())
    rec.add_observation(pid, pycolmap.TrackElement(1, 0))
    d.mkdir(parents=True, exist_ok=True)
    rec.write_binary(str(d))
    return rec


def test_images_bin_reads_as_pycolmap_writes_it(tmp_path: Path) -> None:
    d = tmp_path / "sparse" / "0"
    rec = pycolmap_binary_model(d)
    images = read_images_binary(d / "images.bin")
    assert sorted((im.image_id, im.camera_id, im.name) for im in images) == sorted(BIN_IMAGES)
    for im in images:
        want = rec.images[im.image_id]
        pose = want.cam_from_world()
        qx, qy, qz, qw = pose.rotation.quat  # pycolmap: x, y, z, w; images.bin: w, x, y, z
        assert im.qvec == (qw, qx, qy, qz) and im.tvec == tuple(pose.translation)
        assert np.array_equal(
            np.stack([im.points["x"], im.points["y"]], 1), [p.xy for p in want.points2D]
        )
        assert im.points["id"].tolist() == [p.point3D_id for p in want.points2D]
    # Written back, the bytes are COLMAP's own.
    assert write_images_binary(images) == (d / "images.bin").read_bytes()
    assert read_colmap_images(d / "images.bin") == {n: str(c) for _, c, n in BIN_IMAGES}
    # A binary model is a COLMAP project as a text one is: every image on its camera.
    cams = ld.read_all(d / "cameras.bin")
    assert sorted(cams) == ["0", "7"]
    by_image = ld.colmap_image_cameras(d)
    assert {n: c for n, c in by_image.items()} == {n: cams[str(c)] for _, c, n in BIN_IMAGES}
    assert colmap_image_files(d, tmp_path / "images") == {
        n: tmp_path / "images" / n for _, _, n in BIN_IMAGES
    }


def _cut(data: bytes, path: Path) -> list[tuple[bytes, str]]:
    sizes = [64 + len(im.name) + 1 + 8 + 24 * len(im.points) for im in read_images_binary(path)]
    last = 8 + sizes[0] + sizes[1]  # where the last image starts
    return [
        (data[:5], "truncated at byte 0"),
        (data[: last + 10], f"truncated at byte {last} "),
        (data[: last + 64 + 4], "no terminating NUL"),
        (data[:-7], r"truncated at byte \d+ \(2 2-D points"),
        (data + b"\0\0", "2 bytes after the last image"),
        (struct.pack("<Q", 10**12) + data[8:], "claims 1000000000000 images"),
        (data[:100], "claims 3 images in 100 bytes"),
    ]


def test_truncated_or_malformed_images_bin_is_one_line_naming_the_file(tmp_path: Path) -> None:
    d = tmp_path / "sparse"
    pycolmap_binary_model(d)
    data = (d / "images.bin").read_bytes()
    for bad, match in _cut(data, d / "images.bin"):
        (d / "images.bin").write_bytes(bad)
        with pytest.raises(FormatError, match=match) as e:
            ld.colmap_image_cameras(d)
        msg = str(e.value)
        assert msg.startswith(f"{d / 'images.bin'}: ") and "\n" not in msg
        assert "byte" in msg or "images in" in msg
    # The last image's points: the error names the image.
    (d / "images.bin").write_bytes(data[:-7])
    with pytest.raises(FormatError, match=r"image 3 \(id \d, '[a-z]+/000\d\.png'\)"):
        read_images_binary(d / "images.bin")


def test_a_folder_with_both_forms_is_read_as_colmap_reads_it(tmp_path: Path) -> None:
    # COLMAP's Reconstruction::Read takes the binary files where they are: a folder holding
    # a binary model and a stale text export of another calibration is the binary model.
    d = tmp_path / "sparse" / "0"
    rec = pycolmap_binary_model(d)
    stale = pycolmap.Reconstruction()
    stale.read_binary(str(d))
    for cam in stale.cameras.values():
        cam.params = np.asarray(cam.params) * 1.01
    stale.write_text(str(d))
    assert {p.name for p in d.iterdir()} >= {"cameras.txt", "images.txt", "cameras.bin"}
    oracle = pycolmap.Reconstruction(str(d))
    assert {i: list(c.params) for i, c in oracle.cameras.items()} == {
        i: list(c.params) for i, c in rec.cameras.items()
    }
    path, fmt = colmap_cameras_file(d)
    assert (path.name, fmt) == ("cameras.bin", "colmap-bin")
    assert colmap_images_file(d).name == "images.bin"
    cams = colmap_image_cameras(d)
    for _, cid, name in BIN_IMAGES:
        assert cams[name].fx == pytest.approx(oracle.cameras[cid].focal_length_x, rel=1e-15)


#: Two least-squares fits of the same points, made apart: they agree but for the
#: solver's round-off in an ill-conditioned fit, which moves with BLAS's thread count
#: between the suite's tests (measured: 5e-16 relative in the mean, 2e-8 in the p99 of a
#: fresh-clone CI run).
SAME_FIT_REL = 1e-6


def test_convert_fits_each_candidate_by_least_squares_once(monkeypatch):
    # ld.convert's minimax conversion and its least-squares baseline share the fits.
    from lensdist.formats import _represent
    from lensdist.formats.photomodeler import read_report

    report = DATA.parent / "photomodeler" / "glimpse_tests_CalibrationReport.txt"
    src = read_report(report, image_size=(4288, 2848))["NIKON D300 [28.00]"]
    calls = []
    real = _represent._Fit._least_squares

    def counted(*args, **kwargs):
        calls.append(args[1:])
        return real(*args, **kwargs)

    monkeypatch.setattr(_represent._Fit, "_least_squares", staticmethod(counted))
    conv = ld.convert(src, "colmap")
    assert not conv.exact and conv.lsq is not None
    assert calls and len(calls) == len(set(map(repr, calls)))
    lsq = ld.convert(src, "colmap", criterion="lsq")
    # The same fit made again apart: equal to SAME_FIT_REL.
    for field in ("mean_px", "rms_px", "p99_px", "max_px"):
        got, want = getattr(conv.lsq, field), getattr(lsq.fidelity, field)
        assert got == pytest.approx(want, rel=SAME_FIT_REL), field
    assert conv.lsq.worst == lsq.fidelity.worst
