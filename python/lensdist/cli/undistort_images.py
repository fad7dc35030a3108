"""``lensdist undistort-images`` and ``distort-images``: image files through a camera or a
project's cameras into an output folder, resumable, on threads or a Dask cluster."""

from __future__ import annotations

import argparse
import math
import sys
from typing import Any

from ..formats.lensfun import SEMANTICS
from ..image.batch import FITS, BatchResult, distort_images, undistort_images
from ..image.lensfun_photos import CLI_NAMES, DEFAULT_SEMANTICS, LensfunPhotos
from ..image.remap import BORDERS, INTERPOLATIONS
from ._common import MAX_THREADS, CliError, cli_words, say, threads_arg

COMMANDS = ("undistort-images", "distort-images")
#: Exit status when the batch ran but some images failed (each listed on stderr), as 3
#: means "done, with results missing" for --strict points and refused conversions.
EXIT_FAILED_IMAGES = 3
MAX_JOBS = 1024


def _jobs_arg(text: str) -> int:
    try:
        n = int(text)
    except ValueError:
        n = 0
    if not 1 <= n <= MAX_JOBS:
        raise argparse.ArgumentTypeError(
            f"expected a whole number of images at once from 1 to {MAX_JOBS}, got {text!r}"
        )
    return n


def _positive(what: str) -> Any:
    def parse(text: str) -> float:
        try:
            v = float(text)
        except ValueError:
            v = math.nan
        if not (math.isfinite(v) and v > 0):
            raise argparse.ArgumentTypeError(f"expected a positive {what}, got {text!r}")
        return v

    return parse


def _add_lensfun_args(p: argparse.ArgumentParser) -> None:
    g = p.add_argument_group(
        "Lensfun per photo",
        "each image's camera from its EXIF (Make, Model, LensMake, LensModel, FocalLength, "
        "FocalLengthIn35mmFilm) and a Lensfun database, as darktable's lens correction "
        "finds it; every image says which lens it used, and one without a lens fails alone "
        "with the reason",
    )
    g.add_argument(
        "--lensfun",
        metavar="DB",
        help="a Lensfun database: an XML file or a folder of them (a Lensfun install has it "
        "in /usr/share/lensfun/version_1, updates in /var/lib/lensfun-updates/version_1); "
        "then every positional argument is an image",
    )
    g.add_argument("--lens", metavar="NAME", help="the lens model, instead of EXIF LensModel")
    g.add_argument(
        "--focal",
        type=_positive("focal length in mm"),
        metavar="MM",
        help="the focal length in mm, instead of EXIF FocalLength",
    )
    g.add_argument(
        "--crop",
        type=_positive("crop factor"),
        metavar="FACTOR",
        help="the camera's crop factor, instead of the Lensfun camera of EXIF Make/Model "
        "(else FocalLengthIn35mmFilm / FocalLength)",
    )
    g.add_argument(
        "--lensfun-semantics",
        choices=SEMANTICS,
        default=DEFAULT_SEMANTICS,
        help=f"which Lensfun's correction to apply (default {DEFAULT_SEMANTICS}: Lensfun "
        "0.3.4, what darktable, RawTherapee and lensfunpy ship on most systems; master: "
        "Lensfun's development version)",
    )


def _camera_source(a: argparse.Namespace) -> tuple[Any, list[str]]:
    """The camera (or per-image source) and the images of the command line."""
    positional = ([a.camera] if a.camera is not None else []) + list(a.images)
    if a.lensfun is None:
        given = [
            flag
            for flag, v in (("--lens", a.lens), ("--focal", a.focal), ("--crop", a.crop))
            if v is not None
        ]
        if a.lensfun_semantics != DEFAULT_SEMANTICS:
            given.append("--lensfun-semantics")
        if given:
            raise CliError(f"{', '.join(given)}: only with --lensfun DB (the photos' lenses)")
        if len(positional) < 2:
            raise CliError(
                "give CAMERA_OR_PROJECT and at least one IMAGE (or --lensfun DB and the images)"
            )
        return a.camera, positional[1:]
    if a.command != "undistort-images":
        # Its inputs are undistorted images, and the camera written beside its outputs is
        # the Lensfun one itself, which no default camera format holds at its image size.
        raise CliError("--lensfun is for undistort-images: photos as the camera took them")
    if not positional:
        raise CliError("--lensfun: give at least one IMAGE")
    source = LensfunPhotos(
        a.lensfun,
        lens=a.lens,
        focal=a.focal,
        crop_factor=a.crop,
        semantics=a.lensfun_semantics,
        names=CLI_NAMES,
    )
    return source, positional


