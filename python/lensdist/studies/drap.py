"""Drap & Lefèvre (2016), "An Exact Formula for Calculating Inverse Radial Lens
Distortions", reproduced: Tables 1–5, Fig. 4 / 5 and Algorithm 1, each of our numbers next
to the paper's.

The paper's data are transcribed below with their table; where the paper is ambiguous
the decision is written beside the value (and in docs/inversion.md).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray

from ..fitting.inverse import fit_inverse, inverse_report, series_inverse
from ..fitting.series import inverse_series, series_convergence_radius
from ..frame import Frame
from ..model.brown import Brown

# ----------------------------------------------------------------------- the paper's data

#: Table 1 / Fig. 3: Nikon D700 + Sigma 14 mm calibrated in PhotoModeler, in mm. A
#: PhotoModeler model corrects measured points, so it is a correction model here.
D700_K = (1.532e-4, -9.656e-8, 7.245e-11)
#: Sec. 4.2: full frame 36 × 24 mm, 4256 × 2832 px; the pixel is 0.008459 mm.
D700_FRAME_MM = (36.0, 24.0)
D700_PIXEL_MM = 0.008459
#: Table 1, "Computed Inverse Value"; the table drops k1's sign, which Table 2 prints.
TABLE_1_INVERSE = (
    -1.532e-4,
    1.6697072e-7,
    -2.33941625216e-10,
    3.1255518770316804e-13,
    -4.774156462972984e-16,
    7.680785197322419e-19,
    -1.1582853960835112e-21,
    2.1694555835054252e-24,
    -3.779164309884112e-27,
)
#: Table 2: the drift after one and after 10,000 double inversions with four coefficients.
TABLE_2_DELTA_1 = (0.0, 0.0, 1.292469707114e-26, 1.009741958682e-28)
TABLE_2_DELTA_10000 = (0.0, 0.0, 1.292469707e-26, 1.009842932e-24)
#: Table 3: of 10,000 frame pixels, 9344 below 0.2 px and 9732 below 1 px (k1..k9).
TABLE_3_SHARES = (0.9344, 0.9732)
#: Table 4: the coefficients put on the Wild P32 image, and their inverse.
P32_K = (0.09532, -9.656e-8, 7.245e-11)
TABLE_4_INVERSE = (
    -0.09532,
    0.02725780376,
    -0.010392892306459602,
    0.004540497555744342,
    -0.0021482705738196948,
    0.0010711249019932042,
    -5.542464764540273e-4,
    2.948490225469636e-4,
    -1.6024842649677896e-4,
)
#: Both tables' b7 (index 6) is not what Appendix C's b7 gives for their k's.
PRINTED_B7_INDEX = 6
#: Table 5: 58.885 px per mm, 4860 × 3575 px, CoD at (2423.212, 2377.528) px; Sec. 4.3:
#: f = 64 mm. Table 4's k1 = 0.09532 would move a 40 mm radius by 150 % in mm, so we read
#: Table 4 in focal-normalized units (our decision).
P32_PX_PER_MM = 58.885
P32_SIZE_PX = (4860.0, 3575.0)
P32_COD_PX = (2423.212, 2377.528)
P32_FOCAL_MM = 64.0
#: Table 5's fiducial marks in mm from the centre, y up. "left" is printed (−37.5, 37.5);
#: the text puts the three outer marks 37.5 mm from the PP on the axes, so (−37.5, 0).
P32_FIDUCIALS_MM = {
    "up": (0.0, 37.5),
    "right": (37.5, 0.0),
    "down": (0.0, -17.5),
    "left": (-37.5, 0.0),
    "center": (0.0, 0.0),
}
#: Fig. 4a: "The maximum residual is close to 4 pixels" (k1..k4, along X to the border);
#: Fig. 4b: "less than 0.07 pixel on the frame border along 0X" (k1..k9).
FIG_4_TEXT = {4: "close to 4", 9: "< 0.07"}


def d700() -> Brown:
    return Brown(k=D700_K, direction="correction")


def d700_frame() -> Frame:
    return Frame(*D700_FRAME_MM, pixel_size=D700_PIXEL_MM)


def p32() -> Brown:
    return Brown(k=P32_K, direction="correction")


def p32_frame() -> Frame:
    u = P32_PX_PER_MM * P32_FOCAL_MM  # pixels per focal-normalized unit
    w, h = P32_SIZE_PX
    cx, cy = P32_COD_PX
    return Frame(w / u, h / u, center=(cx / u, cy / u), pixel_size=1 / u)


def printed_series(k: tuple[float, ...], table: tuple[float, ...]) -> Brown:
    """The series with the table's own (misprinted) b7 — how the paper's figures were made."""
    b = inverse_series(k, len(table))
    b[PRINTED_B7_INDEX] = table[PRINTED_B7_INDEX]
    return Brown(k=b.tolist(), direction="distortion")


# -------------------------------------------------------------------------- the study


@dataclass(frozen=True)
class Row:
    """One reproduced number: what it is, ours, the paper's, and a note."""

    section: str
    quantity: str
    ours: float
    paper: float | None
    note: str = ""


