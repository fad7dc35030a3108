"""Images: exact undistortion and distortion maps (``ld.undistort_map``, ``ld.distort_map``)
and resampling (``ld.remap``, ``ld.undistort_image``, ``ld.distort_image``)."""

from __future__ import annotations

from .batch import BatchResult, distort_images, undistort_images
from .files import ImageFileError, ImageMeta, read_image, write_image
from .maps import MapInfo, distort_map, undistort_map
from .new_camera import ValidRegion, new_camera
from .remap import distort_image, remap, undistort_image

__all__ = ["MapInfo", "distort_image", "distort_map", "remap", "undistort_image", "undistort_map"]
__all__ += ["BatchResult", "ImageFileError", "ImageMeta", "distort_images", "read_image"]
__all__ += ["undistort_images", "write_image"]
__all__ += ["ValidRegion", "new_camera"]
