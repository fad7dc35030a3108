"""Ma, Chen & Moore, "Rational radial distortion models with analytical undistortion
formulae" (arXiv cs/0307047), Table III: models #0–#9 of their Table II calibrated on
Zhang's five images (the "Microsoft images"), with the skew free.

Each model is calibrated by ``ld.calibrate`` (Zhang's closed-form start, distortion
starting at the identity — the paper's "initial guess for k is chosen to be 0" — then
Levenberg–Marquardt over everything); the table gives our J (eq. 8: the sum of squared
pixel residuals over all points), the rank of J among the ten models, k and
(α, γ, u0, β, v0) beside the paper's. Model #0 is also compared with Zhang's own
published calibration of the same data (README.txt beside it).

Tables IV and V use the authors' desktop and ODIS camera images, which were never
published ("available upon request"), so they are not reproduced.
"""

from __future__ import annotations

import csv
import io
from dataclasses import dataclass
from importlib.resources import files

import numpy as np
from numpy.typing import NDArray

from ..calib import calibrate

#: Zhang's images: 640 × 480.
IMAGE_SIZE = (640, 480)
NAMES = tuple(f"ma{i}" for i in range(10))

#: Ma, Chen & Moore, Table III ("Comparison results using Microsoft images"): per model
#: #, J, rank, k and (α, γ, u0, β, v0), as printed.
PAPER_TABLE_III: dict[str, tuple[float, int, tuple[float, ...], tuple[float, ...]]] = {
    "ma0": (144.8802, 2, (-0.2286, 0.1905), (832.4860, 0.2042, 303.9605, 832.5157, 206.5811)),
    "ma1": (180.5714, 8, (-0.0984,), (845.3051, 0.1918, 303.5723, 845.2628, 208.4394)),
    "ma2": (148.2789, 7, (-0.1984,), (830.7425, 0.2166, 303.9486, 830.7983, 206.5574)),
    "ma3": (145.6592, 5, (-0.0215, -0.1566), (833.6508, 0.2075, 303.9847, 833.6866, 206.5553)),
    "ma4": (185.0628, 9, (0.1031,), (846.1300, 0.1921, 303.5070, 846.0823, 208.6944)),
    "ma5": (147.0000, 6, (0.2050,), (831.0863, 0.2139, 303.9647, 831.1368, 206.5175)),
    "ma6": (145.4682, 4, (-0.0174, 0.1702), (833.3970, 0.2071, 303.9689, 833.4324, 206.5567)),
    "ma7": (145.4504, 3, (0.0170, 0.1725), (833.3849, 0.2068, 303.9719, 833.4198, 206.5443)),
    "ma8": (
        144.8328,
        1,
        (1.6457, 1.6115, 0.4054),
        (830.9411, 0.2044, 303.9571, 830.9705, 206.5833),
    ),
    "ma9": (
        144.8257,
        0,
        (1.2790, -0.0119, 1.5478),
        (831.7373, 0.2045, 303.9573, 831.7665, 206.5925),
    ),
}

#: Zhang's own calibration of the data (README.txt, from MSR-TR-98-71): α, γ, u0, β, v0,
#: k1, k2 of model #0, as printed.
ZHANG_1998 = {
    "alpha": 832.5,
    "gamma": 0.2045,
    "u0": 303.959,
    "beta": 832.53,
    "v0": 206.585,
    "k1": -0.228601,
    "k2": 0.190353,
}

INTRINSICS = ("alpha", "gamma", "u0", "beta", "v0")
#: Our camera's field of each of the paper's intrinsics.
CAMERA_FIELD = {"alpha": "fx", "gamma": "skew", "u0": "cx", "beta": "fy", "v0": "cy"}
CSV_COLUMNS = (
    "model",
    "J",
    "paper_J",
    "rank",
    "paper_rank",
    "k",
    "paper_k",
    *(c for name in INTRINSICS for c in (name, f"paper_{name}")),
    *(f"std_{name}" for name in INTRINSICS),
    "std_k",
)


@dataclass(frozen=True)
class Row:
    """One model: ours (J, rank, k, intrinsics and their 1σ) and the paper's."""

    model: str
    J: float
    rank: int
    k: tuple[float, ...]
    intrinsics: tuple[float, ...]  # α, γ, u0, β, v0
    std_k: tuple[float, ...]
    std_intrinsics: tuple[float, ...]
    paper_J: float
    paper_rank: int
    paper_k: tuple[float, ...]
    paper_intrinsics: tuple[float, ...]


