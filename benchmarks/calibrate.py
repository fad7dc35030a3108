"""Calibration: ld.calibrate against cv2.calibrateCamera, in one run.

    python benchmarks/calibrate.py [--repeat 15] [--ma-repeat 3]

(a) 20 synthetic views of an 11 × 8 target (88 points, 30 mm), seen by a 1280 × 960
camera with OpenCV's sample distortion (Brown k1 k2 p1 p2 k3, no skew), 0.1 px Gaussian
noise on the corners; (b) the 13 left*.jpg views of OpenCV's samples (examples/left,
ld.detect_chessboard's corners); both calibrated by OpenCV with its default flags
(k1 k2 p1 p2 k3, no skew, its own closed-form start) and by lensdist with the same model
(``model="brown:k3p2", skew=False``) on 1 thread, 2 threads and the default
(``threads=None``), and OpenCV also with its thread pool pinned to one thread.

Wall time, best of ``--repeat`` rounds that each call every method once in turn (so a
burst of load on a shared machine slows all of them, not one); ratio = OpenCV at its
default threads / the row (above 1: faster than OpenCV); each row's RMS and fx.

(c) The Ma, Chen & Moore Table III reproduction end to end
(``lensdist.studies.ma_calibration.run``: ten models on Zhang's five images, skew free,
best of ``--ma-repeat``), and its model #0 (k1, k2) with the skew held beside OpenCV on
the same data with k1 k2 only (OpenCV has no skew).
"""

from __future__ import annotations

import argparse
import os
import platform
from collections.abc import Callable
from pathlib import Path
from typing import Any

import cv2
import numpy as np
from _timing import best_of

import lensdist as ld

ROOT = Path(__file__).resolve().parents[1]
SIZE = (1280, 960)
#: OpenCV's samples/data/left_intrinsics.yml, its focal length scaled to 1280 px.
TRUE_K = np.array([[1071.8, 0.0, 645.3], [0.0, 1071.8, 478.1], [0.0, 0.0, 1.0]])
TRUE_D = np.array([-0.266373, -0.038589, 0.001783, -0.000281, 0.238392])
TARGET, SPACING_MM, VIEWS, NOISE_PX = (11, 8), 30.0, 20, 0.1
LEFT_BOARD, LEFT_SQUARE_MM, LEFT_SIZE = (9, 6), 25.0, (640, 480)
ZHANG_SIZE = (640, 480)


def _rotation(axis: np.ndarray, angle: float) -> np.ndarray:
    r, _ = cv2.Rodrigues(axis / np.linalg.norm(axis) * angle)
    return r


def synthetic(seed: int = 0) -> tuple[list[np.ndarray], list[np.ndarray]]:
    """VIEWS views of the target, tilted 15°–45° about varied in-plane axes and rolled,
    0.5–0.8 m away, every corner inside the frame; OpenCV projects them (the truth) and
    0.1 px noise is added."""
    rng = np.random.default_rng(seed)
    obj = ld.target_points(TARGET, SPACING_MM)
    objs, imgs = [], []
    while len(imgs) < VIEWS:
        phi = rng.uniform(0, 2 * np.pi)
        tilt = _rotation(np.array([np.cos(phi), np.sin(phi), 0.0]), np.radians(rng.uniform(15, 45)))
        roll = _rotation(np.array([0.0, 0.0, 1.0]), rng.uniform(-np.pi, np.pi))
        r = tilt @ roll
        t = np.array([rng.uniform(-60, 60), rng.uniform(-40, 40), rng.uniform(500, 800)])
        # target_points puts corner 0 at the origin: shift t so that the board's middle
        # lands where t says.
        t = t - r @ obj.mean(axis=0)
        uv, _ = cv2.projectPoints(obj, cv2.Rodrigues(r)[0], t, TRUE_K, TRUE_D)
        uv = uv.reshape(-1, 2)
        inside = (
            (uv[:, 0] > 0) & (uv[:, 0] < SIZE[0] - 1) & (uv[:, 1] > 0) & (uv[:, 1] < SIZE[1] - 1)
        )
        if not inside.all():
            continue
        objs.append(obj)
        imgs.append(uv + rng.normal(0.0, NOISE_PX, uv.shape))
    return objs, imgs


def left() -> tuple[list[np.ndarray], list[np.ndarray]]:
    paths = sorted((ROOT / "examples" / "left").glob("left*.jpg"))
    dets = [ld.detect_chessboard(p, LEFT_BOARD) for p in paths]
    assert all(d.found for d in dets), [p.name for p, d in zip(paths, dets, strict=True)]
    obj = ld.target_points(LEFT_BOARD, LEFT_SQUARE_MM)
    return [obj] * len(dets), [d.points for d in dets]


def opencv(objs: list[np.ndarray], imgs: list[np.ndarray], size: tuple[int, int], flags: int = 0):
    """(rms, fx) of cv2.calibrateCamera; float32 as its Python samples pass the points."""
    o = [x.astype(np.float32) for x in objs]
    i = [x.astype(np.float32).reshape(-1, 1, 2) for x in imgs]
    return lambda: cv2.calibrateCamera(o, i, size, None, None, flags=flags)


Method = tuple[str, Callable[[], Any]]


