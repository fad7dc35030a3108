"""What a file holds that a camera does not, and what a conversion therefore drops.

A reader puts the fields of the file it read that an ``ld.Camera`` cannot carry — a rig's
extrinsics (Kalibr's ``T_cn_cnm1``, ``T_cam_imu``), a calibration's board, frame count,
per-view errors and poses (OpenCV's calibration sample) — in the camera's
``source["extras"]``, by name, with their values (a writer of the same format writes them
back: Kalibr's does). A format's representer keeps ``extras`` only where its writer
writes them, so what a conversion drops is the difference between the source camera's
extras and the converted camera's: :func:`dropped_fields`. ``lensdist convert`` lists it
on stderr and in ``--json``.
"""

from __future__ import annotations

from collections.abc import Mapping

from ..camera import Camera

#: The key of ``Camera.source`` under which a reader keeps the file's other fields.
EXTRAS = "extras"


def extra_fields(camera: Camera) -> tuple[str, ...]:
    """The names of the fields of ``camera``'s file that the camera does not carry."""
    extras = (camera.source or {}).get(EXTRAS)
    return tuple(str(k) for k in extras) if isinstance(extras, Mapping) else ()


def dropped_fields(source: Camera, target: Camera) -> list[str]:
    """The fields of ``source``'s file that ``target`` (its conversion) no longer holds,
    in the file's order."""
    kept = set(extra_fields(target))
    return [k for k in extra_fields(source) if k not in kept]


__all__ = ["EXTRAS", "dropped_fields", "extra_fields"]