def coefficient_rows(section: str, k: tuple[float, ...], table: tuple[float, ...]) -> list[Row]:
    b = inverse_series(k, len(table))
    rows = []
    for i, (ours, paper) in enumerate(zip(b, table, strict=True)):
        note = ""
        if i == PRINTED_B7_INDEX:
            note = "Appendix C's b7 gives ours; the printed value does not follow it"
        rows.append(Row(section, f"b{i + 1}", float(ours), paper, note))
    return rows


def loop_rows(n_loops: int = 10_000) -> list[Row]:
    """Table 2: invert the inverse n times with four coefficients."""
    k = np.array([*D700_K, 0.0])
    one = inverse_series(inverse_series(k, 4), 4)
    c = k.copy()
    for _ in range(n_loops):
        c = inverse_series(inverse_series(c, 4), 4)
    rows = []
    for i in range(4):
        rows.append(
            Row("Table 2", f"delta k{i + 1}, 1 loop", abs(one[i] - k[i]), TABLE_2_DELTA_1[i])
        )
        rows.append(
            Row(
                "Table 2",
                f"delta k{i + 1}, {n_loops} loops",
                abs(c[i] - k[i]),
                TABLE_2_DELTA_10000[i],
                "round-off only: b_n depends on k1..kn, truncation loses nothing",
            )
        )
    return rows


def frame_rows() -> list[Row]:
    """Table 3 and Fig. 4 on the D700; the frame-optimal inverse beside the series."""
    m, frame = d700(), d700_frame()
    grid = frame.grid(100, 100)
    printed = inverse_report(m, printed_series(D700_K, TABLE_1_INVERSE), frame, grid=grid)
    formula = inverse_report(m, series_inverse(m, 9), frame, grid=grid)
    rows = [
        Row(
            "Table 3",
            "share < 0.2 px, printed b7",
            printed.share_below_0_2px,
            TABLE_3_SHARES[0],
            "100 × 100 grid over the frame",
        ),
        Row("Table 3", "share < 1 px, printed b7", printed.share_below_1px, TABLE_3_SHARES[1]),
        Row("Table 3", "share < 0.2 px, Appendix C b7", formula.share_below_0_2px, None),
        Row("Table 3", "share < 1 px, Appendix C b7", formula.share_below_1px, None),
    ]
    x = np.column_stack([np.linspace(0, D700_FRAME_MM[0] / 2, 1001), np.zeros(1001)])
    for n in (4, 9):
        s = series_inverse(m, n) if n == 4 else printed_series(D700_K, TABLE_1_INVERSE)
        rep = inverse_report(m, s, frame, grid=x)
        rows.append(
            Row(
                f"Fig. 4{'a' if n == 4 else 'b'}",
                f"max px along X, series k1..k{n}",
                rep.max_px,
                None,
                f"paper: {FIG_4_TEXT[n]} px",
            )
        )
    full = inverse_report(m, series_inverse(m, 9), frame)
    rows.append(
        Row(
            "Fig. 5",
            "max px over the frame, series k1..k9",
            full.max_px,
            None,
            "the corners lie past the series' radius of convergence",
        )
    )
    for n in (4, 9):
        for crit in ("lsq", "minimax"):
            _, rep = fit_inverse(m, frame, n, criterion=crit)
            rows.append(Row("frame-optimal", f"max px, {crit} fit k1..k{n}", rep.max_px, None))
    rows.append(
        Row(
            "Sec. 5.2",
            "series radius of convergence (mm)",
            series_convergence_radius(D700_K),
            None,
            f"the frame corner {frame.corner_radius:.4g} mm maps to "
            f"{formula.inverse_input_radius:.4g} mm",
        )
    )
    return rows


