"""Mallon & Whelan, "Precise radial un-distortion of images": Figs. 1 and 2 reproduced.

Points on a regular grid normalized to [−0.5, 0.5]² are distorted by eq. 1,
p_d = p_u (1 + k1 r² + k2 r⁴), with k1 stepped from −0.5 to 0.5 and k2 = k1/2. At every
level each inverse form (eqs. 2, 4, 5: ``mallon2``, ``mallon4``, ``mallon5``) is
re-estimated from the (distorted, ideal) pairs by ``ld.fit`` and evaluated by its mean
Euclidean error on the perimeter points (the paper's "mean perimeter error"; the centre
is easy and would bias it). Fig. 2 adds Gaussian noise to the distorted points used for
estimation, barrel levels only, the error still against the noise-free truth.
"""

from __future__ import annotations

import csv
import io
from collections.abc import Iterator
from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray

from ..fitting.fitter import fit
from ..model.brown import Brown

#: The grid: 21 × 21 points on [−0.5, 0.5]², 80 of them on the perimeter.
GRID = 21
#: Fig. 1's levels: k1 from −0.5 to 0.5 (21 steps), k2 = k1 / 2.
LEVELS = np.linspace(-0.5, 0.5, 21)
#: Fig. 2: σ = 0.1 px in the paper, for data "normalised to 1"; we take a 640-px-wide
#: image, so σ = 0.1 / 640 in normalized units (our decision), barrel levels only.
NOISE_PX = 0.1
IMAGE_WIDTH_PX = 640.0
#: The paper's models and ours.
MODELS = {"eq2": "mallon2", "eq4": "mallon4", "eq5": "mallon5"}
CSV_COLUMNS = ("k1", "k2", "noise_sigma", "model", "mean_perimeter_error")
SEED = 2004


@dataclass(frozen=True)
class Row:
    k1: float
    k2: float
    noise_sigma: float
    model: str
    mean_perimeter_error: float


def grid() -> tuple[NDArray[np.float64], NDArray[np.bool_]]:
    t = np.linspace(-0.5, 0.5, GRID)
    pts = np.stack(np.meshgrid(t, t), axis=-1).reshape(-1, 2)
    perimeter = (np.abs(pts) == 0.5).any(axis=1)
    return pts, perimeter


def levels(
    noise: bool = False,
) -> Iterator[tuple[float, float, NDArray[np.float64], NDArray[np.float64]]]:
    """Each level's (k1, k2, distorted points, the points the fit sees): Fig. 1's, or
    with ``noise`` Fig. 2's barrel levels with the noise added (one seeded draw per
    level, in order)."""
    pts, _ = grid()
    rng = np.random.default_rng(SEED)
    sigma = NOISE_PX / IMAGE_WIDTH_PX if noise else 0.0
    for k1 in LEVELS[LEVELS < 0] if noise else LEVELS:
        k2 = k1 / 2
        d = Brown(k=[k1, k2]).distort(pts)
        d_obs = d + rng.normal(0.0, sigma, d.shape) if sigma else d
        yield float(k1), float(k2), d, d_obs


def run(noise: bool = False) -> list[Row]:
    pts, perimeter = grid()
    sigma = NOISE_PX / IMAGE_WIDTH_PX if noise else 0.0
    rows = []
    for k1, k2, d, d_obs in levels(noise):
        for label, family in MODELS.items():
            res = fit(family, d_obs, pts, direction="correction")
            err = np.hypot(*(res.model.undistort(d) - pts).T)
            rows.append(Row(k1, k2, sigma, label, float(err[perimeter].mean())))
    return rows


def to_csv(rows: list[Row]) -> str:
    buf = io.StringIO()
    w = csv.writer(buf, lineterminator="\n")
    w.writerow(CSV_COLUMNS)
    for r in rows:
        w.writerow(
            [repr(r.k1), repr(r.k2), repr(r.noise_sigma), r.model, repr(r.mean_perimeter_error)]
        )
    return buf.getvalue()


def to_markdown(rows: list[Row]) -> str:
    out = []
    for noise in sorted({r.noise_sigma for r in rows}):
        sub = [r for r in rows if r.noise_sigma == noise]
        title = "Fig. 1 (noise-free)" if noise == 0 else f"Fig. 2 (noise σ = {noise:.3g})"
        out += [
            f"### {title}: mean perimeter error, normalized units",
            "",
            "| k1 | " + " | ".join(MODELS) + " |",
            "|---" * (len(MODELS) + 1) + "|",
        ]
        for k1 in sorted({r.k1 for r in sub}):
            cells = {r.model: r.mean_perimeter_error for r in sub if r.k1 == k1}
            out.append(f"| {k1:+.2f} | " + " | ".join(f"{cells[m]:.2e}" for m in MODELS) + " |")
        out.append("")
    return "\n".join(out)


def plot(rows: list[Row], path: str) -> None:
    from .._plotting import _pyplot, save

    plt = _pyplot()
    noises = sorted({r.noise_sigma for r in rows})
    fig, axes = plt.subplots(1, len(noises), figsize=(6 * len(noises), 4.5), squeeze=False)
    for ax, noise in zip(axes[0], noises, strict=True):
        for m in MODELS:
            sub = sorted(
                (r.k1, r.mean_perimeter_error)
                for r in rows
                if r.model == m and r.noise_sigma == noise
            )
            ax.semilogy([s[0] for s in sub], [max(s[1], 1e-16) for s in sub], marker="o", label=m)
        ax.set_xlabel("k1 (k2 = k1/2)")
        ax.set_ylabel("mean perimeter error (normalized)")
        ax.set_title("Fig. 1: noise-free" if noise == 0 else f"Fig. 2: noise σ = {noise:.2g}")
        ax.grid(True, which="both", alpha=0.3)
        ax.legend()
    fig.tight_layout()
    save(fig, path, dpi=110)
    plt.close(fig)