def interleaved(methods: list[Method], repeat: int) -> list[tuple[float, Any]]:
    """Best of ``repeat`` rounds, each round calling every method once in turn: on a shared
    machine a burst of load then slows all of them, not the one that happened to run."""
    best = [float("inf")] * len(methods)
    out: list[Any] = [None] * len(methods)
    for _ in range(repeat):
        for k, (_, fn) in enumerate(methods):
            t, out[k] = best_of(fn, 1)
            best[k] = min(best[k], t)
    return list(zip(best, out, strict=True))


def _opencv_threads(fn: Callable[[], Any], n: int) -> Callable[[], Any]:
    """``fn`` with OpenCV's thread pool at ``n`` threads (restored after)."""

    def run() -> Any:
        saved = cv2.getNumThreads()
        cv2.setNumThreads(n)
        try:
            return fn()
        finally:
            cv2.setNumThreads(saved)

    return run


def compare(title: str, objs: list[np.ndarray], imgs: list[np.ndarray], size, repeat: int) -> None:
    n = sum(len(x) for x in imgs)
    print(f"\n{title}: {len(imgs)} views, {n} points, {size[0]}×{size[1]}, best of {repeat}")
    print(f"  {'method':<36} {'ms':>8} {'OpenCV / this':>14} {'RMS px':>10} {'fx px':>12}")
    cv = opencv(objs, imgs, size)
    methods: list[Method] = [
        (f"cv2.calibrateCamera ({cv2.getNumThreads()} threads)", cv),
        # OpenCV's thread pool pinned to one thread: the like-for-like of threads=1.
        ("cv2.calibrateCamera (1 thread)", _opencv_threads(cv, 1)),
    ]
    for threads in (1, 2, None):
        label = "None (default)" if threads is None else f"{threads}"
        methods.append(
            (
                f"ld.calibrate threads={label}",
                lambda th=threads: ld.calibrate(
                    objs, imgs, size, model="brown:k3p2", skew=False, threads=th
                ),
            )
        )
    results = interleaved(methods, repeat)
    t_cv = results[0][0]
    for (name, _), (t, res) in zip(methods, results, strict=True):
        if isinstance(res, tuple):
            rms, fx = res[0], res[1][0, 0]
        else:
            rms, fx = res.rms_px, res.camera.fx
        print(f"  {name:<36} {t * 1e3:8.1f} {t_cv / t:14.2f} {rms:10.6f} {fx:12.4f}")


def bench_ma(repeat: int, repeat_one: int) -> None:
    try:
        from lensdist.studies import ma_calibration
    except ImportError:
        # Not in this checkout yet (the study of issue #12 is written separately).
        print("\n(c) Ma, Chen & Moore Table III: skipped, lensdist.studies.ma_calibration absent")
        return
    obj, imgs = ma_calibration.zhang_data()
    # Zhang's target is (X, Y) in inches; OpenCV wants Z = 0 spelled out.
    objs = [np.column_stack([obj, np.zeros(len(obj))])] * len(imgs)
    t_all, rows = best_of(ma_calibration.run, repeat)
    n = sum(len(x) for x in imgs)
    print(
        f"\n(c) Ma, Chen & Moore Table III end to end: {len(rows)} models × {len(imgs)} "
        f"views × {len(obj)} points (Zhang's data), skew free, best of {repeat}"
    )
    print(f"  study run() (all ten models)            {t_all * 1e3:8.1f} ms")
    print(f"  per model                               {t_all / len(rows) * 1e3:8.1f} ms")

    def ma0() -> Any:
        return ld.calibrate(objs, imgs, ZHANG_SIZE, model="ma0", skew=False)

    flags = cv2.CALIB_FIX_K3 | cv2.CALIB_ZERO_TANGENT_DIST
    cv = opencv(objs, imgs, ZHANG_SIZE, flags)
    (t_cv, (rms_cv, *_)), (t_ld, cal) = interleaved([("cv", cv), ("ma0", ma0)], repeat_one)
    print(f"  model #0 alone, best of {repeat_one}:")
    print(
        f"  model #0 (k1 k2), skew held at 0:       {t_ld * 1e3:8.1f} ms, RMS {cal.rms_px:.6f} px"
    )
    print(
        f"  cv2.calibrateCamera k1 k2 (FIX_K3 | ZERO_TANGENT_DIST): {t_cv * 1e3:6.1f} ms, "
        f"RMS {rms_cv:.6f} px; OpenCV / lensdist {t_cv / t_ld:.2f}; {n} points"
    )


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--repeat", type=int, default=15)
    ap.add_argument("--ma-repeat", type=int, default=3)
    args = ap.parse_args()
    print(
        f"{platform.processor() or platform.machine()}, {os.cpu_count()} cores, "
        f"OpenCV {cv2.__version__} ({cv2.getNumThreads()} threads), lensdist {ld.__version__}"
    )
    cases: list[tuple[str, Callable[[], Any], tuple[int, int]]] = [
        ("(a) synthetic, Brown k3p2, 0.1 px noise", synthetic, SIZE),
        ("(b) OpenCV's left*.jpg", left, LEFT_SIZE),
    ]
    for title, make, size in cases:
        objs, imgs = make()
        compare(title, objs, imgs, size, args.repeat)
    bench_ma(args.ma_repeat, args.repeat)


if __name__ == "__main__":
    main()
