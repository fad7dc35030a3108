"""The command line, run as a user would: files in, files out, errors that name the line."""

from __future__ import annotations

import json
import subprocess
import sys
from pathlib import Path

import cv2
import numpy as np
import pytest

import lensdist as ld
from lensdist.cli import main

DATA = Path(__file__).parent / "data"
K = ["535.9157", "535.9157", "342.2832", "235.5708"]
D = ["-0.266373", "-0.038589", "0.001783", "-0.000281", "0.238392"]
#: Round-off in pixels at f ≈ 536 px.
PX_TOL = 1e-9


def _cv_reference():
    uv = np.loadtxt(DATA / "left01_corners.csv", delimiter=",", comments="#", skiprows=3)
    Km = np.array([[535.9157, 0, 342.2832], [0, 535.9157, 235.5708], [0, 0, 1]])
    crit = (cv2.TERM_CRITERIA_COUNT | cv2.TERM_CRITERIA_EPS, 1000, 1e-15)
    ref = cv2.undistortPoints(uv.reshape(-1, 1, 2), Km, np.array(D, float), P=Km, criteria=crit)
    return uv, ref.reshape(-1, 2)


def test_undistort_points_csv_against_opencv(tmp_path):
    out = tmp_path / "ideal.csv"
    args = ["undistort-points", str(DATA / "left01_corners.csv"), "--K", *K, "--opencv", *D]
    assert main([*args, "-o", str(out)]) == 0
    rows = np.genfromtxt(out, delimiter=",", names=True)
    _, ref = _cv_reference()
    assert len(rows) == 54
    np.testing.assert_allclose(np.column_stack([rows["x"], rows["y"]]), ref, atol=PX_TOL, rtol=0)
    assert (rows["status"] == 0).all() and (rows["converged"] == 1).all()


def test_json_and_npy_outputs_and_round_trip(tmp_path):
    src = DATA / "left01_corners.csv"
    js = tmp_path / "ideal.json"
    assert main(["undistort-points", str(src), "--K", *K, "--opencv", *D, "-o", str(js)]) == 0
    doc = json.loads(js.read_text())
    assert doc["summary"]["converged"] == 54
    assert doc["model"]["params"]["k3"] == pytest.approx(0.238392)
    ideal = tmp_path / "ideal.npy"
    assert main(["undistort-points", str(src), "--K", *K, "--opencv", *D, "-o", str(ideal)]) == 0
    rec = np.load(ideal)
    assert rec.dtype.names == ("x", "y", "status", "converged", "iterations", "residual")
    back = tmp_path / "back.csv"
    assert main(["distort-points", str(ideal), "--K", *K, "--opencv", *D, "-o", str(back)]) == 0
    uv, _ = _cv_reference()
    rows = np.genfromtxt(back, delimiter=",", names=True)
    np.testing.assert_allclose(np.column_stack([rows["x"], rows["y"]]), uv, atol=PX_TOL, rtol=0)


def test_flags_form_equals_opencv_form(tmp_path, capsys):
    src = str(DATA / "left01_corners.csv")
    main(["undistort-points", src, "--K", *K, "--opencv", *D])
    a = capsys.readouterr().out
    main(["undistort-points", src, "--K", *K, "--k", D[0], D[1], D[4], "--p", D[2], D[3]])
    assert capsys.readouterr().out == a


def test_points_past_the_fold_are_nan_and_strict_exits_3(tmp_path, capsys):
    pts = tmp_path / "p.csv"
    pts.write_text("x,y\n0.1,0.2\n0.9,0.0\n")  # k1=-0.3 maps no ideal point to r=0.9
    assert main(["undistort-points", str(pts), "--k", "-0.3"]) == 0
    out = capsys.readouterr()
    lines = out.out.strip().splitlines()
    assert lines[2].startswith("nan,nan,2,0")
    assert "1 outside the invertible domain" in out.err
    assert main(["undistort-points", str(pts), "--k", "-0.3", "--strict"]) == 3


@pytest.mark.parametrize(
    ("content", "message"),
    [
        ("x,y\n1,2\n3,oops\n", r"p\.csv:3: not a number in '3', 'oops'"),
        ("x,y\n1\n", r"p\.csv:2: expected at least 2 columns"),
        ("x,y\n", r"p\.csv: no points"),
    ],
)
def test_malformed_csv_names_file_and_line(tmp_path, capsys, content, message):
    pts = tmp_path / "p.csv"
    pts.write_text(content)
    assert main(["undistort-points", str(pts), "--k", "0.1"]) == 2
    import re

    assert re.search(message, capsys.readouterr().err)


def test_model_flag_errors(capsys):
    src = str(DATA / "left01_corners.csv")
    assert main(["undistort-points", src, "--opencv", "0.1", "0.2", "0.3"]) == 2
    assert "4, 5, 8, 12 or 14" in capsys.readouterr().err
    assert main(["undistort-points", src]) == 2
    assert "no model" in capsys.readouterr().err
    assert main(["undistort-points", src, "--k", "0.1", "--K", "1", "2", "3"]) == 2
    assert "--K takes 4 values" in capsys.readouterr().err


@pytest.mark.parametrize("command", ["distort-points", "undistort-points"])
def test_help_runs_as_a_program(command):
    r = subprocess.run(
        [sys.executable, "-m", "lensdist", command, "--help"], capture_output=True, text=True
    )
    assert r.returncode == 0 and "--opencv" in r.stdout and "--direction" in r.stdout


def test_correction_direction_flag(tmp_path, capsys):
    pts = tmp_path / "p.csv"
    pts.write_text("0.3,0.2\n")
    main(["undistort-points", str(pts), "--k", "0.1", "--direction", "correction"])
    x, y = map(float, capsys.readouterr().out.splitlines()[1].split(",")[:2])
    expect = ld.Brown(k=[0.1], direction="correction").undistort([0.3, 0.2])
    assert (x, y) == tuple(expect)
