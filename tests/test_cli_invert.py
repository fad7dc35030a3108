"""``lensdist invert`` and ``lensdist study drap``, run as a user would."""

from __future__ import annotations

import csv
import io
import json
import subprocess
import sys

import numpy as np
import pytest

import lensdist as ld
from lensdist.cli import main
from lensdist.studies import drap

#: The issue's (and the README's) example: the D700 of Drap & Lefèvre, Table 1.
D700_ARGS = [
    "invert",
    "--k",
    "1.532e-4",
    "-9.656e-8",
    "7.245e-11",
    "--units",
    "mm",
    "--frame",
    "36",
    "24",
    "--pixel-size",
    "0.008459",
    "--order",
    "9",
]


def test_d700_side_by_side(capsys):
    assert main([*D700_ARGS, "--method", "both"]) == 0
    out, err = capsys.readouterr()
    assert "series" in out and "fit (lsq)" in out
    assert "series convergence radius  22.0366 mm" in out
    assert "frame corner radius        21.6333 mm" in out
    # b7 of the series is Appendix C's, not Table 1's printed value.
    assert "-1.27199307702e-21" in out
    assert "past the series' radius of convergence" in err


def test_d700_json():
    # As a subprocess: the installed entry point, argv exponents with a leading minus.
    res = subprocess.run(
        [sys.executable, "-m", "lensdist", *D700_ARGS, "--method", "both", "--json"],
        capture_output=True,
        text=True,
        check=True,
    )
    doc = json.loads(res.stdout)
    series, fit = doc["methods"]["series"], doc["methods"]["fit (lsq)"]
    np.testing.assert_array_equal(series["k"], ld.inverse_series(drap.D700_K, 9))
    assert series["direction"] == "distortion" and doc["model"]["direction"] == "correction"
    assert fit["report"]["max_px"] <= 1e-4 < series["report"]["max_px"]
    assert doc["convergence_radius"] == pytest.approx(22.0366, abs=1e-4)
    assert doc["inverse_input_radius"] > doc["convergence_radius"]
    assert doc["frame"]["corner_radius"] == pytest.approx(21.6333, abs=1e-4)
    assert any("convergence" in w for w in doc["warnings"])


def test_pixels_and_focal_length_mean_normalized_units(capsys):
    # OpenCV's sample camera, radial part, frame in pixels: the same as the API in
    # focal-normalized units, with a distortion model by default.
    f, cx, cy = 535.9157, 342.2832, 235.5708
    k = [-0.266373, -0.038589, 0.238392]
    args = ["invert", "--k", *map(str, k), "--units", "px", "--frame", "640", "480"]
    args += ["--focal", str(f), "--center", str(cx), str(cy), "--order", "6"]
    assert main([*args, "--method", "fit", "--criterion", "minimax", "--json"]) == 0
    doc = json.loads(capsys.readouterr().out)
    frame = ld.Frame(640 / f, 480 / f, center=(cx / f, cy / f), pixel_size=1 / f)
    inv, rep = ld.fit_inverse(ld.Brown(k=k), frame, 6, criterion="minimax")
    got = doc["methods"]["fit (minimax)"]
    assert doc["model"]["direction"] == "distortion" and got["direction"] == "correction"
    np.testing.assert_allclose(got["k"], inv.k, rtol=1e-9)
    assert got["report"]["max_px"] == pytest.approx(rep.max_px, rel=1e-9)


def test_plot_writes_a_png(tmp_path):
    out = tmp_path / "d700.png"
    assert main([*D700_ARGS, "--method", "both", "--plot", str(out)]) == 0
    assert out.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"


@pytest.mark.parametrize(
    ("extra", "message"),
    [
        (["--units", "px", "--frame", "640", "480"], "--focal"),
        (["--p", "0.001", "0.0", "--method", "series"], "series inverts a radial model"),
        (["--order", "0"], "--order"),
    ],
)
def test_bad_arguments(extra, message, capsys):
    base = ["invert", "--k", "0.1", "--frame", "36", "24"]
    assert main([*base, *extra]) == 2
    assert message in capsys.readouterr().err


def test_study_drap_csv(tmp_path):
    out = tmp_path / "drap.csv"
    assert main(["study", "drap", "--format", "csv", "--loops", "10", "-o", str(out)]) == 0
    rows = list(csv.DictReader(io.StringIO(out.read_text())))
    assert list(rows[0]) == list(drap.CSV_COLUMNS)
    table3 = {r["quantity"]: r for r in rows if r["section"] == "Table 3"}
    # Table 3 comes out exactly with the table's printed b7.
    assert float(table3["share < 0.2 px, printed b7"]["ours"]) == 0.9344
    assert float(table3["share < 1 px, printed b7"]["ours"]) == 0.9732
    b7 = next(r for r in rows if r["section"] == "Table 1" and r["quantity"] == "b7")
    assert "Appendix C" in b7["note"]


def test_study_drap_markdown(capsys):
    assert main(["study", "drap", "--loops", "10"]) == 0
    out = capsys.readouterr().out
    assert "### Table 1" in out and "### Algorithm 1" in out
    assert "| quantity | ours | paper | note |" in out


def test_algorithm_1_needs_more_iterations_than_newton():
    # Algorithm 1 converges linearly (factor ≈ 2 k1 r² at the D700's corner), Newton
    # quadratically; both land on the same points.
    m = drap.d700()
    img = np.array([[18.0, 12.0], [9.0, 6.0]])
    ideal = m.undistort(img)
    p, its = drap.algorithm_1(drap.D700_K, ideal, tol=1e-13)
    _, info = m.distort(ideal, return_info=True)
    np.testing.assert_allclose(p, img, atol=1e-11)
    assert its[0] > its[1] > int(info.iterations.max())
