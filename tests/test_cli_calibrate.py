"""``lensdist calibrate`` run as a user would on OpenCV's 13 left*.jpg chessboard images:
the camera files it writes against cv2.calibrateCamera on the same detections, its
report, JSON and figure, and every refusal as one line and exit 2 — before any image is
read where nothing needs to be."""

from __future__ import annotations

import contextlib
import io
import json
import re
import shutil
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest
from PIL import Image

import lensdist as ld
import lensdist.cli.calibrate as cli_calibrate
from lensdist.calib.plot import DPI, FIGSIZE
from lensdist.cli import main

cv2 = pytest.importorskip("cv2")

ROOT = Path(__file__).resolve().parents[1]
LEFT = sorted((ROOT / "examples" / "left").glob("left*.jpg"))
BOARD, SQUARE_MM, SIZE = (9, 6), 25.0, (640, 480)
ARGS = ["--chessboard", "9x6", "--square", "25mm", "--no-progress"]

#: The issue's bound on the focal length against OpenCV (both reach the same minimum, so
#: they agree to ~1e-9 in practice).
FX_REL = 1e-3
#: Our RMS against OpenCV's (px): the same sum of squares minimized by two stopping rules;
#: far below the corners' own precision (~0.05 px). The report prints 6 decimals.
RMS_TOL_PX = 1e-4
#: Distortion coefficients against OpenCV's (dimensionless; tests/test_calibrate.py's bound).
DISTORTION_ABS = 1e-5
#: Two writes of the same camera through different unit spellings (round-off only).
SAME_REL = 1e-9


@pytest.fixture(scope="module")
def opencv():
    """lensdist's detections of every left*.jpg and OpenCV's calibration of exactly
    those points: (points per view, rms, K, D)."""
    pts = [ld.detect_chessboard(p, BOARD).points for p in LEFT]
    obj = ld.target_points(BOARD, SQUARE_MM).astype(np.float32)
    flags = 0  # OpenCV's default: k1 k2 p1 p2 k3, no skew, as the command's default
    rms, k, d, _, _ = cv2.calibrateCamera(
        [obj] * len(pts), [p.astype(np.float32) for p in pts], SIZE, None, None, flags=flags
    )
    return pts, rms, k, d.ravel()


@pytest.fixture(scope="module")
def run(tmp_path_factory):
    """One calibration of all 13 images into a YAML file and a figure, and its report."""
    out = tmp_path_factory.mktemp("cal")
    yaml, png = out / "camera.yaml", out / "cal.png"
    res = calibrate_cli([*map(str, LEFT), *ARGS, "-o", str(yaml), "--plot", str(png)])
    return yaml, png, res


def calibrate_cli(argv):
    """``main`` in-process: (exit status, stdout, stderr). argparse's refusals exit
    through SystemExit, as they do for a user."""
    out, err = io.StringIO(), io.StringIO()
    with contextlib.redirect_stdout(out), contextlib.redirect_stderr(err):
        try:
            rc = main(["calibrate", *argv])
        except SystemExit as e:
            rc = e.code
    return rc, out.getvalue(), err.getvalue()


def _rms(report: str) -> float:
    m = re.search(r"images \(\d+ points, 640 × 480 px\): RMS (\d+\.\d+) px", report)
    assert m, report
    return float(m[1])


def test_yaml_matches_opencv_and_info_reads_it(run, opencv, capsys):
    yaml, _, (rc, out, err) = run
    _, rms_cv, k_cv, d_cv = opencv
    assert rc == 0, err
    cam = ld.read(yaml)
    assert cam.size == SIZE and cam.skew == 0.0
    assert cam.fx == pytest.approx(k_cv[0, 0], rel=FX_REL)
    assert cam.fy == pytest.approx(k_cv[1, 1], rel=FX_REL)
    assert cam.cx == pytest.approx(k_cv[0, 2], rel=FX_REL)
    np.testing.assert_allclose(cam.to_opencv()[1], d_cv, atol=DISTORTION_ABS)
    assert _rms(out) == pytest.approx(rms_cv, abs=RMS_TOL_PX)
    assert "calibrated brown:k3p2 from 13 of 13 images (702 points" in out
    assert f"wrote {yaml} (opencv-yaml)" in out
    # left02's corners are off by ~1.2 px against ~0.2 px for the rest (OpenCV's own data).
    assert "left02.jpg: 54 points, RMS 1.2" in out and "OUTLIER" in out
    assert out.count("OUTLIER") == 1
    assert "warning: views [1] have an RMS above 3×" in err
    assert main(["info", str(yaml)]) == 0
    info = capsys.readouterr().out
    assert f"fx {cam.fx:.10g}" in info and "model: brown, distortion" in info


