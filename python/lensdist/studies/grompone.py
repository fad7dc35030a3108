"""Grompone von Gioi, Monasse, Morel & Tang, "Self-consistency and universality of camera
lens distortion models": Tables 2, 3 and 4 reproduced cell by cell.

Each distortion of Table 1 is generated on M = 5104 regularly spaced points of a
1761 × 1174 image with the centre of distortion at (880.5, 587), then corrected by every
model and order of the paper's rows (``ld.fit`` with ``direction="correction"``); each
cell is D̄ / D∞ (eqs. 15–16, measured on the undistorted points, eq. 9) in pixels.

Which points lie on the regular grid is read from Table 1's radii (undistorted →
distorted): for the radial, division and FOV distortions the distorted radius is the
image's (1084 → 1050, 991.6 → 1050, …, 501.4 → 1050), so the *distorted* points fill the
image and the undistorted ones are their exact preimages; for the polynomials the
undistorted radius is the image's (1050 → 1064, 1050 → 1075), so the undistorted points
fill it (see ``pairs`` and docs/studies.md#which-points-fill-the-image).

Table 1's OCR is damaged; what we read it as is written beside each entry of
``DISTORTIONS`` and in docs/studies.md#grompone-von-gioi-et-al.
"""

from __future__ import annotations

import csv
import io
import math
import re
import time
from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray

from ..fitting.fitter import fit
from ..model.family import exponents as _exponents
from ..model.registry import model

#: Sec. 3.1: the image and its centre of distortion.
IMAGE = (1761, 1174)
CENTER = (880.5, 587.0)
#: 5104 = 88 × 58 points, about 20 px apart, spanning the image (our reading of
#: "regularly distributed").
GRID = (88, 58)
#: Table 3: the correction starts this far from the true centre.
CENTER_OFFSET = (50.0, 50.0)
#: Table 4 (Sec. 3.4): decentering and thin prism added to every distortion, in the
#: paper's convention x += p1 (r² + 2x²) + 2 p2 x y + s1 r², y += p2 (r² + 2y²) + 2 p1 x y + s2 r²
#: (its p1/p2 are OpenCV's p2/p1), p3 = 0.
TANGENTIAL = {"p1": 4.0e-6, "p2": -2.0e-6, "s1": 3.0e-6, "s2": 1.0e-6}


def _poly_table_1(order: int) -> list[float]:
    """Table 1's polynomials in pixels: every coefficient of one degree equal (P3: cubic
    −1e-8, quadratic 2e-5; P4 adds quartic 5e-12), linear parts (0.9, 0.1) and (0.1, 0.9),
    no constant — our reading of the table's "…"."""
    per = {4: 5.0e-12, 3: -1.0e-8, 2: 2.0e-5}
    linear = {(1, 0): (0.9, 0.1), (0, 1): (0.1, 0.9)}
    a, b = [], []
    for i, j in _exponents(order):
        va, vb = linear.get((i, j), (per.get(i + j, 0.0),) * 2)
        a.append(va)
        b.append(vb)
    return a + b


#: Table 1, in pixels (family, parameters). Reading of the damaged OCR:
#: - radial and division: the second line of each entry repeats the first with its digits
#:   garbled ("k_0 = -0.5e-7" is k2, "k_0 = 1.0e-10" is k3); the radii check it: R2 maps
#:   1084 → 1050 px, R4 991.6 → 1050, D2 1083 → 1050, D4 988.7 → 1050, as the table says.
#: - FOV 3°: k0 = 1, ω = 1e-3, k2 = −2e-7, k3 = 4e-10, with f = k0 + FOV term + k2 r² + k3 r³
#:   — the only reading that maps 501.4 → 1050 px (see the `fov` model).
#: - polynomials: see `_poly_table_1`; rational: as printed.
DISTORTIONS: dict[str, tuple[str, list[float]]] = {
    "R2": ("radial", [1.0, 0.25e-4, -0.5e-7]),
    "R4": ("radial", [1.0, 0.25e-4, -0.5e-7, 1.0e-10, -1.5e-14]),
    "D2": ("division", [1.0, -0.25e-4, 0.5e-7]),
    "D4": ("division", [1.0, -0.25e-4, 0.5e-7, -1.0e-10, 1.5e-14]),
    "F3": ("fov", [1.0, 1.0e-3, -2.0e-7, 4.0e-10]),
    "P3": ("polynomial", _poly_table_1(3)),
    "P4": ("polynomial", _poly_table_1(4)),
    "Ra2": (
        "rational",
        [
            *(1e-5, 2e-5, 3e-5, 0.9, 0.1, 0.0),
            *(3e-5, 2e-5, 1e-5, 0.1, 0.9, 0.0),
            *(1e-8, 1e-8, 1e-8, 1e-4, 1e-4, 1.0),
        ],
    ),
}

