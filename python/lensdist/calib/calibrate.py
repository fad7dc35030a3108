"""Planar-target calibration with any distortion model of the zoo (issue #12): Zhang's
closed-form start, then a sparse Levenberg–Marquardt over intrinsics, distortion and poses."""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any


@dataclass(frozen=True)
class Calibration:
    """The result of :func:`calibrate` (being written: issue #12)."""


def calibrate(*args: Any, **kwargs: Any) -> Calibration:
    """Calibrate a camera from planar-target observations (being written: issue #12)."""
    raise NotImplementedError("ld.calibrate is being written (issue #12)")
