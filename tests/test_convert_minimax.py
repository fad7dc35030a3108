"""``ld.convert`` and ``lensdist convert`` fit what they are judged by — the max error over
the frame — and report the least-squares fit beside it (issue #20, point 2;
docs/fitting.md#criterion).

The case is the seed paper's own: Drap & Lefèvre, "An Exact Formula for Calculating
Inverse Radial Lens Distortions" (Sensors 2016), Sec. 5.1, "A Bridge between PhotoModeler
and Agisoft": a PhotoModeler calibration (here ezwelty/glimpse's Nikon D300 report,
4288 × 2848) re-expressed as Metashape's k1..k4, p1, p2.
"""

from __future__ import annotations

import json
import math
import warnings
from dataclasses import replace
from pathlib import Path

import numpy as np
import pytest
from _fixtures import DATA_FORMATS, LEFT_YML_DATA
from hypothesis import given, settings
from hypothesis import strategies as st
from scipy.optimize import linprog

import lensdist as ld
from lensdist.cli import main
from lensdist.cli.convert import DEFAULT_MAX_ERROR
from lensdist.formats import table
from lensdist.formats.photomodeler import read_report

DATA = DATA_FORMATS
REPORT = DATA / "photomodeler" / "glimpse_tests_CalibrationReport.txt"
#: The report's images (ezwelty/glimpse's tests read it at this size).
D300 = (4288, 2848)

#: Least squares' max error for the bridge: issue #20 measured 0.0125 px (0.012475 px on
#: the default 250,000-pixel grid), past ``lensdist convert``'s default --max-error.
LSQ_MAX_PX = 0.012
#: The minimax fit's max error asked for by the issue ("~0.006 px"): measured 0.00523 px.
MINIMAX_MAX_PX = 0.007
#: How close the minimax fit comes to the best any k1..k4, p1, p2 can do, relative to the
#: linear program's lower bound below: measured 0.27 % (0.005227 px against 0.005213 px).
NEAR_OPTIMAL_REL = 0.01
#: The linear program bounds each point's error length by its projections on this many
#: directions: |e| ≥ max projection ≥ |e| cos(π/16), so its optimum is a lower bound.
LP_DIRECTIONS = 16
#: Grid pixels of the linear program (a subset of the frame: its optimum can only be lower
#: than the optimum over the whole frame, so it stays a lower bound).
LP_POINTS = 2000
#: The judged grid of the property sweeps: their subject is which fit is smaller, not
#: the figures' precision (the API default is 250,000).
SWEEP_POINTS = 20_000


def d300() -> ld.Camera:
    return read_report(REPORT, image_size=D300)["NIKON D300 [28.00]"]


def test_the_d300_bridge_meets_the_default_bar() -> None:
    conv = ld.convert(d300(), "metashape")
    assert not conv.exact and conv.criterion == "minimax"
    assert conv.camera.model.layout()["k"] == 4 and conv.camera.model.layout()["p"] == 2
    assert conv.fidelity.max_px <= MINIMAX_MAX_PX < DEFAULT_MAX_ERROR
    # Least squares is what was refused: its max is past the bar, its RMS (what it
    # minimizes) below the minimax fit's.
    assert conv.lsq is not None and conv.lsq.max_px > LSQ_MAX_PX > DEFAULT_MAX_ERROR
    assert conv.lsq.rms_px < conv.fidelity.rms_px
    # The report's least-squares figures are those of criterion="lsq" itself.
    lsq = ld.convert(d300(), "metashape", criterion="lsq")
    assert lsq.criterion == "lsq" and lsq.lsq is None and lsq.fidelity == conv.lsq
    assert conv.fidelity == ld.fidelity(d300(), conv.camera)


