"""``lensdist undistort-images`` and ``distort-images``: image files through a camera or a
project's cameras into an output folder, resumable, on threads or a Dask cluster."""

from __future__ import annotations

import argparse
import sys
from typing import Any

from ..image.batch import FITS, BatchResult, distort_images, undistort_images
from ..image.remap import BORDERS, INTERPOLATIONS
from ._common import MAX_THREADS, CliError, say, threads_arg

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


def _add_args(p: argparse.ArgumentParser, undistort: bool) -> None:
    p.add_argument(
        "camera",
        metavar="CAMERA_OR_PROJECT",
        help="a camera file of any readable format (FILE#NAME for one of several), or a "
        "project mapping images to cameras: Metashape cameras.xml (labels = file names or "
        "stems), a COLMAP model folder or its cameras.txt beside images.txt, Pix4D's "
        "calibrated_camera_parameters.txt",
    )
    p.add_argument(
        "images",
        nargs="+",
        metavar="IMAGE",
        help="JPEG, PNG or TIFF files, or folders (all such files in them, sorted)",
    )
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
        help=f"the pinhole camera {what}: same (the camera's K), crop (only valid pixels), "
        "full (every source pixel); default same",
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
        "metadata kept) and write the pinhole camera of the results beside them. Existing "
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
        say(f"lensdist {command}: failed: {why}")
    for note in r.notes:
        say(f"lensdist {command}: note: {note}")
    if not quiet:
        cams = f"; cameras: {', '.join(r.cameras)}" if r.cameras else ""
        say(f"lensdist {command}: {r.summary()}{cams}")


def run(a: argparse.Namespace) -> int:
    undistort = a.command == "undistort-images"
    progress = not (a.no_progress or a.quiet) and sys.stderr is not None and sys.stderr.isatty()
    client = None
    if a.scheduler:
        from ..image.cluster import connect

        client = connect(a.scheduler)
    try:
        fn = undistort_images if undistort else distort_images
        try:
            r = fn(
                a.images,
                a.camera,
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