#: The paper's rows: correction model and order.
CORRECTIONS: list[tuple[str, str, int]] = [
    ("R", "radial", 2),
    ("R", "radial", 4),
    ("D", "division", 2),
    ("D", "division", 4),
    ("F", "fov", 3),
    ("P", "polynomial", 3),
    ("P", "polynomial", 4),
    ("P", "polynomial", 8),
    ("P", "polynomial", 15),
    ("Ra", "rational", 2),
    ("Ra", "rational", 6),
    ("Ra", "rational", 10),
]
COLUMNS = list(DISTORTIONS)

# The paper's cells, row by row in CORRECTIONS order, columns in COLUMNS order, as the OCR
# gives them; "7e+1/2" is a cell whose max lost its exponent (the last column was cut).
_T2 = """
9e-2/8e-1 1e-1/4e-1 6e-2/5e-1 2e-1/5e-1 3e-2/1e-1 6e+1/2e+2 6e+1/2e+2 7e+1/2
2e-3/3e-2 2e-3/2e-2 8e-4/9e-3 2e-3/8e-3 8e-4/6e-3 6e+1/2e+2 6e+1/2e+2 7e+1/2
6e-2/6e-1 2e-1/6e-1 3e-2/3e-1 2e-1/1e+0 4e-2/2e-1 6e+1/2e+2 6e+1/2e+2 7e+1/2
1e-3/2e-2 1e-3/9e-3 4e-4/4e-3 1e-3/7e-3 7e-4/6e-3 6e+1/2e+2 6e+1/2e+2 7e+1/2
8e-2/3e-1 7e-2/8e-1 9e-2/4e-1 6e-2/7e-1 2e-2/2e-1 6e+1/2e+2 6e+1/2e+2 7e+1/2
6e-1/3e+0 5e-1/2e+0 5e-1/3e+0 6e-1/3e+0 2e-1/8e-1 2e-1/2e+0 7e-1/6e+0 5e-1/3
6e-1/3e+0 5e-1/2e+0 5e-1/3e+0 6e-1/3e+0 2e-1/8e-1 5e-2/6e-1 1e-1/2e+0 7e-2/6
6e-2/4e-1 2e-2/1e-1 6e-2/4e-1 2e-2/1e-1 7e-3/6e-2 7e-5/1e-3 7e-4/1e-2 4e-5/6
1e-2/6e-2 8e-3/5e-2 1e-2/6e-2 8e-3/5e-2 3e-4/1e-3 1e-7/7e-7 2e-7/3e-6 4e-7/4
5e+0/2e+1 7e+0/3e+1 5e+0/2e+1 7e+0/3e+1 4e+1/1e+3 5e-1/3e+0 4e-1/1e+0 1e-1/8
5e-2/2e-1 3e-2/2e-1 1e-1/7e-1 9e-2/7e-1 1e-1/6e-1 2e-6/3e-5 1e-4/2e-3 8e-8/9
4e-2/2e-1 2e-2/1e-1 1e-1/8e-1 9e-2/7e-1 3e-2/3e-1 8e-8/1e-6 2e-7/3e-6 4e-9/5
"""
_T3 = """
9e-2/8e-1 1e-1/4e-1 6e-2/5e-1 2e-1/5e-1 3e-2/1e-1 6e+1/2e+2 6e+1/2e+2 7e+1/2
2e-3/3e-2 2e-3/2e-2 8e-4/9e-3 2e-3/8e-3 8e-4/6e-3 6e+1/2e+2 6e+1/2e+2 7e+1/2
6e-2/6e-1 2e-1/6e-1 3e-2/3e-1 2e-1/1e+0 4e-2/2e-1 6e+1/2e+2 6e+1/2e+2 7e+1/2
1e-3/2e-2 1e-3/9e-3 4e-4/4e-3 1e-3/7e-3 2e+1/4e+1 6e+1/2e+2 6e+1/2e+2 7e+1/2
7e-1/2e+0 3e+0/2e+1 2e+0/9e+0 3e+0/2e+1 4e+1/6e+1 6e+1/2e+2 6e+1/2e+2 7e+1/2
6e-1/3e+0 5e-1/2e+0 5e-1/3e+0 6e-1/3e+0 2e-1/8e-1 2e-1/2e+0 7e-1/6e+0 5e-1/3
6e-1/3e+0 5e-1/2e+0 5e-1/3e+0 6e-1/3e+0 2e-1/8e-1 5e-2/6e-1 1e-1/2e+0 7e-2/6
6e-2/4e-1 2e-2/1e-1 6e-2/4e-1 2e-2/1e-1 7e-3/6e-2 7e-5/1e-3 7e-4/1e-2 4e-5/6
1e-2/6e-2 8e-3/5e-2 1e-2/6e-2 8e-3/5e-2 3e-4/1e-3 1e-7/7e-7 2e-7/3e-6 4e-7/4
7e+1/9e+1 7e+1/1e+2 7e+1/9e+1 7e+1/1e+2 7e+1/8e+1 7e+1/7e+1 7e+1/7e+1 7e+1/7
7e+1/7e+1 7e+1/7e+1 7e+1/7e+1 7e+1/7e+1 7e+1/7e+1 7e+1/7e+1 7e+1/7e+1 7e+1/7
7e+1/7e+1 7e+1/7e+1 7e+1/7e+1 7e+1/7e+1 7e+1/7e+1 7e+1/7e+1 7e+1/7e+1 7e+1/7
"""
_T4 = """
7e+0/3e+1 5e+0/2e+1 7e+0/3e+1 5e+0/2e+1 7e-1/2e+0 6e+1/2e+2 6e+1/2e+2 7e+1/2
7e+0/3e+1 5e+0/2e+1 7e+0/3e+1 5e+0/2e+1 7e-1/2e+0 6e+1/2e+2 6e+1/2e+2 7e+1/2
7e+0/3e+1 5e+0/2e+1 7e+0/3e+1 5e+0/1e+1 7e-1/2e+0 6e+1/2e+2 6e+1/2e+2 7e+1/2
7e+0/3e+1 5e+0/2e+1 7e+0/3e+1 5e+0/2e+1 7e-1/2e+0 6e+1/2e+2 6e+1/2e+2 7e+1/2
7e+0/3e+1 5e+0/2e+1 7e+0/3e+1 5e+0/2e+1 7e-1/2e+0 6e+1/2e+2 6e+1/2e+2 7e+1/2
6e-1/4e+0 5e-1/4e+0 5e-1/4e+0 6e-1/4e+0 2e-1/9e-1 3e-1/3e+0 8e-1/7e+0 3e-1/2
6e-1/3e+0 5e-1/2e+0 5e-1/3e+0 6e-1/3e+0 2e-1/8e-1 6e-2/7e-1 2e-1/2e+0 5e-2/4
6e-2/4e-1 2e-2/1e-1 6e-2/4e-1 2e-2/1e-1 7e-3/6e-2 1e-4/2e-3 1e-3/2e-2 1e-5/2
1e-2/6e-2 8e-3/5e-2 1e-2/6e-2 8e-3/5e-2 3e-4/2e-3 3e-7/2e-6 3e-7/6e-6 3e-7/4
5e+0/2e+1 7e+0/3e+1 5e+0/2e+1 7e+0/3e+1 3e+0/1e+1 6e-1/3e+0 4e-1/1e+0 1e-1/8
1e-1/9e-1 1e-1/8e-1 1e-1/9e-1 9e-2/8e-1 3e-2/3e-1 2e-6/3e-5 2e-4/2e-3 3e-7/5
1e-1/9e-1 1e-1/8e-1 1e-1/8e-1 9e-2/7e-1 3e-2/2e-1 8e-8/1e-6 3e-7/5e-6 3e-9/6
"""
PAPER = {2: _T2, 3: _T3, 4: _T4}
#: Cells more than this factor from the paper's are listed with a reason.
FACTOR = 3.0