def algorithm_1(
    k: tuple[float, ...], q: NDArray[np.float64], tol: float = 1e-12, max_iterations: int = 1000
) -> tuple[NDArray[np.float64], NDArray[np.int64]]:
    """Algorithm 1 (the iterative inverse): P ← P_n / (1 + k1 r² + …) with r = |P| until
    the step is below ``tol`` (in the units of ``q``); returns the points and the
    iterations each needed (``max_iterations`` where it did not converge)."""
    q = np.asarray(q, np.float64).reshape(-1, 2)
    p = q.copy()
    its = np.full(len(q), max_iterations, np.int64)
    active = np.ones(len(q), bool)
    coeffs = np.array(k)
    for it in range(1, max_iterations + 1):
        s = (p[active] ** 2).sum(axis=1)
        dr = 1 + sum(c * s ** (i + 1) for i, c in enumerate(coeffs))
        new = q[active] / dr[:, None]
        step = np.hypot(*(new - p[active]).T)
        p[active] = new
        done = np.flatnonzero(active)[step <= tol]
        its[done] = it
        active[done] = False
        if not active.any():
            break
    return p, its


def algorithm_1_rows() -> list[Row]:
    """Iterations Algorithm 1 needs along the frame diagonal, against our Newton's."""
    m, frame = d700(), d700_frame()
    corner = frame.corners()[2]
    img = np.outer(np.linspace(0, 1, 11)[1:], corner)
    ideal = m.undistort(img)  # where the inverse is evaluated: the images of frame points
    p, its = algorithm_1(D700_K, ideal, tol=1e-12 * frame.corner_radius)
    _, info = m.distort(ideal, return_info=True)
    err = float(np.max(np.hypot(*(p - img).T)) / frame.pixel)
    return [
        Row(
            "Algorithm 1",
            "iterations at 1/2 of the diagonal",
            float(its[4]),
            None,
            "the paper: 'only a few iterations are necessary'",
        ),
        Row(
            "Algorithm 1",
            "iterations at the frame corner",
            float(its[-1]),
            None,
            "step below 1e-12 of the corner radius",
        ),
        Row(
            "Algorithm 1",
            "Newton iterations at the corner (ours)",
            float(info.iterations[-1]),
            None,
        ),
        Row("Algorithm 1", "max error on the diagonal (px)", err, None),
    ]