def test_colmap_cameras_txt_and_metashape_xml(tmp_path, opencv):
    _, _, k_cv, _ = opencv
    txt, xml = tmp_path / "cameras.txt", tmp_path / "cal.xml"
    assert calibrate_cli([*map(str, LEFT), *ARGS, "-o", str(txt)])[0] == 0
    rc, out, _ = calibrate_cli([*map(str, LEFT), *ARGS, "-o", str(xml), "--format", "metashape"])
    assert rc == 0 and f"wrote {xml} (metashape)" in out
    a, b = ld.read(txt), ld.read(xml)
    assert txt.read_text().splitlines()[-1].split()[1] == "FULL_OPENCV"
    for cam in (a, b):
        assert cam.fx == pytest.approx(k_cv[0, 0], rel=FX_REL)
    # Both readers undo their pixel-corner origin: the same principal point.
    assert a.cx == pytest.approx(b.cx, rel=SAME_REL) and a.cy == pytest.approx(b.cy, rel=SAME_REL)


def test_json_has_every_field(tmp_path, opencv):
    _, rms_cv, _, _ = opencv
    yaml = tmp_path / "c.yaml"
    rc, out, err = calibrate_cli([*map(str, LEFT), *ARGS, "-o", str(yaml), "--json"])
    assert rc == 0 and err == ""
    doc = json.loads(out)
    for key in ("images", "params", "std", "rms_px", "objective", "warnings", "outliers"):
        assert key in doc
    assert doc["output"] == str(yaml) and doc["format"] == "opencv-yaml"
    assert doc["rms_px"] == pytest.approx(rms_cv, abs=RMS_TOL_PX)
    assert doc["objective"] == pytest.approx(doc["rms_px"] ** 2 * 702, rel=1e-12)
    rows = doc["images"]
    assert [r["status"] for r in rows] == ["detected"] * 13
    per_view = np.array([r["rms_px"] for r in rows])
    # The outliers are the views above 3× the median view (Calibration.outlier_views' rule).
    expected = [
        r["path"] for r, v in zip(rows, per_view, strict=True) if v > 3 * np.median(per_view)
    ]
    assert doc["outliers"] == expected == [str(LEFT[1])]
    assert doc["params"]["fx"] == ld.read(yaml).fx
    assert doc["std"]["skew"] == 0.0 and doc["std"]["fx"] > 0 and doc["std"]["k1"] > 0
    assert len(doc["poses"]) == 13 and len(doc["poses"][0]["tvec_mm"]) == 3


def test_plot_is_a_png_of_the_figure_size(run):
    _, png, (rc, out, _) = run
    assert rc == 0 and f"wrote {png}" in out
    with Image.open(png) as im:
        assert im.format == "PNG"
        assert im.size == (int(FIGSIZE[0] * DPI), int(FIGSIZE[1] * DPI))


def test_subprocess_with_a_quoted_glob():
    # The shell leaves a quoted pattern alone; the command expands it (sorted).
    res = subprocess.run(
        [sys.executable, "-m", "lensdist", "calibrate", str(ROOT / "examples/left/left*.jpg"),
         *ARGS, "--json"],
        capture_output=True, text=True, check=False, cwd=ROOT,
    )  # fmt: skip
    assert res.returncode == 0, res.stderr
    doc = json.loads(res.stdout)
    assert [r["path"] for r in doc["images"]] == [str(p) for p in LEFT]


