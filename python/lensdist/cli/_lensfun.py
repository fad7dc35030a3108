"""What ``lensdist info`` and ``lensdist convert`` share for a Lensfun database: a lens by
its own name (``DB#LENS``) at a focal length, image size and crop factor, and the file's
cameras at another image size (``--image-size``), through ``ld.lensfun_camera``."""

from __future__ import annotations

import argparse
from pathlib import Path

from ..camera import Camera
from ..formats import FormatError
from ..formats._io import read_all_as
from ..formats.lensfun import SEMANTICS
from ..image.lensfun_photos import (
    CLI_NAMES,
    DEFAULT_SEMANTICS,
    lensfun_lens_camera,
    lensfun_resized,
)
from ._common import CliError

FLAGS = ("--focal", "--crop", "--maker", "--lensfun-semantics")


def add_lensfun_args(p: argparse.ArgumentParser) -> None:
    g = p.add_argument_group(
        "Lensfun databases",
        "DB#LENS names a lens by its Lensfun name; the camera is the one Lensfun corrects "
        "an image of --image-size with, taken at --focal on a camera of --crop (defaults: "
        "the lens's calibration sensor, a nominal image with a short side of 2000 px). "
        "--image-size, --crop and --lensfun-semantics also apply to every entry of DB.",
    )
    g.add_argument("--focal", type=float, metavar="MM", help="the focal length (interpolated)")
    g.add_argument("--crop", type=float, metavar="FACTOR", help="the camera's crop factor")
    g.add_argument("--maker", metavar="MAKER", help="the lens maker, where the name is ambiguous")
    g.add_argument(
        "--lensfun-semantics",
        choices=SEMANTICS,
        help=f"which Lensfun's correction (default {DEFAULT_SEMANTICS}: Lensfun 0.3.4, what "
        "darktable and lensfunpy ship; master: Lensfun's development version)",
    )


def lensfun_folder(spec: str) -> bool:
    """Whether ``spec`` is a folder of Lensfun XML files (a database as Lensfun installs
    it, e.g. /usr/share/lensfun/version_1, or lensfunpy's ``db_files``)."""
    p = Path(spec)
    if not p.is_dir():
        return False
    for f in sorted(p.glob("*.xml")):
        with open(f, "rb") as fh:
            if b"<lensdatabase" in fh.read(4096):
                return True
    return False


def refuse_lensfun_args(a: argparse.Namespace, fmt: str) -> None:
    """The Lensfun-only flags given for a file of another format: an error naming them."""
    given = [f for f in FLAGS if getattr(a, f[2:].replace("-", "_")) is not None]
    if given:
        raise CliError(f"{', '.join(given)}: only for a Lensfun database; this file is {fmt}")


def lensfun_cli_cameras(
    db: str, cams: dict[str, Camera], name: str | None, a: argparse.Namespace
) -> dict[str, Camera]:
    """The cameras the command works on: ``DB#NAME``'s entry or lens, or every entry, at
    ``--image-size`` / ``--crop`` / ``--lensfun-semantics`` when given. A database folder
    comes with no entries read (``cams`` empty): it needs a lens name."""
    if not cams and name is None:
        raise CliError(f"{db} is a Lensfun database folder: name a lens, as DB#LENS")
    for flag, v in (("--focal", a.focal), ("--crop", a.crop)):
        if v is not None and not v > 0:
            raise CliError(f"{flag}: expected a positive number, got {v:g}")
    size = None if a.image_size is None else (int(a.image_size[0]), int(a.image_size[1]))
    semantics = a.lensfun_semantics or DEFAULT_SEMANTICS
    try:
        if name is not None and (name not in cams or a.focal is not None or a.maker):
            # A lens by its own Lensfun name (or an entry's at another focal length).
            lens = name
            if name in cams:
                lens = (cams[name].source or {}).get("model", name)
            cam = lensfun_lens_camera(
                db,
                lens,
                focal=a.focal,
                image_size=size,
                crop_factor=a.crop,
                maker=a.maker,
                semantics=semantics,
                names=CLI_NAMES,
            )
            return {cam.name: cam}
        if name is None and (a.focal is not None or a.maker):
            raise CliError("--focal and --maker pick one lens: give DB#LENS")
        if name is not None:
            cams = {name: cams[name]}
        if size is None and a.crop is None and a.lensfun_semantics is None:
            return cams  # as read: each entry on its nominal image
        return {n: lensfun_resized(db, c, size, a.crop, semantics) for n, c in cams.items()}
    except (FormatError, ValueError) as e:
        raise CliError(str(e)) from None  # main names the flags (cli_words)


def selected_cameras(
    spec: str, cams: dict[str, Camera], name: str | None, a: argparse.Namespace, fmt: str
) -> dict[str, Camera]:
    """The cameras ``info`` and ``convert`` work on: a Lensfun file's through
    :func:`lensfun_cli_cameras` (``--image-size``, ``--focal``, ``DB#LENS``), any other
    file's as read, or its one ``FILE#NAME`` (the Lensfun flags are then refused)."""
    if fmt == "lensfun":
        return lensfun_cli_cameras(spec, cams, name, a)
    refuse_lensfun_args(a, fmt)
    if name is None:
        return cams
    if name not in cams:
        raise CliError(f"{spec}: no camera named {name!r}; the file has {list(cams)}")
    return {name: cams[name]}


def read_cli_cameras(
    given: str, format: str | None, a: argparse.Namespace
) -> tuple[str, str, dict[str, Camera]]:
    """The file, format and cameras ``info`` and ``convert`` work on, for ``FILE[#NAME]``
    ``given`` (``format``: the one the command line names, if any): a Lensfun database
    folder's ``DB#LENS``, a COLMAP model folder's cameras file (``sparse/0``, as
    undistort-images takes it), else the file as read; then :func:`selected_cameras`."""
    spec, name = given, None
    if "#" in spec and not Path(spec).exists():
        spec, name = spec.rsplit("#", 1)
    cams: dict[str, Camera]
    if format in (None, "lensfun") and lensfun_folder(spec):
        fmt, cams = "lensfun", {}  # a Lensfun database folder: DB#LENS
    else:
        if Path(spec).is_dir():
            from ..formats.colmap import colmap_cameras_file

            cams_path, fmt_colmap = colmap_cameras_file(spec)
            spec, format = str(cams_path), format or fmt_colmap
        source, cams = read_all_as(spec, format, image_size=a.image_size)
        fmt = source.name
    # Lensfun: --image-size (and DB#LENS --focal) through ld.lensfun_camera, not the
    # nominal image.
    return spec, fmt, selected_cameras(spec, cams, name, a, fmt)


__all__ = [
    "add_lensfun_args",
    "lensfun_cli_cameras",
    "lensfun_folder",
    "read_cli_cameras",
    "refuse_lensfun_args",
    "selected_cameras",
]