def p32_rows() -> list[Row]:
    """The Wild P32's eccentric centre of distortion (Tables 4 and 5)."""
    m, frame = p32(), p32_frame()
    series9 = inverse_report(m, series_inverse(m, 9), frame)
    fit9, rep = fit_inverse(m, frame, 9, criterion="minimax")
    fid = np.array(list(P32_FIDUCIALS_MM.values())) * [1.0, -1.0] / P32_FOCAL_MM
    fid_err = np.hypot(*(fit9.distort(m.undistort(fid)) - fid).T) / frame.pixel
    return [
        Row(
            "Wild P32 (Tables 4, 5)",
            "farthest corner from the CoD (mm)",
            frame.corner_radius * P32_FOCAL_MM,
            None,
            "top-right: the CoD sits 10 mm above the frame's middle",
        ),
        Row(
            "Wild P32 (Tables 4, 5)",
            "series radius of convergence (mm)",
            series_convergence_radius(P32_K) * P32_FOCAL_MM,
            None,
            f"the farthest corner maps to {series9.inverse_input_radius * P32_FOCAL_MM:.4g} mm",
        ),
        Row("Wild P32 (Tables 4, 5)", "max px over the frame, series k1..k9", series9.max_px, None),
        Row(
            "Wild P32 (Tables 4, 5)", "max px over the frame, minimax fit k1..k9", rep.max_px, None
        ),
        Row(
            "Wild P32 (Tables 4, 5)",
            "max px at the five fiducial marks, fit",
            float(fid_err.max()),
            None,
        ),
    ]


def run(n_loops: int = 10_000) -> list[Row]:
    return [
        *coefficient_rows("Table 1", D700_K, TABLE_1_INVERSE),
        *loop_rows(n_loops),
        *frame_rows(),
        *algorithm_1_rows(),
        *coefficient_rows("Table 4", P32_K, TABLE_4_INVERSE),
        *p32_rows(),
    ]


#: Significant digits in the markdown: the inverse coefficients come from exact integer
#: formulas and are compared with the paper's printed digits; every other number of ours is
#: a measurement (residuals, round-off) whose last digits follow the platform's BLAS and
#: SIMD paths, so four are shown (the CSV keeps them all).
COEFFICIENT_DIGITS = 10
MEASURED_DIGITS = 4


def _fmt(v: float | None, digits: int = COEFFICIENT_DIGITS) -> str:
    if v is None:
        return ""
    if v == 0 or (abs(v) >= 1e-3 and abs(v) < 1e6 and float(v).is_integer()):
        return f"{v:g}"
    return f"{v:.{digits}g}" if math.isfinite(v) else str(v)


def _is_coefficient(r: Row) -> bool:
    return r.quantity[:1] == "b" and r.quantity[1:].isdigit()


def to_markdown(rows: list[Row]) -> str:
    out: list[str] = []
    section = None
    for r in rows:
        if r.section != section:
            section = r.section
            out += [
                "",
                f"### {section}",
                "",
                "| quantity | ours | paper | note |",
                "|---|---|---|---|",
            ]
        ours = _fmt(r.ours, COEFFICIENT_DIGITS if _is_coefficient(r) else MEASURED_DIGITS)
        out.append(f"| {r.quantity} | {ours} | {_fmt(r.paper)} | {r.note} |")
    return "\n".join(out[1:])


CSV_COLUMNS = ("section", "quantity", "ours", "paper", "note")


def to_csv(rows: list[Row]) -> str:
    import csv
    import io

    buf = io.StringIO()
    w = csv.writer(buf, lineterminator="\n")
    w.writerow(CSV_COLUMNS)
    for r in rows:
        w.writerow(
            [r.section, r.quantity, repr(r.ours), "" if r.paper is None else repr(r.paper), r.note]
        )
    return buf.getvalue()


def plot(path: str) -> None:
    """Fig. 4 / 5 for the D700: the series (k1..k4, k1..k9) and the lsq fit (k1..k9)."""
    from .drap_plots import plot_inverse_residuals

    m = d700()
    plot_inverse_residuals(
        m,
        d700_frame(),
        {
            "series k1..k4": series_inverse(m, 4),
            "series k1..k9": series_inverse(m, 9),
            "lsq fit k1..k9": fit_inverse(m, d700_frame(), 9)[0],
        },
        path,
    )
