"""``lensdist invert`` and ``lensdist study drap``, run as a user would."""

from __future__ import annotations

import csv
import io
import json
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest
from _fixtures import LEFT_K_TYPED, LEFT_RADIAL_TYPED, LEFT_YML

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
    np.testing.assert_array_equal(series["b"], ld.inverse_series(drap.D700_K, 9))
    assert series["direction"] == "distortion" and doc["model"]["direction"] == "correction"
    assert fit["report"]["max_px"] <= 1e-4 < series["report"]["max_px"]
    assert doc["convergence_radius"] == pytest.approx(22.0366, abs=1e-4)
    assert doc["inverse_input_radius"] > doc["convergence_radius"]
    assert doc["frame"]["corner_radius"] == pytest.approx(21.6333, abs=1e-4)
    assert any("convergence" in w for w in doc["warnings"])


def test_pixels_and_focal_length_mean_normalized_units(capsys):
    # OpenCV's sample camera, radial part, frame in pixels: the same as the API in
    # focal-normalized units, with a distortion model by default.
    f, _, cx, cy = LEFT_K_TYPED
    k = list(LEFT_RADIAL_TYPED)
    args = ["invert", "--k", *map(str, k), "--units", "px", "--frame", "640", "480"]
    args += ["--focal", str(f), "--center", str(cx), str(cy), "--order", "6"]
    assert main([*args, "--method", "fit", "--criterion", "minimax", "--json"]) == 0
    doc = json.loads(capsys.readouterr().out)
    frame = ld.Frame(640 / f, 480 / f, center=(cx / f, cy / f), pixel_size=1 / f)
    inv, rep = ld.fit_inverse(ld.Brown(k=k), frame, 6, criterion="minimax")
    got = doc["methods"]["fit (minimax)"]
    assert doc["model"]["direction"] == "distortion" and got["direction"] == "correction"
    np.testing.assert_allclose(got["b"], inv.k, rtol=1e-9)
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


#: A one-term model on the D700's frame: quick to invert.
D700_MM = ["--k", "1.532e-4", "--frame", "36", "24", "--pixel-size", "0.008459"]


def test_inverse_coefficients_are_labelled_b(capsys):
    assert main([*D700_ARGS, "--method", "series"]) == 0
    rows = {
        line.split()[0]: line.split()[1:] for line in capsys.readouterr().out.splitlines() if line
    }
    b = ld.inverse_series(drap.D700_K, 9)
    assert [float(rows[f"b{i + 1}"][0]) for i in range(9)] == pytest.approx(b, rel=1e-11)
    assert not any(name.startswith("k") and name[1:].isdigit() for name in rows)


@pytest.mark.parametrize(
    ("args", "message"),
    [
        # Without a pixel size the 0.2 px and 1 px thresholds would be applied to mm.
        (["--k", "1.532e-4", "--frame", "36", "24"], "--units mm needs --pixel-size"),
        (
            [*D700_MM, "--center", "1e6", "1e6"],
            "lies outside the 36 × 24 frame",
        ),
        (
            [*D700_MM, "--plot", "/nonexistent-dir/p.png"],
            "does not exist",
        ),
        (
            [*D700_MM, "--plot", "p.xyz"],
            "matplotlib writes",
        ),
    ],
)
def test_invert_refuses_in_one_line(capsys, args, message):
    assert main(["invert", *args]) == 2
    out, err = capsys.readouterr()
    assert out == "" and err.startswith("lensdist invert: error: ") and err.count("\n") == 1
    assert message in err


def test_plot_is_written_atomically_to_exactly_the_name_given(tmp_path, monkeypatch):
    import matplotlib.figure

    out = tmp_path / "residuals"  # no extension: still PNG, still this name
    assert main([*D700_ARGS, "--method", "series", "--plot", str(out)]) == 0
    assert [p.name for p in tmp_path.iterdir()] == ["residuals"]
    before = out.read_bytes()
    assert before[:8] == b"\x89PNG\r\n\x1a\n"

    def half_then_fail(self, fname, **kw):
        fname.write(b"\x89PNG half a plot")
        raise OSError(28, "No space left on device")

    monkeypatch.setattr(matplotlib.figure.Figure, "savefig", half_then_fail)
    assert main([*D700_ARGS, "--method", "fit", "--plot", str(out)]) == 2
    assert out.read_bytes() == before and [p.name for p in tmp_path.iterdir()] == ["residuals"]


