"""Target detection through OpenCV (lensdist.calib.detect): OpenCV's own chessboard
images, a rendered circle grid with known centres, and the errors."""

from __future__ import annotations

import dataclasses
import sys
from pathlib import Path

import cv2
import numpy as np
import pytest
from _fixtures import LEFT_YML

import lensdist as ld

ROOT = Path(__file__).resolve().parent.parent
LEFT = sorted((ROOT / "examples" / "left").glob("left*.jpg"))
CSV = ROOT / "tests" / "data" / "left01_corners.csv"

#: The CSV prints 4 decimals: our corners rounded to 4 decimals must equal it exactly,
#: and differ from it by at most half its last digit.
CSV_DECIMALS = 4
CSV_HALF_DIGIT = 0.5e-4
#: Rendered circles are exact to the supersampling (8 × 8 per pixel); OpenCV's blob
#: centres came within 0.03 px of the truth: the brief's bound.
CIRCLE_TOL_PX = 0.05
#: Corners of left01 undistorted by OpenCV's calibration of these images lie on a
#: homography of the target to 0.38 px (its per-view RMS is 0.19 px): a bound that holds
#: with the right order and fails by orders of magnitude with any other.
HOMOGRAPHY_TOL_PX = 0.5


def _homography_residual(obj: np.ndarray, img: np.ndarray) -> float:
    h, _ = cv2.findHomography(obj[:, :2], img, 0)
    p = np.c_[obj[:, :2], np.ones(len(obj))] @ h.T
    return float(np.hypot(*(p[:, :2] / p[:, 2:] - img).T).max())


def render_circles(centres: np.ndarray, radius: float, size=(640, 480), ss=8) -> np.ndarray:
    """Dark discs on white, each pixel's value its uncovered area (ss × ss samples)."""
    w, h = size
    cover = np.zeros((h, w))
    off = (np.arange(ss) + 0.5) / ss - 0.5
    for cx, cy in centres:
        x0, x1 = int(np.floor(cx - radius - 1)), int(np.ceil(cx + radius + 1))
        y0, y1 = int(np.floor(cy - radius - 1)), int(np.ceil(cy + radius + 1))
        ys, xs = np.mgrid[y0 : y1 + 1, x0 : x1 + 1]
        sx = xs[..., None, None] + off[None, None, None, :]
        sy = ys[..., None, None] + off[None, None, :, None]
        inside = ((sx - cx) ** 2 + (sy - cy) ** 2 <= radius**2).mean(axis=(2, 3))
        cover[y0 : y1 + 1, x0 : x1 + 1] = np.maximum(cover[y0 : y1 + 1, x0 : x1 + 1], inside)
    return np.clip(np.rint(255 * (1 - cover)), 0, 255).astype(np.uint8)


def _project(h: np.ndarray, obj: np.ndarray) -> np.ndarray:
    p = np.c_[obj[:, :2], np.ones(len(obj))] @ h.T
    return p[:, :2] / p[:, 2:]


# --- chessboards ----------------------------------------------------------------------


def test_left01_corners_are_the_csv():
    d = ld.detect_chessboard(LEFT[0])
    ref = np.loadtxt(CSV, delimiter=",", skiprows=3)
    assert d.found and d.points.shape == (54, 2) and d.points.dtype == np.float64
    assert np.array_equal(np.round(d.points, CSV_DECIMALS), ref)
    assert np.abs(d.points - ref).max() <= CSV_HALF_DIGIT
    assert d.pattern == (9, 6) and d.image_size == (640, 480) and d.kind == "chessboard"
    assert d.source == str(LEFT[0])


def test_all_thirteen_left_images_are_found():
    assert len(LEFT) == 13
    found = {p.name: ld.detect_chessboard(p).found for p in LEFT}
    assert found == {p.name: True for p in LEFT}


def test_array_inputs_give_the_path_corners():
    img, _ = ld.read_image(LEFT[0])
    ref = ld.detect_chessboard(LEFT[0]).points
    assert ld.detect_chessboard(img).source == ""
    for arr in (
        img,
        np.repeat(img[:, :, None], 3, axis=2),  # RGB
        np.concatenate(
            [np.repeat(img[:, :, None], 3, axis=2), np.full_like(img, 255)[:, :, None]], 2
        ),
        img[:, :, None],
        img.astype(np.uint16) * 257,
        img.astype(np.float32) / 255,
        img.astype(np.float64),
    ):
        # Each is the same picture: the 8-bit detection image is the same, and the
        # refinement is invariant to the intensity scale.
        assert np.array_equal(ld.detect_chessboard(arr).points, ref), (arr.dtype, arr.shape)