def test_blank_and_corrupt_images_are_named_and_skipped(tmp_path, opencv):
    for p in LEFT[:4]:
        shutil.copy(p, tmp_path / p.name)
    (tmp_path / "corrupt.jpg").write_bytes(LEFT[0].read_bytes()[:600])
    Image.new("L", SIZE, 128).save(tmp_path / "blank.png")
    rc, out, err = calibrate_cli([str(tmp_path), *ARGS])
    assert rc == 0, err
    assert f"{tmp_path / 'corrupt.jpg'}: unreadable, skipped (" in out
    assert f"{tmp_path / 'blank.png'}: no 9×6 chessboard found, skipped" in out
    assert "from 4 of 6 images (216 points" in out
    # The four good views alone, as OpenCV calibrates them.
    pts = opencv[0][:4]
    obj = ld.target_points(BOARD, SQUARE_MM).astype(np.float32)
    rms, *_ = cv2.calibrateCamera([obj] * 4, [p.astype(np.float32) for p in pts], SIZE, None, None)
    assert _rms(out) == pytest.approx(rms, abs=RMS_TOL_PX)


def test_too_few_views_is_one_line(tmp_path):
    Image.new("L", SIZE, 0).save(tmp_path / "black.png")
    rc, out, err = calibrate_cli([str(LEFT[0]), str(LEFT[1]), str(tmp_path), *ARGS])
    assert rc == 2 and out == ""
    assert err.count("\n") == 1
    assert "only 2 of 3 images show the 9×6 chessboard (need 3; --min-views)" in err
    assert str(tmp_path / "black.png") in err


@pytest.mark.parametrize(
    ("args", "message"),
    [
        (["--chessboard", "9x", "--square", "25"], "argument --chessboard: expected"),
        (["--chessboard", "2x6", "--square", "25"], "argument --chessboard: expected"),
        (["--chessboard", "9x6", "--square", "25ft"], "argument --square/--spacing: expected"),
        (["--chessboard", "9x6", "--square", "-1mm"], "argument --square/--spacing: expected"),
        (["--chessboard", "9x6", "--square", "25", "--model", "nope"], "argument --model: "),
        (["--chessboard", "9x6", "--square", "25", "--model", "brown:k3q2"], "argument --model:"),
        (["--chessboard", "9x6", "--square", "25", "--fix", "k1,k9"], "--fix: unknown parameter"),
        (["--chessboard", "9x6", "--square", "25", "--asymmetric"], "--asymmetric goes with"),
        (["--square", "25"], "one of the arguments --chessboard --circles is required"),
    ],
)
def test_bad_flags_are_one_line_naming_the_flag(args, message, monkeypatch):
    monkeypatch.setattr(cli_calibrate, "detect_chessboard", _no_detection)
    rc, out, err = calibrate_cli([str(LEFT[0]), *args])
    assert rc == 2 and out == ""
    assert err.count("\n") == 1 and err.startswith("lensdist calibrate: error: "), err
    assert message in err


def _no_detection(*args, **kwargs):
    raise AssertionError("detection ran before the arguments were checked")


@pytest.mark.parametrize(
    ("output", "extra", "message"),
    [
        ("missing/camera.yaml", [], "cannot write missing/camera.yaml: directory missing does"),
        ("camera.foo", [], "-o: camera.foo: no writable format ends like this; give --format"),
        ("c.yaml", ["--format", "kalibr"], "kalibr cannot hold a brown:k3p2 camera"),
        ("cameras.txt", ["--skew"], "colmap cannot hold a brown:k3p2 camera with skew"),
        ("p.cam", [], "pix4d-cam cannot hold"),
        ("plot.png", ["--format", "metashape-project"], "'metashape-project' is read-only"),
    ],
)
def test_unusable_output_fails_before_detection(tmp_path, monkeypatch, output, extra, message):
    monkeypatch.chdir(tmp_path)
    monkeypatch.setattr(cli_calibrate, "detect_chessboard", _no_detection)
    rc, out, err = calibrate_cli([str(p) for p in LEFT] + ARGS + ["-o", output, *extra])
    assert rc == 2 and out == "" and err.count("\n") == 1
    assert message in err, err
    assert not (tmp_path / output).exists()


def test_a_radtan_model_goes_to_kalibr_and_fix_holds_k3(tmp_path, opencv):
    pts, _, _, _ = opencv
    chain = tmp_path / "camchain.yaml"
    rc, _, err = calibrate_cli([*map(str, LEFT), *ARGS, "--model", "brown:k2p2", "-o", str(chain)])
    assert rc == 0, err
    obj = ld.target_points(BOARD, SQUARE_MM).astype(np.float32)
    _, k_cv, _, _, _ = cv2.calibrateCamera(
        [obj] * 13, [p.astype(np.float32) for p in pts], SIZE, None, None,
        flags=cv2.CALIB_FIX_K3,
    )  # fmt: skip
    assert ld.read(chain).fx == pytest.approx(k_cv[0, 0], rel=FX_REL)
    rc, out, _ = calibrate_cli([*map(str, LEFT), *ARGS, "--fix", "k3", "--json"])
    doc = json.loads(out)
    assert doc["params"]["k3"] == 0.0 and doc["std"]["k3"] == 0.0 and doc["fixed"] == ["k3"]
    assert doc["params"]["fx"] == pytest.approx(k_cv[0, 0], rel=FX_REL)


