"""``lensdist study NAME``: reproduce a paper's tables and figures, ours beside theirs."""

from __future__ import annotations

import argparse
import sys
from collections.abc import Callable
from typing import Any

from .._atomic import OutputError, atomic_path, atomic_write, check_output, refuse_same_file
from .._plotting import check_plot


def add_parser(sub: Any) -> None:
    p = sub.add_parser(
        "study",
        help="reproduce a paper's tables and figures",
        description="Reproduce the tables and figures of the papers lensdist implements, "
        "each of our numbers next to the paper's.",
    )
    studies = p.add_subparsers(dest="study", required=True, metavar="STUDY")
    d = studies.add_parser(
        "drap",
        help="Drap & Lefèvre 2016: inverse series, Tables 1-5, Figs. 4-5, Algorithm 1",
        description="Drap & Lefèvre (2016), the exact inverse of radial distortion: Table 1 and "
        "4 inverse coefficients, Table 2's 10,000-fold loop, Table 3 and Fig. 4/5 residuals on "
        "the Nikon D700, Algorithm 1's iterations, the Wild P32's eccentric centre (Table 5), "
        "and the frame-optimal inverses beside the series.",
    )
    d.add_argument("--format", choices=("markdown", "csv"), default="markdown")
    d.add_argument("-o", "--output", help="write the table here instead of stdout")
    d.add_argument("--plot", metavar="FILE.png", help="Fig. 4 / 5-style plots (needs matplotlib)")
    d.add_argument("--loops", type=int, default=10_000, help="Table 2's loop count (10,000)")
    g = studies.add_parser(
        "grompone",
        help="Grompone von Gioi et al.: self-consistency and universality, Tables 2-4",
        description="Grompone von Gioi et al., self-consistency and universality of distortion "
        "models: each distortion of Table 1 on 5104 points of a 1761 × 1174 image, corrected by "
        "every model and order of the paper's rows; D̄/D∞ in pixels per cell beside the paper's. "
        "Table 2: known centre; 3: the correction starts (50, 50) px off; 4: tangential "
        "distortion added.",
    )
    g.add_argument("--table", type=int, choices=(2, 3, 4), default=2)
    g.add_argument("--format", choices=("markdown", "csv"), default="markdown")
    g.add_argument("-o", "--output", help="write the table here instead of stdout")
    m = studies.add_parser(
        "mallon",
        help="Mallon & Whelan: Figs. 1-2, inverse approximations eqs. 2, 4, 5",
        description="Mallon & Whelan, precise radial un-distortion: points normalized to "
        "[-0.5, 0.5], k1 from -0.5 to 0.5 with k2 = k1/2, each inverse (eqs. 2, 4, 5) "
        "re-estimated at every level; mean perimeter error without noise (Fig. 1) and with "
        "noise on barrel levels (Fig. 2).",
    )
    m.add_argument("--format", choices=("markdown", "csv"), default="markdown")
    m.add_argument("-o", "--output", help="write the table here instead of stdout")
    m.add_argument("--plot", metavar="FILE.png", help="Figs. 1 and 2 (needs matplotlib)")
    a = studies.add_parser(
        "ma",
        help="Ma, Chen & Moore: models #0-#9 fitted and undistorted in closed form; "
        "--table 3: calibrated on Zhang's images",
        description="Ma, Chen & Moore's radial models #0-#9 (Table II), each fitted to the "
        "synthetic set-up of the Mallon study and then undistorting with its closed form "
        "(default, or --table 2). --table 3: Table III, each model calibrated (skew free) on "
        "Zhang's five images: J, rank, k and the intrinsics beside the paper's.",
    )
    a.add_argument(
        "--table",
        type=int,
        choices=(2, 3),
        default=None,
        help="2: the Table II models on the synthetic set-up (the default); 3: Table III",
    )
    a.add_argument("--format", choices=("markdown", "csv"), default="markdown")
    a.add_argument("-o", "--output", help="write the table here instead of stdout")


def _write(a: argparse.Namespace, text: str) -> None:
    if a.output and a.output != "-":
        with atomic_write(a.output) as f:
            f.write(text)
    elif sys.stdout is None:
        raise OutputError("cannot write the table: standard output is closed")
    else:
        sys.stdout.write(text)


def _plot(path: str, draw: Callable[[str], None]) -> None:
    # The studies' plot functions take a file name: give them a temporary one beside the
    # target, with its extension, and rename it into place once it is complete.
    with atomic_path(path, default_suffix=".png") as tmp:
        draw(tmp)
    print(f"wrote {path}", file=sys.stderr)


def run(a: argparse.Namespace) -> int:
    # A study takes seconds to minutes: refuse an unwritable output before running it.
    if a.output and a.output != "-":
        check_output(a.output)
    if getattr(a, "plot", None):
        check_plot(a.plot)
    refuse_same_file([a.output, getattr(a, "plot", None)])  # the table and the plot apart
    if a.study == "mallon":
        from ..studies import mallon

        rows_m = mallon.run() + mallon.run(noise=True)
        _write(a, mallon.to_csv(rows_m) if a.format == "csv" else mallon.to_markdown(rows_m))
        if a.plot:
            _plot(a.plot, lambda tmp: mallon.plot(rows_m, tmp))
        return 0
    if a.study == "ma" and a.table == 3:
        from ..studies import ma_calibration

        rows_t3 = ma_calibration.run()
        _write(
            a,
            ma_calibration.to_csv(rows_t3)
            if a.format == "csv"
            else ma_calibration.to_markdown(rows_t3) + "\n",
        )
        return 0
    if a.study == "ma":
        from ..studies import ma

        rows_ma = ma.run()
        _write(a, ma.to_csv(rows_ma) if a.format == "csv" else ma.to_markdown(rows_ma) + "\n")
        return 0
    if a.study == "grompone":
        from ..studies import grompone

        cells = grompone.run(a.table)
        _write(
            a,
            grompone.to_csv(cells)
            if a.format == "csv"
            else grompone.to_markdown(cells, a.table) + "\n",
        )
        print(grompone.timing(cells), file=sys.stderr)
        return 0
    from ..studies import drap

    if a.loops < 1:
        raise ValueError(f"--loops must be at least 1, got {a.loops}")
    rows = drap.run(a.loops)
    _write(a, drap.to_csv(rows) if a.format == "csv" else drap.to_markdown(rows) + "\n")
    if a.plot:
        _plot(a.plot, drap.plot)
    return 0
