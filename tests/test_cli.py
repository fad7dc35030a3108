"""The command line, run as a user would: files in, files out, errors that name the line."""

from __future__ import annotations

import json
import subprocess
import sys
from pathlib import Path

import cv2
import numpy as np
import pytest
from _fixtures import DATA, LEFT_D_TYPED, LEFT_K_TYPED, LEFT_MATRIX_TYPED

import lensdist as ld
from lensdist.cli import main

K = [str(v) for v in LEFT_K_TYPED]
D = [str(v) for v in LEFT_D_TYPED]
#: Round-off in pixels at f ≈ 536 px.
PX_TOL = 1e-9


def _cv_reference():
    uv = np.loadtxt(DATA / "left01_corners.csv", delimiter=",", comments="#", skiprows=3)
    Km = np.array(LEFT_MATRIX_TYPED)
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
    np.testing.assert_allclose(np.column_stack([rows["u"], rows["v"]]), ref, atol=PX_TOL, rtol=0)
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
    np.testing.assert_allclose(np.column_stack([rows["u"], rows["v"]]), uv, atol=PX_TOL, rtol=0)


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


# --- point files: headers, separators, BOM ------------------------------------------------


@pytest.mark.parametrize(
    ("content", "n_points"),
    [
        ("\ufeff0.1,0.2\n0.3,0.4\n", 2),  # a BOM without a header: both rows are points
        ("\ufeffx,y\n0.1,0.2\n", 1),
        ("0.1 0.2\n0.3   0.4\n", 2),  # space-separated
        ("x y\n0.1 0.2\n", 1),
        ("0.1\t0.2\n0.3\t0.4\n", 2),  # tab-separated
        ("# comment\nv\tu\n0.2\t0.1\n", 1),  # named columns, in any order
    ],
)
def test_points_files_read_every_row_that_has_a_number(tmp_path, capsys, content, n_points):
    pts = tmp_path / "p.txt"
    pts.write_bytes(content.encode("utf-8"))
    assert main(["distort-points", str(pts), "--k", "0.0"]) == 0
    rows = capsys.readouterr().out.strip().splitlines()
    assert len(rows) == 1 + n_points
    assert [float(v) for v in rows[1].split(",")[:2]] == [0.1, 0.2]


@pytest.mark.parametrize(
    ("content", "message"),
    [
        # A first row with a number in it is data: a typo there is an error, not a header.
        ("2.O,3\n3,4\n", r"p\.csv:1: not a number in '2\.O', '3'"),
        ("\ufeff1,2,\n2.O,3\n", r"p\.csv:2: not a number in '2\.O', '3'"),
        ("x,y\n1,2\n" + "1" * 200_000 + ",2\n", r"p\.csv:3: field larger than field limit"),
    ],
)
def test_bad_rows_name_the_line(tmp_path, capsys, content, message):
    import re

    pts = tmp_path / "p.csv"
    pts.write_bytes(content.encode("utf-8"))
    assert main(["undistort-points", str(pts), "--k", "0.1"]) == 2
    err = capsys.readouterr().err
    assert re.search(message, err) and err.count("\n") == 1


def test_csv_output_is_headed_by_the_input_units(tmp_path, capsys):
    src = str(DATA / "left01_corners.csv")
    assert main(["undistort-points", src, "--K", *K, "--opencv", *D]) == 0
    assert capsys.readouterr().out.startswith("u,v,status,converged,iterations,residual\n")
    pts = tmp_path / "p.csv"
    pts.write_text("0.1,0.2\n")
    assert main(["undistort-points", str(pts), "--opencv", *D]) == 0
    assert capsys.readouterr().out.startswith("x,y,status,converged,iterations,residual\n")


def test_json_carries_the_per_point_verdict(tmp_path, capsys):
    pts = tmp_path / "p.csv"
    pts.write_text("x,y\n0.1,0.2\n0.9,0.0\n")  # k1=-0.3 maps no ideal point to r=0.9
    out = tmp_path / "o.json"
    assert main(["undistort-points", str(pts), "--k", "-0.3", "-o", str(out)]) == 0
    doc = json.loads(out.read_text())
    assert doc["converged"] == [True, False] and doc["status"] == [0, 2]
    assert doc["points"][1] == [None, None]


# --- output files: exactly the name given, atomically --------------------------------------


@pytest.mark.parametrize(
    ("name", "extra"),
    [("out.csv", ["--format", "npy"]), ("OUT.NPY", []), ("noext", ["--format", "npy"])],
)
def test_npy_output_is_written_to_exactly_the_name_given(tmp_path, name, extra):
    src = str(DATA / "left01_corners.csv")
    out = tmp_path / name
    assert main(["undistort-points", src, "--K", *K, "--opencv", *D, *extra, "-o", str(out)]) == 0
    assert sorted(p.name for p in tmp_path.iterdir()) == [name]
    assert np.load(out).shape == (54,)


