"""What cv2.remap does with float maps, as docs/images.md ("Full precision") states it:
measured, not assumed. With float32 maps OpenCV 5.1's bilinear remap is the exact bilinear
value (to float32 round-off; rounded half up on integer images): positions are not
rounded to 1/32 px. The fixed-point CV_16SC2 maps (cv2.convertMaps, cv2.undistort) are
where 1/32 px (INTER_TAB_SIZE) and weights in 1/1024 hold."""

from __future__ import annotations

import cv2
import numpy as np
import pytest

N = 4096
#: Sample values span [0, RANGE): float32 round-off of a bilinear sum of them is a few
#: ulps of RANGE (ulp(200) = 1.5e-5); measured 1.9e-5.
RANGE = 200.0
FLOAT32_TOL = 8 * np.spacing(np.float32(RANGE))
#: Positions rounded to 1/32 px move a bilinear value on this noise by up to ~3.5
#: (measured 3.47): a remap that rounded them could not pass FLOAT32_TOL.
ROUNDED_AT_LEAST = 1.0


def positions() -> tuple[np.ndarray, np.ndarray]:
    """(64, 64) float32 x and y maps at fractions k/4096 of a pixel (far below 1/32)."""
    k = np.arange(N)
    x = 10 + k % 40 + (k % 4096) / 4096.0
    y = 10 + (k // 40) % 40 + ((k * 37) % 4096) / 4096.0
    return x.astype(np.float32).reshape(64, 64), y.astype(np.float32).reshape(64, 64)


def bilinear(img: np.ndarray, mx: np.ndarray, my: np.ndarray, step: float = 0.0) -> np.ndarray:
    """Exact bilinear interpolation in float64 (with ``step``: fractions rounded to it)."""
    x, y = mx.astype(np.float64), my.astype(np.float64)
    ix, iy = np.floor(x).astype(int), np.floor(y).astype(int)
    ax, ay = x - ix, y - iy
    if step:
        ax, ay = np.round(ax / step) * step, np.round(ay / step) * step
    v = img.astype(np.float64)
    return (
        v[iy, ix] * (1 - ax) * (1 - ay)
        + v[iy, ix + 1] * ax * (1 - ay)
        + v[iy + 1, ix] * (1 - ax) * ay
        + v[iy + 1, ix + 1] * ax * ay
    )


def test_float_maps_are_exact_bilinear_on_float32_images() -> None:
    img = (np.random.default_rng(0).random((64, 64)) * RANGE).astype(np.float32)
    mx, my = positions()
    got = cv2.remap(img, mx, my, cv2.INTER_LINEAR).astype(np.float64)
    assert np.abs(got - bilinear(img, mx, my)).max() <= FLOAT32_TOL
    assert np.abs(got - bilinear(img, mx, my, 1 / 32)).max() >= ROUNDED_AT_LEAST


@pytest.mark.parametrize("dtype", [np.uint8, np.uint16])
def test_float_maps_are_exact_bilinear_rounded_on_integer_images(dtype: type) -> None:
    img = np.random.default_rng(1).integers(0, 256, (64, 64)).astype(dtype)
    mx, my = positions()
    exact = bilinear(img, mx, my)
    got = cv2.remap(img, mx, my, cv2.INTER_LINEAR).astype(np.float64)
    assert np.array_equal(got, np.floor(exact + 0.5))  # rounded half up
    # The fixed-point maps round positions to 1/32 px: several grey levels off.
    m1, m2 = cv2.convertMaps(mx, my, cv2.CV_16SC2)
    fixed = cv2.remap(img, m1, m2, cv2.INTER_LINEAR).astype(np.float64)
    assert np.abs(fixed - exact).max() >= 1 + ROUNDED_AT_LEAST
