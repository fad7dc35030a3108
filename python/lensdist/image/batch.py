"""Batches of image files: ``ld.undistort_images`` and ``ld.distort_images``.

Each image is one task — read, resample through its camera (``ld.undistort_image`` /
``ld.distort_image``), write atomically into the output folder under its own name — done
by :func:`~lensdist.image._task.process_image`, a top-level function of its own module so
that a Dask cluster can run it as well as a thread pool (``client=``;
``lensdist.image.cluster``, which imports the task module, not this one). A task never raises: a bad
image is a failed outcome with a one-line reason, and the batch goes on. An existing
output is skipped unless ``overwrite``: outputs appear whole or not at all, so a batch
that was interrupted, rerun, resumes where it stopped.

The cameras come from an ``ld.Camera``, a camera file, or a project that maps images to
cameras (Metashape's ``cameras.xml``, a COLMAP model folder or its ``cameras.txt`` with
``images.txt`` beside it, Pix4D's ``calibrated_camera_parameters.txt``). What differs per
tool stays in its formats module, behind the registry's two project hooks
(``lensdist.formats._base``): ``Format.image_cameras`` reads which camera each image has
(and, where image names are paths under an image folder, as COLMAP's ``left/0001.png``,
which file each name is: a folder then stands for the project's images under it and
each output keeps that name), and ``Format.write_project`` the tool's project files for
the outputs (COLMAP's image list with its 2-D points moved). This module names no format.
The camera of the output images is written beside them once an image is (docs/images.md,
"Image files and batches").
"""

from __future__ import annotations

import contextlib
import math
import os
import re
import shutil
import sys
import time
from collections.abc import Callable, Iterable, Sequence
from concurrent.futures import FIRST_COMPLETED, Future, ThreadPoolExecutor, wait
from dataclasses import dataclass, field
from pathlib import Path, PurePath
from typing import Any

from .._atomic import atomic_write, refuse_same_file
from ..camera import Camera
from ..formats import Format, FormatError, get, table
from ..formats._base import Project, WriteProject, distinct_cameras
from ..formats._io import dumps, read, read_all_as
from ._task import ImageOutcome, ImageTask, one_line, process_image
from .cluster import run_on_client
from .files import IMAGE_EXTENSIONS, ImageFileError
from .remap import BORDERS, INTERPOLATIONS, resolve_new_camera

#: Images in flight at once by default, at most: each holds its input and its output
#: (a 24 MP RGB JPEG peaks at 170 MB: docs/images.md, "Memory"), and past four the
#: decoders, the encoders and the kernel's own threads, which all release the GIL,
#: already keep the cores busy.
MAX_DEFAULT_JOBS = 4
FITS = ("same", "crop", "full")
#: The output camera's format where the input's cannot be written (or there is none): a
#: choice of the batch, not a format's project knowledge (OpenCV's YAML, the most read).
DEFAULT_CAMERA_FORMAT = "opencv-yaml"


# --- the result -----------------------------------------------------------------------


@dataclass(frozen=True)
class BatchResult:
    """A batch's outcome: the output files ``written`` and ``skipped`` (they existed),
    the inputs that ``failed`` with a one-line reason each, the camera files written
    beside the outputs, the wall time, and ``notes`` (e.g. points of a COLMAP model that
    have no ideal position)."""

    written: tuple[str, ...]
    skipped: tuple[str, ...]
    failed: tuple[tuple[str, str], ...]
    cameras: tuple[str, ...]
    seconds: float
    notes: tuple[str, ...] = ()

    @property
    def ok(self) -> bool:
        return not self.failed

    @property
    def n_images(self) -> int:
        return len(self.written) + len(self.skipped) + len(self.failed)

    @property
    def images_per_second(self) -> float:
        """Images written per second of the batch's wall time."""
        return len(self.written) / self.seconds if self.seconds > 0 else math.inf

    def summary(self) -> str:
        rate = f" ({self.images_per_second:.3g} images/s)" if self.written else ""
        return (
            f"written {len(self.written)}, skipped {len(self.skipped)}, failed "
            f"{len(self.failed)} of {self.n_images} images in {self.seconds:.2f} s{rate}"
        )