#: Rows written before the simulated failure: part of the file, not all of it.
ROWS_BEFORE_FAILURE = 10


def test_a_write_failing_halfway_leaves_the_old_file_untouched(tmp_path, capsys, monkeypatch):
    from lensdist.cli import pointio

    src = str(DATA / "left01_corners.csv")
    out = tmp_path / "ideal.csv"
    assert main(["undistort-points", src, "--K", *K, "--opencv", *D, "-o", str(out)]) == 0
    before = out.read_bytes()
    calls = {"n": 0}
    real_row = pointio._csv_row

    def row_then_full_disk(*args):
        calls["n"] += 1
        if calls["n"] > ROWS_BEFORE_FAILURE:
            raise OSError(28, "No space left on device")
        return real_row(*args)

    monkeypatch.setattr(pointio, "_csv_row", row_then_full_disk)
    capsys.readouterr()
    assert main(["undistort-points", src, "--k", "0.1", "-o", str(out)]) == 2
    err = capsys.readouterr().err
    assert err == f"lensdist undistort-points: error: cannot write {out}: No space left on device\n"
    assert calls["n"] > ROWS_BEFORE_FAILURE
    assert out.read_bytes() == before
    assert [p.name for p in tmp_path.iterdir()] == ["ideal.csv"]  # no temporary file left


@pytest.mark.parametrize("fmt", ["csv", "npy", "json"])
def test_a_failing_fsync_leaves_the_old_file_untouched(tmp_path, capsys, monkeypatch, fmt):
    from lensdist import _atomic

    out = tmp_path / f"out.{fmt}"
    out.write_bytes(b"previous result\n")
    src = str(DATA / "left01_corners.csv")

    def full_disk(fd):
        raise OSError(28, "No space left on device")

    monkeypatch.setattr(_atomic.os, "fsync", full_disk)
    assert main(["undistort-points", src, "--k", "0.1", "-o", str(out)]) == 2
    assert "No space left on device" in capsys.readouterr().err
    assert out.read_bytes() == b"previous result\n"
    assert [p.name for p in tmp_path.iterdir()] == [out.name]


def test_atomic_write_keeps_the_old_file_on_any_exception(tmp_path):
    from lensdist._atomic import atomic_write

    out = tmp_path / "f.txt"
    out.write_text("old")
    out.chmod(0o640)
    with pytest.raises(KeyboardInterrupt), atomic_write(str(out)) as f:
        f.write("half")
        raise KeyboardInterrupt
    assert out.read_text() == "old" and len(list(tmp_path.iterdir())) == 1
    with atomic_write(str(out)) as f:
        f.write("new")
    assert out.read_text() == "new" and (out.stat().st_mode & 0o777) == 0o640


# --- every failure: exit 2, one line, never a traceback -----------------------------------


def _run(args, stdin=subprocess.DEVNULL, **kw):
    return subprocess.run(
        [sys.executable, "-m", "lensdist", *args],
        capture_output=True,
        text=True,
        stdin=stdin,
        cwd=Path(__file__).parent.parent,
        **kw,
    )


def _one_line_error(r, command):
    assert "Traceback" not in r.stderr, r.stderr
    assert r.returncode == 2, r.stderr
    assert r.stderr.startswith(f"lensdist {command}: error: ") and r.stderr.count("\n") == 1


def _npy(tmp_path, arr):
    path = tmp_path / "in.npy"
    np.save(path, arr)
    return str(path)


SRC = str(DATA / "left01_corners.csv")


@pytest.mark.parametrize(
    ("args", "message"),
    [
        (lambda t: [SRC, "--k", "0.1", "-o", str(t / "missing" / "o.csv")], "does not exist"),
        (lambda t: [SRC, "--k", "0.1", "-o", str(t)], "is a directory"),
        (lambda t: [str(t), "--k", "0.1"], "is a directory"),
        (lambda t: [SRC, "--k", "0.1", "--threads", "1e20"], "whole number of threads"),
        (lambda t: [SRC, "--k", "0.1", "--threads", "0"], "whole number of threads"),
        (lambda t: [SRC, "--k", "0.1", "--threads", "1.5"], "whole number of threads"),
        (lambda t: [SRC, "--k", "0.1", "--threads", str(10**6)], "from 1 to 1024"),
        (lambda t: [SRC, "--k", "0.1", "--K", "1e-300", "1e-300", "0", "0"], "degenerate camera"),
        (lambda t: [SRC, "--k", "0.1", "--K", "1e300", "1e300", "0", "0"], "degenerate camera"),
        (lambda t: [_npy(t, np.zeros((3, 2), complex)), "--k", "0.1"], "got complex128"),
        (lambda t: [_npy(t, np.zeros((3, 2), bool)), "--k", "0.1"], "got bool"),
        (lambda t: [_npy(t, np.array([["a", "b"]])), "--k", "0.1"], "got <U1"),
        (lambda t: [_npy(t, np.array([[2**60 + 1, 0]])), "--k", "0.1"], "cannot hold exactly"),
        (lambda t: [SRC, "--k", "0.1", "--format", "npy"], "needs an output file"),
    ],
)
def test_points_failures_are_one_line(tmp_path, args, message):
    r = _run(["undistort-points", *args(tmp_path)])
    _one_line_error(r, "undistort-points")
    assert message in r.stderr


