"""lensdist: camera lens distortion models, exact inverses and fast batch (un)distortion.

>>> import lensdist as ld
>>> m = ld.Brown.from_opencv([-0.266373, -0.038589, 0.001783, -0.000281, 0.238392])
>>> xy_u, info = m.undistort(m.distort([[0.3, -0.2]]), return_info=True)
"""

from __future__ import annotations

from . import _core

# lensdist.fit and lensdist.convert, the old module paths (aliases of lensdist.fitting's
# modules for one release, issue #22), share their names with ld.fit and ld.convert, the
# functions: imported here first, so that the functions bound below stay the package's
# attributes (a submodule's first import, later, would rebind the name to the module).
from . import convert as _convert_path  # noqa: F401
from . import fit as _fit_path  # noqa: F401
from .calib import (
    Calibration,
    Detection,
    PlumbLineWarning,
    Pose,
    Straightness,
    calibrate,
    detect_chessboard,
    detect_circles,
    fit_plumb_line,
    straightness,
    target_points,
)
from .camera import Camera, Fidelity, fidelity
from .fitting.convert import Conversion, convert_model
from .fitting.fitter import FitResult, fit
from .fitting.inverse import InverseReport, fit_inverse, inverse_report, series_inverse
from .fitting.series import (
    IntPolynomial,
    SymbolicSeries,
    inverse_series,
    inverse_series_symbolic,
    series_convergence_radius,
)
from .formats import FormatError, NotRepresentable
from .formats._io import CameraConversion, FormatInfo, convert, formats, read, read_all, write
from .formats.colmap import colmap_image_cameras, read_colmap_images
from .formats.lensfun import lensfun_camera, lensfun_find_camera, lensfun_find_lens, lensfun_lenses
from .frame import Frame
from .image import MapInfo, distort_image, distort_map, remap, undistort_image, undistort_map
from .image.batch import BatchResult, distort_images, undistort_images
from .image.files import ImageFileError, ImageMeta, read_image, write_image
from .image.lensfun_photos import LensfunChoice, LensfunPhotos, lensfun_photo_camera
from .image.new_camera import ValidRegion, new_camera
from .model.base import Model, RegistryModel
from .model.brown import Brown
from .model.info import PointInfo, Status
from .model.registry import ModelInfo, model, registry
from .pixels import distort_pixels, undistort_pixels

__version__ = "0.1.0"


def models() -> list[str]:
    """Names of the registered models."""
    return [name for name, *_ in _core.models()]


def simd() -> str:
    """The vector instruction set the batch inverse runs on: ``"avx512"`` (16 points per
    block), ``"avx2"`` or ``"baseline"`` (8). The widest the CPU has, capped by the
    environment variable ``LENSDIST_SIMD`` (read once: at the first inverse or call of this):
    ``scalar`` (or ``baseline``, ``sse2``), ``avx2`` or ``avx512``; a cap above the CPU's
    level gives the CPU's. An unknown value caps nothing and is reported once on stderr
    (``lensdist: warning: LENSDIST_SIMD=...``), never ignored silently; see
    docs/inversion.md, "Choosing the SIMD path"."""
    return _core.simd()


__all__ = [
    "BatchResult",
    "Brown",
    "Calibration",
    "Camera",
    "CameraConversion",
    "Conversion",
    "Detection",
    "Fidelity",
    "FitResult",
    "FormatError",
    "FormatInfo",
    "Frame",
    "ImageFileError",
    "ImageMeta",
    "IntPolynomial",
    "InverseReport",
    "LensfunChoice",
    "LensfunPhotos",
    "MapInfo",
    "Model",
    "ModelInfo",
    "NotRepresentable",
    "PlumbLineWarning",
    "PointInfo",
    "Pose",
    "RegistryModel",
    "Status",
    "Straightness",
    "SymbolicSeries",
    "ValidRegion",
    "__version__",
    "calibrate",
    "colmap_image_cameras",
    "convert",
    "convert_model",
    "detect_chessboard",
    "detect_circles",
    "distort_image",
    "distort_images",
    "distort_map",
    "distort_pixels",
    "fidelity",
    "fit",
    "fit_inverse",
    "fit_plumb_line",
    "formats",
    "inverse_report",
    "inverse_series",
    "inverse_series_symbolic",
    "lensfun_camera",
    "lensfun_find_camera",
    "lensfun_find_lens",
    "lensfun_lenses",
    "lensfun_photo_camera",
    "model",
    "models",
    "new_camera",
    "read",
    "read_all",
    "read_colmap_images",
    "read_image",
    "registry",
    "remap",
    "series_convergence_radius",
    "series_inverse",
    "simd",
    "straightness",
    "target_points",
    "undistort_image",
    "undistort_images",
    "undistort_map",
    "undistort_pixels",
    "write",
    "write_image",
]
