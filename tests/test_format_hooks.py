"""The formats registry's project hooks (issue #22): a format that registers
``image_cameras`` and ``write_project`` is a project of the image batches with no edit in
``lensdist.image``; ``lensdist.image`` names no format; the batch's task type has its own
module; every format's numbers are parsed by ``lensdist.formats._fields``."""

from __future__ import annotations

import ast
import importlib
from pathlib import Path

import numpy as np
import pytest

import lensdist as ld
import lensdist.image._task as task
import lensdist.image.batch as batch
from lensdist.formats import Format, FormatError, colmap, metashape, opencv, table
from lensdist.formats import _fields as fields
from lensdist.formats._base import Project, ProjectFiles, distinct_cameras

PACKAGE = Path(ld.__file__).parent
#: The registry module (``ld.formats``, the function listing formats, shadows its name).
formats = importlib.import_module("lensdist.formats")
W, H = 32, 24
LEFT = ld.Camera((W, H), 30.0, 30.0, 15.5, 11.5, model=ld.Brown(k=[-0.2]), name="left")
RIGHT = ld.Camera((W, H), 31.0, 31.0, 15.0, 11.0, model=ld.Brown(k=[0.1]), name="right")

# --- a test-only project format: "TOY PROJECT", then IMAGE CAMERA per line, the cameras
# --- from opencv-yaml files beside it named CAMERA.yml --------------------------------

HEAD = "TOY PROJECT"
PROJECT_NAME = "shots.toy"


def _lines(text: str) -> list[tuple[str, str]]:
    pairs = [line.split() for line in text.splitlines()[1:] if line.strip()]
    return [(image, camera) for image, camera in pairs]


def _read(text: str, path: Path) -> dict[str, ld.Camera]:
    return {cam: ld.read(path.parent / f"{cam}.yml") for _, cam in _lines(text)}


def _image_cameras(path: Path) -> Project | None:
    if path.is_dir():
        path = path / PROJECT_NAME
        if not path.is_file():
            raise FormatError(path.parent, f"no {PROJECT_NAME} in this folder")
    cams = _read(path.read_text(), path)
    images = {image: cams[cam] for image, cam in _lines(path.read_text())}
    return Project(
        tool="toy", path=path, images=images, cameras=distinct_cameras(images), files=(path,)
    )


CALLS: list[tuple[str, dict[str, ld.Camera], bool]] = []


def _write_project(
    project: Project, camera_format: str, new_cameras: dict[str, ld.Camera], undistort: bool
) -> ProjectFiles:
    CALLS.append((camera_format, dict(new_cameras), undistort))
    listing = "".join(f"{n} {c.name}\n" for n, c in sorted(project.images.items()))
    return ProjectFiles(
        files=((PROJECT_NAME, (HEAD + "\n" + listing).encode()),),
        copies=((project.path.parent / "extra.dat", "extra.dat"),),
        notes=("toy: the project written beside the outputs",),
    )


TOY = Format(
    name="toy-project",
    tool="a test-only project format",
    extensions=(".toy",),
    detect=lambda head, path: head.startswith(HEAD),
    read=_read,
    multi=True,
    image_cameras=_image_cameras,
    folders=True,
    write_project=_write_project,
)


@pytest.fixture
def toy_registered(monkeypatch):
    """The registry with the toy format as its last entry, as one more line of MODULES."""
    monkeypatch.setattr(formats, "_TABLE", {**table(), TOY.name: TOY})
    CALLS.clear()
    yield
    CALLS.clear()


def _toy_project(folder: Path) -> Path:
    folder.mkdir(parents=True)
    ld.write(LEFT, folder / "left.yml")
    ld.write(RIGHT, folder / "right.yml")
    (folder / PROJECT_NAME).write_text(f"{HEAD}\na.png left\nb.png right\n")
    (folder / "extra.dat").write_bytes(b"\x00points\xff")
    return folder / PROJECT_NAME


def _images(folder: Path) -> list[Path]:
    folder.mkdir(parents=True)
    rng = np.random.default_rng(7)
    out = []
    for name in ("a.png", "b.png"):
        ld.write_image(folder / name, rng.integers(0, 255, (H, W, 3), dtype=np.uint8))
        out.append(folder / name)
    return out


