"""What every format module provides (a :class:`Format` per file kind), the errors they
raise, and the records of the per-format project hooks (:class:`Project`,
:class:`ProjectFiles`).

A format is one :class:`Format` entry in its tool's module (``FORMATS``) and one line in
the registry's ``MODULES`` (``lensdist/formats/__init__.py``): ``detect``, ``read`` and
``write`` make a camera file; two optional hooks make a *project*, a file that also says
which camera each image has, usable by the image batches (``ld.undistort_images``):

* ``image_cameras(path)`` → a :class:`Project` (each image's camera, every camera of the
  project, the files it was read from, and how image names map to files), or ``None``
  where this file is a plain camera file (COLMAP's ``cameras.txt`` with no ``images.txt``
  beside it). With ``folders``, ``path`` may be a project folder (COLMAP's model folder).
* ``write_project(project, camera_format, new_cameras, undistort)`` → the tool's project
  files for the batch's outputs beside their camera file (:class:`ProjectFiles`: COLMAP's
  ``images.txt`` with its 2-D points moved, its ``points3D`` copied), or ``None`` where
  the outputs' cameras go in another tool's format.

``lensdist.image`` asks these hooks and names no format; the tool's knowledge stays in its
module.
"""

from __future__ import annotations

import re
from collections.abc import Callable, Mapping
from dataclasses import dataclass
from pathlib import Path

from ..camera import Camera

#: (text, path) → cameras by name. ``path`` lets a reader find sibling files (COLMAP's
#: images.txt) and name the file in its errors.
Reader = Callable[[str, Path], dict[str, Camera]]
#: cameras by name → the file's text. Raises :class:`NotRepresentable` for a camera the
#: format cannot hold exactly (``represent`` makes one it can).
Writer = Callable[[Mapping[str, Camera]], str]
#: (the first 64 kB of the file, path) → whether this format reads it.
Detector = Callable[[str, Path], bool]
#: a camera → the closest one this format can write: the same camera, an exact
#: re-expression (units, origin, term order) or a fit (``lensdist.formats.represent``).
Representer = Callable[[Camera], Camera]


_ONE_LINE = re.compile(r"\s*\n\s*")


class FormatError(ValueError):
    """A file that cannot be read: the message names the file, the line when known, and
    the field."""

    def __init__(
        self, path: Path | str, message: str, *, field: str | None = None, line: int | None = None
    ) -> None:
        where = str(path) + (f":{line}" if line is not None else "")
        what = f"{field}: " if field else ""
        # One line, whatever a parser put in its message (PyYAML's second line "in
        # <unicode string>, position 16"): every command prints an error as one line.
        super().__init__(_ONE_LINE.sub(" ", f"{where}: {what}{message}").rstrip())
        self.path = str(path)
        self.field = field
        self.line = line


class NotRepresentable(ValueError):
    """A camera this format cannot write exactly; ``ld.convert`` fits one that it can."""


@dataclass(frozen=True)
class Project:
    """A project read by a format's ``image_cameras`` hook: which camera each image has."""

    tool: str
    """The tool, as its formats module is named ("colmap", "metashape", "pix4d")."""
    path: Path
    """The file or folder the project was read from, as given."""
    images: dict[str, Camera]
    """Image name → its camera. A name is the tool's: a label, a file name, or a path
    relative to the image folder (COLMAP's ``left/0001.png``)."""
    cameras: dict[str, Camera]
    """Every camera of the project by name, those no image uses included (COLMAP's
    cameras by id): the batch writes one output camera for each."""
    format: str | None = None
    """The format of the project's cameras where it is not the format of ``path``'s file
    (a folder: "colmap-bin" for a binary COLMAP model); the outputs' camera file takes it
    by default."""
    listing: Path | None = None
    """The file that lists the images (COLMAP's ``images.txt``), for messages; None:
    ``path``."""
    files: tuple[Path, ...] = ()
    """Every file the project was read from (beside ``path``): no output may replace one."""
    image_files: Callable[[Path], dict[str, Path]] | None = None
    """Where image names are paths relative to an image folder (COLMAP's): image folder →
    {name: its file}. A folder given with such a project stands for those files, and each
    output keeps its name. None: names are matched to files by their tails or stems."""


@dataclass(frozen=True)
class ProjectFiles:
    """What a format's ``write_project`` hook adds beside a batch's output cameras. Names
    are relative to the output folder."""

    files: tuple[tuple[str, bytes], ...] = ()
    """(name, content): written with the output cameras, once an image is, and refused
    as they are where a file of that name holds something else."""
    copies: tuple[tuple[Path, str], ...] = ()
    """(a project file, its name in the output): copied unchanged with the cameras where
    the project file exists (COLMAP's points3D: its 3-D points are as they were)."""
    notes: tuple[str, ...] = ()
    """Lines for the batch's ``notes`` (COLMAP: 2-D points that have no ideal position)."""


