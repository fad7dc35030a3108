"""Lensfun per photo: ``ld.lensfun_photo_camera`` and ``ld.LensfunPhotos``, the camera of
each photo from its own EXIF, as darktable's lens correction finds it.

A photo's EXIF names its camera (Make, Model), its lens (LensMake, LensModel) and the focal
length it was taken at (FocalLength, FocalLengthIn35mmFilm). From these:

* **the crop factor** is the Lensfun camera entry's of Make/Model (Lensfun's
  ``FindCamerasExt``, as darktable and RawTherapee look it up), else FocalLengthIn35mmFilm
  / FocalLength (EXIF's own statement of the crop; an integer number of mm, so a few
  tenths of a percent coarse), else the photo fails with the reason;
* **the lens** is the one Lensfun 0.3.4's ``FindLenses`` ranks first for LensModel on
  that camera (``lensdist.formats.lensfun_search``: the name word by word, the camera's
  mount and crop factor), without a maker, as darktable asks; a photo without LensModel
  gets its camera's lens only where the camera's mount takes one lens (a compact);
* **the camera** is ``ld.lensfun_camera`` of that lens, interpolated at FocalLength, at
  the photo's own stored size (width × height of its pixels, EXIF Orientation not applied
  — undistortion is defined on the stored pixels).

``lens=``, ``focal=`` and ``crop_factor=`` override what the EXIF says (the command
line's ``--lens``, ``--focal``, ``--crop``). The semantics default to ``"0.3"``: Lensfun
0.3.4 is the release Linux distributions, darktable builds and the lensfunpy wheel ship,
so that is what a photographer's other tools apply to the same photo (docs/images.md,
"Lensfun per photo").

``LensfunPhotos`` is a per-image camera source for ``ld.undistort_images``: the batch
asks it for each image's camera, a photo without a usable lens fails alone with the
reason, and ``notes`` says per image which lens it used.
"""

from __future__ import annotations

import math
import os
from collections.abc import Mapping
from dataclasses import dataclass, replace
from pathlib import Path
from typing import Any

from ..camera import Camera
from ..formats import FormatError
from .files import ImageFileError, check_pixels, open_pillow, sniff

#: The semantics a per-photo lookup applies unless told otherwise: Lensfun 0.3.4's, what
#: darktable, RawTherapee and lensfunpy run on most systems (see the module docstring).
DEFAULT_SEMANTICS = "0.3"
#: How the per-image errors name the overrides: the Python keywords by default; the
#: command line passes its flags.
PYTHON_NAMES = {"lens": "lens=", "focal": "focal=", "crop": "crop_factor="}
CLI_NAMES = {"lens": "--lens", "focal": "--focal", "crop": "--crop"}


@dataclass(frozen=True)
class PhotoLens:
    """What a photo file says about how it was taken: its stored ``size`` (w, h) and the
    EXIF tags (None where absent or 0)."""

    path: str
    size: tuple[int, int]
    make: str | None = None
    model: str | None = None
    lens_make: str | None = None
    lens_model: str | None = None
    focal_length: float | None = None
    focal_length_35mm: float | None = None


def read_photo_lens(path: str | os.PathLike[str]) -> PhotoLens:
    """The size and lens tags of a JPEG, PNG or TIFF file, from its header only (the
    pixels are not decoded). Errors are ``ld.ImageFileError`` naming the file."""
    from . import _exif

    p = os.fspath(path)
    fmt = sniff(p)
    try:
        if fmt == "tiff":
            import tifffile

            with tifffile.TiffFile(p) as tif:
                page = tif.pages[0]
                size = (int(page.imagewidth), int(page.imagelength))
                with open(p, "rb") as fp:
                    ex = _exif.from_tiff(fp, page.offset)
            block = None if ex.empty else _exif.to_block(ex)
        else:
            # Not Image.open: its decompression-bomb check (past 89 MP) is not lensdist's.
            with open_pillow(p, fmt) as im:
                size = (int(im.size[0]), int(im.size[1]))
                block = im.info.get("exif")
                if block is None and fmt == "png":
                    check_pixels(p, *size)  # before decoding
                    # PNG's eXIf may follow the pixels, where Pillow finds it on load.
                    im.load()
                    block = im.info.get("exif")
    except ImageFileError:
        raise
    except Exception as e:  # a damaged header is this photo's failure, not the batch's
        raise ImageFileError(p, f"cannot read its header ({e})") from None
    try:
        tags = _exif.lens_tags(block)
    except ValueError as e:
        raise ImageFileError(p, str(e)) from None
    return PhotoLens(path=p, size=size, **tags)


