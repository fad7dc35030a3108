"""Where the commands write: never over an input (the same file by any path: itself, ./,
absolute, through a link), never through a link out of where they were told, special
files (/dev/stdout, /dev/null, a FIFO) written in place; an input that is not there is an
error naming it; a conversion says which fields of the file it drops; a --fill no image
can take is refused once, before any image. (``info`` and ``invert`` write nothing.)"""

from __future__ import annotations

import json
import os
import shutil
import subprocess
import sys
import threading
from pathlib import Path

import numpy as np
import pytest
from _fixtures import DATA, LEFT_YML_DATA

import lensdist as ld
from lensdist._atomic import SameFileError, atomic_write, refuse_same_file, writes_in_place
from lensdist.cli import main

#: Where the lensdist under test was imported from (the source tree with its built core,
#: or site-packages after pip install: a clean clone's python/ has no core), for the
#: child processes.
PACKAGE_ROOT = str(Path(ld.__file__).resolve().parent.parent)
CAMERA = LEFT_YML_DATA
KALIBR = DATA / "formats" / "kalibr" / "open_vins_rs_t265_kalibr_imucam_chain.yaml"
POINTS = DATA / "left01_corners.csv"
#: The rows of left01_corners.csv (9 × 6 chessboard corners).
N_POINTS = 54
#: The fields of left_intrinsics.yml that are no camera's (OpenCV's calibration sample).
OPENCV_EXTRAS = [
    "nframes",
    "board_width",
    "board_height",
    "square_size",
    "aspectRatio",
    "flags",
    "avg_reprojection_error",
    "per_view_reprojection_errors",
    "extrinsic_parameters",
]
#: The rig's fields of each camera of the Kalibr file (cam1 alone has T_cn_cnm1).
KALIBR_EXTRAS = ["T_cam_imu", "cam_overlaps", "rostopic", "timeshift_cam_imu"]
#: Frame pixels a conversion here is measured on: what it drops does not depend on it.
SAMPLES = ["--samples", "2000"]


def _ways(tmp_path: Path, name: str) -> list[str]:
    """The one file ``tmp_path/name`` by its name, ./name, its absolute path and a link
    (the test runs in ``tmp_path``)."""
    link = tmp_path / _link_name(name)
    if not link.exists():
        link.symlink_to(name)
    return [name, f"./{name}", str(tmp_path / name), link.name]


def _link_name(name: str) -> str:
    return "link-to-" + name.replace("/", "-")


def _refused(capsys, argv: list[str], *named: str) -> str:
    """Runs the command, which must refuse with exit 2 and one line naming ``named``."""
    assert main(argv) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1, err
    for n in named:
        assert n in err[0], (n, err[0])
    return err[0]


@pytest.fixture
def files(tmp_path, monkeypatch):
    """A points file, a camera file and one image of the camera's size, in the working
    folder ``tmp_path``, with their bytes."""
    monkeypatch.chdir(tmp_path)
    shutil.copy(POINTS, tmp_path / "p.csv")
    shutil.copy(CAMERA, tmp_path / "cam.yml")
    (tmp_path / "in").mkdir()
    y, x = np.mgrid[0:480, 0:640]
    ld.write_image(tmp_path / "in" / "a.png", ((x * 7 + y * 3) % 256).astype(np.uint8))
    return {p: (tmp_path / p).read_bytes() for p in ("p.csv", "cam.yml", "in/a.png")}


def _unchanged(tmp_path: Path, files: dict[str, bytes]) -> None:
    for p, data in files.items():
        assert (tmp_path / p).read_bytes() == data, p


# --- the same file by any path --------------------------------------------------------


@pytest.mark.parametrize("way", range(4), ids=["name", "dot", "absolute", "link"])
@pytest.mark.parametrize(
    "command",
    [
        # (argv with {} for the output, the input the output is)
        (["distort-points", "p.csv", "--k", "0.1", "-o", "{}"], "p.csv"),
        (["undistort-points", "p.csv", "--k", "0.1", "-o", "{}"], "p.csv"),
        (["undistort-points", "p.csv", "--camera", "cam.yml", "-o", "{}"], "cam.yml"),
        (["distort-points", "p.csv", "--camera", "cam.yml#camera", "-o", "{}"], "cam.yml"),
        (["convert", "cam.yml", "--to", "opencv-yaml", "-o", "{}"], "cam.yml"),
        (["convert", "cam.yml#camera", "--to", "opencv-yaml", "-o", "{}"], "cam.yml"),
        (["calibrate", "in/a.png", "--chessboard", "9x6", "--square", "25mm", "-o", "{}"],
         "in/a.png"),
        (["calibrate", "in/a.png", "--chessboard", "9x6", "--square", "25mm", "--plot", "{}"],
         "in/a.png"),
    ],
    ids=lambda c: " ".join(c[0][:2]) + (" --plot" if "--plot" in c[0] else ""),
)  # fmt: skip
def test_an_output_that_is_an_input_is_refused(tmp_path, files, capsys, command, way):
    argv, target = command
    out = _ways(tmp_path, target)[way]
    line = _refused(capsys, [a.replace("{}", out) for a in argv], out, "its own input")
    assert line.startswith(f"lensdist {argv[0]}: error: ")
    _unchanged(tmp_path, files)
    assert (tmp_path / _link_name(target)).is_symlink()  # the link too is as it was