def _parse(text: str) -> list[list[tuple[float, float]]]:
    rows = []
    for line in text.strip().splitlines():
        cells = []
        for cell in line.split():
            mean, mx = cell.split("/")
            # A max without an exponent lost it to the page edge: unknown.
            cells.append((float(mean), float(mx) if re.search(r"e", mx) else math.nan))
        rows.append(cells)
    return rows


def grid() -> NDArray[np.float64]:
    """The 5104 regularly spaced points spanning the image."""
    x = np.linspace(0.0, IMAGE[0] - 1.0, GRID[0])
    y = np.linspace(0.0, IMAGE[1] - 1.0, GRID[1])
    return np.stack(np.meshgrid(x, y), axis=-1).reshape(-1, 2)


def tangential(u: NDArray[np.float64]) -> NDArray[np.float64]:
    """Sec. 3.4's decentering + prism displacement at undistorted points ``u``."""
    x, y = (u - CENTER).T
    r2 = x * x + y * y
    p1, p2, s1, s2 = (TANGENTIAL[k] for k in ("p1", "p2", "s1", "s2"))
    dx = p1 * (r2 + 2 * x * x) + 2 * p2 * x * y + s1 * r2
    dy = p2 * (r2 + 2 * y * y) + 2 * p1 * x * y + s2 * r2
    return np.column_stack([dx, dy])


