"""Camera files of other tools: one module per tool, each exporting ``FORMATS`` (its
:class:`Format` entries), gathered in the one table below that ``ld.formats()``, format
detection, ``ld.read``/``ld.write`` and the CLI read. docs/formats.md describes every
format with its conventions and their sources.

A format is one module plus one line of ``MODULES`` (docs/formats.md, "Adding a format").
A project format adds the hooks ``Format.image_cameras`` (which camera each image has:
a :class:`Project`) and ``Format.write_project`` (the tool's files beside a batch's
outputs: :class:`ProjectFiles`), described in ``_base``; the image batches ask only these.
Numbers and fields are parsed in ``_fields``."""

from __future__ import annotations

from importlib import import_module

from ._base import Format, FormatError, NotRepresentable, Project, ProjectFiles

#: The tools' modules, in the order ``ld.formats()`` lists them and detection tries them.
MODULES = (
    "opencv",
    "ros",
    "kalibr",
    "colmap",
    "metashape",
    "photomodeler",
    "pix4d",
    "lensfun",
    "opensfm",
    "mrcal",
    "orbslam",
    "camodocal",
)

_TABLE: dict[str, Format] | None = None


def table() -> dict[str, Format]:
    """Every registered format by name."""
    global _TABLE
    if _TABLE is None:
        out: dict[str, Format] = {}
        for mod in MODULES:
            for f in import_module(f"{__name__}.{mod}").FORMATS:
                if f.name in out:
                    raise RuntimeError(f"format {f.name!r} registered twice")
                out[f.name] = f
        _TABLE = out
    return _TABLE


def get(name: str) -> Format:
    t = table()
    if name not in t:
        raise ValueError(f"unknown format {name!r}; the formats are {sorted(t)}")
    return t[name]


__all__ = [
    "MODULES",
    "Format",
    "FormatError",
    "NotRepresentable",
    "Project",
    "ProjectFiles",
    "get",
    "table",
]
