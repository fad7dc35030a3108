"""`lensdist info`, `convert` and `formats` on every camera file fixture, and --camera on
the point commands: each prints what it read, each conversion its fidelity; failures are
one line and exit 2."""

import json
from pathlib import Path

import numpy as np
import pytest
from _fixtures import LEFT_YML

import lensdist as ld
from lensdist.cli import main
from lensdist.formats._io import detect

ROOT = Path(__file__).resolve().parent
FIXTURES = sorted(
    p
    for p in (ROOT / "data" / "formats").glob("*/*")
    if p.is_file() and p.suffix.lower() not in (".md", ".dtd", ".xsd")
)
EXAMPLES = ROOT.parent / "examples"
#: Grid pixels a CLI conversion is measured on in these tests: the report's figures, not
#: their precision, are under test (the API tests use the full default grid).
SAMPLES = "4000"


#: What a file does not say and the command line must: PhotoModeler's report gives the
#: format in mm but not the image in pixels (a D300's 4288 × 2848, per the data's source).
EXTRA = {"glimpse_tests_CalibrationReport.txt": ["--image-size", "4288", "2848"]}


def size_of(p: Path):
    extra = EXTRA.get(p.name)
    return None if extra is None else (int(extra[1]), int(extra[2]))


def ids(p: Path) -> str:
    return f"{p.parent.name}/{p.name}"


@pytest.mark.parametrize("path", FIXTURES, ids=ids)
def test_info_reads_every_fixture(path, capsys):
    extra = EXTRA.get(path.name, [])
    assert main(["info", str(path), "--json", *extra]) == 0
    out = json.loads(capsys.readouterr().out)
    cams = ld.read_all(path, image_size=size_of(path))
    assert out["format"] == detect(path).name
    assert [c["name"] for c in out["cameras"]] == [c.name for c in cams.values()]
    for d, cam in zip(out["cameras"], cams.values(), strict=True):
        assert d["size"] == list(cam.size) and d["fx"] == cam.fx and d["cy"] == cam.cy
        assert set(d["distortion_px"]) == set(cam.landmarks())
    # and as text: one header, one block per camera
    assert main(["info", str(path), *extra]) == 0
    text = capsys.readouterr().out
    assert text.count("\ncamera ") + text.startswith("camera ") == len(cams)


@pytest.mark.parametrize("path", FIXTURES, ids=ids)
def test_convert_every_fixture_prints_its_fidelity(path, tmp_path, capsys):
    first = next(iter(ld.read_all(path, image_size=size_of(path))))
    out = tmp_path / "out.yml"
    rc = main(
        [
            *("convert", f"{path}#{first}", "--to", "opencv-yaml", "-o", str(out)),
            *("--force", "--samples", SAMPLES, "--json", *EXTRA.get(path.name, [])),
        ]
    )
    err = capsys.readouterr().err
    assert rc == 0, err
    # A reader's warnings (ORB-SLAM3's camera 2, ROS's 5 rational coefficients) come first,
    # one "lensdist convert: warning: …" line each; the report is the next line.
    lines = [x for x in err.splitlines() if not x.startswith("lensdist convert: warning: ")]
    rep = json.loads(lines[0])[0]
    assert rep["camera"] == first and rep["format"] == "opencv-yaml"
    assert 0 <= rep["mean_px"] <= rep["p99_px"] <= rep["max_px"]
    back = ld.read(out)
    assert back.size == ld.read(path, name=first, image_size=size_of(path)).size


def test_exact_conversion_passes_and_a_lossy_one_is_refused(tmp_path, capsys):
    src = LEFT_YML
    out = tmp_path / "cameras.txt"
    # OpenCV's k1 k2 p1 p2 k3 is COLMAP's FULL_OPENCV exactly: no --force needed.
    assert main(["convert", str(src), "--to", "colmap", "-o", str(out)]) == 0
    err = capsys.readouterr().err
    assert "(exact)" in err and "max" in err
    a, b = ld.read(src), ld.read(out)
    assert (
        np.abs(
            np.asarray(a.undistort_pixels([[5.0, 7.0]])) - b.undistort_pixels([[5.0, 7.0]])
        ).max()
        < 1e-9
    )
    # Kalibr's radtan has no k3: fitted, 7 px off in the corners, refused with exit 3 and
    # nothing written.
    kb = tmp_path / "camchain.yaml"
    rc = main(["convert", str(src), "--to", "kalibr", "-o", str(kb)])
    err = capsys.readouterr().err
    assert rc == 3 and "(fitted)" in err and "refused" in err and not kb.exists()
    # PhotoModeler works in mm: the pitch is asked for, then the fit is written with --force.
    pm = tmp_path / "pm.txt"
    assert main(["convert", str(src), "--to", "photomodeler", "-o", str(pm)]) == 2
    assert "pixel pitch" in capsys.readouterr().err
    argv = ["convert", str(src), "--to", "photomodeler", "-o", str(pm), "--pixel-pitch", "0.006"]
    assert main([*argv, "--force"]) == 0
    assert ld.read(pm).pixel_pitch_mm == (0.006, 0.006)


