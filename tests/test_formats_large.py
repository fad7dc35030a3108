"""The readers' paths for large files (issue #21, benchmarks/formats.py): cameras that
share a row, the YAML tree built from libyaml's events, and the naming of repeated Lensfun
lenses give what the plain paths give."""

from __future__ import annotations

import glob
import struct
from pathlib import Path

import pytest
import yaml
from _fixtures import DATA_FORMATS

import lensdist as ld
from lensdist.formats import opencv
from lensdist.formats._base import FormatError
from lensdist.formats.colmap import camera_from_colmap

DATA = DATA_FORMATS
ROW = "OPENCV 4000 3000 3101.25 3100.5 2000.5 1500.5 -0.1215 0.0367 0.00021 -0.00034"


def test_colmap_text_repeated_rows_are_each_their_camera(tmp_path):
    lines = [f"{i} {ROW}" for i in (1, 2, 3)] + ["7 SIMPLE_RADIAL 640 480 500 320 240 0.01"]
    lines.append(f"9 {ROW}")
    p = tmp_path / "cameras.txt"
    p.write_text("\n".join(lines) + "\n")
    cams = ld.read_all(p)
    assert list(cams) == ["1", "2", "3", "7", "9"]
    values = [float(t) for t in ROW.split()[3:]]
    for key in ("1", "2", "3", "9"):
        want = camera_from_colmap("OPENCV", (4000, 3000), values, key)
        assert cams[key] == want
        assert cams[key].name == key
        assert cams[key].convention == "colmap"
    # The shared fields are the first camera's; written back, the file's digits come back.
    assert cams["2"].model is cams["1"].model
    out = tmp_path / "out" / "cameras.txt"
    out.parent.mkdir()
    ld.write(cams, out)
    body = [s for s in out.read_text().splitlines() if not s.startswith("#")]
    assert body == lines


def test_colmap_text_repeated_row_keeps_the_id_checks(tmp_path):
    p = tmp_path / "cameras.txt"
    p.write_text(f"1 {ROW}\n\n# note\n5 {ROW}\n1 {ROW}\n")
    with pytest.raises(FormatError, match=r"camera 1 is defined twice \(line 1\)") as e:
        ld.read_all(p)
    assert e.value.line == 5
    p.write_text(f"1 {ROW}\n{2**32} {ROW}\n")
    with pytest.raises(FormatError, match="out of range"):
        ld.read_all(p)


def test_colmap_binary_repeated_records(tmp_path):
    values = [float(t) for t in ROW.split()[3:]]
    rec = struct.Struct("<IiQQ8d")
    data = struct.pack("<Q", 3) + b"".join(rec.pack(i, 4, 4000, 3000, *values) for i in (4, 5, 6))
    p = tmp_path / "cameras.bin"
    p.write_bytes(data)
    cams = ld.read_all(p)
    assert list(cams) == ["4", "5", "6"]
    for key, cam in cams.items():
        assert cam == camera_from_colmap("OPENCV", (4000, 3000), values, key)
    out = tmp_path / "out" / "cameras.bin"
    out.parent.mkdir()
    ld.write(cams, out)
    assert out.read_bytes() == data


def _pyyaml_tree(text: str, path: Path):
    """The tree of PyYAML's own (Python) composer, walked as load_yaml walked it before."""
    text = opencv._YAML_HEADER.sub("", text, count=1)
    loader = opencv._Loader(text)
    try:
        node = loader.get_single_node()
    finally:
        loader.dispose()
    return opencv._walk(node, path, 0)


def _shape(x):
    if isinstance(x, opencv.Map):
        if x.tag == "opencv-matrix" and isinstance(x.get("data"), opencv.Seq):
            # A plain file's matrix data are floats already (formats/_opencv_plain.py):
            # the same values as the parser's text.
            data = x["data"]
            items = [(k, x.key_lines[k], _shape(v)) for k, v in x.items() if k != "data"]
            items.append(("data", x.key_lines["data"], ("seq", data.line, list(map(float, data)))))
            return ("map", x.line, x.tag, items)
        return ("map", x.line, x.tag, [(k, x.key_lines[k], _shape(v)) for k, v in x.items()])
    if isinstance(x, opencv.Seq):
        return ("seq", x.line, [_shape(v) for v in x])
    return ("str", str(x), x.line)


YAML_FILES = sorted(glob.glob(str(DATA / "**" / "*.y*ml"), recursive=True))


@pytest.mark.skipif(not yaml.__with_libyaml__, reason="PyYAML built without libyaml")
@pytest.mark.parametrize("name", [Path(f).name for f in YAML_FILES])
def test_yaml_events_give_pyyamls_tree(name):
    path = next(Path(f) for f in YAML_FILES if Path(f).name == name)
    text = path.read_text(encoding="utf-8")
    try:
        want = _shape(_pyyaml_tree(text, path))
    except yaml.YAMLError:
        # Not YAML as it stands (ORB-SLAM's "key:value"; its reader mends it first).
        with pytest.raises(FormatError, match="not valid YAML"):
            opencv.load_yaml(text, path)
        return
    assert _shape(opencv.load_yaml(text, path)) == want


@pytest.mark.parametrize(
    "text,message,line",
    [
        ("a: &a [1, 1]\nb: [*a, *a]\n", "aliases are not allowed", 2),
        ("a: &x 1\nb: &x 2\n", "second occurrence", 2),
        ("a: 1\n---\nb: 2\n", "but found another document", 2),
        ("a: " + "[" * 70 + "]" * 70 + "\n", "nested too deeply", 1),
        ("? [1, 2]\n: 3\n", "a key that is not a plain name", 1),
        # A YAML error later in the stream comes before the walk's error, as in PyYAML.
        ("a: " + "[" * 70 + "]" * 70 + "\nb: *nope\n", "aliases are not allowed", 2),
        ("", "empty file", None),
    ],
)
def test_yaml_events_errors(text, message, line):
    with pytest.raises(FormatError, match=message) as e:
        opencv.load_yaml(text, Path("f.yml"))
    assert e.value.line == line


def test_yaml_deep_flow_nesting_is_an_error_not_a_crash(monkeypatch):
    # libyaml's own composer recurses in C and crashes the interpreter on this, and both
    # YAML parsers take time growing with the square of the depth (minutes here): it is
    # refused before any parser sees it.
    def no_parser(*args, **kwargs):
        raise AssertionError("a YAML parser was given 200,000 nested brackets")

    monkeypatch.setattr(opencv, "_load_events", no_parser)
    monkeypatch.setattr(opencv, "_Loader", no_parser)
    text = "a: 1\nb: " + "[" * 200_000 + "]" * 200_000 + "\n"
    with pytest.raises(FormatError) as e:
        opencv.load_yaml(text, Path("deep.yml"))
    assert str(e.value) == "deep.yml:2: nested too deeply for a camera file"


def test_lensfun_repeated_lens_names(tmp_path):
    text = (DATA / "lensfun" / "slr-pentax.v2.excerpt.xml").read_text(encoding="utf-8")
    start, end = text.index("<lens>"), text.index("</lens>") + len("</lens>")
    p = tmp_path / "lenses.xml"
    p.write_text(text[:start] + text[start:end] * 4 + text[end:], encoding="utf-8")
    names = [n for n in ld.read_all(p) if "@ 28 mm" in n]
    base = "Pentax-F 28-80mm f/3.5-4.5 @ 28 mm"
    assert names == [base, f"{base} (cropfactor 1.526)", f"{base} #2", f"{base} #3"]
