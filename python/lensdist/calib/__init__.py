"""Calibration from observations: planar targets (:mod:`.calibrate`), plumb lines
(:mod:`.plumb`) and target detection through OpenCV (:mod:`.detect`)."""

from __future__ import annotations

from .calibrate import Calibration, calibrate
from .detect import Detection, detect_chessboard, detect_circles, target_points
from .plumb import PlumbLineWarning, Straightness, fit_plumb_line, straightness

__all__ = [
    "Calibration",
    "Detection",
    "PlumbLineWarning",
    "Straightness",
    "calibrate",
    "detect_chessboard",
    "detect_circles",
    "fit_plumb_line",
    "straightness",
    "target_points",
]
