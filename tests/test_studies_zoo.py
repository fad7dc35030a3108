"""``ld.convert_model`` between model families over a frame (the studies are in
test_studies.py)."""

from __future__ import annotations

import numpy as np
import pytest
from _fixtures import LEFT_D_TYPED, LEFT_K_TYPED

import lensdist as ld

#: OpenCV's sample camera (samples/data/left_intrinsics.yml) on its 640 × 480 frame.
F, _, CX, CY = LEFT_K_TYPED
LEFT = ld.Brown.from_opencv(LEFT_D_TYPED)
FRAME = ld.Frame(640 / F, 480 / F, center=(CX / F, CY / F), pixel_size=1 / F)


def test_convert_to_the_same_family_is_exact():
    c = ld.convert_model(LEFT, "brown", FRAME, order=3)
    assert c.max_px < 1e-10
    np.testing.assert_allclose(c.model.params, LEFT.params, rtol=1e-9, atol=1e-15)


def test_convert_across_directions_uses_the_exact_inverse():
    # A correction polynomial fitted to OpenCV's distortion model: its undistort must
    # agree with the exact inverse to the reported error.
    c = ld.convert_model(LEFT, "polynomial", FRAME, order=10, direction="correction")
    assert c.model.direction == "correction"
    p = FRAME.grid(40, 30).reshape(-1, 2)
    err = np.hypot(*(c.model.undistort(p) - LEFT.undistort(p)).T) / FRAME.pixel
    assert err.max() <= c.max_px * 1.01
    assert c.mean_px <= c.p99_px <= c.max_px
    # The decentering makes a radial target worse than a polynomial one.
    radial = ld.convert_model(LEFT, "radial", FRAME, order=6, direction="correction")
    assert radial.mean_px > c.mean_px


def test_convert_reports_a_fold_in_the_frame():
    folds = ld.Brown(k=[-0.3])
    with pytest.raises(ValueError, match="fold"):
        ld.convert_model(folds, "polynomial", ld.Frame(3, 2), order=3)