# --- cameras of the images ------------------------------------------------------------


@dataclass(frozen=True)
class _Source:
    """Where the images' cameras come from: one camera for all, or a project's mapping
    from image names to cameras."""

    #: "camera", "per-image", or the tool of a project (``Project.tool``, its formats module).
    kind: str
    camera: Camera | None = None
    by_image: dict[str, Camera] = field(default_factory=dict)
    path: Path | None = None
    format: str | None = None
    #: A per-image source (``ld.LensfunPhotos``): ``image_camera(path)`` gives each
    #: image's camera or raises ``ImageFileError``; its ``notes`` go into the result.
    per_image: Any = None
    #: A project read by its format's ``image_cameras`` hook, and that format's
    #: ``write_project`` hook (None: the outputs get their camera file alone).
    project: Project | None = None
    write_project: WriteProject | None = None

    @property
    def files(self) -> Callable[[Path], dict[str, Path]] | None:
        """Where the project's image names are paths under an image folder (COLMAP's,
        subfolders included): image folder → {name: file}. A folder given with such a
        project stands for those files, and each output keeps its name."""
        return self.project.image_files if self.project is not None else None

    def lookup(self, image: str) -> Camera:
        if self.camera is not None:
            return self.camera
        if self.per_image is not None:
            cam: Camera = self.per_image.image_camera(image)
            self.by_image[image] = cam
            return cam
        return self.by_image[_match(self, image)[0]]

    def output_name(self, image: str) -> str:
        """The output's path relative to the output folder: the project's name of
        ``image`` where names are paths (``files``: COLMAP's ``left/0001.png``), else the
        file's own name."""
        if self.files is not None:
            try:
                name, by_tail = _match(self, image)
            except ImageFileError:
                pass  # lookup says why
            else:
                rel = PurePath(name.replace("\\", "/"))
                # A name that climbs out of the output folder keeps the file's own name.
                if by_tail and not rel.is_absolute() and ".." not in rel.parts:
                    return rel.as_posix()
        return os.path.basename(image)


def _match(src: _Source, image: str) -> tuple[str, bool]:
    """The project's name of ``image`` and whether it is a tail of the image's path: the
    listed name that is the longest tail of its path (COLMAP's "sub dir/a.jpg",
    Metashape's "a.jpg"), else the one whose stem is the file's stem (Metashape labels
    without an ending: "DSC_0001" for DSC_0001.JPG)."""
    parts = PurePath(os.path.abspath(image)).parts
    stem = PurePath(image).stem
    best: list[tuple[int, str]] = []
    for name in src.by_image:
        np_ = PurePath(name.replace("\\", "/")).parts
        if np_ and tuple(parts[-len(np_) :]) == np_:
            best.append((len(np_), name))
    if best:
        top = max(n for n, _ in best)
        names = [name for n, name in best if n == top]
    else:
        names = [
            name
            for name in src.by_image
            if name == stem or PurePath(name.replace("\\", "/")).stem == stem
        ]
    cams = {id(src.by_image[n]): src.by_image[n] for n in names}
    if len(cams) == 1:
        return names[0], bool(best)
    where = f"{src.path}"
    if not names:
        listed = list(src.by_image)
        raise ImageFileError(
            image,
            f"not in the project {where} ({len(listed)} images, e.g. {listed[:3]}): no camera",
        )
    raise ImageFileError(image, f"matches several images of {where} {names[:4]}: ambiguous")


def _project_source(p: Path, f: Format, project: Project) -> _Source:
    return _Source(
        project.tool,
        by_image=project.images,
        path=p,
        format=project.format or f.name,
        project=project,
        write_project=f.write_project,
    )


