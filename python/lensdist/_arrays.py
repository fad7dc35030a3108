"""Validation of the arrays users hand in: shapes, dtypes and finiteness, with errors that
say what was expected."""

from __future__ import annotations

from typing import Any

import numpy as np
from numpy.typing import NDArray

Points = NDArray[np.float64]


def as_points(xy: Any, what: str = "xy") -> tuple[Points, tuple[int, ...]]:
    """Returns ``xy`` as a C-contiguous ``(N, 2)`` float64 array and its original shape.

    NumPy arrays must already be float64 (a silent cast would hide float32 precision
    loss); lists and tuples are converted.
    """
    if isinstance(xy, np.ndarray):
        if xy.dtype != np.float64:
            raise ValueError(
                f"{what}: expected a float64 array of shape (..., 2), got {xy.dtype} "
                f"with shape {xy.shape}; convert it with .astype(np.float64)"
            )
        arr = xy
    else:
        try:
            arr = np.asarray(xy, dtype=np.float64)
        except (TypeError, ValueError) as e:
            raise ValueError(f"{what}: expected numbers of shape (..., 2): {e}") from None
    if arr.ndim == 0 or arr.shape[-1] != 2:
        raise ValueError(f"{what}: expected shape (..., 2), got {arr.shape}")
    return np.ascontiguousarray(arr.reshape(-1, 2)), arr.shape


def as_coeffs(values: Any, field: str) -> tuple[float, ...]:
    """A tuple of finite floats from a scalar list; the error names the field."""
    if values is None:
        return ()
    try:
        arr = np.asarray(values, dtype=np.float64)
    except (TypeError, ValueError) as e:
        raise ValueError(f"{field}: expected a list of numbers: {e}") from None
    if arr.ndim != 1:
        raise ValueError(f"{field}: expected a flat list of numbers, got shape {arr.shape}")
    bad = np.flatnonzero(~np.isfinite(arr))
    if bad.size:
        i = int(bad[0])
        raise ValueError(f"{field}[{i}] is {arr[i]}, not a finite number")
    return tuple(float(v) for v in arr)


def as_camera_matrix(K: Any, what: str = "K") -> NDArray[np.float64]:
    """A 3×3 pinhole camera matrix [[fx, s, cx], [0, fy, cy], [0, 0, 1]]."""
    try:
        k = np.asarray(K, dtype=np.float64)
    except (TypeError, ValueError) as e:
        raise ValueError(f"{what}: expected a 3×3 camera matrix: {e}") from None
    if k.shape != (3, 3):
        raise ValueError(f"{what}: expected a 3×3 camera matrix, got shape {k.shape}")
    if not np.all(np.isfinite(k)):
        raise ValueError(f"{what}: has non-finite entries")
    if not (k[1, 0] == 0 and k[2, 0] == 0 and k[2, 1] == 0 and k[2, 2] == 1):
        raise ValueError(
            f"{what}: expected the form [[fx, s, cx], [0, fy, cy], [0, 0, 1]], got {k.tolist()}"
        )
    if k[0, 0] == 0 or k[1, 1] == 0:
        raise ValueError(f"{what}: fx and fy must be non-zero, got {k[0, 0]} and {k[1, 1]}")
    return k


#: The most threads a call may ask for (the core's cap): far past any machine's cores, far
#: short of the thousands of threads an OS refuses to start.
MAX_THREADS = 1024


def resolve_threads(threads: int | None) -> int:
    """0 asks the core for all cores."""
    if threads is None:
        return 0
    if isinstance(threads, bool) or not isinstance(threads, int | np.integer) or threads < 1:
        raise ValueError(f"threads: expected a positive integer or None, got {threads!r}")
    if threads > MAX_THREADS:
        raise ValueError(f"threads: at most {MAX_THREADS} are supported, got {threads}")
    return int(threads)