@pytest.mark.parametrize("way", range(4), ids=["name", "dot", "absolute", "link"])
@pytest.mark.parametrize("command", ["undistort-images", "distort-images"])
def test_a_batch_into_its_input_folder_is_refused(tmp_path, files, capsys, command, way):
    out = _ways(tmp_path, "in")[way]
    _refused(capsys, [command, "cam.yml", "in", "-o", out, "--overwrite"], "a.png", "its own input")
    _unchanged(tmp_path, files)
    assert sorted(os.listdir(tmp_path / "in")) == ["a.png"]  # no camera file either


@pytest.mark.parametrize("command", ["undistort-images", "distort-images"])
def test_a_batch_never_writes_its_camera_file_over_the_camera_read(
    tmp_path, files, capsys, command
):
    # The camera read is where the batch writes the camera of its outputs.
    (tmp_path / "out").mkdir()
    shutil.copy(CAMERA, tmp_path / "out" / "camera.yml")
    before = (tmp_path / "out" / "camera.yml").read_bytes()
    argv = [command, "out/camera.yml", "in", "-o", "out", "--overwrite"]
    _refused(capsys, argv, "out/camera.yml", "its own input")
    assert (tmp_path / "out" / "camera.yml").read_bytes() == before
    assert sorted(os.listdir(tmp_path / "out")) == ["camera.yml"]


def test_two_outputs_of_one_command_at_one_place_are_refused(tmp_path, files, capsys):
    argv = ["calibrate", "in/a.png", "--chessboard", "9x6", "--square", "25mm"]
    _refused(capsys, [*argv, "-o", "x.png", "--plot", "./x.png"], "also the output x.png")
    _refused(capsys, ["study", "drap", "-o", "t.png", "--plot", str(tmp_path / "t.png")], "t.png")
    assert not (tmp_path / "x.png").exists() and not (tmp_path / "t.png").exists()


def test_refuse_same_file_names_both_and_is_a_value_error(tmp_path):
    a = tmp_path / "a.csv"
    a.write_text("1,2\n")
    (tmp_path / "sub").mkdir()
    with pytest.raises(SameFileError, match=r"sub/\.\./a\.csv: it is its own input .*a\.csv"):
        refuse_same_file([tmp_path / "sub" / ".." / "a.csv"], [a])
    assert issubclass(SameFileError, ValueError) and issubclass(SameFileError, OSError)
    # Standard input and output, None and outputs not yet there pass; so does a device
    # (a terminal is standard input and output at once, and loses nothing).
    refuse_same_file(["-", None, tmp_path / "new.csv", "/dev/null"], ["-", a, "/dev/null"])


# --- links ----------------------------------------------------------------------------


def test_a_link_as_the_output_is_replaced_not_written_through(tmp_path, files, capsys):
    (tmp_path / "elsewhere").mkdir()
    keep = tmp_path / "elsewhere" / "kept.csv"
    keep.write_text("not to be touched\n")
    (tmp_path / "o.csv").symlink_to(keep)
    assert main(["distort-points", "p.csv", "--k", "0.1", "-o", "o.csv"]) == 0
    assert keep.read_text() == "not to be touched\n"
    o = tmp_path / "o.csv"
    assert not o.is_symlink() and len(o.read_text().splitlines()) == 1 + N_POINTS
    # A dangling link likewise: the file appears at the link's name, not at its target.
    (tmp_path / "d.yml").symlink_to(tmp_path / "elsewhere" / "nothing.yml")
    assert main(["convert", "cam.yml", "--to", "opencv-yaml", "-o", "d.yml"]) == 0
    assert not (tmp_path / "elsewhere" / "nothing.yml").exists()
    assert ld.read(tmp_path / "d.yml") == ld.read(CAMERA)
    _unchanged(tmp_path, files)