@pytest.mark.parametrize("given", ["file", "folder"])
def test_a_registered_project_format_drives_a_batch(toy_registered, tmp_path, given):
    project = _toy_project(tmp_path / "project")
    images = _images(tmp_path / "in")
    where = project if given == "file" else project.parent
    r = ld.undistort_images(images, where, tmp_path / "out")
    assert r.ok and len(r.written) == 2
    # Each image through its own camera, as the project says.
    for p, cam in zip(images, (LEFT, RIGHT), strict=True):
        src, _ = ld.read_image(p)
        got, _ = ld.read_image(tmp_path / "out" / p.name)
        assert np.array_equal(got, ld.undistort_image(src, cam))
    # The hook was asked once, with the outputs' camera format (the toy one is read-only:
    # opencv-yaml) and each project camera's pinhole.
    [(camera_format, news, undistort)] = CALLS
    assert camera_format == "opencv-yaml" and undistort
    assert news == {"left": LEFT.pinhole(), "right": RIGHT.pinhole()}
    # Its files beside the output cameras, its copy byte for byte, its note.
    out = tmp_path / "out"
    assert sorted(Path(p).name for p in r.cameras) == [
        "extra.dat",
        "left.yml",
        "right.yml",
        PROJECT_NAME,
    ]
    assert (out / PROJECT_NAME).read_text() == f"{HEAD}\na.png left\nb.png right\n"
    assert (out / "extra.dat").read_bytes() == b"\x00points\xff"
    assert r.notes == ("toy: the project written beside the outputs",)
    # A rerun with another project file there is refused, as a camera file would be.
    (out / PROJECT_NAME).write_text("something else\n")
    with pytest.raises(ValueError, match=f"{PROJECT_NAME} exists and describes other"):
        ld.undistort_images(images, where, out)


def test_a_folder_no_format_reads_names_the_first_hooks_reason(toy_registered, tmp_path):
    (tmp_path / "empty").mkdir()
    images = _images(tmp_path / "in")
    # COLMAP's hook is asked first (the registry's order) and says why the folder is none.
    with pytest.raises(FormatError, match=r"no cameras\.txt or cameras\.bin in this folder"):
        ld.undistort_images(images, tmp_path / "empty", tmp_path / "out")


def test_a_hook_that_sees_no_project_leaves_a_camera_file(toy_registered, tmp_path):
    # COLMAP's cameras.txt with no images.txt beside it is one camera, not a project.
    ld.write({"1": LEFT}, tmp_path / "cameras.txt")
    hook = formats.get("colmap").image_cameras
    assert hook is not None and hook(tmp_path / "cameras.txt") is None
    images = _images(tmp_path / "in")
    r = ld.undistort_images(images, tmp_path / "cameras.txt", tmp_path / "out")
    assert r.ok and [Path(p).name for p in r.cameras] == ["cameras.txt"]


# --- what lensdist.image may know -----------------------------------------------------


def _strings(path: Path) -> set[str]:
    tree = ast.parse(path.read_text(encoding="utf-8"))
    doc_nodes = {
        id(n.body[0].value)
        for n in ast.walk(tree)
        if isinstance(n, ast.Module | ast.ClassDef | ast.FunctionDef)
        and n.body
        and isinstance(n.body[0], ast.Expr)
        and isinstance(n.body[0].value, ast.Constant)
    }
    return {
        n.value
        for n in ast.walk(tree)
        if isinstance(n, ast.Constant) and isinstance(n.value, str) and id(n) not in doc_nodes
    }


def test_the_image_package_names_no_project_format():
    projects = {f.name for f in table().values() if f.image_cameras or f.write_project}
    assert {"colmap", "colmap-bin", "metashape-project", "pix4d-txt"} <= projects
    for path in sorted((PACKAGE / "image").glob("*.py")):
        named = {s for s in _strings(path) if s in projects}
        assert not named, f"{path.name} names the formats {sorted(named)}: use their hooks"


def _imports(path: Path) -> tuple[set[str], list[str]]:
    """The modules ``path`` imports (relative ones as ".name") and those it imports inside
    a function."""
    tree = ast.parse(path.read_text(encoding="utf-8"))
    top: set[str] = set()
    inner: list[str] = []
    for node in ast.walk(tree):
        if isinstance(node, ast.ImportFrom):
            name = "." * node.level + (node.module or "")
            top.add(name)
    for fn in ast.walk(tree):
        if isinstance(fn, ast.FunctionDef):
            for node in ast.walk(fn):
                if isinstance(node, ast.ImportFrom):
                    inner.append("." * node.level + (node.module or ""))
    return top, inner


def test_batch_and_cluster_share_the_task_module_and_do_not_import_each_other():
    batch_imports, batch_inner = _imports(PACKAGE / "image" / "batch.py")
    cluster_imports, cluster_inner = _imports(PACKAGE / "image" / "cluster.py")
    assert ".batch" not in cluster_imports and "._task" in cluster_imports
    assert "._task" in batch_imports
    # Nothing of lensdist imported inside a function to hold a cycle apart.
    assert [m for m in batch_inner + cluster_inner if m.startswith(".")] == []


def test_the_task_types_are_the_batch_modules_names_still():
    assert batch.ImageTask is task.ImageTask and batch.process_image is task.process_image
    assert task.process_image.__module__ == "lensdist.image._task"


# --- one place for numbers ------------------------------------------------------------


def test_old_number_names_are_the_fields_functions():
    assert opencv.number is fields.value_number and opencv.integer is fields.value_integer
    assert opencv.numbers is fields.value_numbers and opencv.fmt is fields.shortest
    assert metashape.number is fields.text_number
    assert metashape.integer is fields.text_positive_integer and metashape.fmt is fields.shortest
    assert colmap._number is fields.token_number and colmap._count is fields.token_count


