"""What every format module provides (a :class:`Format` per file kind) and the errors
they raise."""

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

    @property
    def readable(self) -> bool:
        return self.read is not None

    @property
    def writable(self) -> bool:
        return self.write is not None
