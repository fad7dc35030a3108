"""One validation for every camera (issue #21, points 2 and 3): what no camera can be is
refused by ``ld.Camera`` itself, so the constructor (``ValueError``), every reader
(``FormatError`` naming the file and the field) and ``lensdist info`` (exit 2, one line)
refuse the same cameras with the same words; and a reader is never handed a file it cannot
bound (a device, a FIFO, a folder, a file past the size limit), nor lets a parser's own
exception out."""

from __future__ import annotations

import dataclasses
import os
import subprocess
import sys
import time
from pathlib import Path

import pytest
from _fixtures import LEFT_YML_DATA

import lensdist as ld
from lensdist._camera_checks import (
    MAX_PRINCIPAL_OFFSET_PX,
    MAX_SIZE_PX,
    MAX_TERM,
    CameraError,
    check_frame,
)
from lensdist.cli import main
from lensdist.formats import FormatError
from lensdist.formats._io import MAX_FILE_BYTES, MAX_FILE_BYTES_ENV, max_file_bytes

ROOT = Path(__file__).resolve().parent
#: Where the lensdist under test was imported from (the source tree with its built core,
#: or site-packages after pip install: a clean clone's python/ has no core), for the
#: child processes.
PACKAGE_ROOT = str(Path(ld.__file__).resolve().parent.parent)
OPENCV = LEFT_YML_DATA
#: A command that has not answered in this long is waiting on its input (a FIFO's writer).
CLI_SECONDS = 60

YAML = """%YAML:1.0
image_width: {w}
image_height: {h}
camera_matrix: !!opencv-matrix
   rows: 3
   cols: 3
   dt: d
   data: [ {fx}, 0., {cx}, 0., {fy}, {cy}, 0., 0., 1. ]
distortion_coefficients: !!opencv-matrix
   rows: 4
   cols: 1
   dt: d
   data: [ {k1}, -0.03, 0.001, -0.0003 ]
"""
#: COLMAP's OPENCV model: fx fy cx cy k1 k2 p1 p2, cx and cy from the pixel corner.
COLMAP = "1 OPENCV {w} {h} {fx} {fy} {cx} {cy} {k1} -0.03 0.001 -0.0003\n"
GOOD = {"w": 640, "h": 480, "fx": 535.9, "fy": 535.9, "cx": 342.3, "cy": 235.6, "k1": -0.27}

#: Each of the issue's cases: the file's values (text, as a file writes them), the camera
#: field refused and words of the reason.
CASES = {
    "fx = fy = 1e308": ({"fx": "1e308", "fy": "1e308"}, "fx", "r² underflows"),
    "cx = 1e308": ({"cx": "1e308"}, "cx", "more than 2^30 px"),
    "cx = -1e308": ({"cx": "-1e308"}, "cx", "more than 2^30 px"),
    "k1 = 1e300": ({"k1": "1e300"}, "model", "k1 = 1e+300"),
    "width 1e308 as 309 digits": ({"w": "1" + "0" * 308}, "size", "whole pixels from 1"),
    "2^63 x 2^63": ({"w": str(2**63), "h": str(2**63)}, "size", "whole pixels from 1"),
    "1e20 x 480": ({"w": "100000000000000000000"}, "size", "whole pixels from 1"),
    "fx = 1e-300": ({"fx": "1e-300"}, "fx", "r² overflows"),
    "fx < 0": ({"fx": "-535.9"}, "fx", "must be positive"),
    "fy = 5e-324": ({"fy": "5e-324"}, "fy", "r² overflows"),
}


def _values(case: dict[str, str]) -> dict[str, str]:
    return {k: str(v) for k, v in {**GOOD, **case}.items()}


def _camera(v: dict[str, str]) -> ld.Camera:
    """The camera the OpenCV file of values ``v`` holds, made by the constructor."""
    return ld.Camera(
        size=(int(v["w"]), int(v["h"])),
        fx=float(v["fx"]),
        fy=float(v["fy"]),
        cx=float(v["cx"]),
        cy=float(v["cy"]),
        model=ld.Brown(k=(float(v["k1"]), -0.03), p=(0.001, -0.0003)),
        convention="opencv",
    )


def _info(path: Path, capsys: pytest.CaptureFixture[str]) -> tuple[int, list[str]]:
    rc = main(["info", str(path)])
    return rc, capsys.readouterr().err.strip().splitlines()