def _tangential_jacobian(u: NDArray[np.float64]) -> NDArray[np.float64]:
    x, y = (u - CENTER).T
    p1, p2, s1, s2 = (TANGENTIAL[k] for k in ("p1", "p2", "s1", "s2"))
    j = np.empty((len(u), 2, 2))
    j[:, 0, 0] = 6 * p1 * x + 2 * p2 * y + 2 * s1 * x
    j[:, 0, 1] = 2 * p1 * y + 2 * p2 * x + 2 * s1 * y
    j[:, 1, 0] = 2 * p2 * x + 2 * p1 * y + 2 * s2 * x
    j[:, 1, 1] = 6 * p2 * y + 2 * p1 * x + 2 * s2 * y
    return j


def distorted(name: str, u: NDArray[np.float64], table: int) -> NDArray[np.float64]:
    """The distortion ``name`` (with Sec. 3.4's tangential part in Table 4) applied to
    undistorted points ``u``."""
    family, params = DISTORTIONS[name]
    d: NDArray[np.float64] = model(family, params, direction="distortion", center=CENTER).distort(u)
    if table == 4:
        d = d + tangential(u)
    return d


#: Table 1's distortions whose distorted points fill the image (the radial ones: their
#: radii end at the image's 1050 px); the polynomial and rational ones start from it.
FILLS_DISTORTED = frozenset({"R2", "R4", "D2", "D4", "F3"})
#: Newton steps that invert a distortion with its tangential part (Table 4): from the
#: radial part's exact inverse, the tangential part (≤ 5 px) converges quadratically.
NEWTON_STEPS = 8
#: Where the preimages of the distorted grid count as exact: 1e-12 relative of the image.
NEWTON_TOL_PX = 1e-9


def undistorted(name: str, d: NDArray[np.float64], table: int) -> NDArray[np.float64]:
    """The exact preimages of distorted points ``d`` under the distortion ``name``
    (Table 4: with its tangential part, by Newton from the radial part's inverse)."""
    family, params = DISTORTIONS[name]
    m = model(family, params, direction="distortion", center=CENTER)
    u: NDArray[np.float64] = m.undistort(d)
    if table != 4:
        return u
    for _ in range(NEWTON_STEPS):
        f = m.distort(u) + tangential(u) - d
        if np.max(np.abs(f)) < NEWTON_TOL_PX:
            return u
        j = m.jacobian(u, wrt="point") + _tangential_jacobian(u)
        u = u - np.linalg.solve(j, f[:, :, None])[:, :, 0]
    raise RuntimeError(
        f"grompone: the Table 4 distortion {name} did not invert"
    )  # pragma: no cover