def test_formats_lists_the_table(capsys):
    assert main(["formats", "--json"]) == 0
    rows = json.loads(capsys.readouterr().out)
    assert (
        {r["name"] for r in rows} == set(ld.formats.table())
        if hasattr(ld.formats, "table")
        else True
    )
    assert main(["formats"]) == 0
    assert "opencv-yaml" in capsys.readouterr().out


def test_points_through_a_camera_file_equal_the_api(tmp_path, capsys):
    src = LEFT_YML
    pts = EXAMPLES / "left01_corners.csv"
    out = tmp_path / "ideal.npy"
    assert main(["undistort-points", str(pts), "--camera", str(src), "-o", str(out)]) == 0
    cam = ld.read(src)
    uv = np.loadtxt(pts, delimiter=",", skiprows=3)
    got = np.load(out)
    assert np.array_equal(np.c_[got["x"], got["y"]], cam.undistort_pixels(uv))
    assert got["converged"].all()


@pytest.mark.parametrize(
    "argv, message",
    [
        (["info", "missing.yml"], "missing.yml"),
        (["convert", "missing.yml", "--to", "colmap"], "missing.yml"),
        (["convert", str(LEFT_YML), "--to", "nope"], "unknown format"),
        (["info", f"{ROOT / 'data' / 'formats' / 'opencv' / 'stereo_intrinsics.yml'}#M9"], "M9"),
        (["undistort-points", "x.csv", "--camera", "missing.yml"], "missing.yml"),
    ],
)
def test_errors_are_one_line(argv, message, capsys):
    assert main(argv) == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and message in err and "Traceback" not in err


def test_info_takes_a_colmap_model_folder(tmp_path, capsys):
    # As undistort-images does: the folder's cameras.txt (else cameras.bin).
    fixture = ROOT / "data" / "formats" / "colmap" / "vork_StatueOfLiberty_cameras.txt"
    model = tmp_path / "sparse" / "0"
    model.mkdir(parents=True)
    (model / "cameras.txt").write_bytes(fixture.read_bytes())
    assert main(["info", str(model), "--json"]) == 0
    out = json.loads(capsys.readouterr().out)
    cams = ld.read_all(fixture)
    assert out["format"] == "colmap"
    assert [c["name"] for c in out["cameras"]] == list(cams)
    assert [c["fx"] for c in out["cameras"]] == [c.fx for c in cams.values()]
    binary = tmp_path / "bin"
    binary.mkdir()
    ld.write(cams, binary / "cameras.bin")
    assert main(["info", str(binary), "--json"]) == 0
    assert json.loads(capsys.readouterr().out)["format"] == "colmap-bin"
    # A folder that is no COLMAP model says so, in one line.
    assert main(["info", str(tmp_path)]) == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and "no cameras.txt or cameras.bin" in err


@pytest.mark.parametrize("command", ["info", "convert"])
def test_messages_name_the_commands_flags(command, capsys):
    # PhotoModeler's reader says how to give the image size in Python
    # (read_report(path, image_size=(W, H))); the command line names its flag.
    report = ROOT / "data" / "formats" / "photomodeler" / "glimpse_tests_CalibrationReport.txt"
    argv = [command, str(report)] + (["--to", "colmap"] if command == "convert" else [])
    assert main(argv) == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and "give --image-size W H" in err and "image_size" not in err
    with pytest.raises(ld.FormatError, match=r"image_size=\(W, H\)"):
        ld.read(report)


def test_cli_words_translate_only_the_commands_own_flags():
    from lensdist.cli._common import cli_words

    assert cli_words("undistort-images", "use overwrite=True or") == "use --overwrite or"
    assert cli_words("info", "x (give format=)") == "x (give --format)"
    assert cli_words("undistort-points", "x (give format=)") == "x (give --camera-format)"
    assert cli_words("convert", "x (give format=)") == "x (give --from)"
    assert "give init=" not in cli_words("calibrate", "add views, or give init=")
    assert cli_words("calibrate", "add views, or give init=").endswith("(ld.calibrate, init=)")
    # A keyword of another name, a command without the flag, or a message that already
    # names both stay as they are.
    assert cli_words("info", "camera_format='x'") == "camera_format='x'"
    assert cli_words("study", "give format=") == "give format="
    both = "name the format (format= in Python; --format or --from on the command line)"
    assert cli_words("info", both) == both


def test_a_readers_warning_is_one_line_naming_the_command(capsys):
    # ORB-SLAM3's TUM-VI settings give camera 2 its own k1..k4, which ORB-SLAM3 1.0 does not
    # use: the reader warns. On the command line that is one line, like an error — not
    # Python's "file.py:161: UserWarning: …" followed by the library's source line.
    path = ROOT / "data" / "formats" / "orbslam" / "ORB_SLAM3_Stereo_TUM-VI.yaml"
    assert main(["info", str(path)]) == 0
    err = capsys.readouterr().err.splitlines()
    warned = [x for x in err if "Camera2.k1..k4 differ" in x]
    assert len(warned) == 1 and warned[0].startswith("lensdist info: warning: ")
    assert not any("UserWarning" in x or "cams = " in x for x in err)
