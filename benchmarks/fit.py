"""Fitting speed: an order-15 bivariate polynomial on Grompone von Gioi et al.'s 5104
points, and the whole of their Table 2, in one run.

    python benchmarks/fit.py [--repeat 20]

The peer for the polynomial fit is the plain NumPy route: the Vandermonde matrix by
broadcasting powers and `numpy.linalg.lstsq` (SVD). Both fit the same correction of the
Table 1 radial 4° distortion; the residuals are printed to show they solve the same
problem. Table 2 has no peer to run here (the paper's code is not published with it): its
96 fits are timed alone.
"""

from __future__ import annotations

import argparse
import os
import platform
import time

import numpy as np
from _timing import best_of

import lensdist as ld
from lensdist.studies import grompone


def numpy_fit(src, dst, order):
    ex = [(i, d - i) for d in range(order, -1, -1) for i in range(d, -1, -1)]
    px = src[:, 0:1] ** np.arange(order + 1)
    py = src[:, 1:2] ** np.arange(order + 1)
    v = np.column_stack([px[:, i] * py[:, j] for i, j in ex])
    scale = np.linalg.norm(v, axis=0)
    coef = np.linalg.lstsq(v / scale, dst, rcond=None)[0] / scale[:, None]
    return v @ coef


def main(repeat: int) -> None:
    print(
        f"{os.cpu_count()} cores, lensdist {ld.__version__}, NumPy {np.__version__}, "
        f"{platform.processor() or platform.machine()}"
    )
    u, d = grompone.pairs("R4", 2)
    c = grompone.CENTER
    t_ld, res = best_of(
        lambda: ld.fit("polynomial", d, u, order=15, direction="correction", center=c), repeat
    )
    t_np, fitted = best_of(lambda: numpy_fit(d - c, u - c, 15), repeat)
    e_np = np.sqrt(np.mean(np.sum((fitted - (u - c)) ** 2, axis=1)))
    print(
        f"\norder-15 polynomial fit, {len(u)} points, 136 coefficients per axis (best of {repeat})"
    )
    print(f"{'method':<34}{'time ms':>10}{'ratio':>9}{'D̄ px':>12}")
    label = "ld.fit (CSNE, QR fallback)"
    print(f"{label:<34}{t_ld * 1e3:>10.2f}{t_np / t_ld:>8.1f}×{res.mean_error:>12.3e}")
    print(f"{'numpy lstsq (SVD)':<34}{t_np * 1e3:>10.2f}{1.0:>8.1f}×{e_np:>12.3e}")
    for table in (2, 3, 4):
        t0 = time.perf_counter()
        cells = grompone.run(table)
        t = time.perf_counter() - t0
        slowest = max(cells, key=lambda x: x.seconds)
        print(
            f"\nTable {table}: {len(cells)} fits in {t:.1f} s (slowest: "
            f"{slowest.correction} {slowest.correction_order}° on {slowest.distortion} "
            f"{slowest.distortion_order}°, {slowest.seconds:.1f} s)"
        )


if __name__ == "__main__":
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--repeat", type=int, default=20)
    main(ap.parse_args().repeat)