#: (parser, its arguments, the whole message): file, line where known, field, reason.
FIELD_ERRORS = [
    ("value_number", ("0x10", "f.yml", "fx", 4), "f.yml:4: fx: expected a number, got '0x10'"),
    ("value_number", (True, "f.yml", "fx", 4), "f.yml:4: fx: expected a number, got True"),
    ("value_number", (1e400, "f.yml", "fx"), "f.yml: fx: expected a finite number, got inf"),
    ("value_integer", ("2.5", "f.yml", "w", 2), "f.yml:2: w: expected an integer, got '2.5'"),
    (
        "value_numbers",
        ("1 2", "f.yml", "D", 9),
        "f.yml:9: D: expected a list of numbers, got '1 2'",
    ),
    ("text_number", ("  ", "c.xml", "k1", 7), "c.xml:7: k1: missing value"),
    ("text_number", (" 1,5 ", "c.xml", "k1", 7), "c.xml:7: k1: not a number: '1,5'"),
    ("text_number", ("nan", "c.xml", "k1", 7), "c.xml:7: k1: not a finite number: 'nan'"),
    (
        "text_positive_integer",
        ("0", "c.xml", "width", 3),
        "c.xml:3: width: expected a positive whole number, got 0.0",
    ),
    (
        "text_numbers",
        ("1 2", 3, "p.txt", "K row 1", 5),
        "p.txt:5: K row 1: expected 3 numbers, got 2: '1 2'",
    ),
    ("token_number", ("1_0", "c.txt", "fx", 3), "c.txt:3: fx: expected a number, got '1_0'"),
    ("token_number", ("1e999", "c.txt", "fx", 3), "c.txt:3: fx: '1e999' is not a finite number"),
    ("token_count", ("-1", "c.txt", "W", 3), "c.txt:3: W: expected a whole number, got '-1'"),
]


@pytest.mark.parametrize("parser, args, message", FIELD_ERRORS)
def test_field_errors_name_the_file_the_line_and_the_field(parser, args, message):
    with pytest.raises(FormatError) as e:
        getattr(fields, parser)(*args)
    assert str(e.value) == message


def test_field_values_parse_as_their_tools_write_them():
    assert fields.value_number(" 1e3 ", "f", "x") == 1000.0
    assert (
        fields.value_integer("-7", "f", "x") == -7 and fields.value_integer(640.0, "f", "x") == 640
    )
    assert fields.value_numbers([1, "2.5"], "f", "x") == [1.0, 2.5]
    assert fields.text_number(" 4000.0\n", "f", "x") == 4000.0
    assert fields.text_positive_integer("4000.0", "f", "x") == 4000
    assert fields.text_numbers(" 1 2.5  -3 ", 3, "f", "x", 1) == [1.0, 2.5, -3.0]
    assert fields.token_number("-.5e-3", "f", "x", 1) == -0.0005
    assert fields.token_count("0042", "f", "x", 1) == 42
    # The shortest text that reads back to the same double.
    x = 0.1 + 0.2
    assert fields.shortest(x) == "0.30000000000000004" and float(fields.shortest(x)) == x


def test_a_value_that_carries_its_line_names_it():
    # OpenCV's readers keep YAML scalars as text with their line: that line wins.
    text = "%YAML:1.0\n---\ncam:\n  image_width: 640\n  image_height: 480.5\n"
    path = Path("never-read.yml")
    tree = opencv.load_yaml(text, path)
    with pytest.raises(FormatError, match=r"never-read.yml:5: image_height: expected an integer"):
        fields.value_integer(tree["cam"]["image_height"], path, "image_height", 1)


def test_colmap_writes_its_model_only_beside_colmap_cameras(tmp_path):
    model = tmp_path / "model"
    model.mkdir()
    ld.write({"1": LEFT}, model / "cameras.txt")
    (model / "images.txt").write_text("1 1 0 0 0 0 0 0 1 a.png\n10.5 12.25 -1\n")
    (model / "points3D.txt").write_text("# no points\n")
    images = _images(tmp_path / "in")[:1]
    mine = ld.undistort_images(images, model, tmp_path / "yaml", camera_format="opencv-yaml")
    assert mine.ok and [Path(p).name for p in mine.cameras] == ["camera.yml"]
    r = ld.undistort_images(images, model, tmp_path / "colmap")
    assert r.ok
    assert [Path(p).name for p in r.cameras] == ["cameras.txt", "images.txt", "points3D.txt"]
    # The 2-D point at its ideal position in the pinhole camera (COLMAP's origin).
    pin = LEFT.pinhole()
    x, y = np.asarray(LEFT.undistort_pixels(np.array([[10.0, 11.75]]), pin))[0] + 0.5
    fields_line = (tmp_path / "colmap" / "images.txt").read_text().splitlines()[1].split()
    assert (float(fields_line[0]), float(fields_line[1])) == (x, y) and fields_line[2] == "-1"
    assert (tmp_path / "colmap" / "points3D.txt").read_text() == "# no points\n"
