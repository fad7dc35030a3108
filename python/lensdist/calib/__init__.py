"""Calibration from observations: planar targets (:mod:`.calibrate`), plumb lines
(:mod:`.plumb`) and target detection through OpenCV (:mod:`.detect`)."""

from __future__ import annotations

from .calibrate import Calibration, Pose, calibrate, parse_model
from .detect import Detection, detect_chessboard, detect_circles, target_points
from .plumb import PlumbLineWarning, Straightness, fit_plumb_line, straightness

__all__ = [
    "Calibration",
    "Detection",
    "PlumbLineWarning",
    "Pose",
    "Straightness",
    "calibrate",
    "detect_chessboard",
    "detect_circles",
    "fit_plumb_line",
    "parse_model",
    "straightness",
    "target_points",
]