def zhang_data() -> tuple[NDArray[np.float64], list[NDArray[np.float64]]]:
    """Zhang's target (256 corners (X, Y) in inches, Z = 0) and its corners in each of the
    five images (pixels), in the same order: every line of Model.txt / dataN.txt holds
    the four corners of one square."""
    root = files("lensdist.studies") / "data" / "zhang1998"

    def read(name: str) -> NDArray[np.float64]:
        text = (root / name).read_text(encoding="utf-8")
        return np.array(text.split(), dtype=np.float64).reshape(-1, 2)

    return read("Model.txt"), [read(f"data{i}.txt") for i in range(1, 6)]


def run() -> list[Row]:
    obj, imgs = zhang_data()
    cals = {name: calibrate(obj, imgs, IMAGE_SIZE, model=name) for name in NAMES}
    order = sorted(NAMES, key=lambda n: cals[n].objective)
    rows = []
    for name in NAMES:
        cal = cals[name]
        cam = cal.camera
        assert cam.model is not None
        paper = PAPER_TABLE_III[name]
        fields = [CAMERA_FIELD[n] for n in INTRINSICS]
        rows.append(
            Row(
                model=name,
                J=cal.objective,
                rank=order.index(name),
                k=tuple(float(v) for v in cam.model.params),
                intrinsics=tuple(float(getattr(cam, f)) for f in fields),
                std_k=tuple(cal.std[n] for n in cam.model.param_names),
                std_intrinsics=tuple(cal.std[f] for f in fields),
                paper_J=paper[0],
                paper_rank=paper[1],
                paper_k=paper[2],
                paper_intrinsics=paper[3],
            )
        )
    return rows


def _pair(ours: float, paper: float) -> str:
    return f"{ours:.4f} / {paper:.4f}"


def to_markdown(rows: list[Row]) -> str:
    """Table III as the paper prints it (4 decimals), each cell "ours / paper"."""
    out = [
        "| # | J | rank | k (ours) | k (paper) | α | γ | u0 | β | v0 |",
        "|---|---|---|---|---|---|---|---|---|---|",
    ]
    for r in rows:
        cells = [
            r.model[2:],
            _pair(r.J, r.paper_J),
            f"{r.rank} / {r.paper_rank}",
            ", ".join(f"{v:.4f}" for v in r.k),
            ", ".join(f"{v:.4f}" for v in r.paper_k),
            *(_pair(o, p) for o, p in zip(r.intrinsics, r.paper_intrinsics, strict=True)),
        ]
        out.append("| " + " | ".join(cells) + " |")
    r0 = next(r for r in rows if r.model == "ma0")
    ours0 = dict(zip(INTRINSICS, r0.intrinsics, strict=True)) | {"k1": r0.k[0], "k2": r0.k[1]}
    out += [
        "",
        "Model #0 against Zhang's own calibration of the same data (README.txt):",
        "",
        "| | α | γ | u0 | β | v0 | k1 | k2 |",
        "|---|---|---|---|---|---|---|---|",
        "| ours | " + " | ".join(f"{ours0[n]:.6g}" for n in ZHANG_1998) + " |",
        "| Zhang | " + " | ".join(f"{v:g}" for v in ZHANG_1998.values()) + " |",
    ]
    return "\n".join(out)


def to_csv(rows: list[Row]) -> str:
    buf = io.StringIO()
    w = csv.writer(buf, lineterminator="\n")
    w.writerow(CSV_COLUMNS)

    def vec(v: tuple[float, ...]) -> str:
        return " ".join(repr(x) for x in v)

    for r in rows:
        pairs = [x for o, p in zip(r.intrinsics, r.paper_intrinsics, strict=True) for x in (o, p)]
        w.writerow(
            [
                r.model,
                repr(r.J),
                repr(r.paper_J),
                r.rank,
                r.paper_rank,
                vec(r.k),
                vec(r.paper_k),
                *(repr(x) for x in pairs),
                *(repr(x) for x in r.std_intrinsics),
                vec(r.std_k),
            ]
        )
    return buf.getvalue()