@dataclass(frozen=True)
class LensfunChoice:
    """The Lensfun camera of one photo and where each of its inputs came from."""

    path: str
    camera: Camera
    lens_maker: str
    lens_model: str
    lens_crop_factor: float
    """The crop factor the lens's calibration was made at (which of its entries)."""
    focal: float
    focal_from: str
    crop_factor: float
    crop_from: str
    semantics: str

    def describe(self) -> str:
        """One line: the lens, focal length and crop factor used, and their sources."""
        w, h = self.camera.size
        maker = f"{self.lens_maker}, " if self.lens_maker else ""
        return (
            f"{self.path}: Lensfun lens {self.lens_model!r} ({maker}calibrated at crop factor "
            f"{self.lens_crop_factor:.4g}) at {self.focal:g} mm "
            f"({self.focal_from}), crop factor {self.crop_factor:.4g} ({self.crop_from}), "
            f"{w} × {h} px, semantics {self.semantics}"
        )


def _memo(cache: dict[Any, Any] | None, key: Any, compute: Any) -> Any:
    """``compute()``, or its result for ``key`` from ``cache``; an exception is kept too,
    so that a hundred photos of an unknown lens cost one search."""
    if cache is None:
        return compute()
    if key not in cache:
        try:
            cache[key] = (True, compute())
        except (FormatError, ValueError, LookupError) as e:
            cache[key] = (False, e)
    ok, value = cache[key]
    if not ok:
        raise value
    return value


def _crop_of(
    db: Any, photo: PhotoLens, cache: dict[Any, Any] | None
) -> tuple[float, str, str | None] | None:
    """The crop factor of the photo's camera, where it comes from, and the camera's
    Lensfun mount (None without a Lensfun camera entry)."""
    from ..formats.lensfun import lensfun_find_camera

    if photo.make and photo.model:
        make, model = photo.make, photo.model
        try:
            cam = _memo(
                cache, ("camera", make, model), lambda: lensfun_find_camera(db, make, model)
            )
        except FormatError:
            cam = None  # not in the database (or no single crop factor): EXIF's own
        if cam is not None:
            mount = cam.mounts[0] if cam.mounts else None
            return cam.crop_factor, f"Lensfun camera {cam.maker} / {cam.model}", mount
    if photo.focal_length and photo.focal_length_35mm:
        return (
            photo.focal_length_35mm / photo.focal_length,
            f"EXIF FocalLengthIn35mmFilm {photo.focal_length_35mm:g} / FocalLength "
            f"{photo.focal_length:g}",
            None,
        )
    return None


def _search(
    db: Any, name: str, crop: float, mount: str | None, cache: dict[Any, Any] | None
) -> Any:
    """The lens Lensfun's search ranks first for ``name`` (empty: the camera's fixed
    lens) on a camera of ``crop`` and ``mount``, or a ``ValueError`` saying why none."""
    from ..formats import lensfun_search

    sdb = _memo(cache, ("search db",), lambda: lensfun_search.load(db))
    hits = lensfun_search.find_lenses(sdb, name, crop_factor=crop, mount=mount)
    on = f"a camera of crop factor {crop:.4g}" + (f" and mount {mount!r}" if mount else "")
    if not name:
        # No LensModel: only a camera whose mount takes one lens (a compact) has an answer.
        names = {(x.maker, x.model) for _, x in hits}
        if mount is None or len(names) != 1:
            raise LookupError(f"{len(names)} Lensfun lenses fit {on}")
    elif not hits:
        raise ValueError(f"Lensfun finds no lens named like {name!r} for {on}")
    return hits[0][1]


def _camera_label(photo: PhotoLens) -> str:
    return " ".join(x for x in (photo.make, photo.model) if x) or "no Make/Model in its EXIF"


