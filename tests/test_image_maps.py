"""ld.undistort_map / ld.distort_map: the point API at every pixel, OpenCV's maps, NaN
counting, other output cameras and thread independence."""

from __future__ import annotations

from dataclasses import replace

import numpy as np
import pytest
from _fixtures import LEFT_YML

import lensdist as ld

#: A float32 map rounds a position of a few hundred pixels to ~3e-5 px; this bounds it.
FLOAT32_TOL_PX = 1e-4
#: OpenCV computes its CV_32FC1 maps in double and rounds them: twice the float32 step
#: plus its own arithmetic.
OPENCV_TOL_PX = 1e-3


def opencv_camera() -> ld.Camera:
    return ld.read(LEFT_YML)


def correction_camera() -> ld.Camera:
    return ld.Camera(
        (640, 480),
        500.0,
        500.0,
        319.5,
        239.5,
        model=ld.Brown(k=[-0.2, 0.05], direction="correction"),
    )


def fisheye_camera() -> ld.Camera:
    kb = ld.model("kannala_brandt", [0.05, -0.01, 0.002, -0.0003])
    return ld.Camera((640, 480), 280.0, 281.0, 321.2, 238.7, model=kb)


CAMERAS = {
    "opencv": opencv_camera,
    "correction": correction_camera,
    "fisheye": fisheye_camera,
}


def pixel_grid(w: int, h: int) -> np.ndarray:
    return np.stack(np.meshgrid(np.arange(w, dtype=float), np.arange(h, dtype=float)), axis=-1)


def assert_map_equals(m: np.ndarray, expected: np.ndarray, tol: float) -> None:
    assert m.dtype == np.float32
    assert m.shape == expected.shape
    np.testing.assert_array_equal(np.isnan(m), np.isnan(expected))
    ok = ~np.isnan(expected)
    err = np.abs(m.astype(np.float64) - expected)[ok]
    assert err.size == 0 or err.max() <= tol, err.max()


@pytest.mark.parametrize("name", sorted(CAMERAS))
def test_undistort_map_is_distort_pixels(name: str) -> None:
    cam = CAMERAS[name]()
    m, info = ld.undistort_map(cam, return_info=True)
    assert_map_equals(m, cam.distort_pixels(pixel_grid(*cam.size)), FLOAT32_TOL_PX)
    assert info.n_pixels == 640 * 480
    assert info.inverse == (cam.model is not None and cam.model.direction == "correction")


@pytest.mark.parametrize("name", sorted(CAMERAS))
def test_distort_map_is_undistort_pixels(name: str) -> None:
    cam = CAMERAS[name]()
    m, info = ld.distort_map(cam, return_info=True)
    expected = cam.undistort_pixels(pixel_grid(*cam.size))
    assert_map_equals(m, expected, FLOAT32_TOL_PX)
    assert info.n_invalid == int(np.isnan(expected).any(axis=-1).sum())
    assert info.inverse == (cam.model is not None and cam.model.direction == "distortion")


def test_undistort_map_matches_opencv() -> None:
    cv2 = pytest.importorskip("cv2")
    cam = opencv_camera()
    K, D = cam.to_opencv()
    mx, my = cv2.initUndistortRectifyMap(K, D, None, K, cam.size, cv2.CV_32FC1)
    m = ld.undistort_map(cam)
    assert np.abs(m[..., 0] - mx).max() <= OPENCV_TOL_PX
    assert np.abs(m[..., 1] - my).max() <= OPENCV_TOL_PX


def test_undistort_map_matches_opencv_new_k() -> None:
    cv2 = pytest.importorskip("cv2")
    cam = opencv_camera()
    new = ld.Camera((800, 600), 450.0, 452.0, 401.0, 298.0)
    K, D = cam.to_opencv()
    mx, my = cv2.initUndistortRectifyMap(K, D, None, new.K, new.size, cv2.CV_32FC1)
    m = ld.undistort_map(cam, new)
    assert m.shape == (600, 800, 2)
    assert np.abs(m[..., 0] - mx).max() <= OPENCV_TOL_PX
    assert np.abs(m[..., 1] - my).max() <= OPENCV_TOL_PX


def fold_camera() -> ld.Camera:
    # r_d = r (1 − r²) folds at r = 1/√3 (r_d ≈ 0.385, ~190 px): the frame's corners
    # (~400 px from the centre) lie past it.
    return ld.Camera((640, 480), 500.0, 500.0, 319.5, 239.5, model=ld.Brown(k=[-1.0]))


