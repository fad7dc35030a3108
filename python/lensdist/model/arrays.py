"""Validation of the arrays users hand in: shapes, dtypes and finiteness, with errors that
say what was expected."""

from __future__ import annotations

import math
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
    flat = np.ascontiguousarray(arr.reshape(-1, 2))
    if not flat.flags.aligned:
        # The core reads the buffer as a Rust &[f64], which must be 8-byte aligned; NumPy
        # keeps a C-contiguous array that is not (np.frombuffer at an odd offset, a field of
        # a packed record array) as it is, so it is copied here, not refused.
        flat = flat.copy()
    return flat, arr.shape


#: The element types :func:`as_coeffs` converts without NumPy (``bool`` is not among them:
#: NumPy's path decides what a flag in a coefficient list means).
_PLAIN = frozenset((float, int))


def as_coeffs(values: Any, field: str) -> tuple[float, ...]:
    """A tuple of finite floats from a scalar list; the error names the field."""
    if values is None:
        return ()
    if type(values) is tuple or type(values) is list:
        # The common case, a short list of Python floats, checked without NumPy (which costs
        # microseconds per call and a model has five such groups); anything else, and any
        # non-finite value, takes the general path below and its message.
        if not values:
            return ()
        if _PLAIN.issuperset(map(type, values)):
            out = tuple(map(float, values))
            if all(map(math.isfinite, out)):
                return out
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


def as_camera_matrix(K: Any, what: str = "K") -> tuple[float, float, float, float, float]:
    """A 3×3 pinhole camera matrix [[fx, s, cx], [0, fy, cy], [0, 0, 1]] as
    ``(fx, s, cx, fy, cy)``.

    Checked on Python floats: for a 3×3 matrix that is several times faster than NumPy's
    element-wise tests, and it is on the path of every one-point call.
    """
    try:
        arr = K if isinstance(K, np.ndarray) else np.asarray(K, dtype=np.float64)
    except (TypeError, ValueError) as e:
        raise ValueError(f"{what}: expected a 3×3 camera matrix: {e}") from None
    if arr.shape != (3, 3):
        raise ValueError(f"{what}: expected a 3×3 camera matrix, got shape {arr.shape}")
    if arr.dtype.kind not in "fiu":
        raise ValueError(f"{what}: expected a 3×3 camera matrix of numbers, got {arr.dtype}")
    # Straight-line code on purpose: generators and NumPy reductions cost microseconds here.
    (fx, s, cx), (a, fy, cy), (b, c, d) = arr.tolist()
    fx, s, cx, fy, cy = float(fx), float(s), float(cx), float(fy), float(cy)
    isfinite = math.isfinite
    if not (isfinite(fx) and isfinite(s) and isfinite(cx) and isfinite(fy) and isfinite(cy)):
        raise ValueError(f"{what}: has non-finite entries")
    if not (a == 0 and b == 0 and c == 0 and d == 1):
        raise ValueError(
            f"{what}: expected the form [[fx, s, cx], [0, fy, cy], [0, 0, 1]], got {arr.tolist()}"
        )
    if fx == 0 or fy == 0:
        raise ValueError(f"{what}: fx and fy must be non-zero, got {fx} and {fy}")
    return fx, s, cx, fy, cy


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
