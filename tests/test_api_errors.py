"""Bad input gets a clear error that names what was expected."""

from __future__ import annotations

import numpy as np
import pytest
from _fixtures import LEFT_D_TYPED

import lensdist as ld

LEFT = list(LEFT_D_TYPED)


@pytest.fixture
def model():
    return ld.Brown.from_opencv(LEFT)


@pytest.mark.parametrize(
    ("xy", "message"),
    [
        (np.zeros((5, 3)), r"expected shape \(\.\.\., 2\), got \(5, 3\)"),
        (np.zeros(7), r"expected shape \(\.\.\., 2\), got \(7,\)"),
        (np.float64(1.0), r"expected shape \(\.\.\., 2\), got \(\)"),
        (
            np.zeros((4, 2), np.float32),
            r"expected a float64 array of shape \(\.\.\., 2\), got float32",
        ),
        (np.zeros((4, 2), np.int64), r"got int64"),
        ([["a", "b"]], r"expected numbers of shape \(\.\.\., 2\)"),
    ],
)
def test_points_shape_and_dtype(model, xy, message):
    with pytest.raises(ValueError, match=message):
        model.undistort(xy)
    with pytest.raises(ValueError, match=message):
        model.distort(xy)


def test_lists_are_accepted(model):
    out = model.distort([[0.1, 0.2], [0.3, -0.1]])
    assert out.dtype == np.float64 and out.shape == (2, 2)


@pytest.mark.parametrize(
    ("kwargs", "message"),
    [
        ({"k": [0.1, np.nan]}, r"Brown\.k\[1\] is nan"),
        ({"p": [0.1]}, r"p must have 0, 2 \(p1, p2\) or 4"),
        ({"s": [0.1, 0.2]}, r"s must have 0 or 4"),
        ({"tilt": [0.1]}, r"tilt must have 0 or 2"),
        ({"k": [0.1], "direction": "forward"}, r'direction must be "distortion" or "correction"'),
        ({"k": [[0.1, 0.2]]}, r"Brown\.k: expected a flat list"),
    ],
)
def test_bad_parameters(kwargs, message):
    with pytest.raises(ValueError, match=message):
        ld.Brown(**kwargs)


@pytest.mark.parametrize("n", [0, 3, 6, 13, 15])
def test_from_opencv_lengths(n):
    with pytest.raises(ValueError, match=r"expected 4, 5, 8, 12 or 14 values, got"):
        ld.Brown.from_opencv([0.0] * n)


def test_from_opencv_layouts_round_trip():
    for n in (4, 5, 8, 12, 14):
        c = tuple(float(i + 1) * 1e-3 for i in range(n))
        assert ld.Brown.from_opencv(c).to_opencv() == c


@pytest.mark.parametrize(
    ("K", "message"),
    [
        (np.eye(2), r"K: expected a 3×3 camera matrix, got shape \(2, 2\)"),
        ([[1, 0, 0], [0, 1, 0], [0, 0, 2]], r"K: expected the form"),
        ([[0, 0, 0], [0, 1, 0], [0, 0, 1]], r"fx and fy must be non-zero"),
        ([[np.nan, 0, 0], [0, 1, 0], [0, 0, 1]], r"non-finite"),
    ],
)
def test_bad_camera_matrix(model, K, message):
    with pytest.raises(ValueError, match=message):
        ld.undistort_pixels([[1.0, 2.0]], K, model)


@pytest.mark.parametrize("threads", [0, -1, 1.5, True])
def test_bad_threads(model, threads):
    with pytest.raises(ValueError, match="threads: expected a positive integer"):
        model.undistort([[0.1, 0.1]], threads=threads)


def test_jacobian_wrt(model):
    with pytest.raises(ValueError, match='wrt must be "point" or "params"'):
        model.jacobian([[0.1, 0.1]], wrt="k")


def test_frozen(model):
    with pytest.raises(AttributeError):
        model.k = (0.0,)  # type: ignore[misc]


@pytest.mark.parametrize("shape", [(5, 1), (1, 5), (8, 1), (1, 14), (4,)])
def test_from_opencv_takes_opencvs_column_and_row(shape):
    # cv2.calibrateCamera returns (1, N), cv2.FileStorage's getNode().mat() (N, 1).
    n = max(shape)
    c = np.arange(1, n + 1, dtype=np.float64).reshape(shape) * 1e-3
    assert ld.Brown.from_opencv(c) == ld.Brown.from_opencv(c.ravel().tolist())


@pytest.mark.parametrize("shape", [(2, 5), (5, 2), (2, 2)])
def test_from_opencv_refuses_other_2d_shapes_naming_them(shape):
    c = np.zeros(shape)
    with pytest.raises(ValueError, match=rf"got shape \({shape[0]}, {shape[1]}\)"):
        ld.Brown.from_opencv(c)
