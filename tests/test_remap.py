"""ld.remap, ld.undistort_image, ld.distort_image: OpenCV's cv2.remap as the oracle, an
analytic image for accuracy, the fused path equal to map + remap, dtypes, channels,
strides, threads and bad input."""

from __future__ import annotations

import cv2
import numpy as np
import pytest
from _fixtures import LEFT_YML

import lensdist as ld
from lensdist.image.remap import BORDERS, INTERPOLATIONS

#: cv2.remap and lensdist compute the kernels' weights and sums in different arithmetic
#: (the order of the sums, OpenCV's fixed-point weights for 8-bit images) and round the
#: result to the sample type; on 8-bit images the difference is at most one grey level
#: (issue #11, point 6). (Positions are not rounded to 1/32 px with float maps: that is the
#: fixed-point CV_16SC2 maps only, tests/test_opencv_remap_precision.py.)
OPENCV_GREY_LEVELS = 1
#: Analytic image: pixels of the ideal image farther than this from the frame's
#: undistorted border are compared (their taps all lie inside the distorted frame).
MARGIN_PX = 4
#: Least RMSE ratio of OpenCV's cubic (a = −0.75) to Keys' (a = −0.5) on the pattern below
#: (measured 8.5).
KEYS_GAIN = 5.0


def camera() -> ld.Camera:
    return ld.read(LEFT_YML)


def noise(shape: tuple[int, ...], dtype: type, seed: int = 0) -> np.ndarray:
    rng = np.random.default_rng(seed)
    if dtype is np.float32:
        return rng.random(shape).astype(np.float32)
    top = np.iinfo(dtype).max
    return rng.integers(0, top + 1, shape).astype(dtype)


CV_INTER = {"nearest": cv2.INTER_NEAREST, "bilinear": cv2.INTER_LINEAR, "bicubic": cv2.INTER_CUBIC}


@pytest.mark.parametrize(
    ("dtype", "channels"),
    [(np.uint8, 3), (np.uint8, 1), (np.uint16, 1), (np.float32, 4), (np.uint8, 4)],
)
def test_nearest_equals_opencv(dtype: type, channels: int) -> None:
    cam = camera()
    img = noise((480, 640, channels) if channels > 1 else (480, 640), dtype)
    m = ld.undistort_map(cam)
    want = cv2.remap(img, m[..., 0], m[..., 1], cv2.INTER_NEAREST)
    got = ld.remap(img, m, "nearest")
    assert got.dtype == img.dtype and got.shape == img.shape
    assert np.array_equal(got, want)


@pytest.mark.parametrize("interpolation", ["bilinear", "bicubic"])
@pytest.mark.parametrize("channels", [1, 3])
def test_smooth_kernels_within_a_grey_level_of_opencv(interpolation: str, channels: int) -> None:
    cam = camera()
    img = noise((480, 640, channels) if channels > 1 else (480, 640), np.uint8, seed=1)
    m = ld.undistort_map(cam)
    want = cv2.remap(img, m[..., 0], m[..., 1], CV_INTER[interpolation])
    # OpenCV's cubic has a = −0.75; ours defaults to Keys' −0.5.
    got = ld.remap(img, m, interpolation, cubic_a=-0.75)
    diff = np.abs(got.astype(int) - want.astype(int))
    assert diff.max() <= OPENCV_GREY_LEVELS
    # Nearly every pixel is identical: the arithmetic's last bits move few across a level.
    assert (diff > 0).mean() < 0.01


def render(cam: ld.Camera, f: object) -> np.ndarray:
    """``f`` (a function of ideal pixel coordinates of cam.pinhole()) rendered exactly at
    every pixel of the distorted image: each pixel's ideal position is its exact inverse."""
    h, w = cam.height, cam.width
    uv = np.stack(np.meshgrid(np.arange(w, dtype=float), np.arange(h, dtype=float)), -1)
    ideal = cam.undistort_pixels(uv.reshape(-1, 2)).reshape(h, w, 2)
    return f(ideal[..., 0], ideal[..., 1]).astype(np.float32)  # type: ignore[operator]


