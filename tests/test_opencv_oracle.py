"""OpenCV as the oracle: ``distort`` equals ``cv2.projectPoints`` and ``undistort`` agrees
with ``cv2.undistortPoints`` run to convergence, and is right where OpenCV is not."""

from __future__ import annotations

import cv2
import numpy as np
import pytest
from _fixtures import LEFT_D, LEFT_K, LEFT_SIZE

import lensdist as ld

#: The issue's bound: distort equals cv2.projectPoints to 1e-12 relative.
PROJECT_REL_TOL = 1e-12
#: OpenCV's converged result and ours are both exact up to its stopping rule (1e-15 px on
#: the reprojection): 1e-9 px leaves room for its conditioning near the frame corner.
AGREE_PX = 1e-9
#: "Converged" for OpenCV's output: it reprojects onto the input within this.
REPROJECT_PX = 1e-9
#: Ours reprojects onto the input to round-off in pixels (~1e-13 px seen at f ≈ 600).
OURS_REPROJECT_PX = 1e-10

# Real cameras where the files give them; the 12- and 14-coefficient models are synthetic
# (no public calibration at hand), sized like wide-angle fits.
CAMERAS = {
    # Kalibr, EuRoC MAV cam0 (open_vins config/euroc_mav/kalibr_imucam_chain.yaml): radtan.
    "euroc-4": (
        [-0.28340811, 0.07395907, 0.00019359, 1.76187114e-05],
        [458.654, 457.296, 367.215, 248.375],
        (752, 480),
    ),
    # OpenCV samples/data/left_intrinsics.yml.
    "opencv-left-5": (list(LEFT_D), list(LEFT_K), LEFT_SIZE),
    # An Azure Kinect colour camera's factory calibration (ROS camera_info,
    # distortion_model rational_polynomial).
    "kinect-8": (
        [
            0.5463702082633972,
            -2.601414203643799,
            0.0008451102185063064,
            -0.0003721700340975076,
            1.4684650897979736,
            0.42450839281082153,
            -2.430366039276123,
            1.4001946449279785,
        ],
        [611.9021606445312, 611.7799682617188, 637.0317993164062, 369.0512390136719],
        (1280, 720),
    ),
    "prism-12": (
        [-0.2, 0.05, 1e-3, -5e-4, -0.01, 0.01, 0.0, 0.0, 2e-3, -1e-4, -1.5e-3, 2e-4],
        [800.0, 800.0, 640.0, 360.0],
        (1280, 720),
    ),
    "tilt-14": (
        [-0.2, 0.05, 1e-3, -5e-4, -0.01, 0.01, 0.0, 0.0, 2e-3, -1e-4, -1.5e-3, 2e-4, 0.01, -0.02],
        [800.0, 800.0, 640.0, 360.0],
        (1280, 720),
    ),
}


def _K(f):
    fx, fy, cx, cy = f
    return np.array([[fx, 0, cx], [0, fy, cy], [0, 0, 1.0]])


def _frame_pixels(size, n=41):
    w, h = size
    g = np.stack(np.meshgrid(np.linspace(0, w, n), np.linspace(0, h, n)), -1)
    return g.reshape(-1, 2).astype(np.float64)


@pytest.mark.parametrize("name", CAMERAS)
def test_distort_equals_project_points(name):
    D, f, size = CAMERAS[name]
    assert len(D) in (4, 5, 8, 12, 14)
    m = ld.Brown.from_opencv(D)
    K = _K(f)
    ideal_px = _frame_pixels(size)
    x = (ideal_px - K[:2, 2]) / [K[0, 0], K[1, 1]]
    obj = np.column_stack([x, np.ones(len(x))])
    cv, _ = cv2.projectPoints(obj, np.zeros(3), np.zeros(3), np.eye(3), np.array(D))
    cv = cv.reshape(-1, 2)
    ours = m.distort(x)
    assert np.all(np.abs(ours - cv) <= PROJECT_REL_TOL * np.maximum(1.0, np.abs(cv)))
    # Same through the camera matrix, in pixels.
    cvp, _ = cv2.projectPoints(obj, np.zeros(3), np.zeros(3), K, np.array(D))
    ourp = ld.distort_pixels(ideal_px, K, m)
    assert np.all(np.abs(ourp - cvp.reshape(-1, 2)) <= PROJECT_REL_TOL * np.abs(cvp.reshape(-1, 2)))


def _cv_undistort(uv, K, D, iterations):
    crit = (cv2.TERM_CRITERIA_COUNT | cv2.TERM_CRITERIA_EPS, iterations, 1e-15)
    if iterations == 0:
        out = cv2.undistortPoints(uv.reshape(-1, 1, 2), K, np.array(D), P=K)
    else:
        out = cv2.undistortPoints(uv.reshape(-1, 1, 2), K, np.array(D), P=K, criteria=crit)
    return out.reshape(-1, 2)


@pytest.mark.parametrize("name", CAMERAS)
def test_undistort_agrees_with_converged_opencv(name):
    D, f, size = CAMERAS[name]
    m = ld.Brown.from_opencv(D)
    K = _K(f)
    uv = _frame_pixels(size)
    cv = _cv_undistort(uv, K, D, 1000)
    cv_ok = np.hypot(*(ld.distort_pixels(cv, K, m) - uv).T) <= REPROJECT_PX
    ours, info = ld.undistort_pixels(uv, K, m, return_info=True)
    assert info.converged.all(), info.summary()
    assert cv_ok.sum() > 0.9 * len(uv)
    assert np.abs(ours[cv_ok] - cv[cv_ok]).max() <= AGREE_PX
    # Wherever OpenCV did not converge, ours still reprojects onto the input.
    assert np.hypot(*(ld.distort_pixels(ours, K, m) - uv).T).max() <= OURS_REPROJECT_PX


@pytest.mark.parametrize("name", ["opencv-left-5", "kinect-8", "euroc-4"])
def test_right_where_opencv_default_is_not(name):
    D, f, size = CAMERAS[name]
    m = ld.Brown.from_opencv(D)
    K = _K(f)
    uv = _frame_pixels(size)
    cv = _cv_undistort(uv, K, D, 0)  # OpenCV's default: 5 fixed-point iterations
    cv_err = np.hypot(*(ld.distort_pixels(cv, K, m) - uv).T)
    off = cv_err > REPROJECT_PX
    assert off.sum() > 0, "the default must leave some points unconverged for this test to bite"
    ours = ld.undistort_pixels(uv, K, m)
    ours_err = np.hypot(*(ld.distort_pixels(ours, K, m) - uv).T)
    assert ours_err[off].max() <= OURS_REPROJECT_PX
    assert cv_err.max() > 1e3 * ours_err.max()


def test_opencv_default_error_near_the_border_of_a_6000x4000_frame():
    # The headline: OpenCV's default leaves a sub-pixel-to-pixel error at the corners
    # of a large frame with a mild 5-coefficient model; lensdist leaves round-off.
    D, f, _ = CAMERAS["opencv-left-5"]
    s = 6000 / 640
    K = np.array([[f[0] * s, 0, 3000.0], [0, f[1] * s, 2000.0], [0, 0, 1]])
    m = ld.Brown.from_opencv(D)
    ideal = _frame_pixels((6000, 4000), 21)
    uv = ld.distort_pixels(ideal, K, m)
    cv = _cv_undistort(uv, K, D, 0)
    ours = ld.undistort_pixels(uv, K, m)
    assert np.abs(cv - ideal).max() > 0.01
    assert np.abs(ours - ideal).max() <= 1e-9
