"""The figure of ``lensdist calibrate --plot`` (matplotlib, the ``plot`` extra): what a
calibration can be judged by at a glance — the residuals of every view, how much of the
frame the observations cover, and how well the result is known over the frame."""

from __future__ import annotations

from collections.abc import Sequence
from typing import Any

import numpy as np
from numpy.typing import NDArray

from .calibrate import Calibration

#: The figure is this many inches at DPI, so a PNG is exactly FIGSIZE × DPI pixels
#: (no tight bounding box, which would make the size depend on the labels).
FIGSIZE = (16.0, 5.0)
DPI = 100
#: Grid of the uncertainty map: smooth at any image size, ~5 ms of propagation.
UNCERTAINTY_GRID = (81, 61)
#: The longest residual arrows (their 95th percentile) are drawn this share of the image
#: width: visible without hiding the pattern.
ARROW_SHARE = 0.04
#: The uncertainty map's colours span this ratio below its maximum (log scale).
LOG_RANGE = 1e-4
#: A "nice" length for the scale key: the largest of these (px) not above the p95.
KEY_STEPS = (0.01, 0.02, 0.05, 0.1, 0.2, 0.5, 1, 2, 5, 10, 20, 50)


def _key_length(p95: float) -> float:
    fits = [s for s in KEY_STEPS if s <= p95]
    return fits[-1] if fits else KEY_STEPS[0]


def plot_calibration(
    cal: Calibration,
    image_points: Sequence[NDArray[np.float64]],
    path: str,
    *,
    title: str = "",
) -> None:
    """Three panels into ``path`` (atomically): residual vectors of every view at their
    observed points (scaled, with a key), the observed points over the image rectangle
    (coverage), and the projection's 1σ uncertainty over the frame (px)."""
    from ..plots import _pyplot, save

    plt = _pyplot()
    cam = cal.camera
    w, h = cam.size
    obs = [np.asarray(p, dtype=np.float64).reshape(-1, 2) for p in image_points]
    fig, axes = plt.subplots(1, 3, figsize=FIGSIZE, dpi=DPI, layout="constrained")
    colours = plt.get_cmap("tab20")(np.arange(len(obs)) % 20)
    try:
        _residuals(axes[0], cal, obs, colours)
        _coverage(axes[1], obs, colours, (w, h))
        _uncertainty(fig, axes[2], cal, obs)
        for ax in axes:
            # Image convention: y down, the frame's pixel edges at −0.5 and W − 0.5.
            ax.set_xlim(-0.5, w - 0.5)
            ax.set_ylim(h - 0.5, -0.5)
            ax.set_aspect("equal")
            ax.set_xlabel("u (px)")
        axes[0].set_ylabel("v (px)")
        if title:
            fig.suptitle(title)
        save(fig, path, dpi=DPI)
    finally:
        plt.close(fig)


def _residuals(ax: Any, cal: Calibration, obs: list[NDArray[np.float64]], colours: Any) -> None:
    res = np.concatenate(cal.residuals)
    lengths = np.hypot(res[:, 0], res[:, 1])
    p95 = float(np.percentile(lengths, 95)) if len(lengths) else 0.0
    w = cal.camera.width
    # quiver's scale is data units of the arrow per axis unit: p95 px → ARROW_SHARE · w.
    scale = p95 / (ARROW_SHARE * w) if p95 > 0 else 1.0
    q = None
    for v, (o, r) in enumerate(zip(obs, cal.residuals, strict=True)):
        outlier = v in cal.outlier_views
        q = ax.quiver(
            o[:, 0],
            o[:, 1],
            r[:, 0],
            r[:, 1],  # angles="xy": in data coordinates, so the flipped axis flips it
            color="red" if outlier else colours[v],
            angles="xy",
            scale_units="xy",
            scale=scale,
            width=0.004 if outlier else 0.003,
        )
    if q is not None:
        key = _key_length(p95) if p95 > 0 else 1.0
        # Inside the frame's bottom-right corner, where a target's points seldom are.
        ax.quiverkey(q, 0.93, 0.05, key, f"{key:g} px", labelpos="W", coordinates="axes")
    n_out = len(cal.outlier_views)
    ax.set_title(
        f"residuals of {len(obs)} views (RMS {cal.rms_px:.3g} px"
        + (f"; {n_out} outlier view{'s' if n_out != 1 else ''} in red)" if n_out else ")"),
        loc="left",
        fontsize=10,
    )


def _coverage(ax: Any, obs: list[NDArray[np.float64]], colours: Any, size: tuple[int, int]) -> None:
    w, h = size
    for v, o in enumerate(obs):
        ax.plot(o[:, 0], o[:, 1], ".", ms=3, color=colours[v])
    ax.add_patch(_rect(w, h))
    pts = np.concatenate(obs)
    # The share of a 10 × 10 grid of cells with at least one observation: a number for
    # what the eye reads off the panel.
    cells = np.unique(
        np.column_stack(
            [
                np.clip((pts[:, 0] + 0.5) * 10 // w, 0, 9),
                np.clip((pts[:, 1] + 0.5) * 10 // h, 0, 9),
            ]
        ),
        axis=0,
    )
    ax.set_title(
        f"coverage: {len(pts)} points, {len(cells)} % of 10 × 10 cells", loc="left", fontsize=10
    )


def _rect(w: int, h: int) -> Any:
    from matplotlib.patches import Rectangle

    return Rectangle((-0.5, -0.5), w, h, fill=False, edgecolor="black", linewidth=1.0)


def _uncertainty(fig: Any, ax: Any, cal: Calibration, obs: list[NDArray[np.float64]]) -> None:
    w, h = cal.camera.size
    x = np.linspace(-0.5, w - 0.5, UNCERTAINTY_GRID[0])
    y = np.linspace(-0.5, h - 0.5, UNCERTAINTY_GRID[1])
    grid = np.stack(np.meshgrid(x, y), axis=-1)
    sigma = cal.projection_uncertainty(grid)
    finite = np.isfinite(sigma)
    if finite.any() and np.nanmax(sigma) > 0:
        from matplotlib.colors import LogNorm

        top = float(np.nanmax(sigma))
        # Log levels: the uncertainty grows by orders of magnitude from the observed
        # middle to extrapolated corners, and a linear map would show only the corners.
        floor = max(float(np.nanmin(sigma)), top * LOG_RANGE)
        levels = np.geomspace(floor, top, 13) if top > floor else np.array([top / 2, top])
        cs = ax.contourf(
            x,
            y,
            np.where(finite, np.maximum(sigma, floor), np.nan),
            levels=levels,
            norm=LogNorm(levels[0], levels[-1]),
            cmap="viridis",
        )
        fig.colorbar(cs, ax=ax, fraction=0.035, pad=0.02, label="1σ (px)", format="%.2g")
        low = float(np.nanmin(sigma))
        title = f"projection uncertainty (1σ): {low:.2g} to {top:.2g} px"
    else:
        title = "projection uncertainty: not determined (see the warnings)"
    pts = np.concatenate(obs)
    ax.plot(pts[:, 0], pts[:, 1], ",", color="white", alpha=0.5)
    ax.set_title(title, loc="left", fontsize=10)