def test_a_twelve_bit_image_is_stretched_not_blackened():
    img, _ = ld.read_image(LEFT[0])
    twelve = (img.astype(np.uint16) * 16).astype(np.uint16)  # max 4080 of 65535
    assert ld.detect_chessboard(twelve).found


def test_without_refinement_the_corners_are_coarser():
    raw = ld.detect_chessboard(LEFT[0], subpix=False).points
    ref = ld.detect_chessboard(LEFT[0]).points
    moved = np.hypot(*(raw - ref).T)
    # cornerSubPix moves corners by up to a pixel here; an unrefined result equal to the
    # refined one would mean the flag is ignored.
    assert 0.1 < moved.max() < 2.0


def test_a_blank_image_is_not_found():
    d = ld.detect_chessboard(np.full((480, 640), 128, np.uint8))
    assert not d.found and d.points.shape == (0, 2) and d.points.dtype == np.float64
    assert not ld.detect_circles(np.full((480, 640), 255, np.uint8)).found


def test_detection_is_frozen():
    d = ld.detect_chessboard(LEFT[0])
    with pytest.raises(dataclasses.FrozenInstanceError):
        d.found = False  # type: ignore[misc]
    with pytest.raises(ValueError):
        d.points[0, 0] = 0.0
    assert d == ld.detect_chessboard(LEFT[0])


# --- circles --------------------------------------------------------------------------


@pytest.mark.parametrize(
    "kind, pattern, h",
    [
        ("circles", (7, 5), [[38.0, 4.0, 150.0], [-3.0, 36.0, 60.0], [2e-4, 1e-4, 1.0]]),
        (
            "asymmetric_circles",
            (4, 11),
            [[30.0, 3.0, 150.0], [-2.0, 31.0, 40.0], [2e-4, 1e-4, 1.0]],
        ),
    ],
)
def test_rendered_circle_grid_is_found_at_its_centres_in_target_order(kind, pattern, h):
    obj = ld.target_points(pattern, 1.0, kind)
    truth = _project(np.array(h), obj)
    img = render_circles(truth, 10.3)
    d = ld.detect_circles(img, pattern, symmetric=kind == "circles")
    assert d.found and d.kind == "circles" and d.points.shape == (len(obj), 2)
    # Point by point: the same order as target_points, and the blob centres on the truth.
    assert np.hypot(*(d.points - truth).T).max() < CIRCLE_TOL_PX


# --- target points --------------------------------------------------------------------


def test_target_points_layouts():
    p = ld.target_points((4, 3), 25.0)
    assert p.shape == (12, 3) and p.dtype == np.float64
    assert p[:5].tolist() == [[0, 0, 0], [25, 0, 0], [50, 0, 0], [75, 0, 0], [0, 25, 0]]
    assert p[-1].tolist() == [75, 50, 0]
    a = ld.target_points((3, 3), 1.0, "asymmetric_circles")
    assert a[:, 0].tolist() == [0, 2, 4, 1, 3, 5, 0, 2, 4]  # odd rows shifted by s
    assert a[:, 1].tolist() == [0, 0, 0, 1, 1, 1, 2, 2, 2]


def test_target_points_pair_with_the_left01_corners():
    d = ld.detect_chessboard(LEFT[0])
    ideal = ld.read(LEFT_YML).undistort_pixels(d.points)
    obj = ld.target_points(d.pattern, 25.0)
    assert _homography_residual(obj, ideal) < HOMOGRAPHY_TOL_PX
    # A pairing off by one point breaks it by far more: the test can fail. (The board's
    # own symmetries, reversed or mirrored orders, are homographies too: a homography
    # cannot tell those apart, only a pairing that is not a symmetry.)
    assert _homography_residual(np.roll(obj, 1, axis=0), ideal) > 20 * HOMOGRAPHY_TOL_PX


# --- errors ---------------------------------------------------------------------------