def test_study_output_is_atomic_and_checked_before_the_run(tmp_path, capsys, monkeypatch):
    from lensdist import _atomic
    from lensdist.studies import ma

    out = tmp_path / "ma.csv"
    out.write_text("previous table\n")
    runs = []
    monkeypatch.setattr(ma, "run", lambda: runs.append(1) or [])
    assert main(["study", "ma", "-o", str(tmp_path / "missing" / "ma.csv")]) == 2
    assert "does not exist" in capsys.readouterr().err and runs == []
    monkeypatch.undo()

    def full_disk(fd):
        raise OSError(28, "No space left on device")

    monkeypatch.setattr(_atomic.os, "fsync", full_disk)
    assert main(["study", "ma", "--format", "csv", "-o", str(out)]) == 2
    assert capsys.readouterr().err.count("\n") == 1
    assert out.read_text() == "previous table\n" and len(list(tmp_path.iterdir())) == 1


def test_study_plot_goes_through_a_temporary_file(tmp_path, monkeypatch):
    from lensdist.studies import mallon

    seen = []
    monkeypatch.setattr(mallon, "run", lambda noise=False: [])
    monkeypatch.setattr(mallon, "to_markdown", lambda rows: "")
    monkeypatch.setattr(
        mallon, "plot", lambda rows, path: (seen.append(path), open(path, "w").write("png"))
    )
    out = tmp_path / "fig.png"
    assert main(["study", "mallon", "--plot", str(out)]) == 0
    assert seen[0] != str(out) and seen[0].endswith(".png") and Path(seen[0]).parent == tmp_path
    assert out.read_text() == "png" and [p.name for p in tmp_path.iterdir()] == ["fig.png"]


def test_invert_into_a_closed_stdout_is_one_line():
    args = " ".join(["invert", *D700_MM])
    r = subprocess.run(
        f"{sys.executable} -m lensdist {args} >&-", shell=True, capture_output=True, text=True
    )
    assert r.returncode == 2 and "Traceback" not in r.stderr
    assert (
        r.stderr == "lensdist invert: error: cannot write the report: standard output is closed\n"
    )


def test_mallon_plot_from_the_api_is_written_atomically(tmp_path, monkeypatch):
    import lensdist._plotting
    from lensdist.studies import mallon

    saved = []
    monkeypatch.setattr(lensdist._plotting, "save", lambda fig, path, **kw: saved.append(path))
    mallon.plot([mallon.Row(-0.1, -0.05, 0.0, "eq5", 1e-4)], str(tmp_path / "fig.png"))
    assert saved == [str(tmp_path / "fig.png")]


def test_invert_takes_a_camera_file(capsys):
    """--camera fills --k, --p, --units, --frame, --center and --focal from the file: the
    same report as the options typed out (OpenCV's origin: the frame starts 0.5 px before
    the first pixel centre)."""
    import lensdist as ld

    cam = ld.read(LEFT_YML)
    k1, k2, p1, p2, k3 = cam.model.to_opencv()
    typed = [
        *("invert", "--k", repr(k1), repr(k2), repr(k3), "--p", repr(p1), repr(p2)),
        *("--units", "px", "--focal", repr(cam.fx), "--frame", "640", "640"),
    ]
    typed[typed.index("--frame") + 2] = "480"
    typed += ["--center", repr(cam.cx + 0.5), repr(cam.cy + 0.5), "--method", "fit", "--json"]
    assert main(typed) == 0
    want = json.loads(capsys.readouterr().out)
    argv = ["invert", "--camera", str(LEFT_YML)]
    assert main([*argv, "--method", "fit", "--json"]) == 0
    got = json.loads(capsys.readouterr().out)
    assert got == want
    assert main([*argv, "--k", "0.1"]) == 2
    assert "drop --k" in capsys.readouterr().err
