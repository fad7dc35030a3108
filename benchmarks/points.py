"""Point undistortion and distortion: lensdist against OpenCV, in one run.

    python benchmarks/points.py [--points 1000000] [--repeat 5] [--simd avx2]

1,000,000 distorted pixels spread uniformly over a 6000×4000 frame, for two real cameras
scaled to that frame: OpenCV's sample camera (5 coefficients) and an Azure Kinect's
rational model (8 coefficients). Timed in the same process: cv2.undistortPoints at its
default (5 fixed-point iterations), cv2.undistortPoints to convergence (20 iterations, eps
1e-9), lensdist on 1 thread and on all threads, and a plain copy of the same array (the
memory-bound floor). The error of each is the round trip |distort(result) − input| in
pixels, with lensdist's exact distort (equal to cv2.projectPoints to 1e-12). `--simd`
caps lensdist's vector instruction set (LENSDIST_SIMD) to measure what a CPU with a
narrower vector unit gets.

Then small calls (1 and 100 points through `undistort_pixels` against
cv2.undistortPoints), and the direct map on one thread against a copy of the array and
cv2.projectPoints, with what `return_info=True` costs for `distort` and `undistort`.
"""

from __future__ import annotations

import argparse
import os
import platform

import cv2
import numpy as np
from _timing import best_of

import lensdist as ld

W, H = 6000, 4000
CAMERAS = {
    # OpenCV samples/data/left_intrinsics.yml, focal length scaled from 640 px to 6000 px.
    "opencv-left-5": (
        535.9157 * W / 640,
        [-0.266373, -0.038589, 0.001783, -0.000281, 0.238392],
    ),
    # Azure Kinect colour camera (rational_polynomial), scaled from 1280 px to 6000 px.
    "kinect-rational-8": (
        611.9021606445312 * W / 1280,
        [
            0.5463702082633972,
            -2.601414203643799,
            0.0008451102185063064,
            -0.0003721700340975076,
            1.4684650897979736,
            0.42450839281082153,
            -2.430366039276123,
            1.4001946449279785,
        ],
    ),
}


def methods(uv, K, Dv, m):
    """The timed calls, each returning (N, 2) ideal pixels."""
    src = uv.reshape(-1, 1, 2)
    conv = (cv2.TERM_CRITERIA_COUNT | cv2.TERM_CRITERIA_EPS, 20, 1e-9)
    return [
        (
            "cv2.undistortPoints default (5 it.)",
            lambda: cv2.undistortPoints(src, K, Dv, P=K).reshape(-1, 2),
        ),
        (
            "cv2.undistortPoints 20 it., eps 1e-9",
            lambda: cv2.undistortPoints(src, K, Dv, P=K, criteria=conv).reshape(-1, 2),
        ),
        ("lensdist 1 thread", lambda: ld.undistort_pixels(uv, K, m, threads=1)),
        (f"lensdist {os.cpu_count()} threads", lambda: ld.undistort_pixels(uv, K, m)),
        ("copy of the array", lambda: uv.copy()),
    ]


def per_call(fn, calls: int, repeat: int) -> float:
    """Seconds per call of ``fn``, best of ``repeat`` rounds of ``calls`` calls."""
    t, _ = best_of(lambda: [fn() for _ in range(calls)], repeat)
    return t / calls


def small_calls(repeat: int) -> None:
    """One and 100 points per call: the cost of the call itself against OpenCV's."""
    f, D = CAMERAS["opencv-left-5"]
    K = np.array([[f, 0, W / 2], [0, f, H / 2], [0, 0, 1.0]])
    m, Dv = ld.Brown.from_opencv(D), np.array(D)
    rng = np.random.default_rng(1)
    print(f"\nsmall calls (opencv-left-5, best of {repeat} rounds)")
    print(f"{'points':<8}{'lensdist µs':>13}{'cv2 default µs':>16}{'lensdist / cv2':>16}")
    for n in (1, 100):
        uv = np.column_stack([rng.uniform(0, W, n), rng.uniform(0, H, n)])
        src = uv.reshape(-1, 1, 2)
        calls = 20_000 // n
        t_ld = per_call(lambda: ld.undistort_pixels(uv, K, m), calls, repeat)  # noqa: B023
        t_cv = per_call(lambda: cv2.undistortPoints(src, K, Dv, P=K), calls, repeat)  # noqa: B023
        print(f"{n:<8}{t_ld * 1e6:>13.2f}{t_cv * 1e6:>16.2f}{t_ld / t_cv:>15.2f}×")