def test_the_d300_bridge_is_within_one_percent_of_the_best_possible() -> None:
    """A linear program (SciPy's HiGHS) over a grid of the frame: min t with every pixel's
    error projected on 16 directions ≤ t, the Metashape model being linear in k1..k4, p1,
    p2. Its optimum is a lower bound on any such fit's max error."""
    conv = ld.convert(d300(), "metashape")
    cam = conv.camera
    p = d300().frame_grid(LP_POINTS).reshape(-1, 2)
    x = np.asarray(cam.to_model(np.asarray(d300().undistort_pixels(p))))  # same K
    scale = np.asarray(cam.model_scale())
    jac = np.asarray(cam.model.jacobian(x, wrt="params")) / scale[None, :, None]
    # Brown's distortion is x + J(x) θ: the error at θ is J θ + b.
    b = (x - np.asarray(cam.to_model(p))) / scale
    n_par = jac.shape[2]
    rows, rhs = [], []
    for a in 2 * np.pi * np.arange(LP_DIRECTIONS) / LP_DIRECTIONS:
        u = np.array([math.cos(a), math.sin(a)])
        rows.append(np.hstack([np.einsum("i,nip->np", u, jac), -np.ones((len(x), 1))]))
        rhs.append(-(b @ u))
    a_ub = np.vstack(rows)
    norms = np.linalg.norm(a_ub[:, :n_par], axis=0)
    a_ub[:, :n_par] /= norms
    cost = np.r_[np.zeros(n_par), 1.0]
    bounds = [(None, None)] * n_par + [(0, None)]
    res = linprog(cost, A_ub=a_ub, b_ub=np.concatenate(rhs), bounds=bounds, method="highs")
    assert res.success, res.message
    bound = float(res.x[-1])
    assert bound <= conv.fidelity.max_px <= bound * (1 + NEAR_OPTIMAL_REL)
    # Least squares is far from it.
    assert conv.lsq is not None and conv.lsq.max_px > 2 * bound


def test_the_d300_bridge_holds_in_the_written_file(tmp_path: Path) -> None:
    conv = ld.convert(d300(), "metashape")
    out = tmp_path / "d300.xml"
    ld.write(conv.camera, out, "metashape")
    assert ld.fidelity(d300(), ld.read(out)).max_px <= MINIMAX_MAX_PX


def test_the_d300_bridge_to_colmap_passes_too() -> None:
    # COLMAP's candidates: OPENCV (k1 k2 p1 p2) is past the bar by least squares, so
    # FULL_OPENCV (a rational model: nonlinear, refined by halved steps) is the one;
    # least squares measured 0.0104 px, minimax 0.0052 px.
    conv = ld.convert(d300(), "colmap", SWEEP_POINTS)
    assert conv.camera.model.layout()["d"] == 3
    assert conv.lsq is not None and conv.lsq.max_px > DEFAULT_MAX_ERROR
    assert conv.fidelity.max_px <= MINIMAX_MAX_PX


def test_other_conversions_gain_where_least_squares_spends_the_corners() -> None:
    # OpenCV's sample camera in Kalibr's radtan (no k3): least squares 7.09 px max at a
    # corner, minimax 1.45 px (measured); its mean rises from 0.44 to 0.87 px.
    left = ld.read(LEFT_YML_DATA)
    conv = ld.convert(left, "kalibr")
    assert conv.lsq is not None
    assert conv.fidelity.max_px < conv.lsq.max_px / 4
    assert conv.fidelity.mean_px > conv.lsq.mean_px
    # A correction target (PhotoModeler, errors carried to the image by the Jacobian):
    # Metashape's train_L, least squares 0.209 px, minimax 0.050 px (measured).
    ms = ld.read_all(DATA / "metashape" / "hwiyoung_MappingLocalization_cameras.xml")["train_L"]
    pm = ld.convert(ms, "photomodeler")
    assert pm.camera.model.direction == "correction"
    assert pm.lsq is not None and pm.fidelity.max_px < pm.lsq.max_px / 3


def test_an_exact_conversion_has_no_criterion_to_report() -> None:
    left = ld.read(LEFT_YML_DATA)
    conv = ld.convert(left, "colmap")
    assert conv.exact and conv.lsq is None
    assert ld.convert(left, "colmap", criterion="lsq").camera == conv.camera


def test_a_bad_criterion_is_refused_by_name() -> None:
    with pytest.raises(ValueError, match='criterion must be "lsq" or "minimax"'):
        ld.convert(d300(), "metashape", criterion="max")


# --- property: the minimax fit is never worse than least squares ----------------------

FIXTURES = sorted(
    p for p in DATA.glob("*/*") if p.is_file() and p.suffix.lower() not in (".md", ".dtd", ".xsd")
)
#: What a file does not say: the D300 report's image size.
SIZES = {REPORT.name: D300}
#: One target per way a representation is fitted: Brown distortion k1..k4 p1 p2
#: (metashape), a correction model in mm (photomodeler), k1 k2 p1 p2 (kalibr), the ptlens
#: of Lensfun's own sensor, and a choice among candidates (opensfm).
SWEEP_TARGETS = ("metashape", "photomodeler", "kalibr", "lensfun", "opensfm")


def _first(path: Path) -> ld.Camera:
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")  # the readers' notes are the format tests' subject
        cam = next(iter(ld.read_all(path, image_size=SIZES.get(path.name)).values()))
    if cam.pixel_pitch_mm is None:  # PhotoModeler works in mm: a 5 µm pitch, one focal
        cam = replace(cam, pixel_pitch_mm=(0.005, 0.005 * cam.fx / cam.fy))
    return cam


