"""The figure of ``lensdist calibrate --plot`` (matplotlib, the ``plot`` extra): what a
calibration can be judged by at a glance — the residuals of every view, how much of the
frame the observations cover, and how well the result is known over the frame."""

from __future__ import annotations

from collections.abc import Sequence
from typing import Any

import numpy as np
from numpy.typing import NDArray

from ._report import uncertainty_line, uncertainty_summary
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
#: No arrow is drawn longer than this share of the image width (an outlier view's
#: residuals, 10–100× the p95, would cover the panel), and none past the frame's edge:
#: such arrows are shortened along their direction, and the title says how many.
ARROW_MAX_SHARE = 0.12
#: The outlier views' colour, and the views' colours: matplotlib's tab20 without its two
#: reds, so that no view is drawn in (nearly) the outlier colour.
OUTLIER_COLOUR = "#ff0000"
_TAB20_REDS = (6, 7)


def view_colours(n: int) -> Any:
    """The colours of ``n`` views (RGBA rows), cycling through tab20 less its reds."""
    from .._plotting import _pyplot

    table = _pyplot().get_cmap("tab20")(np.arange(20))
    keep = np.array([i for i in range(20) if i not in _TAB20_REDS])
    return table[keep][np.arange(n) % len(keep)]


def arrows(
    cal: Calibration, obs: list[NDArray[np.float64]]
) -> tuple[list[NDArray[np.float64]], float, int]:
    """Each view's residual arrows in image pixels (N_v, 2), scaled so that the p95
    residual is ARROW_SHARE of the width, capped at ARROW_MAX_SHARE of it and shortened so
    that each tip stays inside the frame; the scale (px of residual per px of arrow) and
    how many were shortened."""
    w, h = cal.camera.size
    res = np.concatenate(cal.residuals) if cal.residuals else np.empty((0, 2))
    lengths = np.hypot(res[:, 0], res[:, 1])
    p95 = float(np.percentile(lengths, 95)) if len(lengths) else 0.0
    scale = p95 / (ARROW_SHARE * w) if p95 > 0 else 1.0
    lo, hi = np.array([-0.5, -0.5]), np.array([w - 0.5, h - 0.5])
    out, shortened = [], 0
    for o, r in zip(obs, cal.residuals, strict=True):
        d = r / scale
        n = np.hypot(d[:, 0], d[:, 1])
        f = np.minimum(1.0, ARROW_MAX_SHARE * w / np.where(n > 0, n, 1.0))
        # The largest f' ≤ f keeping o + f' d inside [lo, hi] on both axes.
        with np.errstate(divide="ignore", invalid="ignore"):
            room = np.where(d > 0, (hi - o) / d, np.where(d < 0, (lo - o) / d, np.inf))
        f = np.clip(np.minimum(f, room.min(axis=1)), 0.0, 1.0)
        shortened += int(np.sum(f < 1.0))
        out.append(d * f[:, None])
    return out, scale, shortened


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
    from .._plotting import _pyplot, save

    plt = _pyplot()
    cam = cal.camera
    w, h = cam.size
    obs = [np.asarray(p, dtype=np.float64).reshape(-1, 2) for p in image_points]
    fig, axes = plt.subplots(1, 3, figsize=FIGSIZE, dpi=DPI, layout="constrained")
    colours = view_colours(len(obs))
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
    drawn, scale, shortened = arrows(cal, obs)
    q = None
    for v, (o, d) in enumerate(zip(obs, drawn, strict=True)):
        outlier = v in cal.outlier_views
        # The arrows are already in pixels of the image: quiver scale 1 in data units
        # (angles="xy", so the flipped axis flips them as it flips the points).
        q = ax.quiver(
            o[:, 0],
            o[:, 1],
            d[:, 0],
            d[:, 1],
            color=OUTLIER_COLOUR if outlier else colours[v],
            angles="xy",
            scale_units="xy",
            scale=1.0,
            width=0.004 if outlier else 0.003,
        )
    res = np.concatenate(cal.residuals)
    p95 = float(np.percentile(np.hypot(res[:, 0], res[:, 1]), 95)) if len(res) else 0.0
    if q is not None:
        key = _key_length(p95) if p95 > 0 else 1.0
        # Inside the frame's bottom-right corner, where a target's points seldom are.
        ax.quiverkey(q, 0.93, 0.05, key / scale, f"{key:g} px", labelpos="W", coordinates="axes")
    n_out = len(cal.outlier_views)
    notes = []
    if n_out:
        notes.append(f"{n_out} outlier view{'s' if n_out != 1 else ''} in red")
    if shortened:
        notes.append(f"{shortened} arrow{'s' if shortened != 1 else ''} shortened")
    # Two lines: one is wider than the panel with both notes.
    ax.set_title(
        f"residuals of {len(obs)} views (RMS {cal.rms_px:.3g} px)"
        + ("\n" + "; ".join(notes) if notes else ""),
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


def _uncertainty(fig: Any, ax: Any, cal: Calibration, obs: list[NDArray[np.float64]]) -> Any:
    """The uncertainty panel; its colour levels (None when undetermined)."""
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
        # The scale starts at the figure the report quotes, the centre's (nearer the
        # principal point it falls to 0, the correction being the identity there): one
        # smallest figure in the title, the colour bar and the text report.
        mid, _ = uncertainty_summary(cal)
        floor = (
            mid
            if np.isfinite(mid) and 0 < mid < top
            else max(float(np.nanmin(sigma)), top * LOG_RANGE)
        )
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
        title = uncertainty_line(cal).replace(": ", ":\n", 1)  # the panel's width
    else:
        levels = None
        title = "projection uncertainty: not determined (see the warnings)"
    pts = np.concatenate(obs)
    ax.plot(pts[:, 0], pts[:, 1], ",", color="white", alpha=0.5)
    ax.set_title(title, loc="left", fontsize=10)
    return levels