def distort_and_flags(n: int, repeat: int) -> None:
    """The direct map against a copy of the same array (the memory floor) and
    cv2.projectPoints, and what the per-point flags cost, on one thread."""
    rng = np.random.default_rng(7)
    rows = []
    for name, (f, D) in CAMERAS.items():
        # Ideal points over the camera's 6000×4000 frame, in normalized coordinates.
        x = np.column_stack([rng.uniform(-W / 2, W / 2, n), rng.uniform(-H / 2, H / 2, n)]) / f
        m = ld.Brown.from_opencv(D)
        obj = np.column_stack([x, np.ones(n)])
        zero = np.zeros(3)
        Dv = np.array(D)
        d = m.distort(x)
        t_copy, _ = best_of(lambda: x.copy(), repeat)  # noqa: B023
        t_d, _ = best_of(lambda: m.distort(x, threads=1), repeat)  # noqa: B023
        t_di, _ = best_of(lambda: m.distort(x, threads=1, return_info=True), repeat)  # noqa: B023
        t_cv, _ = best_of(
            lambda: cv2.projectPoints(obj, zero, zero, np.eye(3), Dv),  # noqa: B023
            repeat,
        )
        t_u, _ = best_of(lambda: m.undistort(d, threads=1), repeat)  # noqa: B023
        t_ui, _ = best_of(lambda: m.undistort(d, threads=1, return_info=True), repeat)  # noqa: B023
        rows.append((name, t_copy, t_d, t_di, t_cv, t_u, t_ui))
    print(f"\ndistort and flags ({n:,} normalized points, 1 thread, best of {repeat})")
    print(
        f"{'camera':<20}{'copy ms':>9}{'distort ms':>12}{'vs copy':>9}{'cv2.project ms':>16}"
        f"{'cv2 / ld':>10}{'+flags':>8}{'undistort ms':>14}{'+flags':>8}"
    )
    for name, t_copy, t_d, t_di, t_cv, t_u, t_ui in rows:
        print(
            f"{name:<20}{t_copy * 1e3:>9.2f}{t_d * 1e3:>12.2f}{t_d / t_copy:>8.2f}×"
            f"{t_cv * 1e3:>16.2f}{t_cv / t_d:>9.1f}×{t_di / t_d:>7.2f}×"
            f"{t_u * 1e3:>14.2f}{t_ui / t_u:>7.2f}×"
        )


def run(n: int, repeat: int) -> None:
    rng = np.random.default_rng(2026)
    uv = np.column_stack([rng.uniform(0, W, n), rng.uniform(0, H, n)])
    print(
        f"{n:,} points over {W}×{H}; best of {repeat}; {os.cpu_count()} cores; "
        f"OpenCV {cv2.__version__}, lensdist {ld.__version__}, "
        f"{platform.processor() or platform.machine()}, lensdist SIMD {ld.simd()}"
    )
    for name, (f, D) in CAMERAS.items():
        K = np.array([[f, 0, W / 2], [0, f, H / 2], [0, 0, 1.0]])
        m = ld.Brown.from_opencv(D)
        rows = methods(uv, K, np.array(D), m)
        times, errs = [], []
        for label, fn in rows:
            t, out = best_of(fn, repeat)
            times.append(t)
            if label.startswith("copy"):
                errs.append(float("nan"))
            else:
                back = ld.distort_pixels(out, K, m)
                errs.append(float(np.nanmax(np.hypot(*(back - uv).T))))
        _, info = ld.undistort_pixels(uv, K, m, return_info=True)
        conv_t, dflt_t = times[1], times[0]
        print(
            f"\n{name}: f = {f:.1f} px, corner radius {np.hypot(W / 2, H / 2) / f:.3f}, "
            f"invertible radius {m.invertible_radius:.3g}; lensdist: {info.summary()}"
        )
        print(
            f"{'method':<40}{'time ms':>10}{'vs cv conv.':>13}{'vs cv dflt':>12}{'max err px':>13}"
        )
        for (label, _), t, e in zip(rows, times, errs, strict=True):
            print(f"{label:<40}{t * 1e3:>10.2f}{conv_t / t:>12.1f}×{dflt_t / t:>11.1f}×{e:>13.2e}")


if __name__ == "__main__":
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--points", type=int, default=1_000_000)
    ap.add_argument("--repeat", type=int, default=5)
    ap.add_argument("--simd", choices=["avx512", "avx2", "baseline"])
    a = ap.parse_args()
    if a.simd:
        # Read by the core at its first inverse, which comes after this.
        os.environ["LENSDIST_SIMD"] = a.simd
    run(a.points, a.repeat)
    small_calls(a.repeat)
    distort_and_flags(a.points, a.repeat)
