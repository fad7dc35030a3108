"""Every reader, fed mutated copies of the real files of tests/data and examples/ — bytes
flipped, the file cut short, lines duplicated or deleted, numbers turned into 1e308, −0,
nan, a 400-digit integer, values nested 1,000 deep, a NUL — either returns cameras that
pass ``ld.Camera``'s validation or raises a ``FormatError`` naming the file: nothing else
(issue #21, point 8). Bounded: a fixed number of examples per format, each read in
seconds (the files are a few kB)."""

from __future__ import annotations

import dataclasses
import re
import tempfile
import warnings
from datetime import timedelta
from pathlib import Path

import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

import lensdist as ld
from lensdist._camera_checks import check_frame
from lensdist.formats import FormatError
from lensdist.formats._io import detect, dumps

ROOT = Path(__file__).resolve().parent
#: PhotoModeler's report does not state the image size (its test reads it with this).
IMAGE_SIZE = (4288, 2848)
#: Examples per format: 18 formats × 2 reads each, about 25 s on 2 shared cores.
EXAMPLES = 30
#: One example (two reads of a file of a few kB): a read past this is hanging.
DEADLINE = timedelta(seconds=10)


def _fixtures() -> dict[str, list[tuple[str, bytes]]]:
    """Format name → (file name, bytes) of its real files; COLMAP's cameras.bin written
    from the COLMAP fixtures, which have no binary one."""
    kinds = (".yml", ".yaml", ".xml", ".txt", ".json", ".cam", ".cameramodel")
    found = [*(ROOT / "data" / "formats").glob("*/*"), *(ROOT.parent / "examples").glob("*")]
    out: dict[str, list[tuple[str, bytes]]] = {}
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        for p in sorted(p for p in found if p.is_file() and p.suffix.lower() in kinds):
            # PhotoModeler's report is detected only with the image size it lacks.
            fmt = "photomodeler" if p.parent.name == "photomodeler" else detect(p).name
            out.setdefault(fmt, []).append((p.name, p.read_bytes()))
        # The formats with no real file here, written from real files of their families.
        colmap = ROOT / "data" / "formats" / "colmap" / "5697526_NeRF-TensoRF_cameras.txt"
        cams = ld.read_all(colmap)
        out["colmap-bin"] = [("cameras.bin", dumps(cams, "colmap-bin").encode("latin-1"))]
        stereo = ld.read_all(ROOT / "data" / "formats" / "opencv" / "stereo_intrinsics.yml")
        for fmt, name in (("opencv-xml", "stereo.xml"), ("opencv-json", "stereo.json")):
            out[fmt] = [(name, dumps(stereo, fmt).encode())]
    return out


FIXTURES = _fixtures()
#: Files a format's reader reads beside the one given, written unmutated next to it:
#: Pix4D's .cam takes its image size from the project's _calibrated_camera_parameters.txt.
SIBLINGS = {"pix4d-cam": FIXTURES["pix4d-txt"]}

#: Numbers at float64's edges and past them, and words where numbers go.
EXTREMES = [
    b"1e308", b"-1e308", b"1e309", b"-0", b"-0.0", b"nan", b"inf", b"-inf", b"5e-324",
    b"1e-300", b"0", b"-1", b"9223372036854775808", b"1" + b"0" * 400, b"1" + b"0" * 5000,
    b"0x10", b"1_000", b"", b"abc", b"[]", b"{}", b'"1.5"', b"true", b"~",
]  # fmt: skip
DEEP = 1000
NESTINGS = [
    b"[" * DEEP + b"]" * DEEP,
    b"{a: " * DEEP + b"1" + b"}" * DEEP,
    b"<x>" * DEEP + b"</x>" * DEEP,
    b"".join(b"\n" + b"  " * i + b"k:" for i in range(DEEP)) + b" 1\n",
]
_NUMBER = re.compile(rb"-?\d+(?:\.\d*)?(?:[eE][-+]?\d+)?")


@st.composite
def mutation(draw: st.DrawFn, data: bytes) -> bytes:
    kind = draw(st.sampled_from(["flip", "cut", "dup", "drop", "number", "nest", "nul", "swap"]))
    n = len(data)
    if kind == "flip" and n:
        at = draw(st.integers(0, n - 1))
        return data[:at] + bytes([data[at] ^ draw(st.integers(1, 255))]) + data[at + 1 :]
    if kind == "cut":
        return data[: draw(st.integers(0, n))]
    if kind == "nul":
        at = draw(st.integers(0, n))
        return (
            data[:at] + draw(st.sampled_from([b"\x00", b"\x07", b"\x1b", b"\xff\xfe"])) + data[at:]
        )
    lines = data.splitlines(keepends=True)
    if kind in ("flip", "dup", "drop", "swap"):
        if not lines:
            return data  # nothing to flip or move in an empty file
        i = draw(st.integers(0, len(lines) - 1))
        if kind == "dup":
            return b"".join(lines[: i + 1] + lines[i:])
        if kind == "drop":
            return b"".join(lines[:i] + lines[i + 1 :])
        j = draw(st.integers(0, len(lines) - 1))
        lines[i], lines[j] = lines[j], lines[i]
        return b"".join(lines)
    numbers = list(_NUMBER.finditer(data))
    if not numbers:
        return data
    m = numbers[draw(st.integers(0, len(numbers) - 1))]
    new = draw(st.sampled_from(EXTREMES if kind == "number" else NESTINGS))
    return data[: m.start()] + new + data[m.end() :]


@st.composite
def mutated(draw: st.DrawFn, fmt: str) -> tuple[str, bytes]:
    name, data = draw(st.sampled_from(FIXTURES[fmt]))
    for _ in range(draw(st.integers(1, 3))):
        data = draw(mutation(data))
    return name, data


def _read_or_format_error(path: Path, fmt: str | None) -> None:
    try:
        cams = ld.read_all(path, fmt, image_size=IMAGE_SIZE)
    except FormatError as e:
        assert str(path) in str(e), f"the error does not name the file: {e}"
        return
    assert cams
    for cam in cams.values():
        assert isinstance(cam, ld.Camera)
        check_frame(cam)  # the validation's last step, again
        assert dataclasses.replace(cam) == cam  # and all of it, by re-construction


@pytest.mark.parametrize("fmt", sorted(FIXTURES))
@settings(
    max_examples=EXAMPLES,
    deadline=DEADLINE,
    database=None,
    suppress_health_check=[HealthCheck.too_slow, HealthCheck.data_too_large],
)
@given(data=st.data())
def test_every_reader_returns_valid_cameras_or_a_format_error(
    fmt: str, data: st.DataObject
) -> None:
    name, text = data.draw(mutated(fmt))
    with tempfile.TemporaryDirectory() as d, warnings.catch_warnings():
        warnings.simplefilter("ignore")  # a mutated file's notes are expected
        for sib_name, sib in SIBLINGS.get(fmt, []):
            (Path(d) / sib_name).write_bytes(sib)
        path = Path(d) / name
        path.write_bytes(text)
        _read_or_format_error(path, fmt)  # as the format named
        _read_or_format_error(path, None)  # detected


def test_every_format_has_fixtures() -> None:
    readable = {f.name for f in ld.formats() if f.read}
    assert set(FIXTURES) == readable, readable ^ set(FIXTURES)