@pytest.mark.parametrize("path", FIXTURES, ids=lambda p: f"{p.parent.name}/{p.name}")
def test_minimax_is_never_worse_than_least_squares_on_every_fixture(path: Path) -> None:
    cam = _first(path)
    for fmt in SWEEP_TARGETS:
        with warnings.catch_warnings():
            warnings.simplefilter("ignore")
            conv = ld.convert(cam, fmt, SWEEP_POINTS)
        if conv.exact:
            assert conv.lsq is None
            continue
        assert conv.lsq is not None, fmt
        assert conv.fidelity.max_px <= conv.lsq.max_px, fmt


@st.composite
def brown_cameras(draw: st.DrawFn) -> ld.Camera:
    w = draw(st.integers(320, 6000))
    h = draw(st.integers(240, 4000))
    f = draw(st.floats(0.6, 2.0)) * max(w, h)
    k = [draw(st.floats(-0.3, 0.3)), draw(st.floats(-0.1, 0.1)), draw(st.floats(-0.05, 0.05))]
    p = [draw(st.floats(-1e-3, 1e-3)), draw(st.floats(-1e-3, 1e-3))]
    return ld.Camera((w, h), f, f, (w - 1) / 2, (h - 1) / 2, model=ld.Brown(k=k, p=p))


@settings(max_examples=10)
@given(cam=brown_cameras(), fmt=st.sampled_from(["kalibr", "photomodeler", "colmap"]))
def test_minimax_is_never_worse_than_least_squares_on_brown_cameras(
    cam: ld.Camera, fmt: str
) -> None:
    # k3 ≠ 0 for Kalibr's k1 k2; a distortion model for PhotoModeler's correction one;
    # COLMAP holds it exactly as FULL_OPENCV (no fit: no criterion).
    cam = replace(cam, pixel_pitch_mm=(0.004, 0.004))
    try:
        conv = ld.convert(cam, fmt, SWEEP_POINTS)
    except ValueError:
        return  # a camera whose frame reaches past its fold: nothing to fit
    if conv.exact:
        assert conv.lsq is None
        return
    assert conv.lsq is not None and conv.fidelity.max_px <= conv.lsq.max_px


# --- the command line -----------------------------------------------------------------

CLI_D300 = [str(REPORT), "--image-size", "4288", "2848", "--to", "metashape"]


def test_cli_converts_the_d300_at_the_default_bar_and_shows_both_fits(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    out = tmp_path / "d300.xml"
    assert main(["convert", *CLI_D300, "-o", str(out)]) == 0
    err = capsys.readouterr().err
    assert "(fitted)" in err and "--criterion minimax" in err
    assert "least squares gave mean 0.00211 px, max 0.0125 px" in err
    assert ld.fidelity(d300(), ld.read(out)).max_px <= MINIMAX_MAX_PX
    # As JSON: the criterion and both fits' figures.
    assert main(["convert", *CLI_D300, "-o", str(tmp_path / "j.xml"), "--json"]) == 0
    rep = json.loads(capsys.readouterr().err.splitlines()[0])[0]
    assert rep["criterion"] == "minimax" and rep["max_px"] <= MINIMAX_MAX_PX
    assert rep["lsq"]["max_px"] > LSQ_MAX_PX and rep["lsq"]["mean_px"] < rep["mean_px"]


def test_cli_least_squares_is_refused_at_the_default_bar(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    out = tmp_path / "d300.xml"
    assert main(["convert", *CLI_D300, "-o", str(out), "--criterion", "lsq"]) == 3
    err = capsys.readouterr().err
    assert "max error 0.0125 px exceeds --max-error 0.01 px" in err
    assert "--criterion minimax fits the max error" in err and not out.exists()
    with pytest.raises(SystemExit) as e:  # argparse's choices: one line, exit 2
        main(["convert", *CLI_D300, "--criterion", "max"])
    assert e.value.code == 2 and "--criterion" in capsys.readouterr().err


def test_every_writable_format_takes_the_criterion() -> None:
    # The criterion travels to every format's representation: none refuses it.
    cam = ld.read(LEFT_YML_DATA)
    cam = replace(cam, model=ld.Brown.from_opencv([-0.27, 0.1, 1e-3, -3e-4, 0.0, 0.02, 0.0, 0.0]))
    cam = replace(cam, pixel_pitch_mm=(0.006, 0.006))
    for name, f in table().items():
        if f.write is None or f.represent is None:
            continue
        for crit in ("lsq", "minimax"):
            conv = ld.convert(cam, name, SWEEP_POINTS, criterion=crit)
            assert conv.criterion == crit, name
            assert math.isfinite(conv.fidelity.max_px), name