def test_skew_is_estimated_on_request():
    rc, out, _ = calibrate_cli([*map(str, LEFT), *ARGS, "--skew", "--json"])
    doc = json.loads(out)
    assert rc == 0 and doc["skew"] is True
    assert doc["params"]["skew"] != 0.0 and doc["std"]["skew"] > 0


@pytest.mark.parametrize("square", ["2.5cm", "0.025m", "25"])
def test_square_units_change_only_the_poses_unit(square):
    base = json.loads(calibrate_cli([*map(str, LEFT[:5]), *ARGS, "--json"])[1])
    args = [*map(str, LEFT[:5]), "--chessboard", "9x6", "--square", square, "--json"]
    doc = json.loads(calibrate_cli(args)[1])
    assert doc["target"]["spacing_mm"] == pytest.approx(SQUARE_MM, rel=SAME_REL)
    assert doc["params"]["fx"] == pytest.approx(base["params"]["fx"], rel=SAME_REL)
    t0, t1 = base["poses"][0]["tvec_mm"], doc["poses"][0]["tvec_mm"]
    np.testing.assert_allclose(t1, t0, rtol=SAME_REL)


def test_inches_scale_the_poses_not_the_camera():
    base = json.loads(calibrate_cli([*map(str, LEFT[:5]), *ARGS, "--json"])[1])
    args = [*map(str, LEFT[:5]), "--chessboard", "9x6", "--square", "1in", "--json"]
    doc = json.loads(calibrate_cli(args)[1])
    assert doc["params"]["fx"] == pytest.approx(base["params"]["fx"], rel=SAME_REL)
    t0, t1 = base["poses"][0]["tvec_mm"], doc["poses"][0]["tvec_mm"]
    np.testing.assert_allclose(t1, np.array(t0) * 25.4 / SQUARE_MM, rtol=SAME_REL)


#: A circle grid's views rendered from a known pinhole camera (no distortion).
CIRCLES_K = np.array([[600.0, 0.0, 321.0], [0.0, 600.0, 238.0], [0.0, 0.0, 1.0]])
#: Blob centres land within 0.03 px of the projected centres (tests/test_detect.py); from
#: 4 such views fx came 0.07 % (1.5σ) from the truth: 0.5 % is several σ.
CIRCLES_FX_REL = 5e-3


def test_asymmetric_circle_grid(tmp_path):
    from test_detect import render_circles

    obj = ld.target_points((4, 11), 20.0, "asymmetric_circles")
    middle = obj.mean(axis=0)
    for n, axis in enumerate([(1, 0, 0), (0, 1, 0), (1, 1, 0), (1, -1, 0)]):
        rvec = np.array(axis, float) / np.linalg.norm(axis) * np.radians(25)
        r = cv2.Rodrigues(rvec)[0]
        t = np.array([0.0, 0.0, 450.0]) - r @ middle
        uv = cv2.projectPoints(obj, rvec, t, CIRCLES_K, np.zeros(5))[0].reshape(-1, 2)
        Image.fromarray(render_circles(uv, 7.0)).save(tmp_path / f"grid{n}.png")
    args = [str(tmp_path), "--circles", "4x11", "--asymmetric", "--square", "2cm"]
    rc, out, err = calibrate_cli([*args, "--model", "brown:k2", "--json", "--no-progress"])
    assert rc == 0, err
    doc = json.loads(out)
    assert [r["status"] for r in doc["images"]] == ["detected"] * 4
    assert doc["target"] == {"kind": "asymmetric_circles", "pattern": [4, 11], "spacing_mm": 20.0}
    assert doc["params"]["fx"] == pytest.approx(CIRCLES_K[0, 0], rel=CIRCLES_FX_REL)
    assert doc["params"]["cx"] == pytest.approx(CIRCLES_K[0, 2], rel=CIRCLES_FX_REL)
    # The poses come out in mm: the board's middle 450 mm in front of the camera.
    r0 = cv2.Rodrigues(np.array(doc["poses"][0]["rvec"]))[0]
    z = (r0 @ middle + np.array(doc["poses"][0]["tvec_mm"]))[2]
    assert z == pytest.approx(450.0, rel=CIRCLES_FX_REL)


