"""OpenCV FileStorage YAML read without a parser (``formats/_opencv_plain.py``) gives the
tree libyaml's events give — the same keys, values, tags and lines, a matrix's data as
the floats of its text — or leaves the text to libyaml (issue #21's reading speed must not
change an answer or an error)."""

from __future__ import annotations

import math
from pathlib import Path
from typing import Any

import numpy as np
import pytest
from _fixtures import answer_or_error
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from lensdist.formats import _opencv_plain, opencv
from lensdist.formats._base import FormatError

ROOT = Path(__file__).parent / "data"
#: Every OpenCV-family YAML fixture (OpenCV's samples, ROS, Kalibr's are not FileStorage).
FIXTURES = sorted(
    [*ROOT.glob("formats/opencv/*.yml"), *ROOT.glob("formats/orbslam/*.yaml")]
    + [p for p in ROOT.glob("*.yml") if p.is_file()]
)


def plain(text: str) -> Any:
    body = opencv._YAML_HEADER.sub("", text, count=1)
    items = _opencv_plain.entries(body)
    return None if items is None else _opencv_plain.tree(items, opencv.Map, opencv.Seq, opencv._str)


def parsed(text: str, path: Path = Path("cam.yml")) -> Any:
    body = opencv._YAML_HEADER.sub("", text, count=1)
    return opencv._load_events(body, path)


def norm(node: Any) -> Any:
    """A tree as plain values with every line and tag, a matrix's data as floats."""
    if isinstance(node, opencv.Map):
        items = []
        for k, v in node.items():
            if k == "data" and node.tag == "opencv-matrix" and isinstance(v, list):
                v = ("data", v.line, [float(x) for x in v])
            else:
                v = norm(v)
            items.append((k, node.key_lines[k], v))
        return ("map", node.tag, node.line, items)
    if isinstance(node, opencv.Seq):
        return ("seq", node.line, [norm(v) for v in node])
    assert isinstance(node, opencv.Str)
    return ("str", node.line, str(node))


def same_or_declined(text: str) -> bool:
    """The plain reading equals the parser's, or there is none; True when there is one."""
    fast = plain(text)
    if fast is None:
        return False
    try:
        slow = parsed(text)
    except FormatError as e:
        pytest.fail(f"read plainly, but the parser refuses it: {e}")
    assert norm(fast) == norm(slow)
    return True


def test_fixtures_read_alike() -> None:
    """OpenCV's own files (calibration sample, stereo intrinsics) read plainly and as the
    parser reads them; the others are declined."""
    assert len(FIXTURES) >= 3
    read = [p.name for p in FIXTURES if same_or_declined(p.read_text())]
    assert "left_intrinsics.yml" in read and "stereo_intrinsics.yml" in read


SAMPLE = """%YAML:1.0
---
# written by hand
image_width: 640
image_height: 480
camera_name: "left camera"
distortion_model: plumb_bob
K1: !!opencv-matrix
   rows: 3
   cols: 3
   dt: d
   data: [ 5.0e+02, 0., 3.195e+02, 0., 5.005e+02,
       2.395e+02, 0., 0., 1. ]
D1: !!opencv-matrix
   rows: 1
   cols: 5
   dt: d
   data: [ -0.1, 0.01, 0.001, -0.002, 0. ]
E: !!opencv-matrix
   rows: 0
   cols: 0
   dt: d
   data: [ ]
image_width: 641
"""


def test_hand_written_sample() -> None:
    """Wrapped data, an empty matrix, a quoted name, a comment and a repeated key (the last
    value in the first place): read plainly, as the parser reads it, and the same camera."""
    assert same_or_declined(SAMPLE)
    tree = plain(SAMPLE)
    assert tree["image_width"] == "641" and next(iter(tree)) == "image_width"
    assert tree["K1"]["data"][3] == 0.0 and tree["K1"]["data"].line == 12
    assert tree.key_lines["image_width"] == 24