def lensfun_photo_camera(
    db: str | Path,
    photo: str | os.PathLike[str] | PhotoLens,
    *,
    lens: str | None = None,
    focal: float | None = None,
    crop_factor: float | None = None,
    semantics: str = DEFAULT_SEMANTICS,
    names: Mapping[str, str] = PYTHON_NAMES,
    _cache: dict[Any, Any] | None = None,
) -> LensfunChoice:
    """The Lensfun camera of one photo (a path, or its :class:`PhotoLens`), from its EXIF
    (see the module docstring); ``lens``, ``focal`` and ``crop_factor`` override the EXIF.
    A photo whose lens, focal length or crop factor cannot be found raises
    ``ld.ImageFileError`` naming the file and the reason; a database that cannot be read
    raises ``ld.FormatError``."""
    from ..formats.lensfun import lensfun_camera, lensfun_find_lens

    info = photo if isinstance(photo, PhotoLens) else read_photo_lens(photo)
    path = info.path
    if focal is not None:
        if not (math.isfinite(focal) and focal > 0):
            raise ValueError(f"{names['focal']}: expected a positive focal length in mm")
        f_mm, f_from = float(focal), names["focal"]
    elif info.focal_length is not None:
        f_mm, f_from = info.focal_length, "EXIF FocalLength"
    else:
        raise ImageFileError(path, f"no FocalLength in its EXIF: give {names['focal']}")
    mount: str | None = None
    if crop_factor is not None:
        if not (math.isfinite(crop_factor) and crop_factor > 0):
            raise ValueError(f"{names['crop']}: expected a positive crop factor")
        crop, crop_from = float(crop_factor), names["crop"]
    else:
        got = _crop_of(db, info, _cache)
        if got is None:
            raise ImageFileError(
                path,
                f"no crop factor: the camera ({_camera_label(info)}) is not in the Lensfun "
                f"database and the EXIF has no FocalLengthIn35mmFilm: give {names['crop']}",
            )
        crop, crop_from, mount = got
    if crop_factor is not None and info.make and info.model:
        got = _crop_of(db, info, _cache)
        mount = got[2] if got is not None else None
    name = (lens if lens is not None else info.lens_model) or ""
    try:
        top = _memo(
            _cache, ("search", name, crop, mount), lambda: _search(db, name, crop, mount, _cache)
        )
    except LookupError as e:
        raise ImageFileError(
            path, f"no LensModel in its EXIF ({e}): give {names['lens']}"
        ) from None
    except ValueError as e:
        raise ImageFileError(path, str(e)) from None
    what = f"Lensfun's lens for {name!r}" if name else "the camera's lens"
    try:
        # The entry of that name Lensfun offers this crop factor (ld.lensfun_find_lens).
        found = _memo(
            _cache,
            ("lens", top.model, top.maker, crop),
            lambda: lensfun_find_lens(db, top.model, maker=top.maker or None, crop_factor=crop),
        )
    except (FormatError, ValueError) as e:
        why = str(e).replace(f"{db}: ", "")
        raise ImageFileError(path, f"{what} is {top.model!r}, but {why}") from None
    if found.distortion_model is None:
        raise ImageFileError(path, f"{what} is {top.model!r}, which has no distortion calibration")
    try:
        cam = _memo(
            _cache,
            ("camera of", found, f_mm, info.size, crop, semantics),
            lambda: lensfun_camera(
                db, found.model, f_mm, info.size, crop, maker=found.maker, semantics=semantics
            ),
        )
    except (FormatError, ValueError) as e:
        why = str(e).replace(f"{db}: ", "")
        raise ImageFileError(path, f"{what} is {top.model!r}, but {why}") from None
    return LensfunChoice(
        path=path,
        camera=cam,
        lens_maker=found.maker,
        lens_model=found.model,
        lens_crop_factor=found.crop_factor,
        focal=f_mm,
        focal_from=f_from,
        crop_factor=crop,
        crop_from=crop_from,
        semantics=semantics,
    )


