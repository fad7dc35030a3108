"""Ma, Chen & Moore, "Rational radial distortion models with analytical undistortion
formulae": models #0–#9 compared on the synthetic set-up of the Mallon study.

Points on [−0.5, 0.5]² are distorted by p_d = p_u (1 + k1 r² + k2 r⁴) (eq. 5 of Ma et al.,
model #0's form) at three levels; each model of Table II is fitted in the distortion
direction (ideal → distorted, as the paper estimates them) and then undistorts the
distorted points with its closed form (#1–#9; #0 by Newton). The table gives the fit's D̄
and the undistortion's mean and max error against the true ideal points, all in
normalized units, and the Newton iterations the undistortion took (0: closed form).
"""

from __future__ import annotations

import csv
import io
from dataclasses import dataclass

import numpy as np

from ..fitting.fitter import fit
from ..model.brown import Brown
from .mallon import grid

#: Distortion levels (k1; k2 = k1 / 2): mild and strong barrel, pincushion.
LEVELS = (-0.1, -0.4, 0.3)
NAMES = [f"ma{i}" for i in range(10)]
CSV_COLUMNS = ("model", "k1", "k2", "fit_mean", "undistort_mean", "undistort_max", "iterations")


@dataclass(frozen=True)
class Row:
    model: str
    k1: float
    k2: float
    fit_mean: float
    undistort_mean: float
    undistort_max: float
    iterations: int


def run() -> list[Row]:
    pts, _ = grid()
    rows = []
    for k1 in LEVELS:
        d = Brown(k=[k1, k1 / 2]).distort(pts)
        for name in NAMES:
            res = fit(name, pts, d)
            back, info = res.model.undistort(d, return_info=True)
            err = np.hypot(*(back - pts).T)
            rows.append(
                Row(
                    name,
                    k1,
                    k1 / 2,
                    res.mean_error,
                    float(np.nanmean(err)),
                    float(np.nanmax(err)),
                    int(info.iterations.max()),
                )
            )
    return rows


#: Errors below this (normalized units, points within 0.71 of the centre) are round-off:
#: model #0 contains the truth and its digits follow the last bits of the input and of
#: Newton's stopping point (1e-17 ↔ 2e-16 between two builds of the core), so the table
#: shows them as "<1e-12".
ROUNDOFF = 1e-12


def _fmt(v: float) -> str:
    return f"<{ROUNDOFF:.0e}" if v < ROUNDOFF else f"{v:.1e}"


def to_markdown(rows: list[Row]) -> str:
    out = [
        "| model | "
        + " | ".join(f"k1 = {k:+g}: fit D̄ / undistort mean / max" for k in LEVELS)
        + " | Newton its |",
        "|---" * (len(LEVELS) + 2) + "|",
    ]
    for name in NAMES:
        cells = []
        its = 0
        for k in LEVELS:
            r = next(r for r in rows if r.model == name and r.k1 == k)
            errors = (r.fit_mean, r.undistort_mean, r.undistort_max)
            cells.append(" / ".join(_fmt(v) for v in errors))
            its = max(its, r.iterations)
        out.append(f"| {name} | " + " | ".join(cells) + f" | {its} |")
    return "\n".join(out)


def to_csv(rows: list[Row]) -> str:
    buf = io.StringIO()
    w = csv.writer(buf, lineterminator="\n")
    w.writerow(CSV_COLUMNS)
    for r in rows:
        w.writerow(
            [
                r.model,
                repr(r.k1),
                repr(r.k2),
                repr(r.fit_mean),
                repr(r.undistort_mean),
                repr(r.undistort_max),
                r.iterations,
            ]
        )
    return buf.getvalue()