@pytest.mark.parametrize("case", sorted(CASES))
def test_constructor_reader_and_info_refuse_alike(
    case: str, tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    values, field, words = CASES[case]
    v = _values(values)
    with pytest.raises(ValueError) as ctor:
        _camera(v)
    assert str(ctor.value).startswith(f"Camera.{field}: ") and words in str(ctor.value)

    path = tmp_path / "cam.yml"
    path.write_text(YAML.format(**v))
    with pytest.raises(FormatError) as read:
        ld.read_all(path)
    # The same words as the constructor's, after the file (and its line and field).
    assert str(read.value).startswith(f"{path}:") and str(ctor.value) in str(read.value)

    rc, err = _info(path, capsys)
    assert rc == 2 and len(err) == 1, err
    assert err[0].startswith(f"lensdist info: error: {path}:") and str(ctor.value) in err[0]


@pytest.mark.parametrize("case", sorted(CASES))
def test_colmap_refuses_alike(case: str, tmp_path: Path) -> None:
    """A second format, whose camera the reader builds in its own origin: the same
    camera field refused, the file and its line named."""
    values, field, words = CASES[case]
    v = _values(values)
    path = tmp_path / "cameras.txt"
    path.write_text(COLMAP.format(**v))
    with pytest.raises(FormatError) as e:
        ld.read_all(path)
    assert str(e.value).startswith(f"{path}:1: ") and f"Camera.{field}: " in str(e.value)
    assert words in str(e.value)


def test_the_good_values_read() -> None:
    cam = _camera(_values({}))
    assert cam.size == (640, 480) and cam.fx == 535.9


def test_fy_5e_324_is_refused_by_the_constructor_not_later() -> None:
    # It used to be read by ld.read_all and refused only when `info` normalized through K.
    with pytest.raises(CameraError) as e:
        ld.Camera((640, 480), 500.0, 5e-324, 320.0, 240.0)
    assert e.value.field == "fy" and isinstance(e.value, ValueError)


@pytest.mark.parametrize(
    "size, ok",
    [
        ((MAX_SIZE_PX, 1), True),
        ((1, MAX_SIZE_PX), True),
        ((640.0, 480.0), True),
        ((MAX_SIZE_PX + 1, 480), False),
        ((0, 480), False),
        ((640.5, 480), False),
        ((float("inf"), 480), False),
        ((True, 480), False),
        ((640, 480, 3), False),
    ],
)
def test_size_bounds(size: tuple[float, ...], ok: bool) -> None:
    if ok:
        cam = ld.Camera(size, 500.0, 500.0, 0.0, 0.0)  # type: ignore[arg-type]
        assert cam.size == tuple(int(s) for s in size)
        assert all(type(s) is int for s in cam.size)
    else:
        with pytest.raises(ValueError, match=r"^Camera\.size: expected \(width, height\)"):
            ld.Camera(size, 500.0, 500.0, 0.0, 0.0)  # type: ignore[arg-type]


def test_principal_point_bound() -> None:
    mid = (640 - 1) / 2
    ld.Camera((640, 480), 500.0, 500.0, mid + MAX_PRINCIPAL_OFFSET_PX, 240.0)  # a far tile
    with pytest.raises(ValueError, match=r"^Camera\.cy: the principal point"):
        ld.Camera((640, 480), 500.0, 500.0, 320.0, 239.5 - 2 * MAX_PRINCIPAL_OFFSET_PX)


@pytest.mark.parametrize(
    "fx, ok",
    [
        (1e150, True),  # corners ~ 4e-148 normalized: r² ~ 1e-295, still a normal float
        (1e300, False),  # corners ~ 4e-298: r² underflows
        (1e-148, True),  # corners ~ 4e150: r² ~ 1e301
        (1e-152, False),  # corners ~ 4e154: r² overflows
    ],
)
def test_frame_radius_bound(fx: float, ok: bool) -> None:
    make = lambda: ld.Camera((640, 480), fx, fx, 319.5, 239.5)  # noqa: E731
    if ok:
        make()
    else:
        with pytest.raises(ValueError, match=r"^Camera\.fx: the 640 × 480 frame's farthest"):
            make()


def test_term_bound_scales_with_the_frame() -> None:
    """k1 in L⁻² is judged as k1·R² at the frame's farthest corner: the same k1 is taken
    on a frame of R² = 0.25 and refused on one of R² = 1 (the bound is at R² = 0.5)."""
    k1 = MAX_TERM / 0.5
    for r2, ok in ((0.25, True), (1.0, False)):
        # A 2 × 2 px frame about its centre: corners 1 px off on each axis, R² = 2/fx².
        fx = (2 / r2) ** 0.5
        cam = lambda fx=fx: ld.Camera((2, 2), fx, fx, 0.5, 0.5, model=ld.Brown(k=(k1,)))  # noqa: E731
        if ok:
            cam()
        else:
            with pytest.raises(ValueError, match=r"^Camera\.model: brown k1 = 2e\+100"):
                cam()


def test_dimensionless_terms_are_bounded_as_they_are() -> None:
    kb = ld.model("kannala_brandt", [0.1, 2e100])
    with pytest.raises(ValueError, match=r"^Camera\.model: kannala_brandt k2 = 2e\+100"):
        ld.Camera((640, 480), 500.0, 500.0, 320.0, 240.0, model=kb)
    ld.Camera((640, 480), 500.0, 500.0, 320.0, 240.0, model=ld.model("kannala_brandt", [0.1, 1e99]))


def test_a_far_centre_of_distortion_is_the_model_at_fault() -> None:
    m = ld.model("division", [1.0, 0.1], center=(1e160, 0.0))
    with pytest.raises(ValueError, match=r"^Camera\.model: the 640 × 480 frame's farthest"):
        ld.Camera((640, 480), 500.0, 500.0, 320.0, 240.0, model=m)


def _identity_poly40() -> ld.Model:
    """The identity as a degree-40 polynomial: x⁴⁰ is the highest power it computes."""
    t = 41 * 42 // 2  # monomials of degree ≤ 40; x, y, 1 are the last three
    a, b = [0.0] * t, [0.0] * t
    a[t - 3] = b[t - 2] = 1.0
    return ld.model("polynomial", a + b)


POLY40 = _identity_poly40()
TINY = (1e-170, 1e-170)  # mm per pixel: a 2^20 px frame's corner at 1.5e-164 mm


@pytest.mark.parametrize(
    "units, good, bad, field",
    [
        ("mm", {"pixel_pitch_mm": (4e-3, 4e-3)}, {"pixel_pitch_mm": TINY}, "pixel_pitch_mm"),
        ("scaled", {"unit_px": 1000.0}, {"unit_px": 1e170}, "unit_px"),
        # In pixels, the frame's corner at 1.5e6 px gives x⁴⁰ = 7e246; with the principal
        # point 2^29 px away, 5e8⁴⁰ overflows (though r² does not).
        ("pixels", {"model": POLY40}, {"model": POLY40, "cx": 2.0**29}, "model"),
    ],
)  # fmt: skip
def test_other_units_are_checked_in_their_own_terms(
    units: str, good: dict, bad: dict, field: str
) -> None:
    base = {"size": (MAX_SIZE_PX, MAX_SIZE_PX), "fx": 500.0, "fy": 500.0, "cx": 0.0, "cy": 0.0}
    ld.Camera(**{**base, "units": units, **good})
    with pytest.raises(ValueError, match=rf"^Camera\.{field}: "):
        ld.Camera(**{**base, "units": units, **bad})


def test_replace_runs_the_same_validation() -> None:
    cam = ld.read(OPENCV)
    check_frame(cam)
    with pytest.raises(ValueError, match=r"^Camera\.fx: must be positive"):
        dataclasses.replace(cam, fx=-cam.fx)


# --- files a reader is never handed ---------------------------------------------------


def _refused(path: str, words: str, capsys: pytest.CaptureFixture[str]) -> None:
    with pytest.raises(FormatError) as e:
        ld.read_all(path)
    assert str(e.value).startswith(f"{path}: ") and words in str(e.value)
    rc, err = _info(Path(path), capsys)
    assert rc == 2 and len(err) == 1 and err[0].startswith(f"lensdist info: error: {path}: ")
    assert words in err[0]


def test_dev_zero_is_refused_unread(capsys: pytest.CaptureFixture[str]) -> None:
    _refused("/dev/zero", "is a character device, not a regular camera file", capsys)


def test_a_fifo_is_refused_unopened(tmp_path: Path) -> None:
    fifo = tmp_path / "cam.yml"
    os.mkfifo(fifo)
    # Opening a FIFO with no writer blocks: run the CLI where a hang is a timeout.
    t = time.monotonic()
    r = subprocess.run(
        [sys.executable, "-m", "lensdist", "info", str(fifo)],
        capture_output=True,
        text=True,
        timeout=CLI_SECONDS,
        env={**os.environ, "PYTHONPATH": PACKAGE_ROOT},
    )
    assert r.returncode == 2 and time.monotonic() - t < CLI_SECONDS
    assert r.stderr.strip().splitlines() == [
        f"lensdist info: error: {fifo}: is a FIFO (named pipe), not a regular camera file"
    ]


def test_a_directory_is_refused(tmp_path: Path) -> None:
    with pytest.raises(FormatError, match=r"is a directory, not a camera file"):
        ld.read_all(tmp_path, format="opencv-yaml")


def test_the_size_limit_is_settable(
    tmp_path: Path, monkeypatch: pytest.MonkeyPatch, capsys: pytest.CaptureFixture[str]
) -> None:
    assert max_file_bytes() == MAX_FILE_BYTES == 64 * 1024 * 1024
    size = OPENCV.stat().st_size
    monkeypatch.setenv(MAX_FILE_BYTES_ENV, str(size))
    assert ld.read(OPENCV).size == (640, 480)  # at the limit: read
    monkeypatch.setenv(MAX_FILE_BYTES_ENV, str(size - 1))
    _refused(
        str(OPENCV),
        f"{size} bytes is more than a camera file's {size - 1} bytes "
        f"({MAX_FILE_BYTES_ENV} sets another limit)",
        capsys,
    )


def test_a_file_that_grows_after_the_stat_is_still_bounded(
    tmp_path: Path, monkeypatch: pytest.MonkeyPatch
) -> None:
    path = tmp_path / "cam.yml"
    path.write_bytes(OPENCV.read_bytes())
    real = os.stat(path)
    # The stat saw 10 bytes; by the read the file has its 3 kB.
    small = os.stat_result((real.st_mode, *real[1:6], 10, *real[7:10]))
    monkeypatch.setattr(Path, "stat", lambda self, **kw: small)
    monkeypatch.setenv(MAX_FILE_BYTES_ENV, "100")
    with pytest.raises(FormatError, match=r"cam\.yml: grew past 100 bytes while being read"):
        ld.read_all(path)


@pytest.mark.parametrize("raw", ["0", "-5", "64M", "1e6"])
def test_a_bad_limit_names_the_variable(raw: str, monkeypatch: pytest.MonkeyPatch) -> None:
    monkeypatch.setenv(MAX_FILE_BYTES_ENV, raw)
    with pytest.raises(ValueError, match=rf"^{MAX_FILE_BYTES_ENV}='{raw}': expected a whole"):
        ld.read_all(OPENCV)


# --- parsers' own exceptions ------------------------------------------------------------

DEPTH = 1000
#: (file name, text, the format to name, words of the error). The words are what any
#: reader of these says, whether the parser's own error reaches the reader boundary or
#: the reader catches it (PyYAML's ReaderError, a depth limit before the recursion limit).
NESTED = {
    "NUL in YAML": (
        "cam.yml",
        OPENCV.read_text().replace("nframes: 13", "nframes: 13\x00"),
        None,
        "#x0000",
    ),
    "YAML flow nesting": (
        "cam.yml",
        "%YAML:1.0\nimage_width: " + "[" * DEPTH + "]" * DEPTH + "\n",
        "opencv-yaml",
        "nested too deeply",
    ),
    "YAML block nesting": (
        "cam.yml",
        "%YAML:1.0\n"
        + "".join("  " * i + f"k{i}:\n" for i in range(DEPTH))
        + "  " * DEPTH
        + "x: 1\n",
        "opencv-yaml",
        "nested too deeply",
    ),
    "OpenSfM JSON nesting": (
        "cameras.json",
        '{"v2 unknown unknown 640 480 perspective 0": ' + "[" * DEPTH + "]" * DEPTH + "}",
        "opensfm",
        "nested too deeply",
    ),
}


@pytest.mark.parametrize("case", sorted(NESTED))
def test_parser_failures_are_format_errors(
    case: str, tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    name, text, fmt, words = NESTED[case]
    path = tmp_path / name
    path.write_text(text)
    with pytest.raises(FormatError) as e:
        ld.read_all(path, format=fmt)
    assert str(e.value).startswith(f"{path}:") and words in str(e.value), e.value
    assert "\n" not in str(e.value)
    # Detected, the file is still named (no detector takes a file no reader reads).
    with pytest.raises(FormatError) as detected:
        ld.read_all(path)
    assert str(detected.value).startswith(f"{path}: ")
    args = ["info", str(path)] + ([] if fmt is None else ["--format", fmt])
    assert main(args) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and err[0] == f"lensdist info: error: {e.value}"


@pytest.mark.parametrize("images", ["images.txt", "images.bin"])
def test_a_colmap_image_list_that_is_a_fifo_is_refused_unopened(
    tmp_path: Path, images: str
) -> None:
    # A model's image list is read without the camera files' size limit (it holds every
    # 2-D point of the model), but never from a FIFO or a device (a folder's model skips
    # what is not a file; the list named itself is refused).
    os.mkfifo(tmp_path / images)
    child = (
        "import sys, lensdist as ld\n"
        "from lensdist.formats.colmap import read_colmap_images\n"
        "try:\n"
        f"    read_colmap_images({str(tmp_path / images)!r})\n"
        "except ld.FormatError as e:\n"
        "    print(e)\n"
    )
    r = subprocess.run(
        [sys.executable, "-c", child],
        capture_output=True,
        text=True,
        timeout=CLI_SECONDS,
        env={**os.environ, "PYTHONPATH": PACKAGE_ROOT},
    )
    assert (
        r.stdout.strip()
        == f"{tmp_path / images}: is a FIFO (named pipe), not a regular camera file"
    )
