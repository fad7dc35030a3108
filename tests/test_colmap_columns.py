"""COLMAP's camera lists read in arrays (``formats/_colmap_columns.py``) give exactly what
the one-camera-at-a-time reader gives — the same cameras, names, order and sources — or
leave the file to it (issue #21's reading speed must not change a single answer)."""

from __future__ import annotations

import math
import struct
from collections.abc import Callable, Iterator
from contextlib import contextmanager
from pathlib import Path
from typing import Any

import numpy as np
import pytest
from _fixtures import answer_or_error
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

import lensdist as ld
from lensdist._camera_checks import MAX_TERM, frames_pass
from lensdist.formats import _colmap_columns, colmap

DATA = Path(__file__).parent / "data" / "formats" / "colmap"


@contextmanager
def one_at_a_time() -> Iterator[None]:
    """The readers with the array path refused, as for a file that is not plain."""
    saved = _colmap_columns.read_text, _colmap_columns.read_binary

    def refuse(*_: Any) -> Any:
        raise _colmap_columns.NotPlain("test")

    _colmap_columns.read_text = _colmap_columns.read_binary = refuse  # type: ignore[assignment]
    try:
        yield
    finally:
        _colmap_columns.read_text, _colmap_columns.read_binary = saved


def both(read: Callable[[], Any]) -> tuple[Any, Any]:
    """``read()`` as it is and one camera at a time: each a result or the error's text."""
    fast = answer_or_error(read)
    with one_at_a_time():
        slow = answer_or_error(read)
    return fast, slow


def same(fast: Any, slow: Any) -> None:
    """The same answer: equal cameras in the same order with equal sources, or the same
    error."""
    if isinstance(slow, str) or isinstance(fast, str):
        assert fast == slow
        return
    assert list(fast) == list(slow)
    for key in slow:
        a, b = fast[key], slow[key]
        assert a == b, key
        assert a.source == b.source, key
        assert a.convention == b.convention
        # The array path's models are the constructor's: the core builds and uses them.
        if a.model is not None:
            xy = np.array([[0.1, -0.2]])
            assert np.array_equal(a.model.distort(xy), b.model.distort(xy))


def text_of(rows: list[str]) -> str:
    return "# Camera list\n" + "".join(r + "\n" for r in rows)


def read_text(text: str) -> Any:
    return colmap.read_cameras_text(text, Path("cameras.txt"))


def read_binary(data: bytes) -> Any:
    return colmap.read_cameras_binary(data.decode("latin-1"), Path("cameras.bin"))


ROWS = [
    "1 OPENCV 4000 3000 3208.49 3203.74 2000 1500 -0.1215 0.0367 0.00021 -0.00034",
    "2 OPENCV 4000 3000 3179.88 3176.39 2000 1500 -0.12 0.036 0.0002 -0.0003",
    "3 SIMPLE_RADIAL 640 480 500 320 240 0.01",
    "4 RADIAL 640 480 500 320 240 0.01 -0.002",
    "5 PINHOLE 640 480 500 501 320 240",
    "6 SIMPLE_PINHOLE 640 480 500 320 240",
    "7 FULL_OPENCV 640 480 500 501 320 240 0.1 0.01 0.001 0.002 0.003 0 0 0",
    "8 FULL_OPENCV 640 480 500 501 320 240 0.1 0.01 0.001 0.002 0.003 0.4 0.05 0.006",
    "9 BROWN_CONRADY 640 480 500 320 240 0.1 0.01 0.001 0.002 0.003",
    "10 OPENCV 4000 3000 3208.49 3203.74 2000 1500 -0.1215 0.0367 0.00021 -0.00034",
]


def test_fixtures_read_alike() -> None:
    """Every COLMAP fixture: the array path and the loop agree (and the array path is the
    one that answered: NeRF-TensoRF's 80 cameras are a plain file)."""
    paths = sorted(DATA.glob("*cameras.txt"))
    assert len(paths) == 5
    for p in paths:
        text = p.read_text()
        same(*both(lambda text=text: read_text(text)))
    text = (DATA / "5697526_NeRF-TensoRF_cameras.txt").read_text()
    assert len(_colmap_columns.read_text(text, colmap.MODELS, colmap._columns_maker())) == 80