def test_fold_inside_frame_is_nan_and_counted() -> None:
    cam = fold_camera()
    m, info = ld.distort_map(cam, return_info=True)
    bad = np.isnan(m).any(axis=-1)
    assert info.n_invalid == int(bad.sum()) > 0
    assert np.isnan(m[bad]).all()
    assert not bad[240, 320] and bad[0, 0]
    expected = cam.undistort_pixels(pixel_grid(640, 480))
    assert_map_equals(m, expected, FLOAT32_TOL_PX)
    # The correction direction of the same model: undistort_map runs the inverse.
    corr = replace(cam, model=ld.Brown(k=[-1.0], direction="correction"))
    m2, info2 = ld.undistort_map(corr, return_info=True)
    assert info2.inverse and info2.n_invalid > 0
    assert_map_equals(m2, corr.distort_pixels(pixel_grid(640, 480)), FLOAT32_TOL_PX)


@pytest.mark.parametrize("name", sorted(CAMERAS))
def test_new_camera_other_size_and_k(name: str) -> None:
    cam = CAMERAS[name]()
    new = ld.Camera((500, 333), 300.0, 310.0, 250.3, 170.1, skew=0.5)
    m = ld.undistort_map(cam, new)
    assert m.shape == (333, 500, 2)
    assert_map_equals(m, cam.distort_pixels(pixel_grid(500, 333), new), FLOAT32_TOL_PX)
    d = ld.distort_map(cam, new)
    assert d.shape == (480, 640, 2)
    assert_map_equals(d, cam.undistort_pixels(pixel_grid(640, 480), new), FLOAT32_TOL_PX)


@pytest.mark.parametrize("fn", [ld.undistort_map, ld.distort_map])
@pytest.mark.parametrize("name", [*sorted(CAMERAS), "fold"])
def test_threads_do_not_change_the_map(fn, name: str) -> None:  # type: ignore[no-untyped-def]
    cam = fold_camera() if name == "fold" else CAMERAS[name]()
    a = fn(cam, threads=1)
    b = fn(cam, threads=2)
    assert a.tobytes() == b.tobytes()


def test_pinhole_camera_map() -> None:
    cam = ld.Camera((64, 48), 50.0, 50.0, 31.5, 23.5)
    m, info = ld.undistort_map(cam, return_info=True)
    np.testing.assert_array_equal(m, pixel_grid(64, 48).astype(np.float32))
    assert info.n_invalid == 0
    new = ld.Camera((32, 24), 25.0, 25.0, 15.5, 11.5)
    assert_map_equals(ld.distort_map(cam, new), cam.undistort_pixels(pixel_grid(64, 48), new), 1e-5)


def test_centered_model_map() -> None:
    b = ld.model("division", [0.2], center=(0.01, -0.02))
    cam = ld.Camera((320, 240), 300.0, 300.0, 159.5, 119.5, model=b)
    assert_map_equals(
        ld.undistort_map(cam), cam.distort_pixels(pixel_grid(320, 240)), FLOAT32_TOL_PX
    )
    assert_map_equals(
        ld.distort_map(cam), cam.undistort_pixels(pixel_grid(320, 240)), FLOAT32_TOL_PX
    )


def test_bad_arguments() -> None:
    cam = opencv_camera()
    with pytest.raises(ValueError, match="pinhole"):
        ld.undistort_map(cam, cam)
    with pytest.raises(ValueError, match="Camera"):
        ld.distort_map("camera")  # type: ignore[call-overload]
    with pytest.raises(ValueError, match="threads"):
        ld.undistort_map(cam, threads=0)


@pytest.mark.parametrize("fit", ["same", "crop", "full"])
@pytest.mark.parametrize("interpolation", ["bilinear", "lanczos3"])
def test_distort_image_takes_the_fit_names(fit: str, interpolation: str) -> None:
    # ld.distort_image takes "same" | "crop" | "full" as ld.undistort_image and
    # distort-images --fit do: the camera the undistorted image was made in.
    cam = opencv_camera()
    new = ld.new_camera(cam, fit, interpolation=interpolation)
    ideal = np.random.default_rng(3).random((new.height, new.width), dtype=np.float32)
    got = ld.distort_image(ideal, cam, fit, interpolation=interpolation)
    assert np.array_equal(got, ld.distort_image(ideal, cam, new, interpolation=interpolation))


def test_distort_image_same_is_none() -> None:
    cam = opencv_camera()
    ideal = np.random.default_rng(4).random((cam.height, cam.width), dtype=np.float32)
    assert np.array_equal(ld.distort_image(ideal, cam, "same"), ld.distort_image(ideal, cam))
    with pytest.raises(ValueError, match="'same', 'crop' or 'full'"):
        ld.distort_image(ideal, cam, "wide")
