"""Reading camera files: ``ld.read_all`` on large files against the fastest plain parser of
the same bytes, and the conversion of the 94-sensor Metashape project (issue #21).

    python benchmarks/formats.py [--cameras 700000] [--mb 60] [--repeat 1] [--only TEXT]

The files are written to a temporary folder beforehand, each below the 64 MiB limit of a
camera file (``lensdist.formats._io.MAX_FILE_BYTES``):

* COLMAP ``cameras.txt`` and ``cameras.bin`` with ``--cameras`` OPENCV cameras of 4000 × 3000
  pixels, twice: every camera with the same intrinsics (a COLMAP project with one camera per
  image of one body, as ``colmap feature_extractor`` writes it) and every camera with its own
  (after a bundle adjustment that refines each). The peers: ``np.loadtxt`` of the numeric
  columns, ``np.fromfile`` of the fixed-size records.
* An OpenCV FileStorage YAML of indexed cameras (``K1``/``D1``, ``K2``/``D2``, … as OpenCV's
  ``stereoCalibrate`` sample names them) of about ``--mb`` MB; peer ``yaml.load`` with
  ``yaml.CSafeLoader`` (``%YAML:1.0`` blanked, OpenCV's tags accepted as mappings).
* A Lensfun database of about ``--mb`` MB: the two lenses of the test fixture
  ``slr-pentax.v2.excerpt.xml`` (a zoom with ptlens terms, one with poly3) repeated under
  numbered model names; peer ``xml.etree.ElementTree.fromstring`` (lxml where installed).
* ``lensdist convert`` of ``tests/data/formats/metashape/bitbyt3r_metashape-automation_cameras.xml``
  (94 sensors) to opencv-yaml (an exact mapping; each camera's fidelity is measured over
  its frame), in-process, imports excluded.

Every measurement runs in a fresh interpreter (lensdist and the peer each in their own), so
the peak resident set (Linux's VmHWM, reset just before) is that of the read alone, in MB
(10^6 bytes) above the interpreter's set before it. Figures are printed, never asserted.
"""

from __future__ import annotations

import argparse
import json
import os
import platform
import struct
import subprocess
import sys
import tempfile
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent
LENSFUN_FIXTURE = ROOT / "tests/data/formats/lensfun/slr-pentax.v2.excerpt.xml"
METASHAPE_FIXTURE = ROOT / "tests/data/formats/metashape/bitbyt3r_metashape-automation_cameras.xml"
#: Headroom under the 64 MiB camera-file limit for the generated files.
LIMIT_BYTES = 63 * 1024 * 1024

CHILD = r"""
import json, sys, time
how, path, repeat = sys.argv[1], sys.argv[2], int(sys.argv[3])

def status(key):
    with open("/proc/self/status") as f:
        line = next(v for v in f if v.startswith(key + ":"))
    return int(line.split()[1]) * 1024  # kB

def run():
    if how == "lensdist":
        import lensdist as ld
        return len(ld.read_all(path))
    if how == "loadtxt":
        import numpy as np
        a = np.loadtxt(path, comments="#", usecols=[0, 2, 3, 4, 5, 6, 7, 8, 9, 10, 11])
        return len(a)
    if how == "fromfile":
        import numpy as np
        rec = np.dtype([("id", "<u4"), ("model", "<i4"), ("w", "<u8"), ("h", "<u8"),
                        ("p", "<f8", 8)])
        n = int(np.fromfile(path, "<u8", 1)[0])
        return len(np.fromfile(path, rec, n, offset=8))
    if how == "yaml":
        import re, yaml
        text = open(path, encoding="utf-8").read()
        text = re.sub(r"\A%YAML[: ]?1\.\d+", "", text, count=1)
        loader = type("L", (yaml.CSafeLoader,), {})
        opencv = "tag:yaml.org,2002:opencv"
        loader.add_multi_constructor(opencv, lambda l, s, n: l.construct_mapping(n))
        return len(yaml.load(text, Loader=loader))
    if how == "xml":
        try:
            from lxml import etree as et
            return len(et.fromstring(open(path, "rb").read()))
        except ImportError:
            import xml.etree.ElementTree as et
            return len(et.fromstring(open(path, encoding="utf-8").read()))
    if how == "convert":
        import lensdist as ld
        cams = ld.read_all(path)
        return sum(ld.convert(c, "opencv-yaml").exact for c in cams.values())
    raise SystemExit(how)

# Imports and first calls happen before the measurement: a read of a small file warms up.
if how in ("lensdist", "convert"):
    import lensdist as ld
    import lensdist.formats
import numpy, yaml, xml.etree.ElementTree
best = float("inf")
for _ in range(repeat):
    with open("/proc/self/clear_refs", "w") as f:
        f.write("5")  # resets VmHWM, the peak, to the present resident set
    before = status("VmRSS")
    t0 = time.perf_counter()
    n = run()
    best = min(best, time.perf_counter() - t0)
    peak = status("VmHWM") - before
print(json.dumps({"seconds": best, "n": n, "peak": peak}))
"""


