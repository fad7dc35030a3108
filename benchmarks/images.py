"""Images: lensdist against OpenCV at 24 MP in one run — map building, remap with a
prepared map, one-call undistortion, the inverse (distortion) map — and the batch's
throughput against decode + undistort + encode.

    python benchmarks/images.py [--repeat 3] [--quick]

A 6000×4000 frame; two cameras scaled to it: OpenCV's sample camera
(examples/left_intrinsics.yml, 5 coefficients) and the Azure Kinect colour camera (rational,
8 coefficients); images of 1 and 3 channels uint8 and 1 channel uint16; 1 thread
(cv2.setNumThreads(1), threads=1) and all threads. Ratios are OpenCV's time over
lensdist's (above 1: lensdist is faster). lensdist keeps positions at float32 precision;
OpenCV's CV_16SC2 maps (what cv2.undistort uses) round them to 1/32 px. OpenCV's inverse
map takes seconds, so it is timed once per thread setting. Timings are not asserted
anywhere. ``--quick`` runs one camera and the 3-channel image only.
"""

from __future__ import annotations

import argparse
import os
import platform
import tempfile
import time
from pathlib import Path

import cv2
import numpy as np
from _timing import best_of

import lensdist as ld

W, H = 6000, 4000
ROOT = Path(__file__).resolve().parent.parent


def opencv_sample() -> ld.Camera:
    c = ld.read(ROOT / "examples" / "left_intrinsics.yml")
    sx, sy = W / 640, H / 480
    cx, cy = (c.cx + 0.5) * sx - 0.5, (c.cy + 0.5) * sy - 0.5
    return ld.Camera((W, H), c.fx * sx, c.fy * sx, cx, cy, model=c.model)


def kinect() -> ld.Camera:
    # Azure Kinect colour camera (rational_polynomial), focal length scaled from 1280 px.
    f = 611.9021606445312 * W / 1280
    d = [
        0.5463702082633972,
        -2.601414203643799,
        0.0008451102185063064,
        -0.0003721700340975076,
        1.4684650897979736,
        0.42450839281082153,
        -2.430366039276123,
        1.4001946449279785,
    ]
    return ld.Camera((W, H), f, f, (W - 1) / 2, (H - 1) / 2, model=ld.Brown.from_opencv(d))


def images() -> dict[str, np.ndarray]:
    rng = np.random.default_rng(0)
    rgb = rng.integers(0, 256, (H, W, 3), dtype=np.uint8)
    return {
        "u8×1": np.ascontiguousarray(rgb[..., 0]),
        "u8×3": rgb,
        "u16×1": rng.integers(0, 65536, (H, W), dtype=np.uint16),
    }


def row(what: str, label: str, t_ld: float, peer: str, t_cv: float) -> None:
    print(
        f"{what:<26}{label:<9}{t_ld * 1e3:8.1f} ms   {peer:<30}{t_cv * 1e3:8.1f} ms"
        f"{t_cv / t_ld:9.2f}×"
    )


def bench_camera(name: str, cam: ld.Camera, imgs: dict[str, np.ndarray], repeat: int) -> None:
    ncpu = os.cpu_count() or 1
    print(f"\n{name}")
    print(
        f"{'lensdist':<26}{'threads':<9}{'lensdist':>11}   {'OpenCV':<30}{'OpenCV':>11}"
        f"{'ratio':>10}"
    )
    for label, threads in (("1", 1), (f"all {ncpu}", None)):
        cv2.setNumThreads(1 if threads == 1 else ncpu)
        bench_threads(cam, imgs, repeat, label, threads)


