"""What every figure of lensdist shares (matplotlib, optional): importing pyplot with the
Agg backend and a clear error when matplotlib is missing, checking an output path before
the work, and saving atomically. The figures themselves live beside what they show:
``calib/plot.py`` (calibration), ``studies/drap_plots.py`` and ``studies/mallon.py``
(the papers' figures)."""

from __future__ import annotations

import os
from typing import Any

from ._atomic import atomic_write, check_output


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