def _folder_source(p: Path) -> _Source:
    """A project folder (COLMAP's model folder), read by the first format whose hook takes
    folders and finds its project there; none finding one, the first one's reason."""
    errors: list[FormatError] = []
    for f in table().values():
        if f.image_cameras is None or not f.folders:
            continue
        try:
            project = f.image_cameras(p)
        except FormatError as e:
            errors.append(e)
            continue
        if project is not None:
            return _project_source(p, f, project)
    if errors:
        raise errors[0]
    raise FormatError(p, "a folder, and no format reads a project from one")


def _source(camera_or_project: Any) -> _Source:
    if isinstance(camera_or_project, Camera):
        fmt = (camera_or_project.source or {}).get("format")
        return _Source("camera", camera=camera_or_project, format=fmt)
    if callable(getattr(camera_or_project, "image_camera", None)):
        return _Source("per-image", per_image=camera_or_project)
    if not isinstance(camera_or_project, str | os.PathLike):
        raise TypeError(
            "camera_or_project: expected an ld.Camera or the path of a camera or project "
            f"file, got {type(camera_or_project).__name__}"
        )
    spec = os.fspath(camera_or_project)
    p = Path(spec)
    if p.is_dir():
        return _folder_source(p)
    if "#" in spec and not p.exists():
        cam = read(spec)
        return _Source(
            "camera",
            camera=cam,
            path=Path(spec.rsplit("#", 1)[0]),
            format=(cam.source or {}).get("format"),
        )
    f, cams = read_all_as(p)
    project = f.image_cameras(p) if f.image_cameras is not None else None
    if project is not None:
        return _project_source(p, f, project)
    if len(cams) > 1:
        raise FormatError(
            p,
            f"holds {len(cams)} cameras {list(cams)[:10]} and no image list: name one "
            "(FILE#NAME), or give a project (Metashape cameras.xml, COLMAP model)",
        )
    return _Source("camera", camera=next(iter(cams.values())), path=p, format=f.name)


def _project_cameras(src: _Source) -> dict[str, Camera]:
    """Every distinct camera of the source by name (a project's own: COLMAP's by id)."""
    if src.camera is not None:
        return {src.camera.name or "camera": src.camera}
    if src.project is not None:
        return src.project.cameras
    return distinct_cameras(src.by_image)


def _fitted(camera: Camera, spec: Any, interpolation: str) -> Camera:
    """The pinhole camera of the undistorted images (a crop for ``interpolation``'s taps)."""
    return resolve_new_camera(camera, spec, "new_camera", interpolation)


# --- the batch ------------------------------------------------------------------------


def image_paths(paths: str | os.PathLike[str] | Iterable[str | os.PathLike[str]]) -> list[str]:
    """``paths`` with each folder replaced by its JPEG, PNG and TIFF files (sorted; hidden
    files, such as an interrupted write's temporary file, left out)."""
    items = [paths] if isinstance(paths, str | os.PathLike) else list(paths)
    out: list[str] = []
    for item in items:
        p = os.fspath(item)
        if os.path.isdir(p):
            out.extend(
                os.path.join(p, n)
                for n in sorted(os.listdir(p))
                if not n.startswith(".")
                and os.path.splitext(n)[1].lower() in IMAGE_EXTENSIONS
                and os.path.isfile(os.path.join(p, n))
            )
        else:
            out.append(p)
    return out


def _camera_format(src: _Source, camera_format: str | None) -> Format:
    """The format of the outputs' camera files: ``camera_format``, else the input's where
    it is writable, else :data:`DEFAULT_CAMERA_FORMAT`."""
    fmt_name = camera_format
    if fmt_name is None:
        fmt_name = src.format if src.format and get(src.format).writable else None
        fmt_name = fmt_name or DEFAULT_CAMERA_FORMAT
    f = get(fmt_name)
    if not f.writable:
        raise ValueError(f"camera_format: format {f.name!r} is read-only")
    return f