class LensfunPhotos:
    """A per-image camera source for ``ld.undistort_images``: each image's camera is
    :func:`lensfun_photo_camera` of it. ``notes`` lists, per image looked up, the lens it
    used; a photo without one fails alone (``ImageFileError``).

    ``db`` is a Lensfun database file or folder. It is read here first, so that a broken
    database stops the batch before any image rather than failing each image in turn;
    photos that ask the same question (body, lens, focal length, size) share one answer
    and one camera."""

    def __init__(
        self,
        db: str | Path,
        *,
        lens: str | None = None,
        focal: float | None = None,
        crop_factor: float | None = None,
        semantics: str = DEFAULT_SEMANTICS,
        names: Mapping[str, str] = PYTHON_NAMES,
    ) -> None:
        from ..formats.lensfun import SEMANTICS, _load

        if semantics not in SEMANTICS:
            raise ValueError(f"semantics: expected one of {SEMANTICS}, got {semantics!r}")
        _load(db)  # FormatError naming the file and line, before any image
        self.db = db
        self.lens, self.focal, self.crop_factor = lens, focal, crop_factor
        self.semantics = semantics
        self.names = dict(names)
        self.notes: list[str] = []
        self._by_name: dict[str, Camera] = {}
        # Photos of one lens, focal and size share a camera: the database is searched
        # once per distinct question, not once per photo.
        self._cache: dict[Any, Any] = {}

    def image_camera(self, path: str) -> Camera:
        """The camera of the image at ``path``; ``ImageFileError`` with the reason if none."""
        choice = lensfun_photo_camera(
            self.db,
            path,
            lens=self.lens,
            focal=self.focal,
            crop_factor=self.crop_factor,
            semantics=self.semantics,
            names=self.names,
            _cache=self._cache,
        )
        self.notes.append(choice.describe())
        return self._unique(choice.camera, choice.crop_factor)

    def _unique(self, cam: Camera, crop: float) -> Camera:
        """``cam`` under a name no other camera of the batch has (the output camera files
        are named after the cameras): the same lens and focal at another size or crop
        factor gets its crop factor, then its size, then a number, added."""
        w, h = cam.size
        tail = f"{w}x{h}, crop {crop:.4g}"
        candidates = [cam.name, f"{cam.name} (crop {crop:.4g})", f"{cam.name} ({tail})"]
        candidates += [f"{cam.name} ({tail}) #{k}" for k in range(2, len(self._by_name) + 3)]
        for name in candidates:
            named = replace(cam, name=name)
            have = self._by_name.get(name)
            if have is None:
                self._by_name[name] = named
                return named
            if have == named:
                return have
        raise AssertionError("unreachable: there is always a free name")


# --- a database's lens at a focal length and image size (lensdist info, convert) --------


def lensfun_lens_camera(
    db: str | Path,
    lens: str,
    *,
    focal: float | None,
    image_size: tuple[int, int] | None = None,
    crop_factor: float | None = None,
    maker: str | None = None,
    semantics: str = DEFAULT_SEMANTICS,
    names: Mapping[str, str] = PYTHON_NAMES,
) -> Camera:
    """The camera of ``lens`` (Lensfun's name for it, as ``lensfun_find_lens`` takes it)
    at ``focal`` mm, interpolated, on an ``image_size`` image of a camera of
    ``crop_factor``. Defaults: the lens's own calibration sensor — its crop factor, and a
    nominal image of its aspect ratio with a short side of 2000 px (what ``ld.read``
    gives). ``focal`` is required unless the lens is calibrated at one focal length."""
    from ..formats.lensfun import NOMINAL_SHORT_PX, lensfun_camera, lensfun_find_lens

    found = lensfun_find_lens(db, lens, maker=maker, crop_factor=crop_factor)
    if focal is None:
        focals = found.calibrated_focals
        if len(focals) != 1:
            listed = ", ".join(f"{f:g}" for f in focals) or "none"
            raise ValueError(
                f"{found.model!r} is a lens: give the focal length ({names['focal']}; "
                f"calibrated at {listed} mm, others are interpolated)"
            )
        focal = focals[0]
    crop = found.crop_factor if crop_factor is None else crop_factor
    if image_size is None:
        image_size = (round(NOMINAL_SHORT_PX * found.aspect), NOMINAL_SHORT_PX)
    return lensfun_camera(
        db, found.model, focal, image_size, crop, maker=found.maker, semantics=semantics
    )


def lensfun_resized(
    db: str | Path,
    camera: Camera,
    image_size: tuple[int, int] | None,
    crop_factor: float | None = None,
    semantics: str = DEFAULT_SEMANTICS,
) -> Camera:
    """A camera that ``ld.read`` gave for a Lensfun entry, as ``ld.lensfun_camera`` gives
    it at ``image_size`` (default: its nominal one) on a camera of ``crop_factor``
    (default: the calibration's own)."""
    src = camera.source or {}
    if not {"maker", "model", "focal", "lens_crop"} <= set(src):
        raise ValueError(f"camera {camera.name!r} was not read from a Lensfun database")
    crop = crop_factor
    if crop is None:
        crop = float(src["calib_attrs"][0] or src["lens_crop"])
    return replace(
        lensfun_lens_camera(
            db,
            src["model"],
            focal=float(src["focal"]),
            image_size=image_size or camera.size,
            crop_factor=crop,
            maker=src["maker"] or None,
            semantics=semantics,
        ),
        name=camera.name,
    )


__all__ = [
    "DEFAULT_SEMANTICS",
    "LensfunChoice",
    "LensfunPhotos",
    "PhotoLens",
    "lensfun_lens_camera",
    "lensfun_photo_camera",
    "lensfun_resized",
    "read_photo_lens",
]