def test_every_fast_model_and_shared_rows() -> None:
    """Each model the array path makes, rows repeated (one camera per image) and rows of
    their own, FULL_OPENCV with and without its denominator: the loop's cameras."""
    text = text_of(ROWS)
    fast, slow = both(lambda: read_text(text))
    same(fast, slow)
    assert fast["7"].model.layout()["d"] == 0 and fast["8"].model.layout()["d"] == 3
    assert fast["10"] == ld.Camera(**{**_fields(fast["1"]), "name": "10"})
    # Only the name differs between rows 1 and 10: the second shares the first's model.
    assert fast["10"].model is fast["1"].model


def _fields(c: ld.Camera) -> dict[str, Any]:
    return {k: getattr(c, k) for k in ("size", "fx", "fy", "cx", "cy", "model", "units")}


def test_binary_alike() -> None:
    """cameras.bin of one model (the array path), of two (the loop), with a repeated
    record, and truncated: the same answers both ways."""
    text = text_of(ROWS[:2] + ROWS[9:])
    cams = read_text(text)
    data = colmap.write_cameras_binary(cams).encode("latin-1")
    fast, slow = both(lambda: read_binary(data))
    same(fast, slow)
    assert fast["10"].model is fast["1"].model
    mixed = colmap.write_cameras_binary(read_text(text_of(ROWS[:6]))).encode("latin-1")
    same(*both(lambda: read_binary(mixed)))
    same(*both(lambda: read_binary(data[:-3])))
    # The doubles are the source's parameters: written back as they were read.
    assert fast["1"].source["colmap_params"] == (
        3208.49,
        3203.74,
        2000.0,
        1500.0,
        -0.1215,
        0.0367,
        0.00021,
        -0.00034,
    )
    assert colmap.write_cameras_binary(fast).encode("latin-1") == data


#: Rows the array checks must leave to the constructor (or pass only when it would): at
#: and around each bound of _camera_checks, and the faults the loop words.
EDGE_ROWS = [
    "2 OPENCV 1048576 3000 3208.49 3203.74 2000 1500 -0.1 0.03 0.0002 -0.0003",
    "2 OPENCV 1048577 3000 3208.49 3203.74 2000 1500 -0.1 0.03 0.0002 -0.0003",
    "2 OPENCV 0 3000 3208.49 3203.74 2000 1500 -0.1 0.03 0.0002 -0.0003",
    "2 OPENCV 4000 3000 0 3203.74 2000 1500 -0.1 0.03 0.0002 -0.0003",
    "2 OPENCV 4000 3000 -5 3203.74 2000 1500 -0.1 0.03 0.0002 -0.0003",
    "2 OPENCV 4000 3000 1e-300 3203.74 2000 1500 -0.1 0.03 0.0002 -0.0003",
    "2 OPENCV 4000 3000 1e308 1e308 2000 1500 -0.1 0.03 0.0002 -0.0003",
    "2 OPENCV 4000 3000 3208.49 3203.74 1073743824 1500 -0.1 0.03 0.0002 -0.0003",
    "2 OPENCV 4000 3000 3208.49 3203.74 1073743825 1500 -0.1 0.03 0.0002 -0.0003",
    "2 OPENCV 4000 3000 3208.49 3203.74 2000 1500 1e100 0.03 0.0002 -0.0003",
    "2 OPENCV 4000 3000 3208.49 3203.74 2000 1500 -0.1 1e300 0.0002 -0.0003",
    "2 OPENCV 4000 3000 3208.49 3203.74 2000 1500 -0.1 0.03 nan -0.0003",
    "2 OPENCV 4000 3000 3208.49 3203.74 2000 1500 -0.1 0.03 inf -0.0003",
    "2 OPENCV 4000 3000 3208.49 3203.74 2000 1500 -0.1 0.03 1e400 -0.0003",
    "2 OPENCV 4000 3000 3208.49 3203.74 2000 1500 -0.1 0.03 1_0 -0.0003",
    "2 OPENCV 4000 3000 3208.49 3203.74 2000 1500 -0.1 0.03 0x10 -0.0003",
    "2 OPENCV 4000 3000 3208.49 3203.74 2000 1500 -0.1 0.03 0.0002",
    "2 OPENCV 4000 3000 3208.49 3203.74 2000 1500 -0.1 0.03 0.0002 -0.0003 7",
    "2 OPENCV 4000 3000 ３２０８ 3203.74 2000 1500 -0.1 0.03 0.0002 -0.0003",
    "1 OPENCV 4000 3000 3208.49 3203.74 2000 1500 -0.1 0.03 0.0002 -0.0003",
    "01 OPENCV 4000 3000 3208.49 3203.74 2000 1500 -0.1 0.03 0.0002 -0.0003",
    "4294967296 OPENCV 4000 3000 3208.49 3203.74 2000 1500 -0.1 0.03 0.0002 -0.0003",
    "2 OPENCV 4000 3000.0 3208.49 3203.74 2000 1500 -0.1 0.03 0.0002 -0.0003",
    "2 OPENCV_FISHEYE 4000 3000 3208.49 3203.74 2000 1500 -0.1 0.03 0.0002 -0.0003",
    "2 FOV 4000 3000 3208.49 3203.74 2000 1500 0.5",
    "2 OPENCVV 4000 3000 3208.49 3203.74 2000 1500 -0.1 0.03 0.0002 -0.0003",
    "2",
]