def pairs(name: str, table: int) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
    """The (undistorted, distorted) points of the distortion ``name`` in ``table``: the
    grid is the distorted points for the radial distortions, the undistorted ones for the
    polynomial and rational ones (``FILLS_DISTORTED``)."""
    g = grid()
    if name in FILLS_DISTORTED:
        return undistorted(name, g, table), g
    return g, distorted(name, g, table)


@dataclass(frozen=True)
class Cell:
    correction: str
    correction_order: int
    distortion: str
    distortion_order: int
    mean_px: float
    max_px: float
    paper_mean_px: float
    paper_max_px: float
    seconds: float

    def off_by(self) -> float:
        """How far our D̄ is from the paper's, as a factor ≥ 1."""
        a, b = self.mean_px, self.paper_mean_px
        if not (a > 0 and b > 0):
            return math.inf if a != b else 1.0
        return max(a / b, b / a)


def run(table: int) -> list[Cell]:
    if table not in PAPER:
        raise ValueError(f"grompone: table must be 2, 3 or 4, got {table}")
    paper = _parse(PAPER[table])
    cells = []
    for name in COLUMNS:
        u, d = pairs(name, table)
        dist_family, dist_order = re.match(r"([A-Za-z]+)(\d+)", name).groups()  # type: ignore[union-attr]
        for row, (label, family, order) in enumerate(CORRECTIONS):
            t0 = time.perf_counter()
            if table == 3:
                start = (CENTER[0] + CENTER_OFFSET[0], CENTER[1] + CENTER_OFFSET[1])
                res = fit(
                    family,
                    d,
                    u,
                    order=order,
                    direction="correction",
                    center="fit",
                    center_init=start,
                )
            else:
                res = fit(family, d, u, order=order, direction="correction", center=CENTER)
            pm, px = paper[row][COLUMNS.index(name)]
            cells.append(
                Cell(
                    label,
                    order,
                    dist_family,
                    int(dist_order),
                    res.mean_error,
                    res.max_error,
                    pm,
                    px,
                    time.perf_counter() - t0,
                )
            )
    return cells


#: D̄ and D∞ below this are round-off of kilopixel coordinates (≈ 1e-13 relative, where
#: the order-10 rational and order-15 polynomial fits of the polynomial and rational
#: distortions end): their digits change with the last bit of the input and the platform's
#: BLAS (2e-13 ↔ 5e-13 measured), so the table shows them as "<1e-10".
ROUNDOFF_PX = 1e-10


#: The cells whose printed digit follows the platform, as (table, row, column, value):
#: the row and column as the markdown labels them, the value "D̄" or "D∞". Least squares
#: minimizes the sum of squares, so D̄ is what the fit settles and D∞ only comes with it:
#: these rational fits end (converged, not capped) in a flat, ill-conditioned valley
#: where the mean agrees between machines but the point along the valley, and with it the
#: max, moves with the order of the sums in OpenBLAS's kernels, which OpenBLAS picks for
#: the CPU. Measured on one 2-core AMD EPYC (AVX2), all else the same bits: Table 2's
#: Ra 6° on F 3° has D∞ 5.7e-3 with the Haswell kernels OpenBLAS picks there, 4.3e-3 with
#: its Sandybridge ones (OPENBLAS_CORETYPE) and 4e-3 on the AVX-512 machine that made the
#: docs; Table 3's Ra 10° on D 2° has 7.7e-3 and 7.5e-3 (8e-3 and 7e-3 printed). The
#: BLAS thread count and the Rust kernels' SIMD path (baseline, AVX2) change no bit. The
#: docs check (studies/docs.py) holds these cells to PLATFORM_FACTOR of the documented
#: digit and every other character of the block exactly
#: (docs/studies.md#cells-that-follow-the-platform).
PLATFORM_CELLS: frozenset[tuple[int, str, str, str]] = frozenset(
    {(2, "Ra 6°", "F3°", "D∞"), (3, "Ra 10°", "D2°", "D∞")}
)
#: How far a platform-dependent cell may be from the documented value (either way).
PLATFORM_FACTOR = 2.0


def platform_cells(table: int) -> list[tuple[str, str, int]]:
    """Table ``table``'s platform-dependent cells as (row label, column label, index of
    the value in the cell's "D̄/D∞ (paper D̄/paper D∞)": 0 for D̄, 1 for D∞)."""
    return sorted(
        (row, col, 0 if which == "D̄" else 1) for t, row, col, which in PLATFORM_CELLS if t == table
    )