def _measure(how: str, path: Path, repeat: int) -> dict[str, float]:
    env = dict(os.environ, PYTHONPATH=str(ROOT / "python"))
    out = subprocess.run(
        [sys.executable, "-c", CHILD, how, str(path), str(repeat)],
        check=True,
        capture_output=True,
        text=True,
        env=env,
    )
    result: dict[str, float] = json.loads(out.stdout.strip().splitlines()[-1])
    return result


# --- the files ------------------------------------------------------------------------------


def _opencv_params(i: int, distinct: bool) -> tuple[float, ...]:
    if not distinct:
        return (3101.25, 3100.5, 2000.5, 1500.5, -0.1215, 0.0367, 0.00021, -0.00034)
    # Every camera its own focal lengths and radial terms (what a bundle adjustment refines
    # per image), 6 significant digits: 700,000 such lines stay under the file limit.
    a, b = i % 100_000, i // 100_000  # (fx, k1) differs for every i below 10⁷
    return (
        3000.0 + a * 0.01,
        3000.25 + a * 0.01,
        2000.5,
        1500.5,
        -0.12 - b * 0.001,
        0.036 + a * 1e-7,
        0.00021,
        -0.00034,
    )


def _g(x: float) -> str:
    return f"{x:.6g}"


def write_colmap(folder: Path, n: int, distinct: bool) -> tuple[Path, Path]:
    tag = "distinct" if distinct else "same"
    txt, binary = folder / f"{tag}_cameras.txt", folder / f"{tag}_cameras.bin"
    with open(txt, "w") as f:
        f.write("# Camera list with one line of data per camera:\n")
        f.write("#   CAMERA_ID, MODEL, WIDTH, HEIGHT, PARAMS[]\n")
        f.write(f"# Number of cameras: {n}\n")
        same = " ".join(_g(v) for v in _opencv_params(0, False))
        for i in range(1, n + 1):
            p = " ".join(_g(v) for v in _opencv_params(i, True)) if distinct else same
            f.write(f"{i} OPENCV 4000 3000 {p}\n")
    head = struct.Struct("<IiQQ8d")
    with open(binary, "wb") as f:
        f.write(struct.pack("<Q", n))
        for i in range(1, n + 1):
            f.write(head.pack(i, 4, 4000, 3000, *_opencv_params(i, distinct)))
    for p in (txt, binary):
        assert p.stat().st_size < LIMIT_BYTES, f"{p} is {p.stat().st_size} bytes"
    return txt, binary


def write_yaml(folder: Path, mb: float) -> Path:
    path = folder / "cameras.yml"
    block = (
        "K{i}: !!opencv-matrix\n   rows: 3\n   cols: 3\n   dt: d\n"
        "   data: [ {fx}, 0., 1.9995e+03, 0., {fy}, 1.4995e+03, 0., 0., 1. ]\n"
        "D{i}: !!opencv-matrix\n   rows: 1\n   cols: 5\n   dt: d\n"
        "   data: [ -1.215e-01, 3.67e-02, 2.1e-04, -3.4e-04, {k3} ]\n"
        "image_width{i}: 4000\nimage_height{i}: 3000\n"
    )
    size, i = 0, 0
    with open(path, "w") as f:
        f.write("%YAML:1.0\n---\n")
        while size < mb * 1e6:
            i += 1
            j = (i * 7919) % 10007
            s = block.format(
                i=i, fx=_g(3100 + j * 0.0137), fy=_g(3100 + j * 0.0131), k3=_g(j * 1e-7)
            )
            f.write(s)
            size += len(s)
    assert path.stat().st_size < LIMIT_BYTES
    return path