@pytest.mark.parametrize(
    "image, match",
    [
        (np.zeros((480, 640), np.int32), "uint8, uint16 or float image, got int32"),
        (np.zeros((480, 640), bool), "got bool"),
        (
            np.zeros((480, 640, 2), np.uint8),
            r"\(H, W, 3\|4\) RGB\(A\) image, got shape \(480, 640, 2\)",
        ),
        (np.zeros(5, np.uint8), r"got shape \(5,\)"),
        (np.full((480, 640), np.nan, np.float32), "NaN or inf"),
        (np.zeros((1, 640), np.uint8), "no room"),
        ([[0, 1], [2, 3]], "expected an image array or a path, got list"),
    ],
)
def test_bad_images_are_refused_by_name(image, match):
    with pytest.raises(ValueError, match=match):
        ld.detect_chessboard(image)


@pytest.mark.parametrize(
    "kw, match",
    [
        ({"pattern": (2, 6)}, r"pattern: expected two integers ≥ 3, got \(2, 6\)"),
        ({"pattern": (9.0, 6)}, "pattern: expected two integers"),
        ({"pattern": 9}, "pattern: expected two integers, got 9"),
        ({"window": (0, 11)}, r"window: expected two integers ≥ 1, got \(0, 11\)"),
    ],
)
def test_bad_arguments_are_refused_by_name(kw, match):
    with pytest.raises(ValueError, match=match):
        ld.detect_chessboard(np.zeros((48, 64), np.uint8), **kw)


def test_bad_target_points_arguments():
    with pytest.raises(ValueError, match="kind must be one of"):
        ld.target_points((9, 6), 1.0, "hexagons")
    with pytest.raises(ValueError, match="spacing must be positive"):
        ld.target_points((9, 6), -1.0)
    with pytest.raises(ValueError, match="spacing must be a number"):
        ld.target_points((9, 6), "25")


def test_without_opencv_the_error_says_how_to_install(monkeypatch):
    monkeypatch.setitem(sys.modules, "cv2", None)  # makes `import cv2` raise ImportError
    with pytest.raises(ImportError, match=r'pip install "lensdist\[opencv\]"'):
        ld.detect_chessboard(np.zeros((48, 64), np.uint8))
    with pytest.raises(ImportError, match=r'pip install "lensdist\[opencv\]"'):
        ld.detect_circles(np.zeros((48, 64), np.uint8))


# --- GIF and BMP ------------------------------------------------------------------------

#: Zhang's own image1.gif (tests/data/SOURCES.md): his grid of squares, which OpenCV's
#: chessboard detector takes for 7 × 7 inner corners.
ZHANG_GIF = ROOT / "tests" / "data" / "zhang1998" / "image1.gif"


def test_a_gif_is_read_as_pillow_decodes_it():
    from PIL import Image

    det = ld.detect_chessboard(ZHANG_GIF, (7, 7))
    assert det.found and det.image_size == (640, 480) and det.source == str(ZHANG_GIF)
    with Image.open(ZHANG_GIF) as im:
        rgb = np.asarray(im.convert("RGB"))
    assert ld.detect_chessboard(rgb, (7, 7)) == dataclasses.replace(det, source="")


def test_a_bmp_gives_the_corners_of_its_pixels(tmp_path):
    from PIL import Image

    rgb, _ = ld.read_image(LEFT[0])
    Image.fromarray(rgb).save(tmp_path / "left01.bmp")
    det = ld.detect_chessboard(tmp_path / "left01.bmp")
    assert det.found and np.array_equal(det.points, ld.detect_chessboard(rgb).points)


def test_other_files_are_refused_by_name(tmp_path):
    from PIL import Image

    frames = [Image.new("L", (64, 48), v) for v in (0, 255)]
    frames[0].save(tmp_path / "anim.gif", save_all=True, append_images=frames[1:])
    (tmp_path / "cut.gif").write_bytes(ZHANG_GIF.read_bytes()[:40])
    (tmp_path / "notes.txt").write_text("not an image")
    for name, match in (
        ("anim.gif", "anim.gif: an animated GIF of 2 frames, not one image"),
        ("cut.gif", "cut.gif: cannot read this GIF file"),
        ("notes.txt", "notes.txt: not a JPEG, PNG, TIFF, GIF or BMP file"),
    ):
        with pytest.raises(ValueError, match=match):
            ld.detect_chessboard(tmp_path / name)