def _add_args(p: argparse.ArgumentParser, undistort: bool) -> None:
    p.add_argument(
        "camera",
        nargs="?",
        metavar="CAMERA_OR_PROJECT",
        help="a camera file of any readable format (FILE#NAME for one of several), or a "
        "project mapping images to cameras: Metashape cameras.xml (labels = file names or "
        "stems), a COLMAP model folder (text or binary: the output model has the input's "
        "form) or its cameras.txt/.bin beside images.txt/.bin (an IMAGE folder is then "
        "COLMAP's image folder: the model's images under it, subfolders included, each "
        "written under its name in the model), Pix4D's "
        "calibrated_camera_parameters.txt; left out with --lensfun",
    )
    p.add_argument(
        "images",
        nargs="*",
        metavar="IMAGE",
        help="JPEG, PNG or TIFF files, or folders (all such files in them, sorted)",
    )
    _add_lensfun_args(p)
    p.add_argument(
        "-o",
        "--output",
        required=True,
        metavar="OUTDIR",
        help="output folder (created if missing); each image keeps its name and format",
    )
    what = "of the undistorted images" if undistort else "the undistorted input images have"
    p.add_argument(
        "--fit",
        choices=FITS,
        default="same",
        help=f"the pinhole camera {what}: same (the camera's K), crop (only valid pixels: "
        "every tap of --interpolation lies inside the frame, so no pixel mixes in the "
        "border; a bicubic crop is a little tighter than a bilinear one, so distort-images "
        "needs the --interpolation the images were undistorted with), full (every source "
        "pixel); default same",
    )
    p.add_argument("--interpolation", choices=INTERPOLATIONS, default="bilinear")
    p.add_argument(
        "--border",
        choices=BORDERS,
        default="constant",
        help="outside the source image: --fill (constant), the edge pixel, or a reflection",
    )
    p.add_argument("--fill", type=float, default=0.0, help="the constant border value (0)")
    p.add_argument(
        "--jobs",
        type=_jobs_arg,
        metavar="N",
        help="images at once (default: min(4, cores))",
    )
    p.add_argument(
        "--threads",
        type=threads_arg,
        metavar="N",
        help=f"resampling threads per image, 1 to {MAX_THREADS} (default: cores / jobs; "
        "1 on a cluster)",
    )
    p.add_argument(
        "--overwrite",
        action="store_true",
        help="write over existing outputs (default: skip them, so a rerun resumes)",
    )
    p.add_argument(
        "--camera-format",
        metavar="FMT",
        help="format of the output camera file written beside the images (default: the "
        "input's when it can be written, else opencv-yaml; see `lensdist formats`)",
    )
    p.add_argument(
        "--scheduler",
        metavar="ADDRESS",
        help="run one task per image on the Dask scheduler at ADDRESS (tcp://host:8786); "
        "the workers must see the same paths; needs pip install 'lensdist[dask]'",
    )
    p.add_argument(
        "--no-progress", action="store_true", help="no progress bar (shown on a terminal)"
    )
    p.add_argument(
        "--quiet",
        action="store_true",
        help="no progress bar and no summary line; failures are still listed",
    )


def add_parser(sub: Any) -> None:
    u = sub.add_parser(
        "undistort-images",
        help="undistort image files through a camera or a project's cameras",
        description="Undistort JPEG, PNG and TIFF files into OUTDIR (names, formats and "
        "metadata kept) and write the pinhole camera of the results beside them; with "
        "--lensfun DB, each photo's camera comes from its EXIF and Lensfun's database, as "
        "darktable finds it. Existing "
        "outputs are skipped, so a rerun resumes; an image that fails is listed and the "
        f"rest go on (exit {EXIT_FAILED_IMAGES}).",
    )
    _add_args(u, True)
    d = sub.add_parser(
        "distort-images",
        help="distort undistorted image files back into a camera's (or project's) frames",
        description="The inverse of undistort-images: IMAGE files are undistorted images "
        "of the pinhole camera --fit picks; each is written as the camera's distorted "
        "image, and the camera itself beside them.",
    )
    _add_args(d, False)


def _report(command: str, r: BatchResult, quiet: bool) -> None:
    for _path, why in r.failed:
        say(f"lensdist {command}: failed: {cli_words(command, why)}")
    for note in r.notes:
        say(f"lensdist {command}: note: {cli_words(command, note)}")
    if not quiet:
        cams = f"; cameras: {', '.join(r.cameras)}" if r.cameras else ""
        say(f"lensdist {command}: {r.summary()}{cams}")


def run(a: argparse.Namespace) -> int:
    undistort = a.command == "undistort-images"
    progress = not (a.no_progress or a.quiet) and sys.stderr is not None and sys.stderr.isatty()
    camera, images = _camera_source(a)  # a bad database stops here, before any work
    client = None
    if a.scheduler:
        from ..image.cluster import connect

        client = connect(a.scheduler)
    try:
        fn = undistort_images if undistort else distort_images
        try:
            r = fn(
                images,
                camera,
                a.output,
                new_camera=a.fit,
                interpolation=a.interpolation,
                border=a.border,
                fill=a.fill,
                jobs=a.jobs,
                overwrite=a.overwrite,
                camera_format=a.camera_format,
                client=client,
                progress=progress,
                threads_per_job=a.threads,
            )
        except TypeError as e:
            raise CliError(str(e)) from None
    finally:
        if client is not None:
            client.close()
    _report(a.command, r, a.quiet)
    return EXIT_FAILED_IMAGES if r.failed else 0