def _camera_files(f: Format, out_cams: dict[str, Camera], out_dir: str) -> list[tuple[str, bytes]]:
    """(path, content) of the camera files of the outputs, in format ``f``."""

    def encode(text: str) -> bytes:
        return text.encode("latin-1" if f.binary else "utf-8")

    ext = f.extensions[0]
    if not ext.startswith("."):
        # A format whose file has a fixed name (cameras.txt, cameras.json): one file.
        if len(out_cams) > 1 and not f.multi:
            raise ValueError(
                f"camera_format {f.name!r} holds one camera; the project has {len(out_cams)}"
            )
        return [(os.path.join(out_dir, ext), encode(dumps(out_cams, f.name)))]
    if len(out_cams) == 1:
        return [(os.path.join(out_dir, "camera" + ext), encode(dumps(out_cams, f.name)))]
    files = []
    used: set[str] = set()
    for name, cam in out_cams.items():
        base = re.sub(r"[^\w.-]+", "_", name).strip("._") or "camera"
        stem, i = base, 1
        while stem.lower() in used:
            i += 1
            stem = f"{base}-{i}"
        used.add(stem.lower())
        files.append((os.path.join(out_dir, stem + ext), encode(dumps({name: cam}, f.name))))
    return files


def _check_fill(fill: Any) -> None:
    """Refuses a ``fill`` the resampler cannot take, once, before any image is opened:
    NaN or an infinity cannot be stored in a uint8 or uint16 image, and the resampling
    core takes finite values only for float32 images too, so the refusal needs no
    image's type (each image of the batch would fail alike)."""
    try:
        v = float(fill)
    except (TypeError, ValueError):
        raise ValueError(f"fill= must be a number, got {fill!r}") from None
    if not math.isfinite(v):
        raise ValueError(
            f"fill= must be a finite number, got {fill!r}: an integer image has no NaN or "
            "infinity, and the resampler takes finite border values for every image type"
        )


def _inside(output: str, out_dir: str) -> None:
    """Refuses an output whose real path leaves ``out_dir``: a linked subfolder
    (out/left -> elsewhere) or a linked file would put it outside the output folder,
    maybe over an input. (A link at the output's own name would be replaced, not written
    through, by the atomic write; it is refused all the same, as one rule for every
    link that leads out.)"""
    real_out = os.path.normcase(os.path.realpath(out_dir))
    key = os.path.normcase(os.path.realpath(output))
    if os.path.commonpath([real_out, key]) != real_out:
        raise ValueError(
            f"{output} leads out of the output folder {out_dir} (a link): remove the link"
        )


def _source_files(src: _Source) -> list[str]:
    """The files the cameras were read from: the camera or project file, and every file
    its project was read from (a COLMAP model folder's)."""
    found: list[str] = []
    if src.path is not None and src.path.is_file():
        found.append(os.fspath(src.path))
    if src.project is not None:
        found += [os.fspath(f) for f in src.project.files]
    return found


def _check_camera_files(files: list[tuple[str, bytes]], overwrite: bool) -> None:
    """Refuses an existing camera file that describes other cameras (unless
    ``overwrite``): the images beside it were made for it."""
    for path, data in files:
        if not overwrite and os.path.exists(path):
            with open(path, "rb") as fh:
                if fh.read() != data:
                    raise ValueError(
                        f"{path} exists and describes other output cameras (the images "
                        "there were made for it): use overwrite=True or another output "
                        "folder"
                    )


def _write_camera_files(files: list[tuple[str, bytes]], overwrite: bool) -> None:
    for path, data in files:
        if not overwrite and os.path.exists(path):
            continue  # the same content (_check_camera_files)
        with atomic_write(path, "wb") as fb:
            fb.write(data)


