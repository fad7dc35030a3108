"""The image frame a model is used on, in the model's units."""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray

#: Default number of sample points over a frame: a 612 × 408 grid on a 3:2 frame, dense
#: enough that a residual map is smooth between samples, small enough for a quick report.
DEFAULT_SAMPLES = 250_000


@dataclass(frozen=True)
class Frame:
    """An image frame of ``width`` × ``height`` in the model's units.

    Frame coordinates run from the top-left corner (0, 0), x right and y down; the model's
    coordinates are frame coordinates minus ``center``, the centre of distortion, which
    defaults to the frame's middle. ``pixel_size`` is the size of one pixel in the model's
    units (mm per pixel, or 1/f for focal-normalized models) and turns residuals into
    pixels; without it residuals are reported in the model's units.
    """

    width: float
    height: float
    center: Sequence[float] | None = None
    pixel_size: float | None = None

    def __post_init__(self) -> None:
        for name in ("width", "height"):
            v = getattr(self, name)
            if not (isinstance(v, int | float | np.floating) and math.isfinite(v) and v > 0):
                raise ValueError(f"Frame.{name}: expected a positive number, got {v!r}")
            object.__setattr__(self, name, float(v))
        if self.center is not None:
            c = tuple(float(v) for v in np.asarray(self.center, dtype=np.float64).ravel())
            if len(c) != 2 or not all(math.isfinite(v) for v in c):
                raise ValueError(f"Frame.center: expected two finite numbers, got {self.center!r}")
            object.__setattr__(self, "center", c)
        ps = self.pixel_size
        if ps is not None:
            if not (isinstance(ps, int | float | np.floating) and math.isfinite(ps) and ps > 0):
                raise ValueError(f"Frame.pixel_size: expected a positive number, got {ps!r}")
            object.__setattr__(self, "pixel_size", float(ps))

    @property
    def origin(self) -> tuple[float, float]:
        """The centre of distortion in frame coordinates."""
        if self.center is None:
            return (self.width / 2, self.height / 2)
        return (float(self.center[0]), float(self.center[1]))

    @property
    def pixel(self) -> float:
        """One pixel in the model's units (1 when no pixel size is given)."""
        return 1.0 if self.pixel_size is None else self.pixel_size

    @property
    def size_px(self) -> tuple[float, float]:
        """The frame in pixels."""
        return (self.width / self.pixel, self.height / self.pixel)

    def corners(self) -> NDArray[np.float64]:
        """The four corners in model coordinates, (4, 2)."""
        cx, cy = self.origin
        c = [(0.0, 0.0), (self.width, 0.0), (self.width, self.height), (0.0, self.height)]
        return np.array([(x - cx, y - cy) for x, y in c])

    @property
    def corner_radius(self) -> float:
        """Distance from the centre of distortion to the farthest corner."""
        return float(np.max(np.hypot(*self.corners().T)))

    def grid(
        self, nx: int | None = None, ny: int | None = None, max_points: int = DEFAULT_SAMPLES
    ) -> NDArray[np.float64]:
        """A regular ``(ny, nx, 2)`` grid over the whole frame, edges and corners included,
        in model coordinates. Without ``nx``/``ny``, about ``max_points`` points at the
        frame's aspect ratio (and never more than one per pixel)."""
        if nx is None or ny is None:
            w, h = self.size_px
            n = min(float(max_points), max(w, 2.0) * max(h, 2.0))
            nx = max(2, round(math.sqrt(n * self.width / self.height)))
            ny = max(2, round(n / nx))
        if nx < 2 or ny < 2:
            raise ValueError(f"Frame.grid: expected at least 2 × 2 points, got {nx} × {ny}")
        cx, cy = self.origin
        x = np.linspace(0.0, self.width, nx) - cx
        y = np.linspace(0.0, self.height, ny) - cy
        return np.stack(np.meshgrid(x, y), axis=-1)
