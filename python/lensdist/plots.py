"""Residual plots in the style of Drap & Lefèvre's Figs. 4 and 5 (matplotlib, optional)."""

from __future__ import annotations

import os
from typing import Any

import numpy as np

from ._atomic import atomic_write, check_output
from .brown import Brown
from .frame import Frame
from .inverse_fit import inverse_report

#: Grid of the residual maps: enough to show the corner structure, quick to draw.
MAP_GRID = (241, 161)
#: Floor of the log scale, below any residual a double-precision round trip reports.
LOG_FLOOR = 1e-12


def check_plot(path: str) -> None:
    """Fails now, before the work, if ``path`` cannot take a plot: no matplotlib, a format
    matplotlib does not write, a missing directory."""
    plt = _pyplot()
    fmt = _format(path)
    supported = plt.figure().canvas.get_supported_filetypes()
    plt.close("all")
    if fmt not in supported:
        raise ValueError(
            f"cannot plot to {path}: matplotlib writes {', '.join(sorted(supported))}, not {fmt}"
        )
    check_output(path)


def _format(path: str) -> str:
    """The plot format from the name, PNG when it has no extension."""
    return os.path.splitext(path)[1].lstrip(".").lower() or "png"


def save(fig: Any, path: str, **kwargs: Any) -> None:
    """``fig.savefig`` into exactly ``path`` (matplotlib would append an extension to a
    name without one), atomically."""
    with atomic_write(path, "wb") as f:
        fig.savefig(f, format=_format(path), **kwargs)


def _pyplot() -> Any:
    try:
        import matplotlib

        matplotlib.use("Agg")
        import matplotlib.pyplot as plt
    except ImportError:
        raise ImportError(
            "--plot needs matplotlib: pip install 'lensdist[plot]' (or pip install matplotlib)"
        ) from None
    return plt


def _errors(model: Brown, inverse: Brown, frame: Frame, pts: np.ndarray) -> np.ndarray:
    from .inverse_fit import _round_trip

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