@pytest.mark.parametrize("command", ["undistort-images", "distort-images"])
def test_a_batch_never_writes_through_a_link_out_of_its_folder(tmp_path, files, capsys, command):
    # out/a.png -> ../precious.png: with --overwrite, precious.png was written over.
    precious = tmp_path / "precious.png"
    shutil.copy(tmp_path / "in" / "a.png", precious)
    before = precious.read_bytes()
    (tmp_path / "out").mkdir()
    (tmp_path / "out" / "a.png").symlink_to("../precious.png")
    for extra in ([], ["--overwrite"]):
        argv = [command, "cam.yml", "in", "-o", "out", *extra]
        _refused(capsys, argv, "out/a.png", "leads out of the output folder")
        assert precious.read_bytes() == before
        assert os.listdir(tmp_path / "out") == ["a.png"]
    # The camera file written beside the images too.
    (tmp_path / "out" / "a.png").unlink()
    (tmp_path / "precious.yml").write_text("keep\n")
    (tmp_path / "out" / "camera.yml").symlink_to("../precious.yml")
    argv = [command, "cam.yml", "in", "-o", "out", "--overwrite"]
    _refused(capsys, argv, "out/camera.yml", "leads out of the output folder")
    assert (tmp_path / "precious.yml").read_text() == "keep\n"
    assert os.listdir(tmp_path / "out") == ["camera.yml"]
    _unchanged(tmp_path, files)


# --- special files --------------------------------------------------------------------


def _lensdist(*args: str, **kw) -> subprocess.CompletedProcess:
    env = {**os.environ, "PYTHONPATH": PACKAGE_ROOT}
    return subprocess.run(
        [sys.executable, "-m", "lensdist", *args], env=env, timeout=120, check=False, **kw
    )


def test_dev_stdout_a_pipe_a_file_and_dev_null_are_written_in_place(tmp_path):
    args = ["distort-points", str(POINTS), "--k", "0.1", "-o", "/dev/stdout"]
    piped = _lensdist(*args, capture_output=True, text=True)
    assert piped.returncode == 0, piped.stderr
    rows = piped.stdout.splitlines()
    assert rows[0] == "x,y,status,converged,iterations,residual" and len(rows) == 1 + N_POINTS
    # Standard output sent to a file (``>> log``): appended after what is there, and
    # /dev/stdout, a link to /proc/self/fd/1, is neither replaced nor refused.
    log = tmp_path / "log.csv"
    log.write_text("before\n")
    with open(log, "a") as f:
        r = _lensdist(*args, stdout=f, stderr=subprocess.PIPE, text=True)
    assert r.returncode == 0, r.stderr
    assert log.read_text() == "before\n" + piped.stdout
    r = _lensdist(*args[:-1], "/dev/null", capture_output=True, text=True)
    assert r.returncode == 0 and r.stdout == "" and "54 of 54" in r.stderr
    assert os.path.islink("/dev/stdout") and writes_in_place("/dev/stdout")
    assert writes_in_place("/dev/null") and not writes_in_place(str(log))


def test_a_fifo_is_written_in_place(tmp_path):
    fifo = tmp_path / "pipe"
    os.mkfifo(fifo)
    got: list[str] = []
    reader = threading.Thread(target=lambda: got.append(fifo.read_text()))
    reader.start()
    with atomic_write(str(fifo)) as f:
        f.write("through the pipe\n")
    reader.join(timeout=30)
    assert got == ["through the pipe\n"] and fifo.is_fifo()


# --- missing inputs -------------------------------------------------------------------


@pytest.mark.parametrize("command", ["undistort-images", "distort-images"])
@pytest.mark.parametrize("missing", ["ideal/", "ideal", "ideal/x.png"])
def test_a_missing_image_input_is_an_error_naming_it(tmp_path, files, capsys, command, missing):
    line = _refused(capsys, [command, "cam.yml", missing, "-o", "out"], missing)
    assert line.endswith(f"{missing}: no such image file or folder")
    assert not (tmp_path / "out").exists()  # no camera.yml for no image
    # Beside images that are there, likewise, before any is written.
    _refused(capsys, [command, "cam.yml", "in", missing, "-o", "out"], missing)
    assert not (tmp_path / "out").exists()


@pytest.mark.parametrize(
    "argv, missing",
    [
        (["undistort-points", "gone.csv", "--k", "0.1", "-o", "o.csv"], "gone.csv"),
        (["undistort-points", "p.csv", "--camera", "gone.yml", "-o", "o.csv"], "gone.yml"),
        (["convert", "gone.yml", "--to", "colmap", "-o", "o.txt"], "gone.yml"),
        (["calibrate", "gone.png", "--chessboard", "9x6", "--square", "25mm"], "gone.png"),
    ],
)
def test_a_missing_input_of_a_file_command_is_an_error_naming_it(
    tmp_path, files, capsys, argv, missing
):
    _refused(capsys, argv, missing)
    assert not (tmp_path / "o.csv").exists() and not (tmp_path / "o.txt").exists()


# --- what a conversion drops ----------------------------------------------------------


