"""Calibration-target detection through OpenCV, the optional extra ``lensdist[opencv]``
(issue #12)."""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any


@dataclass(frozen=True)
class Detection:
    """The result of a detection (being written: issue #12)."""


def detect_chessboard(*args: Any, **kwargs: Any) -> Detection:
    """Chessboard corners with sub-pixel refinement (being written: issue #12)."""
    raise NotImplementedError("ld.detect_chessboard is being written (issue #12)")


def detect_circles(*args: Any, **kwargs: Any) -> Detection:
    """Circle-grid centres (being written: issue #12)."""
    raise NotImplementedError("ld.detect_circles is being written (issue #12)")