def test_jobs_do_not_change_the_result():
    one = calibrate_cli([*map(str, LEFT[:6]), *ARGS, "--jobs", "1"])
    three = calibrate_cli([*map(str, LEFT[:6]), *ARGS, "--jobs", "3"])
    assert one[0] == three[0] == 0 and one[1] == three[1]


def test_a_refused_calibration_lists_the_detections_first(monkeypatch):
    def refuse(*args, **kwargs):
        raise ValueError("calibrate: refused for the test")

    monkeypatch.setattr(cli_calibrate, "calibrate", refuse)
    rc, out, err = calibrate_cli([*map(str, LEFT[:3]), *ARGS])
    assert rc == 2 and err == "lensdist calibrate: error: calibrate: refused for the test\n"
    assert out.splitlines() == [f"{p}: 54 points" for p in LEFT[:3]]


ZHANG_GIF = ROOT / "tests" / "data" / "zhang1998" / "image1.gif"


def test_gif_and_bmp_images_in_a_folder_are_read(tmp_path):
    for p in LEFT[:3]:
        shutil.copy(p, tmp_path / p.name)
    rgb, _ = ld.read_image(LEFT[3])
    Image.fromarray(rgb).save(tmp_path / "left05.bmp")
    shutil.copy(ZHANG_GIF, tmp_path / "zhang.gif")
    rc, out, err = calibrate_cli([str(tmp_path), *ARGS])
    assert rc == 0, err
    assert f"{tmp_path / 'left05.bmp'}: 54 points, RMS" in out
    assert f"{tmp_path / 'zhang.gif'}: no 9×6 chessboard found, skipped" in out
    assert "from 4 of 5 images (216 points" in out


def test_a_grid_of_squares_taken_for_a_chessboard_is_rejected_by_name(tmp_path):
    """Zhang's squares, found as a 7 × 7 chessboard: rejected per image with the reason."""
    args = ["--chessboard", "7x7", "--square", "1in", "--no-progress", "--min-views", "1"]
    rc, out, err = calibrate_cli([str(ZHANG_GIF), *map(str, LEFT[:3]), *args])
    assert out == ""
    assert rc == 2 and err.count("\n") == 1
    assert "only 0 of 4 images show the 7×7 chessboard (need 1; --min-views)" in err
    assert f"rejected: {ZHANG_GIF} (its image points are not a smooth image of the target" in err


def test_direction_flag_calibrates_a_correction_model():
    rc, out, err = calibrate_cli(
        [*map(str, LEFT), *ARGS, "--model", "fov", "--direction", "correction", "--json"]
    )
    assert rc == 0, err
    doc = json.loads(out)
    assert doc["direction"] == "correction" and doc["converged"]
    assert doc["rms_px"] < 0.5  # the 5-coefficient Brown's is 0.409 px


def test_a_shifted_detection_is_rejected_and_the_rest_calibrate(monkeypatch):
    """One image's corners shifted by one against the board: that image is rejected with
    the reason, in the text report and the JSON, and the others calibrate."""
    detect = cli_calibrate.Target.detect

    def shifted(self, path):
        d = detect(self, path)
        if path.endswith("left03.jpg"):
            d = ld.Detection(True, np.roll(d.points, -1, axis=0), d.pattern, d.image_size, d.kind)
        return d

    monkeypatch.setattr(cli_calibrate.Target, "detect", shifted)
    rc, out, err = calibrate_cli([*map(str, LEFT[:5]), *ARGS])
    assert rc == 0, err
    assert f"{LEFT[2]}: 9×6 chessboard found but rejected, skipped: its image points are " in out
    assert "shifted by one against the target points" in out
    assert "from 4 of 5 images" in out
    rc, out, err = calibrate_cli([*map(str, LEFT[:5]), *ARGS, "--json"])
    doc = json.loads(out)
    row = doc["images"][2]
    assert row["status"] == "rejected" and row["view"] is None
    assert row["error"].startswith("its image points are shifted by one")