def _inputs(
    paths: Any, src: _Source
) -> tuple[list[str], list[str], dict[int, str], dict[int, str], list[str]]:
    """The input files, their outputs' paths relative to the output folder, the project's
    names of those found under them and the reasons of those that are missing (both by
    index), and notes. A folder given with a project whose names are paths (COLMAP)
    stands for the project's images under it, subfolders included, each output under its
    name; otherwise for its own image files."""
    items = [paths] if isinstance(paths, str | os.PathLike) else list(paths)
    files: list[str] = []
    rels: list[str] = []
    named: dict[int, str] = {}
    missing: dict[int, str] = {}
    notes: list[str] = []
    for item in items:
        p = os.fspath(item)
        if src.files is None or not os.path.isdir(p):
            for f in image_paths(p):
                files.append(f)
                rels.append(src.output_name(f))
            continue
        listed = src.files(Path(p))
        listing = src.project.listing if src.project and src.project.listing else src.path
        here = {n for n, f in listed.items() if f.is_file()}
        if listed and not here:
            raise ValueError(
                f"{p}: none of the {len(listed)} images of {listing} (e.g. "
                f"{sorted(listed)[:3]}) is in it: give the folder the project's image names "
                "are relative to (COLMAP's --image_path)"
            )
        for name in sorted(listed):
            if name not in here:
                missing[len(files)] = f"{listed[name]}: listed in {listing}, not found"
            named[len(files)] = name
            files.append(os.fspath(listed[name]))
            rels.append(name.replace("\\", "/"))
        known = {os.path.normcase(os.path.abspath(f)) for f in listed.values()}
        extra = [f for f in _image_tree(p) if os.path.normcase(os.path.abspath(f)) not in known]
        if extra:
            notes.append(
                f"{len(extra)} image file(s) under {p} are not in {listing} (e.g. "
                f"{extra[:3]}): left out"
            )
    return files, rels, named, missing, notes


def _image_tree(folder: str) -> list[str]:
    """The JPEG, PNG and TIFF files under ``folder`` and its subfolders (hidden ones left
    out), sorted."""
    out: list[str] = []
    for root, dirs, names in os.walk(folder):
        dirs[:] = sorted(d for d in dirs if not d.startswith("."))
        out.extend(
            os.path.join(root, n)
            for n in sorted(names)
            if not n.startswith(".") and os.path.splitext(n)[1].lower() in IMAGE_EXTENSIONS
        )
    return out


def _run_local(
    tasks: Sequence[ImageTask], jobs: int, done: Callable[[int, ImageOutcome], None]
) -> None:
    if jobs == 1 or len(tasks) <= 1:
        for i, t in enumerate(tasks):
            done(i, process_image(t))
        return
    with ThreadPoolExecutor(max_workers=jobs, thread_name_prefix="lensdist-image") as ex:
        pending: dict[Future[ImageOutcome], int] = {}
        queue = iter(enumerate(tasks))
        try:
            # Keep 2 × jobs submitted, not all: an interrupt then waits for few.
            for i, t in queue:
                pending[ex.submit(process_image, t)] = i
                if len(pending) >= 2 * jobs:
                    break
            while pending:
                finished, _ = wait(pending, return_when=FIRST_COMPLETED)
                for fut in finished:
                    done(pending.pop(fut), fut.result())
                    for i, t in queue:
                        pending[ex.submit(process_image, t)] = i
                        break
        except BaseException:
            for fut in pending:
                fut.cancel()
            # The images already in work finish (the executor waits for them) or were
            # finished beside the one that raised: report them, so that an interrupted
            # batch describes every image it wrote (its camera files are written for them).
            for fut, i in pending.items():
                if not fut.cancelled():
                    with contextlib.suppress(Exception):
                        done(i, fut.result())
            raise


#: Bar width on a terminal that reports no size: a pseudo-terminal opened without one
#: (`script`, `docker exec -t`, some CI runners) says 0 columns, and tqdm then drew a bar
#: of width 0 — nothing at all.
FALLBACK_COLUMNS = 80