def bench_threads(
    cam: ld.Camera, imgs: dict[str, np.ndarray], repeat: int, label: str, threads: int | None
) -> None:
    K, D = cam.to_opencv()
    t_cv, (mx, my) = best_of(
        lambda: cv2.initUndistortRectifyMap(K, D, None, K, (W, H), cv2.CV_32FC1), repeat
    )
    t_ld, m = best_of(lambda: ld.undistort_map(cam, threads=threads), repeat)
    row("undistort_map", label, t_ld, "initUndistortRectifyMap 32F", t_cv)
    f1, f2 = cv2.convertMaps(mx, my, cv2.CV_16SC2)
    for kind, img in imgs.items():
        t_ld, _ = best_of(lambda i=img: ld.remap(i, m, threads=threads), repeat)
        t_cvf, _ = best_of(lambda i=img: cv2.remap(i, mx, my, cv2.INTER_LINEAR), repeat)
        t_cvq, _ = best_of(lambda i=img: cv2.remap(i, f1, f2, cv2.INTER_LINEAR), repeat)
        row(f"remap bilinear {kind}", label, t_ld, "remap float maps", t_cvf)
        row("", "", t_ld, "remap CV_16SC2 maps", t_cvq)
    img3 = imgs["u8×3"]
    t_ld, _ = best_of(lambda: ld.remap(img3, m, "bicubic", threads=threads), repeat)
    t_cv, _ = best_of(lambda: cv2.remap(img3, mx, my, cv2.INTER_CUBIC), repeat)
    row("remap bicubic u8×3", label, t_ld, "remap float maps, cubic", t_cv)
    for kind, img in imgs.items():
        t_ld, _ = best_of(lambda i=img: ld.undistort_image(i, cam, threads=threads), repeat)
        t_cv, _ = best_of(lambda i=img: cv2.undistort(i, K, D), repeat)
        row(f"undistort_image {kind}", label, t_ld, "cv2.undistort", t_cv)
    t_ld, _ = best_of(lambda: ld.distort_map(cam, threads=threads), repeat)
    t_cv, _ = best_of(
        lambda: cv2.initInverseRectificationMap(K, D, None, K, (W, H), cv2.CV_32FC1), 1
    )
    row("distort_map (exact)", label, t_ld, "initInverseRectificationMap", t_cv)


def bench_batch(n: int) -> None:
    """Batch throughput against the same work done image by image in the loop below."""
    cam = opencv_sample()
    small = ld.Camera((1500, 1000), cam.fx / 4, cam.fy / 4, 749.5, 499.5, model=cam.model)
    rng = np.random.default_rng(1)
    with tempfile.TemporaryDirectory() as tmp:
        src = Path(tmp) / "in"
        src.mkdir()
        base = rng.integers(0, 256, (1000, 1500, 3), dtype=np.uint8)
        for i in range(n):
            ld.write_image(src / f"img{i:02d}.jpg", np.roll(base, i, axis=1))
        paths = sorted(src.glob("*.jpg"))
        loop_dir = Path(tmp) / "loop"
        loop_dir.mkdir()
        t0 = time.perf_counter()
        for p in paths:
            img, meta = ld.read_image(p)
            ld.write_image(loop_dir / p.name, ld.undistort_image(img, small), meta)
        t_loop = time.perf_counter() - t0
        t0 = time.perf_counter()
        res = ld.undistort_images(paths, small, Path(tmp) / "batch", progress=False)
        t_batch = time.perf_counter() - t0
        assert not res.failed, res.failed
    print(f"\nbatch: {n} JPEGs of 1500×1000×3, OpenCV's sample camera scaled to them")
    print(f"  decode + undistort + encode, one by one:  {t_loop / n * 1e3:7.1f} ms per image")
    print(f"  ld.undistort_images (default jobs):       {t_batch / n * 1e3:7.1f} ms per image")
    print(f"  batch / one-by-one:                       {t_batch / t_loop:7.2f}")


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--repeat", type=int, default=3)
    ap.add_argument("--quick", action="store_true")
    args = ap.parse_args()
    ncpu = os.cpu_count() or 1
    print(
        f"{platform.processor() or platform.machine()}, {ncpu} cores, SIMD {ld.simd()}, "
        f"OpenCV {cv2.__version__}"
    )
    print(f"{W}×{H} = {W * H / 1e6:.0f} MP, bilinear unless named, best of {args.repeat}")
    imgs = images()
    cams = [("OpenCV's sample camera (5 coefficients)", opencv_sample())]
    if args.quick:
        imgs = {"u8×3": imgs["u8×3"]}
    else:
        cams.append(("Azure Kinect colour camera (rational, 8 coefficients)", kinect()))
    for name, cam in cams:
        bench_camera(name, cam, imgs, args.repeat)
    bench_batch(8)


if __name__ == "__main__":
    main()