def distinct_cameras(images: Mapping[str, Camera]) -> dict[str, Camera]:
    """The cameras of ``images`` by name, each name once (the first image's camera of that
    name): a project's cameras where its file names no others."""
    out: dict[str, Camera] = {}
    for cam in images.values():
        out.setdefault(cam.name or "camera", cam)
    return out


#: path → the project it holds, or None where the file is a plain camera file.
ImageCameras = Callable[[Path], Project | None]
#: (project, the outputs' camera format, the output camera of each of ``project.cameras``,
#: whether the batch undistorts) → the project's files for the outputs, or None where the
#: outputs' camera format is not this tool's.
WriteProject = Callable[[Project, str, Mapping[str, Camera], bool], ProjectFiles | None]


@dataclass(frozen=True)
class Format:
    """One kind of file of one tool."""

    name: str
    """The format's name in ``ld.formats()``, ``--to`` and ``format=`` (e.g. "opencv-yaml")."""
    tool: str
    """The tool and file, in words (e.g. "OpenCV FileStorage YAML")."""
    extensions: tuple[str, ...]
    """File name endings, lower case with the dot (".yml", "cameras.txt")."""
    detect: Detector
    read: Reader | None
    write: Writer | None = None
    represent: Representer | None = None
    multi: bool = True
    """Whether one file holds several cameras."""
    summary: str = ""
    """The conventions in one line (units, origin, direction), for ``ld.formats()``."""
    sized_read: Callable[[str, Path, tuple[int, int]], dict[str, Camera]] | None = None
    """A reader given the image size (W, H) in pixels, for files that do not state it
    (PhotoModeler's report): ``ld.read(..., image_size=)`` and the CLI's ``--image-size``
    use it; without a size, ``read`` runs and says what is missing."""
    binary: bool = False
    """A binary file: its reader gets the bytes as latin-1 text (one character per byte)
    and its writer returns them that way (COLMAP's cameras.bin)."""
    image_cameras: ImageCameras | None = None
    """The project hook: which camera each image of the file (a project) has
    (:class:`Project`); None where the format's files are camera files only."""
    folders: bool = False
    """Whether ``image_cameras`` also takes a project folder (COLMAP's model folder)."""
    write_project: WriteProject | None = None
    """The project files of a batch's outputs (:class:`ProjectFiles`), for a project read
    by ``image_cameras``; None where the outputs get their camera file alone."""

    @property
    def readable(self) -> bool:
        return self.read is not None

    @property
    def writable(self) -> bool:
        return self.write is not None


#: docs/formats.md's "Adding a format" (rendered by ``lensdist.formats.docs``).
ADDING_DOC = """## Adding a format

A format is one file plus one registry line. The file is `lensdist/formats/TOOL.py`: its
docstring documents the tool's conventions and their sources (this page is generated from
it), and it exports `FORMATS`, a tuple of `Format` entries (`lensdist/formats/_base.py`),
each with its `name`, `tool`, `extensions`, `detect(head, path)`, `read(text, path)` and,
where the tool's file can be written, `write(cameras)` with `represent(camera)` for the
cameras it cannot hold exactly. The line is the module's name in `MODULES`
(`lensdist/formats/__init__.py`), whose order is that of `ld.formats()` and of detection.
Numbers are parsed with `lensdist/formats/_fields.py` — `value_number`/`value_integer` for
a value of a parsed YAML or JSON document, `text_number` for a field's text, `token_number`
for a token of a line, `shortest` to write a float that reads back exactly — so that every
error names the file, the line and the field as the others do.

A *project* format, one whose file also says which camera each image has, adds two hooks
to its entry, and the image batches (`ld.undistort_images`, `lensdist undistort-images`)
take its files with no edit in `lensdist/image`, which names no format:

* `image_cameras(path)` returns a `Project`: each image's camera by the tool's image name,
  every camera of the project (those no image uses included), the files it was read from
  (no output may replace one), and, where image names are paths under an image folder,
  a function from that folder to the files (COLMAP's `left/0001.png`); or `None` where the
  file is a plain camera file (a `cameras.txt` with no `images.txt` beside it).
  `folders=True` lets it take a project folder too (a COLMAP model folder).
* `write_project(project, camera_format, new_cameras, undistort)` returns the tool's files
  for the outputs beside their camera file (`ProjectFiles`: files to write, files to copy
  unchanged, notes; COLMAP's image list with its 2-D points moved and its points3D), or
  `None` where the outputs' cameras go in another tool's format.

COLMAP's entries (`lensdist/formats/colmap.py`, `project_of` and `write_project`),
Metashape's and Pix4D's are the examples; tests/test_format_hooks.py registers a test-only
project format and runs a batch through it.
"""
