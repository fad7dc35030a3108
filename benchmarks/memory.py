"""Memory: the peak resident memory one 24 MP image in flight adds, through the batch
worker (``lensdist.image.batch.process_image``: read, undistort, write) and through
``ld.read_image`` + ``ld.undistort_image`` + ``ld.write_image``, for a 6000 × 4000 RGB
uint8 JPEG (docs/images.md quotes the figure).

    python benchmarks/memory.py [--format jpg|png|tif] [--size 6000 4000]

Each measurement runs in a fresh interpreter: it imports everything and runs a small
image through the same path (so libraries and thread pools are loaded), notes its
resident set, runs the 24 MP image on one thread, and reports the peak resident set
(Linux's VmHWM, reset to the present set just before) minus the noted one, in MB
(10^6 bytes). The input file is written beforehand by this process. Figures are not
asserted anywhere.
"""

from __future__ import annotations

import argparse
import json
import os
import subprocess
import sys
import tempfile
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent

CHILD = r"""
import json, os, sys
import numpy as np
import lensdist as ld
from lensdist.image.batch import ImageTask, process_image

src, out, small, small_out, how = sys.argv[1:6]
w, h = (int(v) for v in sys.argv[6:8])
cam = ld.Camera((w, h), 0.8 * w, 0.8 * w, (w - 1) / 2, (h - 1) / 2,
                model=ld.Brown(k=[-0.12, 0.03]))


def status(key):
    with open("/proc/self/status") as f:
        line = next(v for v in f if v.startswith(key + ":"))
    return int(line.split()[1]) * 1024  # kB


def run(path, target, camera):
    if how == "batch":
        t = ImageTask(path, target, camera, camera.pinhole(), True, threads=1, overwrite=True)
        r = process_image(t)
        assert r.status == "written", r.error
    else:
        img, meta = ld.read_image(path)
        ld.write_image(target, ld.undistort_image(img, camera, threads=1), meta)


sw, sh = 64, 48
run(small, small_out, ld.Camera((sw, sh), 50.0, 50.0, 31.5, 23.5, model=ld.Brown(k=[-0.1])))
with open("/proc/self/clear_refs", "w") as f:
    f.write("5")  # resets VmHWM, the peak, to the present resident set
before = status("VmRSS")
run(src, out, cam)
peak = status("VmHWM")
print(json.dumps({"before": before, "peak": peak}))
"""


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--format", default="jpg", choices=["jpg", "png", "tif"])
    ap.add_argument("--size", type=int, nargs=2, default=[6000, 4000])
    args = ap.parse_args()
    import numpy as np

    import lensdist as ld

    w, h = args.size
    rng = np.random.default_rng(0)
    y, x = np.mgrid[0:h, 0:w]
    base = (127 + 100 * np.sin(x / 37.0) * np.cos(y / 23.0)).astype(np.uint8)
    img = np.stack([base, np.roll(base, 5, 1), np.roll(base, 9, 0)], -1)
    img ^= rng.integers(0, 8, img.shape, dtype=np.uint8)  # some texture for the encoder
    env = dict(os.environ, PYTHONPATH=str(ROOT / "python"))
    print(f"{w} × {h} RGB uint8 .{args.format}: {img.nbytes / 1e6:.0f} MB of pixels")
    with tempfile.TemporaryDirectory() as tmp:
        src = Path(tmp) / f"in.{args.format}"
        small = Path(tmp) / f"small.{args.format}"
        ld.write_image(src, img)
        ld.write_image(small, img[:48, :64])
        del img, base, x, y
        for how in ("batch", "api"):
            r = subprocess.run(
                [
                    sys.executable,
                    "-c",
                    CHILD,
                    str(src),
                    str(Path(tmp) / f"out.{args.format}"),
                    str(small),
                    str(Path(tmp) / f"small-out.{args.format}"),
                    how,
                    str(w),
                    str(h),
                ],
                env=env,
                check=True,
                capture_output=True,
                text=True,
            )
            m = json.loads(r.stdout.strip().splitlines()[-1])
            what = "process_image (batch worker)" if how == "batch" else "read + undistort + write"
            print(
                f"{what:32s} peak RSS above the warmed-up process: "
                f"{(m['peak'] - m['before']) / 1e6:.0f} MB"
            )


if __name__ == "__main__":
    main()
