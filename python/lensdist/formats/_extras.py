"""What a file holds that a camera does not, and what a conversion therefore drops.

A reader puts the fields of the file it read that an ``ld.Camera`` cannot carry — a rig's
extrinsics (Kalibr's ``T_cn_cnm1``, ``T_cam_imu``), a calibration's board, frame count,
per-view errors and poses (OpenCV's calibration sample) — in the camera's
``source["extras"]``, by name, with their values (a writer of the same format writes them
back: Kalibr's does); ROS's reader a rectification or projection matrix that says more
than the camera. The settings files' readers (ORB-SLAM, CamOdoCal) keep each entry that is
not the camera's as its text in ``source["kept"]``, whose keys count the same way. A
format's representer keeps ``extras`` (``kept``) only where its writer writes them, so what
a conversion drops is the difference between the source camera's extra fields and the
converted camera's: :func:`dropped_fields`. ``lensdist convert`` lists it on stderr and in
``--json``.
"""

from __future__ import annotations

from collections.abc import Mapping

from ..camera import Camera

#: The key of ``Camera.source`` under which a reader keeps the file's other fields.
EXTRAS = "extras"


#: The key under which the settings-file readers (ORB-SLAM, CamOdoCal) keep the text of
#: each entry that is not the camera's, written back by their own writers.
KEPT = "kept"


def extra_fields(camera: Camera) -> tuple[str, ...]:
    """The names of the fields of ``camera``'s file that the camera does not carry: its
    ``extras`` and the keys of its ``kept`` entries."""
    src = camera.source or {}
    extras = src.get(EXTRAS)
    names = [str(k) for k in extras] if isinstance(extras, Mapping) else []
    kept = src.get(KEPT)
    if isinstance(kept, list | tuple):
        names += [k for k in map(_entry_key, kept) if k is not None]
    return tuple(names)


def _entry_key(entry: object) -> str | None:
    """The key of a kept entry's text: its first line that is not a comment, up to ":"."""
    if not isinstance(entry, str):
        return None
    for line in entry.splitlines():
        s = line.strip()
        if s and not s.startswith("#"):
            return s.split(":", 1)[0].strip() if ":" in s else None
    return None


def dropped_fields(source: Camera, target: Camera) -> list[str]:
    """The fields of ``source``'s file that ``target`` (its conversion) no longer holds,
    in the file's order."""
    kept = set(extra_fields(target))
    return [k for k in extra_fields(source) if k not in kept]


__all__ = ["EXTRAS", "KEPT", "dropped_fields", "extra_fields"]
