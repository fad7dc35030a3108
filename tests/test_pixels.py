"""Pixels through a camera matrix, against OpenCV, including a new camera matrix."""

from __future__ import annotations

import cv2
import numpy as np
from _fixtures import LEFT_D_TYPED, LEFT_MATRIX_TYPED

import lensdist as ld

#: Both sides converge to round-off in pixels (f ≈ 536 px).
AGREE_PX = 1e-9

K = np.array(LEFT_MATRIX_TYPED)
D = list(LEFT_D_TYPED)


def _uv():
    g = np.stack(np.meshgrid(np.linspace(0, 640, 17), np.linspace(0, 480, 13)), -1)
    return g.reshape(-1, 2).astype(np.float64)


def _cv(uv, P):
    crit = (cv2.TERM_CRITERIA_COUNT | cv2.TERM_CRITERIA_EPS, 1000, 1e-15)
    out = cv2.undistortPoints(uv.reshape(-1, 1, 2), K, np.array(D), P=P, criteria=crit)
    return out.reshape(-1, 2)


def test_undistort_pixels_with_and_without_new_K():
    m = ld.Brown.from_opencv(D)
    uv = _uv()
    np.testing.assert_allclose(ld.undistort_pixels(uv, K, m), _cv(uv, K), atol=AGREE_PX, rtol=0)
    new_K = np.array([[400.0, 0.0, 320.0], [0.0, 410.0, 240.0], [0.0, 0.0, 1.0]])
    got = ld.undistort_pixels(uv, K, m, new_K)
    np.testing.assert_allclose(got, _cv(uv, new_K), atol=AGREE_PX, rtol=0)
    # distort_pixels is its inverse, from the new camera's pixels back to K's.
    np.testing.assert_allclose(ld.distort_pixels(got, K, m, new_K), uv, atol=AGREE_PX, rtol=0)


def test_skewed_camera_matrix_round_trip():
    m = ld.Brown.from_opencv(D)
    Ks = K.copy()
    Ks[0, 1] = 2.5
    uv = _uv()
    back = ld.distort_pixels(ld.undistort_pixels(uv, Ks, m), Ks, m)
    np.testing.assert_allclose(back, uv, atol=AGREE_PX, rtol=0)


def test_correction_model_in_pixels():
    # A correction model's undistort is its own formula; distort_pixels inverts it.
    m = ld.Brown(k=[0.2, -0.05], p=[1e-3, -2e-3], direction="correction")
    uv = _uv()
    ideal, info = ld.undistort_pixels(uv, K, m, return_info=True)
    assert info.iterations.max() == 0
    np.testing.assert_allclose(ld.distort_pixels(ideal, K, m), uv, atol=AGREE_PX, rtol=0)
