"""Small things a user meets: unaligned arrays are copied, not refused; ``-``, /dev/stdin
and ``<(…)`` are point inputs as files are (CSV or .npy, read once); an empty .npy and an
empty CSV give the same answer (the header alone, "0 of 0 points", exit 0)."""

from __future__ import annotations

import io
import json
import os
import subprocess
import sys
import tempfile
import threading
from pathlib import Path

import numpy as np
import pytest
from _fixtures import LEFT_YML

import lensdist as ld
from lensdist import _core
from lensdist.cli import main
from lensdist.cli.pointio import PointFileError, read_points

ROOT = Path(__file__).parent.parent
CAMERA = str(LEFT_YML)
CORNERS = ROOT / "examples" / "left01_corners.csv"
MODEL = ld.Brown(k=[-0.2, 0.05], p=[1e-3, -5e-4])
K = np.array([[500.0, 0.0, 320.0], [0.0, 510.0, 240.0], [0.0, 0.0, 1.0]])
CAM = ld.Camera((640, 480), 500.0, 510.0, 320.0, 240.0, model=MODEL)
HEADER = "status,converged,iterations,residual"
NO_POINTS = (
    "0 of 0 points converged; 0 non-finite, 0 outside the invertible domain, 0 not converged"
)


def unaligned(a: np.ndarray) -> np.ndarray:
    """A C-contiguous float64 copy of ``a`` one byte past an 8-byte boundary."""
    raw = bytearray(1 + a.nbytes)
    out = np.frombuffer(raw, dtype=np.float64, offset=1).reshape(a.shape)
    out[...] = a
    assert out.flags.c_contiguous and not out.flags.aligned
    return out


# --- unaligned arrays ---------------------------------------------------------------------

NORMALIZED = np.random.default_rng(3).uniform(-0.4, 0.4, (7, 2))
PIXELS = NORMALIZED * 400 + (320, 240)

CALLS = {
    "Brown.undistort": (MODEL.undistort, NORMALIZED),
    "Brown.distort": (MODEL.distort, NORMALIZED),
    "Brown.jacobian": (MODEL.jacobian, NORMALIZED),
    "ld.undistort_pixels": (lambda uv: ld.undistort_pixels(uv, K, MODEL), PIXELS),
    "ld.distort_pixels": (lambda uv: ld.distort_pixels(uv, K, MODEL), PIXELS),
    "Camera.undistort_pixels": (CAM.undistort_pixels, PIXELS),
    "Camera.distort_pixels": (CAM.distort_pixels, PIXELS),
}


@pytest.mark.parametrize("name", sorted(CALLS))
def test_an_unaligned_array_is_copied_not_refused(name):
    fn, pts = CALLS[name]
    odd = unaligned(pts)
    got = fn(odd)
    assert np.array_equal(got, fn(pts.copy()), equal_nan=True)
    assert np.isfinite(got).all()
    assert np.array_equal(odd, pts)  # the input is read, not written


def test_the_core_refuses_an_unaligned_buffer_with_a_value_error():
    # The binding reads the points as a Rust &[f64], which must be aligned: the Python
    # layer copies (above); the core itself refuses, as a ValueError, never reads it.
    kernel = MODEL._core_model()
    assert isinstance(kernel, _core.CoreModel)
    with pytest.raises(ValueError, match=r"expected a C-contiguous"):
        kernel.direct(unaligned(NORMALIZED), 1, pre=None, post=None, with_info=False)
    out, _ = kernel.direct(NORMALIZED.copy(), 1, pre=None, post=None, with_info=False)
    assert np.array_equal(out, MODEL.distort(NORMALIZED))


# --- standard input, /dev/stdin and <(…) --------------------------------------------------


def _from_file(capsys, path: Path | str, *args: str) -> tuple[int, str, str]:
    rc = main(["undistort-points", str(path), "--camera", CAMERA, *args])
    out = capsys.readouterr()
    return rc, out.out, out.err


@pytest.fixture(scope="module")
def corners_npy(tmp_path_factory) -> Path:
    path = tmp_path_factory.mktemp("npy") / "corners.npy"
    np.save(path, np.loadtxt(CORNERS, delimiter=",", skiprows=3))
    return path


def _pipe(data: bytes) -> tuple[int, threading.Thread]:
    """The read end of a pipe that a thread fills with ``data`` and closes: a stream that
    cannot be sized, seeked or read twice, as ``<(…)`` and ``cat … |`` give."""
    r, w = os.pipe()

    def fill() -> None:
        with os.fdopen(w, "wb") as f:
            f.write(data)

    t = threading.Thread(target=fill)
    t.start()
    return r, t


@pytest.mark.parametrize("kind", ["csv", "npy"])
def test_a_pipe_as_a_path_reads_as_the_file(capsys, corners_npy, kind):
    src = CORNERS if kind == "csv" else corners_npy
    expected = _from_file(capsys, src)
    assert expected[0] == 0 and expected[1].count("\n") == 55  # the header and 54 corners
    assert expected[2].startswith("54 of 54 points converged; 0 non-finite")
    r, t = _pipe(src.read_bytes())
    try:
        assert _from_file(capsys, f"/dev/fd/{r}") == expected  # what <(cat FILE) names
    finally:
        t.join()
        os.close(r)