def test_kalibr_to_opencv_names_the_rig_fields_it_drops(tmp_path, capsys):
    out = tmp_path / "k.yml"
    assert main(["convert", str(KALIBR), "--to", "opencv-yaml", *SAMPLES, "-o", str(out)]) == 0
    err = capsys.readouterr().err.splitlines()
    dropped = [line for line in err if "dropped:" in line]
    assert dropped == [
        "lensdist convert: dropped: T_cam_imu, cam_overlaps, rostopic, timeshift_cam_imu, "
        "T_cn_cnm1 (cam1) (opencv-yaml has no place for them)"
    ]
    assert "T_cn_cnm1" not in out.read_text()
    argv = ["convert", str(KALIBR), "--to", "opencv-yaml", "--json", *SAMPLES, "-o", str(out)]
    assert main(argv) == 0
    reports = json.loads(capsys.readouterr().err)
    assert {r["camera"]: r["dropped"] for r in reports} == {
        "cam0": KALIBR_EXTRAS,
        "cam1": ["T_cam_imu", "T_cn_cnm1", *KALIBR_EXTRAS[1:]],
    }
    # Kalibr to Kalibr keeps them all, and says nothing.
    back = tmp_path / "camchain.yaml"
    assert main(["convert", str(KALIBR), "--to", "kalibr", *SAMPLES, "-o", str(back)]) == 0
    assert "dropped" not in capsys.readouterr().err and "T_cn_cnm1:" in back.read_text()
    assert (
        main(["convert", str(KALIBR), "--to", "kalibr", "--json", *SAMPLES, "-o", str(back)]) == 0
    )
    assert all(r["dropped"] == [] for r in json.loads(capsys.readouterr().err))


def test_opencv_calibration_to_opencv_names_the_nodes_it_drops(tmp_path, capsys):
    out = tmp_path / "c.yml"
    assert main(["convert", str(CAMERA), "--to", "opencv-yaml", *SAMPLES, "-o", str(out)]) == 0
    err = capsys.readouterr().err.splitlines()
    assert err[-1] == (
        f"lensdist convert: dropped: {', '.join(OPENCV_EXTRAS)} (opencv-yaml has no place for them)"
    )
    assert "nframes" not in out.read_text()
    assert main(["convert", str(CAMERA), "--to", "colmap", "--json", *SAMPLES, "-o", str(out)]) == 0
    assert [r["dropped"] for r in json.loads(capsys.readouterr().err)] == [OPENCV_EXTRAS]
    # A file with nothing but its cameras drops nothing.
    stereo = DATA / "formats" / "opencv" / "stereo_intrinsics.yml"
    assert main(["convert", str(stereo), "--to", "opencv-yaml", *SAMPLES, "-o", str(out)]) == 0
    assert "dropped" not in capsys.readouterr().err


# --- --fill --------------------------------------------------------------------------


@pytest.mark.parametrize("command", ["undistort-images", "distort-images"])
@pytest.mark.parametrize("fill", ["nan", "inf", "-inf"])
def test_a_fill_no_image_can_take_is_refused_once_up_front(tmp_path, files, capsys, command, fill):
    # Two images: one refusal, not one failure per image, and nothing written.
    ld.write_image(tmp_path / "in" / "b.png", np.zeros((480, 640), np.uint8))
    line = _refused(capsys, [command, "cam.yml", "in", "-o", "out", f"--fill={fill}"], "--fill")
    assert f"got {float(fill)!r}" in line and "finite" in line
    assert not (tmp_path / "out").exists()
    fn = ld.undistort_images if command == "undistort-images" else ld.distort_images
    with pytest.raises(ValueError, match="fill= must be a finite number"):
        fn(tmp_path / "in", ld.read(CAMERA), tmp_path / "out", fill=float(fill))
    assert not (tmp_path / "out").exists()
    # A finite fill goes through; an integer image saturates it: 300 is 255 in uint8,
    # which only the border can give b.png, all zeros (the fit whose pixels come partly
    # from outside the source frame: undistorting's full, distorting's same).
    fit = "full" if command == "undistort-images" else "same"
    argv = [command, "cam.yml", "in", "-o", "out", "--fill", "300", "--fit", fit, "--quiet"]
    assert main(argv) == 0
    assert sorted(os.listdir(tmp_path / "out")) == ["a.png", "b.png", "camera.yml"]
    assert (ld.read_image(tmp_path / "out" / "b.png")[0] == 255).sum() > 0


def test_ld_convert_names_the_fields_it_drops():
    # The library says what the command line lists: CameraConversion.dropped.
    cams = ld.read_all(KALIBR)
    to_opencv = ld.convert(cams["cam1"], "opencv-yaml", max_points=2_000)
    assert to_opencv.dropped == ("T_cam_imu", "T_cn_cnm1", *KALIBR_EXTRAS[1:])
    assert ld.convert(cams["cam1"], "kalibr", max_points=2_000).dropped == ()