@pytest.mark.parametrize("row", EDGE_ROWS)
def test_edges_read_alike(row: str) -> None:
    """A row at or past a bound, or malformed, among plain ones: the same cameras or the
    same error (file, field and line) both ways."""
    text = text_of([ROWS[0], row, ROWS[2]])
    same(*both(lambda: read_text(text)))


def test_term_bound_is_left_to_the_constructor() -> None:
    """A term of exactly MAX_TERM at the corner passes the constructor; the array check,
    kept inside the bound, does not judge it but leaves it to the constructor."""
    # The frame's outer corners are ±2000 and ±1500 px from the principal point.
    r = math.hypot(2000.0 / 1000.0, 1500.0 / 1000.0)
    k1 = MAX_TERM / r**2
    ok = frames_pass(
        (np.array([4000]), np.array([3000])),
        np.array([1000.0]),
        np.array([1000.0]),
        np.array([1999.5]),
        np.array([1499.5]),
        (3, (-2,)),
        np.array([[k1]]),
    )
    assert not ok[0]
    row = f"2 SIMPLE_RADIAL 4000 3000 1000 2000 1500 {k1!r}"
    fast, slow = both(lambda: read_text(text_of([ROWS[2], row])))
    same(fast, slow)


_token = st.sampled_from(
    ["0", "1", "-1", "1e-300", "1e300", "nan", "1_0", "", " ", "OPENCV", "RADIAL", "\t", "9" * 20]
)


@settings(max_examples=150, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(
    st.lists(st.integers(0, len(ROWS) - 1), min_size=1, max_size=6),
    st.lists(st.tuples(st.integers(0, 200), _token), max_size=3),
)
def test_mutated_files_read_alike(picks: list[int], edits: list[tuple[int, str]]) -> None:
    """Plain rows picked, then tokens of the text replaced at random: whatever the file,
    the array path and the loop give the same cameras or the same error."""
    tokens = text_of([ROWS[i] for i in picks]).split(" ")
    for at, tok in edits:
        tokens[at % len(tokens)] = tok
    text = " ".join(tokens)
    same(*both(lambda: read_text(text)))


def test_binary_records_read_alike() -> None:
    """cameras.bin records with a zero width, a NaN, an id repeated and an unknown model
    id: the same answers both ways."""
    head = struct.Struct("<IiQQ")

    def rec(cid: int, w: int, params: list[float], mid: int = 4) -> bytes:
        return head.pack(cid, mid, w, 3000) + struct.pack(f"<{len(params)}d", *params)

    p = [3208.49, 3203.74, 2000, 1500, -0.1, 0.03, 0.0002, -0.0003]
    for recs in (
        [rec(1, 4000, p), rec(2, 0, p)],
        [rec(1, 4000, p), rec(2, 4000, [*p[:6], math.nan, p[7]])],
        [rec(1, 4000, p), rec(1, 4000, p)],
        [rec(1, 4000, p), rec(2, 4000, p, mid=99)],
        [rec(1, 4000, p), rec(2, 2**40, p)],
    ):
        data = struct.pack("<Q", len(recs)) + b"".join(recs)
        same(*both(lambda data=data: read_binary(data)))


def test_blocks_of_rows_seen_before(monkeypatch: pytest.MonkeyPatch) -> None:
    """A file read in several blocks, the later ones only repeating rows of the first (one
    camera per image): still the array path's (a block with no new row once sent the whole
    file to the loop), and the loop's answer."""
    monkeypatch.setattr(_colmap_columns, "BLOCK_BYTES", 200)
    rows = [f"{i} " + ROWS[i % 2].split(" ", 1)[1] for i in range(1, 60)]
    text = text_of(rows)
    fast = _colmap_columns.read_text(text, colmap.MODELS, colmap._columns_maker())
    with one_at_a_time():
        slow = read_text(text)
    same(fast, slow)
    assert fast["59"].model is fast["1"].model