@pytest.mark.parametrize("kind", ["csv", "npy"])
def test_standard_input_reads_as_the_file(capsys, monkeypatch, corners_npy, kind):
    src = CORNERS if kind == "csv" else corners_npy
    expected = _from_file(capsys, src)
    r, t = _pipe(src.read_bytes())
    try:
        with os.fdopen(r, "rb") as raw:
            monkeypatch.setattr(sys, "stdin", io.TextIOWrapper(raw))
            assert _from_file(capsys, "-") == expected
    finally:
        t.join()


def test_the_shell_forms_read_as_the_file(capsys):
    # The real thing once: bash's <(…), and /dev/stdin on a pipe, in child processes.
    expected = _from_file(capsys, CORNERS)
    script = (
        '"$0" -m lensdist undistort-points <(cat "$1") --camera "$2" > "$3/a"; echo $? >> "$3/a"\n'
        'cat "$1" | "$0" -m lensdist undistort-points /dev/stdin --camera "$2" > "$3/b"; '
        'echo $? >> "$3/b"\n'
    )
    with tempfile.TemporaryDirectory() as out:
        r = subprocess.run(
            ["bash", "-c", script, sys.executable, str(CORNERS), CAMERA, out],
            capture_output=True,
            text=True,
            cwd=ROOT,
            check=False,
        )
        assert r.returncode == 0 and r.stderr == expected[2] * 2
        for name in "ab":
            assert Path(out, name).read_text() == expected[1] + "0\n"


def test_a_text_stream_as_stdin_reads_in_process(monkeypatch, capsys):
    # A program may put a text stream (no .buffer) in sys.stdin: it is read as text.
    monkeypatch.setattr(sys, "stdin", io.StringIO("x,y\n0.1,0.2\n-0.3,0.25\n"))
    assert read_points("-").tolist() == [[0.1, 0.2], [-0.3, 0.25]]
    monkeypatch.setattr(sys, "stdin", io.TextIOWrapper(io.BytesIO(b"0.1 0.2\n")))
    assert main(["distort-points", "-", "--k", "0.1"]) == 0
    x, y = map(float, capsys.readouterr().out.splitlines()[1].split(",")[:2])
    assert (x, y) == tuple(ld.Brown(k=[0.1]).distort([0.1, 0.2]))


def test_a_device_is_refused_before_reading():
    # /dev/zero would be read until memory runs out.
    with pytest.raises(PointFileError, match=r"^/dev/zero: not a regular file or a pipe"):
        read_points("/dev/zero")


def test_cameras_are_read_from_files_only(capsys):
    # Only the points come through stdin; the help says so.
    with pytest.raises(SystemExit) as e:
        main(["undistort-points", "--help"])
    assert e.value.code == 0
    assert "camera files are read from files only" in " ".join(capsys.readouterr().out.split())


# --- empty inputs -------------------------------------------------------------------------

EMPTY_CSV = {
    "zero_bytes": "",
    "header_only": "x,y\n",
    "header_uv": "u,v\n",
    "comments_only": "# no corners found\n\n",
}


def _empty_inputs(folder: Path) -> list[Path]:
    np.save(folder / "empty.npy", np.zeros((0, 2)))
    paths = [folder / "empty.npy"]
    for name, text in EMPTY_CSV.items():
        (folder / f"{name}.csv").write_text(text)
        paths.append(folder / f"{name}.csv")
    return paths


MODES = {
    "normalized": (["--k", "-0.2", "0.05"], "x,y"),
    "pixels": (["--K", "500", "510", "320", "240", "--k", "-0.2"], "u,v"),
    "camera": (["--camera", CAMERA], "u,v"),
}


@pytest.mark.parametrize("mode", sorted(MODES))
@pytest.mark.parametrize("command", ["undistort-points", "distort-points"])
def test_empty_npy_and_empty_csv_give_the_same_answer(tmp_path, capsys, command, mode):
    extra, columns = MODES[mode]
    answers = set()
    for path in _empty_inputs(tmp_path):
        rc = main([command, str(path), *extra, "--strict"])
        out = capsys.readouterr()
        answers.add((rc, out.out, out.err))
    assert answers == {(0, f"{columns},{HEADER}\n", NO_POINTS + "\n")}


def test_empty_input_writes_empty_npy_and_json(tmp_path, capsys):
    for path in _empty_inputs(tmp_path):
        npy, js = tmp_path / f"{path.stem}.out.npy", tmp_path / f"{path.stem}.out.json"
        assert main(["undistort-points", str(path), "--k", "0.1", "-o", str(npy)]) == 0
        assert main(["undistort-points", str(path), "--k", "0.1", "-o", str(js)]) == 0
        rec = np.load(npy)
        assert rec.shape == (0,) and rec.dtype.names[:2] == ("x", "y")
        doc = json.loads(js.read_text())
        assert doc["summary"]["points"] == 0 and doc["points"] == [] and doc["status"] == []
    assert capsys.readouterr().err == (NO_POINTS + "\n") * 2 * (len(EMPTY_CSV) + 1)


def test_dev_null_is_zero_points(capsys):
    # The one device read: it ends at once, as an empty file does.
    assert read_points("/dev/null").shape == (0, 2)
    assert main(["undistort-points", "/dev/null", "--k", "0.1"]) == 0
    assert capsys.readouterr().out == f"x,y,{HEADER}\n"