def write_lensfun(folder: Path, mb: float) -> Path:
    text = LENSFUN_FIXTURE.read_text(encoding="utf-8")
    start, end = text.index("<lens>"), text.rindex("</lens>") + len("</lens>")
    lenses = text[start:end]
    path = folder / "lensfun.xml"
    size, i = 0, 0
    with open(path, "w", encoding="utf-8") as f:
        f.write(text[:start])
        while size < mb * 1e6:
            i += 1
            s = lenses.replace("</model>", f" #{i}</model>") + "\n\n    "
            f.write(s)
            size += len(s)
        f.write(text[end:])
    assert path.stat().st_size < LIMIT_BYTES
    return path


# --- the table ------------------------------------------------------------------------------


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--cameras", type=int, default=700_000, help="cameras of the COLMAP files")
    ap.add_argument("--mb", type=float, default=60.0, help="size of the YAML and Lensfun files")
    ap.add_argument("--repeat", type=int, default=1, help="best of N reads per measurement")
    ap.add_argument("--only", default="", help="the rows whose label contains this text")
    args = ap.parse_args()
    import numpy as np
    import yaml

    import lensdist as ld

    print(
        f"lensdist {ld.__version__}, Python {platform.python_version()}, numpy {np.__version__}, "
        f"PyYAML {yaml.__version__} (libyaml {yaml.__with_libyaml__}), "
        f"{platform.machine()}, {os.cpu_count()} cores, lensdist SIMD {ld.simd()}; "
        f"best of {args.repeat}"
    )
    with tempfile.TemporaryDirectory() as tmp:
        folder = Path(tmp)
        rows = []
        for distinct in (False, True):
            txt, binary = write_colmap(folder, args.cameras, distinct)
            tag = "own intrinsics" if distinct else "one intrinsics"
            rows.append((f"COLMAP cameras.txt, {tag}", txt, "loadtxt"))
            rows.append((f"COLMAP cameras.bin, {tag}", binary, "fromfile"))
        rows.append(("OpenCV YAML, indexed cameras", write_yaml(folder, args.mb), "yaml"))
        rows.append(("Lensfun XML", write_lensfun(folder, args.mb), "xml"))
        print(
            f"{'file':40} {'MB':>6} {'cameras':>8} {'ld s':>7} {'cam/s':>9} {'ld MB':>7} "
            f"{'peer':>9} {'peer s':>7} {'peer MB':>8} {'ld/peer':>8}"
        )
        for label, path, peer in rows:
            if args.only not in label:
                continue
            ours = _measure("lensdist", path, args.repeat)
            theirs = _measure(peer, path, args.repeat)
            mb = path.stat().st_size / 1e6
            print(
                f"{label:40} {mb:6.1f} {ours['n']:8d} {ours['seconds']:7.2f} "
                f"{ours['n'] / ours['seconds']:9.3g} {ours['peak'] / 1e6:7.0f} "
                f"{peer:>9} {theirs['seconds']:7.2f} {theirs['peak'] / 1e6:8.0f} "
                f"{ours['seconds'] / theirs['seconds']:7.1f}×",
                flush=True,
            )
        if args.only and args.only not in "convert":
            return
        conv = _measure("convert", METASHAPE_FIXTURE, args.repeat)
        print(
            f"convert {METASHAPE_FIXTURE.name} → opencv-yaml: {conv['n']} sensors in "
            f"{conv['seconds']:.2f} s, peak {conv['peak'] / 1e6:.0f} MB"
        )


if __name__ == "__main__":
    main()