def _progress(total: int, enabled: bool, desc: str, file: Any = None) -> Any:
    from tqdm import tqdm

    file = sys.stderr if file is None else file
    try:
        sized = os.get_terminal_size(file.fileno()).columns > 0
    except (AttributeError, OSError, ValueError):
        sized = False
    return tqdm(
        total=total,
        unit="img",
        desc=desc,
        file=file,
        disable=not enabled,
        dynamic_ncols=sized,
        ncols=None if sized else FALLBACK_COLUMNS,
        smoothing=0.1,
    )


def _batch(
    undistort: bool,
    paths: Any,
    camera_or_project: Any,
    out_dir: str | os.PathLike[str],
    *,
    new_camera: Any,
    interpolation: str,
    border: str,
    fill: float,
    jobs: int | None,
    overwrite: bool,
    camera_format: str | None,
    client: Any,
    progress: bool,
    threads_per_job: int | None,
) -> BatchResult:
    start = time.perf_counter()
    if interpolation not in INTERPOLATIONS:
        raise ValueError(f"interpolation: expected one of {INTERPOLATIONS}, got {interpolation!r}")
    if border not in BORDERS:
        raise ValueError(f"border: expected one of {BORDERS}, got {border!r}")
    if jobs is not None and (not isinstance(jobs, int) or jobs < 1):
        raise ValueError(f"jobs: expected a positive whole number, got {jobs!r}")
    if threads_per_job is not None and (
        not isinstance(threads_per_job, int) or threads_per_job < 1
    ):
        raise ValueError(
            f"threads_per_job: expected a positive whole number, got {threads_per_job!r}"
        )
    if camera_format is not None:
        get(camera_format)  # an unknown name fails before any work
    _check_fill(fill)
    out = os.fspath(out_dir)
    if os.path.exists(out) and not os.path.isdir(out):
        raise ValueError(f"{out}: the output folder is a file")
    items = [paths] if isinstance(paths, str | os.PathLike) else list(paths)
    for item in items:
        # A path given that is not there is a mistake, not an image that failed: said
        # before anything is read or written (a missing folder would be "one image").
        if not os.path.exists(item):
            raise ValueError(f"{os.fspath(item)}: no such image file or folder")
    src = _source(camera_or_project)
    files, rels, named, missing, notes = _inputs(items, src)
    if not files:
        raise ValueError("no images: give image files or folders holding JPEG, PNG or TIFF")

    # Outputs under the inputs' names (a project's names where they are paths): two
    # inputs of one name, or an output that is its input, are refused before anything
    # is written.
    outputs = [os.path.join(out, rel) for rel in rels]
    seen: dict[str, str] = {}
    for f, o in zip(files, outputs, strict=True):
        _inside(o, out)
        key = os.path.normcase(os.path.realpath(o))
        if key in seen:
            raise ValueError(f"{f} and {seen[key]} would both be written as {o}")
        seen[key] = f
    refuse_same_file(outputs, files)

    # Each distinct camera's new camera once (cameras are equal by value, whichever
    # reading of the project they come from).
    news: dict[Camera, Camera] = {}

    def new_for(cam: Camera) -> Camera:
        if cam not in news:
            news[cam] = _fitted(cam, new_camera, interpolation)
        return news[cam]

    cpu = os.cpu_count() or 1
    n_jobs = jobs if jobs is not None else min(MAX_DEFAULT_JOBS, cpu)
    if threads_per_job is not None:
        threads = threads_per_job
    elif client is not None:
        threads = 1  # a Dask worker runs as many tasks at once as it has threads
    else:
        threads = max(1, cpu // n_jobs)

    tasks: list[ImageTask | None] = []
    early: dict[int, ImageOutcome] = {}
    for i, (f, o) in enumerate(zip(files, outputs, strict=True)):
        if i in missing:
            early[i] = ImageOutcome(f, o, "failed", missing[i])
            tasks.append(None)
            continue
        try:
            # A project image found under its name needs no matching.
            cam = src.by_image[named[i]] if i in named else src.lookup(f)
        except ImageFileError as e:
            early[i] = ImageOutcome(f, o, "failed", one_line(e, f))
            tasks.append(None)
            continue
        # A cluster's workers need paths that do not depend on this process's folder.
        far = client is not None
        tasks.append(
            ImageTask(
                source=os.path.abspath(f) if far else f,
                output=os.path.abspath(o) if far else o,
                camera=cam,
                new_camera=new_for(cam),
                undistort=undistort,
                interpolation=interpolation,
                border=border,
                fill=float(fill),
                threads=threads,
                overwrite=overwrite,
            )
        )

    # The cameras of the outputs, beside them: a rerun with other cameras is refused
    # before any image is written, instead of mixing the two; they are written once an
    # image is (a batch where every image failed leaves no camera describing nothing).
    project = _project_cameras(src)
    out_cams = {n: new_for(c) if undistort else c for n, c in project.items()}
    out_format = _camera_format(src, camera_format)
    cam_files = _camera_files(out_format, out_cams, out)
    notes += list(getattr(src.per_image, "notes", ()))
    # The project's own files for the outputs, where its format writes them and the
    # outputs' cameras are in its tool's format (COLMAP: the image list, points3D).
    extra = None
    if src.project is not None and src.write_project is not None:
        news_by_name = {n: new_for(c) for n, c in project.items()}
        extra = src.write_project(src.project, out_format.name, news_by_name, undistort)
    copies: list[tuple[Path, str]] = []
    if extra is not None:
        cam_files += [(os.path.join(out, name), data) for name, data in extra.files]
        copies = [(source, os.path.join(out, name)) for source, name in extra.copies]
        notes += list(extra.notes)
    cam_outputs = [p for p, _ in cam_files] + [target for _, target in copies]
    for o in cam_outputs:
        _inside(o, out)
    # Neither over the camera or project read, nor over an image.
    refuse_same_file(cam_outputs, [*_source_files(src), *files])
    _check_camera_files(cam_files, overwrite)
    os.makedirs(out, exist_ok=True)
    written_cams: list[str] = []

    def write_cameras() -> None:
        if written_cams or not any(r is not None and r.status != "failed" for r in outcomes):
            return
        _write_camera_files(cam_files, overwrite)
        written_cams.extend(p for p, _ in cam_files)
        # The project's other files, unchanged, where they exist (COLMAP's points3D).
        for source, target in copies:
            if source.exists() and (overwrite or not os.path.exists(target)):
                with atomic_write(target, "wb") as fb, open(source, "rb") as fin:
                    shutil.copyfileobj(fin, fb)
                written_cams.append(target)

    outcomes: list[ImageOutcome | None] = [early.get(i) for i in range(len(tasks))]
    work = [(i, t) for i, t in enumerate(tasks) if t is not None]
    bar = _progress(len(tasks), progress, "undistort" if undistort else "distort")
    try:
        bar.update(len(early))
        n_failed = len(early)

        def done(k: int, outcome: ImageOutcome) -> None:
            nonlocal n_failed
            outcomes[work[k][0]] = outcome
            if outcome.status == "failed":
                n_failed += 1
                bar.set_postfix(failed=n_failed, refresh=False)
            bar.update(1)

        todo = [t for _, t in work]
        if client is not None:
            run_on_client(client, todo, done)
        else:
            _run_local(todo, n_jobs, done)
    except BaseException:
        # An interrupted batch still describes the images it wrote.
        with contextlib.suppress(Exception):
            write_cameras()
        raise
    finally:
        bar.close()
    write_cameras()

    # Reported under the paths as given, in their order, whatever order they finished in.
    final = [(f, o, r) for f, o, r in zip(files, outputs, outcomes, strict=True) if r]
    return BatchResult(
        written=tuple(o for _, o, r in final if r.status == "written"),
        skipped=tuple(o for _, o, r in final if r.status == "skipped"),
        failed=tuple((f, r.error) for f, _, r in final if r.status == "failed"),
        cameras=tuple(written_cams),
        seconds=time.perf_counter() - start,
        notes=tuple(notes),
    )


def undistort_images(
    paths: Any,
    camera_or_project: Any,
    out_dir: str | os.PathLike[str],
    *,
    new_camera: Any = "same",
    interpolation: str = "bilinear",
    border: str = "constant",
    fill: float = 0,
    jobs: int | None = None,
    overwrite: bool = False,
    camera_format: str | None = None,
    client: Any = None,
    progress: bool = False,
    threads_per_job: int | None = None,
) -> BatchResult:
    """Undistorts image files (``paths``: files and folders of JPEG/PNG/TIFF) into
    ``out_dir``, each under its own name and format, with the input's metadata.

    ``camera_or_project``: an ``ld.Camera``, a camera file (``FILE#NAME`` for one of
    several), or a project mapping images to cameras (Metashape ``cameras.xml``, a COLMAP
    model folder or its ``cameras.txt`` beside ``images.txt``, Pix4D's
    ``calibrated_camera_parameters.txt``), or a per-image source (``ld.LensfunPhotos``:
    each photo's Lensfun camera from its EXIF). With a COLMAP project a folder of
    ``paths`` is COLMAP's image folder: the model's images under it, subfolders included,
    each written under its ``images.txt`` name (``out_dir/left/0001.png``).
    ``new_camera``: "same" (the camera's K, no distortion), "crop" or "full"
    (``ld.new_camera``; the crop for ``interpolation``'s taps), or a pinhole
    ``ld.Camera``.

    An existing output is skipped unless ``overwrite`` (so a rerun resumes); an image
    that fails is listed in ``failed`` and the rest go on. The pinhole camera of the
    outputs is written beside them, once an image is, in ``camera_format`` (default: the
    input's format when writable, else opencv-yaml). ``jobs`` images at once on threads (default
    min(4, cores)), each resampled on ``threads_per_job`` threads (default cores / jobs);
    ``client``: a ``dask.distributed.Client`` that runs one task per image instead.
    ``progress``: a tqdm bar (images/s, ETA) on stderr."""
    return _batch(
        True,
        paths,
        camera_or_project,
        out_dir,
        new_camera=new_camera,
        interpolation=interpolation,
        border=border,
        fill=fill,
        jobs=jobs,
        overwrite=overwrite,
        camera_format=camera_format,
        client=client,
        progress=progress,
        threads_per_job=threads_per_job,
    )


def distort_images(
    paths: Any,
    camera_or_project: Any,
    out_dir: str | os.PathLike[str],
    *,
    new_camera: Any = "same",
    interpolation: str = "bilinear",
    border: str = "constant",
    fill: float = 0,
    jobs: int | None = None,
    overwrite: bool = False,
    camera_format: str | None = None,
    client: Any = None,
    progress: bool = False,
    threads_per_job: int | None = None,
) -> BatchResult:
    """The inverse of :func:`undistort_images`: ``paths`` are undistorted images taken by
    the pinhole ``new_camera`` ("same", "crop", "full" or an ``ld.Camera``, as there),
    written as ``camera``'s distorted images; the camera written beside them is the
    distorted camera itself. Everything else as :func:`undistort_images`."""
    return _batch(
        False,
        paths,
        camera_or_project,
        out_dir,
        new_camera=new_camera,
        interpolation=interpolation,
        border=border,
        fill=fill,
        jobs=jobs,
        overwrite=overwrite,
        camera_format=camera_format,
        client=client,
        progress=progress,
        threads_per_job=threads_per_job,
    )


__all__ = [
    "BatchResult",
    "ImageOutcome",
    "ImageTask",
    "distort_images",
    "image_paths",
    "process_image",
    "undistort_images",
]