def pattern(x: np.ndarray, y: np.ndarray) -> np.ndarray:
    # Band-limited: the shortest period (~9 px along the diagonal) is far above 2 px.
    return (
        0.5
        + 0.2 * np.sin(2 * np.pi * x / 13.0 + 0.3)
        + 0.15 * np.cos(2 * np.pi * (x + y) / 17.0)
        + 0.1 * np.sin(2 * np.pi * y / 11.0 + 1.1)
    )


def test_analytic_image_is_recovered_better_than_opencv() -> None:
    cam = camera()
    distorted = render(cam, pattern)
    h, w = cam.height, cam.width
    xs, ys = np.meshgrid(np.arange(w, dtype=float), np.arange(h, dtype=float))
    truth = pattern(xs, ys)
    m = ld.undistort_map(cam)
    inside = (
        (m[..., 0] > MARGIN_PX)
        & (m[..., 0] < w - 1 - MARGIN_PX)
        & (m[..., 1] > MARGIN_PX)
        & (m[..., 1] < h - 1 - MARGIN_PX)
    )
    fixed1, fixed2 = cv2.convertMaps(m[..., 0], m[..., 1], cv2.CV_16SC2)

    def rmse(img: np.ndarray) -> float:
        return float(np.sqrt(np.mean((img[inside] - truth[inside]) ** 2)))

    errors = {}
    for name in ("bilinear", "bicubic"):
        ours = rmse(ld.undistort_image(distorted, cam, interpolation=name))
        cv_float = rmse(cv2.remap(distorted, m[..., 0], m[..., 1], CV_INTER[name]))
        cv_fixed = rmse(cv2.remap(distorted, fixed1, fixed2, CV_INTER[name]))
        errors[name] = (ours, cv_float, cv_fixed)
        assert ours <= cv_float, (name, ours, cv_float)
        assert ours < cv_fixed, (name, ours, cv_fixed)
    # Keys' a = −0.5 against OpenCV's −0.75: 8.5× smaller RMSE on this pattern (periods
    # 11–17 px; the gap grows as the image gets smoother, −0.75 being only first-order).
    ours_cubic, cv_cubic, _ = errors["bicubic"]
    assert cv_cubic / ours_cubic > KEYS_GAIN, errors
    # Lanczos-3 is the most accurate of all on band-limited content.
    lanczos = rmse(ld.undistort_image(distorted, cam, interpolation="lanczos3"))
    assert lanczos < errors["bilinear"][0], (lanczos, errors)


@pytest.mark.parametrize("interpolation", INTERPOLATIONS)
@pytest.mark.parametrize("border", BORDERS)
def test_one_call_equals_map_then_remap(interpolation: str, border: str) -> None:
    cam = camera()
    img = noise((480, 640, 3), np.uint8, seed=2)
    new = ld.Camera((500, 400), 380.0, 380.0, 249.5, 199.5)
    want = ld.remap(img, ld.undistort_map(cam, new), interpolation, border, fill=9)
    got = ld.undistort_image(img, cam, new, interpolation=interpolation, border=border, fill=9)
    assert np.array_equal(got, want)
    want = ld.remap(img, ld.distort_map(cam), interpolation, border, fill=9)
    got = ld.distort_image(img, cam, interpolation=interpolation, border=border, fill=9)
    assert np.array_equal(got, want)


def test_distort_image_fills_pixels_with_no_ideal_point() -> None:
    folded = ld.Camera((640, 480), 500.0, 500.0, 319.5, 239.5, model=ld.Brown(k=[-1.0]))
    img = np.full((480, 640), 200, np.uint8)
    out, info = ld.distort_image(img, folded, fill=17, return_info=True)
    d = ld.distort_map(folded)
    nan = np.isnan(d[..., 0])
    assert info.inverse and info.n_invalid == nan.sum() > 0
    assert (out[nan] == 17).all()
    assert np.array_equal(out, ld.remap(img, d, fill=17))


