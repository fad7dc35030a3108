"""Plumb lines: the straightness of point sets that should be straight, and distortion
estimated from lines alone (issue #12)."""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any


@dataclass(frozen=True)
class Straightness:
    """The result of :func:`straightness` (being written: issue #12)."""


def straightness(*args: Any, **kwargs: Any) -> Straightness:
    """Distances of points to their lines' best fits (being written: issue #12)."""
    raise NotImplementedError("ld.straightness is being written (issue #12)")


def fit_plumb_line(*args: Any, **kwargs: Any) -> Any:
    """A distortion model from plumb lines alone (being written: issue #12)."""
    raise NotImplementedError("ld.fit_plumb_line is being written (issue #12)")
