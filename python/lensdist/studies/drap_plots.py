"""Residual plots in the style of Drap & Lefèvre's Figs. 4 and 5 (matplotlib, optional):
``lensdist invert --plot`` and ``lensdist study drap --plot``."""

from __future__ import annotations

import numpy as np

from .._plotting import _pyplot, save
from ..fitting.inverse import _round_trip, inverse_report
from ..frame import Frame
from ..model.brown import Brown

#: Grid of the residual maps: enough to show the corner structure, quick to draw.
MAP_GRID = (241, 161)
#: Floor of the log scale, below any residual a double-precision round trip reports.
LOG_FLOOR = 1e-12


def _errors(model: Brown, inverse: Brown, frame: Frame, pts: np.ndarray) -> np.ndarray:
    return _round_trip(model, inverse, pts.reshape(-1, 2)) / frame.pixel


def plot_inverse_residuals(
    model: Brown, frame: Frame, inverses: dict[str, Brown], path: str, unit: str = "px"
) -> None:
    """Top row: residual along +x from the centre of distortion to the frame border
    (Fig. 4); bottom row: the residual over the whole frame, one map per inverse (Fig. 5)."""
    plt = _pyplot()
    n = len(inverses)
    fig, axes = plt.subplots(2, max(n, 1), figsize=(5.5 * max(n, 1), 8.5), squeeze=False)
    cx, _ = frame.origin
    x = np.linspace(0.0, frame.width - cx, 1001)
    line = np.column_stack([x, np.zeros_like(x)])
    grid = frame.grid(*MAP_GRID)
    for j, (name, inv) in enumerate(inverses.items()):
        e_line = np.maximum(_errors(model, inv, frame, line), LOG_FLOOR)
        ax = axes[0][j]
        ax.semilogy(x, e_line)
        ax.set_xlabel("distance from the centre of distortion along x")
        ax.set_ylabel(f"round-trip residual ({unit})")
        ax.set_title(f"{name}: along x (Fig. 4)")
        ax.grid(True, which="both", alpha=0.3)
        e_map = _errors(model, inv, frame, grid).reshape(grid.shape[:2])
        ax = axes[1][j]
        im = ax.imshow(
            np.log10(np.maximum(e_map, LOG_FLOOR)),
            extent=(0, frame.width, frame.height, 0),
            cmap="viridis",
        )
        rep = inverse_report(model, inv, frame, grid=grid)
        ax.set_title(f"{name}: log10 residual ({unit}), max {rep.max_px:.3g} (Fig. 5)")
        fig.colorbar(im, ax=ax, shrink=0.8)
    fig.tight_layout()
    try:
        save(fig, path, dpi=110)
    finally:
        plt.close(fig)