def test_correction_model_and_pinhole_camera() -> None:
    corr = ld.Camera(
        (320, 240), 250.0, 250.0, 159.5, 119.5, model=ld.Brown(k=[-0.2], direction="correction")
    )
    img = noise((240, 320, 3), np.uint16, seed=3)
    out, info = ld.undistort_image(img, corr, interpolation="bicubic", return_info=True)
    assert info.inverse  # a correction model is inverted to undistort
    assert np.array_equal(out, ld.remap(img, ld.undistort_map(corr), "bicubic"))
    pin = corr.pinhole()
    assert np.array_equal(ld.undistort_image(img, pin, interpolation="nearest"), img)


def test_strides_threads_and_grey_images() -> None:
    cam = camera()
    rgba = noise((480, 640, 4), np.uint8, seed=4)
    rgb_view = rgba[..., :3]  # pixel stride 4, not contiguous
    flipped = np.ascontiguousarray(rgba[:, ::-1, :3])[:, ::-1]  # negative column stride
    want = ld.undistort_image(np.ascontiguousarray(rgb_view), cam, interpolation="bicubic")
    assert np.array_equal(ld.undistort_image(rgb_view, cam, interpolation="bicubic"), want)
    assert np.array_equal(ld.undistort_image(flipped, cam, interpolation="bicubic"), want)
    for threads in (1, 2):
        got = ld.undistort_image(rgb_view, cam, interpolation="bicubic", threads=threads)
        assert np.array_equal(got, want)
    grey = noise((480, 640), np.float32, seed=5)
    out = ld.undistort_image(grey, cam)
    assert out.shape == (480, 640) and out.dtype == np.float32
    assert np.array_equal(out, ld.undistort_image(grey[..., None], cam)[..., 0])


def test_crop_and_full_new_cameras() -> None:
    cam = camera()
    img = np.full((480, 640), 200, np.uint8)
    # "crop": every pixel has a source inside the frame, so none gets the fill value.
    out = ld.undistort_image(img, cam, "crop", interpolation="nearest", fill=0)
    assert (out == 200).all()
    # "full": every source pixel is kept, so the corners of the output are fill.
    full = ld.undistort_image(img, cam, "full", interpolation="nearest", fill=0)
    assert (full == 0).any() and (full == 200).mean() > 0.8


@pytest.mark.parametrize(
    ("call", "message"),
    [
        (lambda c: ld.undistort_image(np.zeros((480, 640)), c), "dtype"),
        (lambda c: ld.undistort_image(np.zeros((48, 64), np.uint8), c), "640 × 480"),
        (lambda c: ld.undistort_image(np.zeros((480, 640, 3, 1), np.uint8), c), "shape"),
        (lambda c: ld.undistort_image(np.zeros((480, 640), np.uint8), c, "wide"), "new_camera"),
        (
            lambda c: ld.undistort_image(np.zeros((480, 640), np.uint8), c, interpolation="area"),
            "interpolation",
        ),
        (lambda c: ld.undistort_image(np.zeros((480, 640), np.uint8), c, border="wrap"), "border"),
        (lambda c: ld.undistort_image(np.zeros((480, 640), np.uint8), c, fill=np.nan), "fill"),
        (lambda c: ld.remap(np.zeros((4, 4), np.uint8), np.zeros((4, 4, 3))), "(H, W, 2)"),
        (lambda c: ld.remap(np.zeros((0, 4), np.uint8), np.zeros((4, 4, 2))), "shape"),
    ],
)
def test_bad_input_is_named(call: object, message: str) -> None:
    with pytest.raises(ValueError, match=message.replace("(", r"\(").replace(")", r"\)")):
        call(camera())  # type: ignore[operator]