#: Texts the plain reading must decline (the parser reads them, or words their error).
DECLINED = [
    "a: [1, 2]\n",
    "a: {b: 1}\n",
    "a:\n  b: 1\n",
    "a: 1 # comment\n",
    "a: 'single'\n",
    'a: "esc\\"aped"\n',
    "a: &x 1\nb: *x\n",
    "a: !!str 1\n",
    "a: 1\n---\nb: 2\n",
    "a:\t1\n",
    "a: 1\r\n",
    "K: !!opencv-matrix\n   rows: 1\n  cols: 1\n   dt: d\n   data: [ 1. ]\n",
    "K: !!opencv-matrix\n   rows: 1\n   cols: 1\n   dt: d\n   data: [ 1e400 ]\n",
    "K: !!opencv-matrix\n   rows: 1\n   cols: 1\n   dt: d\n   data: [ nan ]\n",
    "K: !!opencv-matrix\n   rows: 1\n   cols: 2\n   dt: d\n   data: [ 1., ]\n",
    "K: !!opencv-matrix\n   cols: 1\n   rows: 1\n   dt: d\n   data: [ 1. ]\n",
    "a: -\n",
    "a: ~\n",
    "",
    "# only a comment\n",
    " a: 1\n",
]


@pytest.mark.parametrize("text", DECLINED)
def test_declined(text: str) -> None:
    assert plain(text) is None


_pieces = st.sampled_from(
    [" ", "\n", ",", ":", "#", "[", "]", "-", "1e400", "x", '"', "!!", "  ", "0", ". "]
)