@pytest.mark.skipif(not Path("/dev/full").exists(), reason="needs /dev/full")
def test_a_full_disk_is_one_line():
    r = _run(["undistort-points", SRC, "--k", "0.1", "-o", "/dev/full"])
    _one_line_error(r, "undistort-points")
    assert "No space left on device" in r.stderr


def test_closed_stdin_and_stdout_are_one_line():
    # Through a shell, which can really close a descriptor (<&-, >&-).
    for args, what in (("- --k 0.1 <&-", "input"), (f"{SRC} --k 0.1 >&-", "output")):
        r = subprocess.run(
            f"{sys.executable} -m lensdist undistort-points {args}",
            shell=True,
            capture_output=True,
            text=True,
        )
        _one_line_error(r, "undistort-points")
        assert f"standard {what} is closed" in r.stderr


def test_a_closed_pipe_ends_quietly(tmp_path):
    # lensdist ... | head: the reader leaves after one line; no traceback, no message.
    pts = tmp_path / "many.csv"
    np.savetxt(pts, np.random.default_rng(0).uniform(-0.5, 0.5, (200_000, 2)), delimiter=",")
    cmd = [sys.executable, "-m", "lensdist", "undistort-points", str(pts), "--k", "0.1"]
    p = subprocess.Popen(cmd, stdout=subprocess.PIPE, stderr=subprocess.PIPE)
    assert p.stdout is not None and p.stderr is not None
    p.stdout.readline()
    p.stdout.close()
    err = p.stderr.read().decode()
    assert p.wait(timeout=60) == 1
    assert err == "", err


def test_plot_without_matplotlib_is_one_line(tmp_path):
    # A matplotlib that cannot be imported, ahead of the real one on the path.
    fake = tmp_path / "site" / "matplotlib"
    fake.mkdir(parents=True)
    (fake / "__init__.py").write_text("raise ImportError(\"No module named 'matplotlib'\")\n")
    env = {**__import__("os").environ, "PYTHONPATH": str(tmp_path / "site")}
    args = ["invert", "--k", "1.532e-4", "--frame", "36", "24", "--pixel-size", "0.008459"]
    r = _run([*args, "--plot", str(tmp_path / "p.png")], env=env)
    _one_line_error(r, "invert")
    assert "--plot needs matplotlib" in r.stderr
    assert r.stdout == ""  # refused before any work is printed
    r = _run(["study", "mallon", "--plot", str(tmp_path / "p.png")], env=env)
    _one_line_error(r, "study")


def test_an_interrupt_is_one_line(monkeypatch, capsys):
    from lensdist import cli

    def interrupted(path):
        raise KeyboardInterrupt

    monkeypatch.setattr(cli.points, "read_points", interrupted)
    assert main(["undistort-points", SRC, "--k", "0.1"]) == 130
    assert capsys.readouterr().err == "lensdist undistort-points: interrupted\n"


def test_any_other_exception_is_one_line(monkeypatch, capsys):
    from lensdist import cli

    def broken(path):
        raise RuntimeError("something\nunexpected")

    monkeypatch.setattr(cli.points, "read_points", broken)
    assert main(["undistort-points", SRC, "--k", "0.1"]) == 2
    err = capsys.readouterr().err
    assert err.startswith("lensdist undistort-points: error: internal error: RuntimeError")
    assert err.count("\n") == 1


def test_argument_errors_are_one_line(capsys):
    with pytest.raises(SystemExit) as e:
        main(["undistort-points", SRC, "--k", "x"])
    assert e.value.code == 2
    err = capsys.readouterr().err
    assert err.startswith("lensdist undistort-points: error: argument --k") and err.count("\n") == 1


@pytest.mark.parametrize(
    ("dtype", "exact"), [(np.int32, True), (np.float32, True), (np.uint8, True), (np.int64, True)]
)
def test_real_npy_inputs_are_converted_exactly(tmp_path, capsys, dtype, exact):
    pts = np.array([[1, 2], [3, 4]]).astype(dtype)
    path = _npy(tmp_path, pts)
    assert main(["distort-points", path, "--k", "0.0"]) == 0
    rows = capsys.readouterr().out.strip().splitlines()[1:]
    got = np.array([[float(v) for v in r.split(",")[:2]] for r in rows])
    np.testing.assert_array_equal(got, pts.astype(np.float64))