def _e(v: float) -> str:
    if math.isnan(v):
        return "—"
    if v < ROUNDOFF_PX:
        return "<" + _e(ROUNDOFF_PX)
    return f"{v:.0e}".replace("e-0", "e-").replace("e+0", "e+")


def timing(cells: list[Cell]) -> str:
    """How long the table's fits took (not part of the table: it changes every run)."""
    return f"({len(cells)} fits in {sum(c.seconds for c in cells):.1f} s)"


def to_markdown(cells: list[Cell], table: int) -> str:
    """The table as the paper lays it out: rows are corrections, columns distortions;
    each cell ours, then the paper's in parentheses."""
    cols = [f"{c}°" for c in COLUMNS]
    out = [
        f"Table {table}: D̄/D∞ in px, ours (paper's)",
        "",
        "| correction | " + " | ".join(cols) + " |",
        "|---" * (len(cols) + 1) + "|",
    ]
    for label, _, order in CORRECTIONS:
        row = [c for c in cells if c.correction == label and c.correction_order == order]
        row.sort(key=lambda c: COLUMNS.index(f"{c.distortion}{c.distortion_order}"))
        txt = [
            f"{_e(c.mean_px)}/{_e(c.max_px)} ({_e(c.paper_mean_px)}/{_e(c.paper_max_px)})"
            for c in row
        ]
        out.append(f"| {label} {order}° | " + " | ".join(txt) + " |")
    far = [c for c in cells if c.off_by() > FACTOR]
    out += [
        "",
        f"{len(far)} of {len(cells)} cells differ from the paper's D̄ by more than {FACTOR:g}×:",
    ]
    for c in far:
        out.append(
            f"- {c.correction} {c.correction_order}° on {c.distortion} {c.distortion_order}°: "
            f"ours {_e(c.mean_px)}, paper {_e(c.paper_mean_px)} — {reason(c, table)}"
        )
    return "\n".join(out)


#: Why a cell may differ from the paper's by more than FACTOR, from what the paper says of
#: its own method (docs/studies.md#grompone-differences). A cell that differs for none of
#: these reasons is reported as UNEXPLAINED, and the tests fail on it.
RATIONAL_LOWER = (
    "ours lower: the paper's incremental LM stalls in local minima for the rational model "
    "(Secs. 3.3, 3.4; in Table 3 it fails outright); ours starts from the lifted linear "
    "solution at the full order, and from the polynomial fit it contains"
)
POLYNOMIAL_LOWER = (
    "ours lower: solved by QR-accurate least squares, not the normal equations (eq. 10) "
    "whose squared condition number limits high orders; both are near round-off"
)
CENTRE_LOWER = (
    "ours lower: our LM recovers the centre from the (50, 50) px offset; the paper's FOV "
    "fits do not (Sec. 3.2: 'a bad initialization of the distortion center degraded the "
    "correction performance'), nor its division fit of the FOV distortion"
)
UNEXPLAINED = "unexplained"


def reason(c: Cell, table: int) -> str:
    """Why a cell differs (one of the constants above)."""
    lower = c.mean_px < c.paper_mean_px
    if c.correction == "Ra" and lower:
        return RATIONAL_LOWER
    if c.correction == "P" and lower:
        return POLYNOMIAL_LOWER
    if table == 3 and lower:
        return CENTRE_LOWER
    return UNEXPLAINED


CSV_COLUMNS = (
    "correction",
    "correction_order",
    "distortion",
    "distortion_order",
    "mean_px",
    "max_px",
    "paper_mean_px",
    "paper_max_px",
)


def to_csv(cells: list[Cell]) -> str:
    buf = io.StringIO()
    w = csv.writer(buf, lineterminator="\n")
    w.writerow(CSV_COLUMNS)
    for c in cells:
        w.writerow(
            [
                c.correction,
                c.correction_order,
                c.distortion,
                c.distortion_order,
                repr(c.mean_px),
                repr(c.max_px),
                repr(c.paper_mean_px),
                "" if math.isnan(c.paper_max_px) else repr(c.paper_max_px),
            ]
        )
    return buf.getvalue()