@settings(max_examples=300, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(st.lists(st.tuples(st.integers(0, len(SAMPLE)), _pieces), max_size=4))
def test_mutated_texts_read_alike(edits: list[tuple[int, str]]) -> None:
    """The sample with characters inserted at random: read plainly only where the parser
    reads the same tree."""
    text = SAMPLE
    for at, piece in sorted(edits, reverse=True):
        text = text[:at] + piece + text[at:]
    same_or_declined(text)


def test_cameras_read_alike(tmp_path: Path) -> None:
    """The cameras of the sample and of OpenCV's stereo intrinsics, read plainly and through
    the parser: equal, with equal sources."""
    for text in (SAMPLE, (ROOT / "formats/opencv/stereo_intrinsics.yml").read_text()):
        p = tmp_path / "cam.yml"
        p.write_text(text)
        fast = opencv.cameras_from_storage(plain(text), p, "opencv-yaml")
        slow = opencv.cameras_from_storage(parsed(text), p, "opencv-yaml")
        assert list(fast) == list(slow) and fast == slow
        for k in fast:
            fs, ss = dict(fast[k].source), dict(slow[k].source)
            assert norm_extras(fs.pop("extras")) == norm_extras(ss.pop("extras"))
            assert fs == ss
    assert math.isclose(fast["M1"].fx, slow["M1"].fx)


def norm_extras(extras: dict[str, Any]) -> dict[str, Any]:
    return {
        k: norm(v) if isinstance(v, opencv.Map | opencv.Seq | opencv.Str) else v
        for k, v in extras.items()
    }


# --- indexed cameras in arrays ---------------------------------------------------------


def indexed(
    n: int,
    d: list[str] | None,
    k: str = "{f}, 0., 1.9995e+03, 0., {f}, 1.4995e+03, 0., 0., 1.",
    w: str = "4000",
    h: str = "3000",
) -> str:
    """Entries of camera ``n`` as OpenCV writes them (its focal length grows with n)."""
    out = [
        f"K{n}: !!opencv-matrix\n   rows: 3\n   cols: 3\n   dt: d\n   data: [ "
        + k.format(f=3000 + n)
        + " ]\n"
    ]
    if d is not None:
        out.append(
            f"D{n}: !!opencv-matrix\n   rows: 1\n   cols: {len(d)}\n   dt: d\n   data: [ "
            + ", ".join(d)
            + " ]\n"
        )
    out.append(f"image_width{n}: {w}\nimage_height{n}: {h}\n")
    return "".join(out)


D5 = ["-0.12", "0.036", "2.1e-04", "-3.4e-04", "0.0007"]
D_ALL = [
    None,
    D5[:4],
    D5,
    [*D5, "0.1", "0.01", "0.001"],
    [*D5, "0.1", "0.01", "0.001", *"1234"],
    [*D5, "0.1", "0.01", "0.001", *"1234", "0.01", "0.02"],
]


def both_ways(text: str, tmp_path: Path) -> tuple[Any, Any]:
    """(the reader's answer, the tree's answer): cameras, or the error's text."""
    p = tmp_path / "cams.yml"
    p.write_text(text)

    fast = answer_or_error(lambda: opencv._read_yaml(text, p))
    slow = answer_or_error(lambda: opencv.cameras_from_storage(parsed(text, p), p, "opencv-yaml"))
    return fast, slow


def assert_same(fast: Any, slow: Any) -> None:
    if isinstance(fast, str) or isinstance(slow, str):
        assert fast == slow
        return
    assert list(fast) == list(slow) and fast == slow
    for k in fast:
        assert dict(fast[k].source) == dict(slow[k].source)


def test_indexed_cameras_every_layout(tmp_path: Path) -> None:
    """Cameras of every OpenCV vector length and none, each layout several times: made in
    arrays (the answer is the tree's, the models the core's)."""
    text = "%YAML:1.0\n---\n" + "".join(indexed(i, D_ALL[i % len(D_ALL)]) for i in range(1, 25))
    items = _opencv_plain.entries(opencv._YAML_HEADER.sub("", text, count=1))
    assert items is not None
    fast, slow = both_ways(text, tmp_path)
    assert_same(fast, slow)
    assert len(fast) == 24 and fast["K16"].model.layout()["s"] == 4
    # Made in arrays, not read from the tree: the reader's own code makes one a layout.
    made: list[str] = []

    def make(own: Any, key: str, n: str) -> Any:
        made.append(key)
        return slow[key]

    assert _opencv_plain.indexed_cameras(items, make) == slow
    assert made == ["K1", "K2", "K3", "K4", "K5", "K6"]  # one prototype a layout
    xy = np.array([[0.2, -0.1]])
    for k in fast:
        m1, m2 = fast[k].model, slow[k].model
        if m1 is not None:
            assert np.array_equal(m1.distort(xy), m2.distort(xy))


#: Cameras the array checks leave to the reader (made there, or refused with its words).
EDGE_CAMERAS = [
    indexed(2, D5, k="3000., 1.5, 2000., 0., 3000., 1500., 0., 0., 1."),  # skew
    indexed(2, D5, k="0., 0., 2000., 0., 3000., 1500., 0., 0., 1."),
    indexed(2, D5, k="3000., 0., 2000., 0., 3000., 1500., 0., 0., 2."),
    indexed(2, D5, k="-3000., 0., 2000., 0., 3000., 1500., 0., 0., 1."),
    indexed(2, D5, k="1e-300, 0., 2000., 0., 3000., 1500., 0., 0., 1."),
    indexed(2, D5, k="3000., 0., 2000., 0., 3000., 1500., 0., 0."),
    indexed(2, D5, k="3000., 0., 1.1e9, 0., 3000., 1500., 0., 0., 1."),
    indexed(2, ["1e300", *D5[1:]]),
    indexed(2, D5[:3]),
    indexed(2, D5, w="0"),
    indexed(2, D5, w="1048577"),
    indexed(2, D5, w="4000.0"),
    indexed(2, D5, w="-4000"),
    indexed(1, D5),  # the same index twice
    indexed(2, D5).replace("K2", "M2"),
    indexed(2, D5).replace("image_height2: 3000\n", ""),
    indexed(2, D5).replace("D2", "D3"),
    indexed(2, D5) + "image_width: 640\nimage_height: 480\n",
    indexed(2, D5) + "fisheye_model2: 1\n",
    indexed(2, D5) + "camera_name2: right\n",
    indexed(2, D5) + "nframes: 13\n",
    indexed(2, D5).replace("dt: d", "dt: f"),
]


@pytest.mark.parametrize("extra", EDGE_CAMERAS)
def test_indexed_edges_read_alike(extra: str, tmp_path: Path) -> None:
    """A camera at or past a bound, a key the array path does not make, or a fault, among
    plain cameras: the reader gives the tree's cameras or its error."""
    text = "%YAML:1.0\n---\n" + indexed(1, D5) + extra + indexed(3, D5)
    assert_same(*both_ways(text, tmp_path))


@settings(max_examples=100, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(edits=st.lists(st.tuples(st.integers(0, 2000), _pieces), max_size=3))
def test_indexed_mutated_read_alike(edits: list[tuple[int, str]], tmp_path_factory: Any) -> None:
    """Indexed cameras with characters inserted at random: the same answer both ways."""
    text = "%YAML:1.0\n---\n" + "".join(indexed(i, D_ALL[i % 6]) for i in range(1, 6))
    for at, piece in sorted(edits, reverse=True):
        at %= len(text)
        text = text[:at] + piece + text[at:]
    assert_same(*both_ways(text, tmp_path_factory.mktemp("m")))
