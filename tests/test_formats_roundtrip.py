"""One round trip over the formats registry: for every format of ``ld.formats()`` that
writes, a camera in that format's terms (``ld.convert(camera, format).camera``) written
and read back is the same camera — its size, K, units and distortion model, parameter for
parameter. A format added to the registry is in this suite without an edit here.

The per-format suites keep their own round trips: they check what this one does not (the
file's digits and unknown fields written back, each format's models and options, property
tests over random cameras), so none of them was a pure duplicate to fold in."""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np
import pytest
from _fixtures import left_camera

import lensdist as ld

#: The sample camera's file states no pixel pitch; formats in mm (PhotoModeler) need one.
#: Any pitch gives the same pixel map, so this one is only a plausible 6 µm.
PIXEL_PITCH_MM = 0.006

#: Relative parameter error a written number may carry. Every text writer prints
#: ``repr(float)`` — the shortest decimal that reads back to the same double — and the
#: binary ones (COLMAP's cameras.bin) store the double itself: nothing is lost.
EXACT_REL = 0.0
#: Per format, where its text holds fewer digits than a double; none does today, and a
#: format that rounds must be added here with the digits it writes.
PARAM_REL_TOL: dict[str, float] = {}

#: A pinhole against the same pinhole with zero distortion terms, in pixels: the round-off
#: of ``ld.fidelity``'s exact inverse at pixel coordinates ~600 (measured 6e-12).
SAME_MAP_TOL_PX = 1e-9

#: Formats whose files state no image size: Lensfun's ``<lens>`` gives the sensor (crop
#: factor, aspect ratio) but not the pixel count, so a camera reads back at the nominal
#: image of that sensor. The same lens at another resolution: the map agrees in units of
#: ``unit_px`` about the principal point.
NO_IMAGE_SIZE = frozenset({"lensfun"})
#: The pixel map read back at the nominal image against the written one, in the written
#: camera's pixels: round-off of pixel coordinates ~1000 through an exact inverse (the
#: Lensfun suite's WRITTEN_BACK_TOL_PX).
RESCALED_MAP_TOL_PX = 1e-9
#: fx / unit_px read back against written: one rounding in each quotient and in the
#: reader's unit (a few units in the last place of a double).
RATIO_REL = 1e-15
#: Points of the frame grid the rescaled map is compared on.
GRID_POINTS = 2_000

WRITABLE = [f.name for f in ld.formats() if f.write]


def _sources() -> dict[str, ld.Camera]:
    pitch = (PIXEL_PITCH_MM, PIXEL_PITCH_MM)
    left = left_camera(pixel_pitch_mm=pitch, name="left")
    return {
        "opencv-sample": left,
        "pinhole": ld.Camera(left.size, left.fx, left.fy, left.cx, left.cy, pixel_pitch_mm=pitch),
    }


SOURCES = _sources()


def _file(tmp_path: Path, fmt: str) -> Path:
    """A path the format's writer takes: its fixed file name ("cameras.txt") or any name
    with its extension."""
    ext = next(e for f in ld.formats() if f.name == fmt for e in f.extensions)
    return tmp_path / (ext if not ext.startswith(".") else "camera" + ext)


def _same_model(cam: ld.Camera, back: ld.Camera, rel: float) -> None:
    a, b = cam.model, back.model
    if a is None or b is None:
        # A format that always writes its coefficients (camodocal's PINHOLE has k1 k2 p1
        # p2) reads a pinhole back with zero terms: the same camera if the same map.
        assert a is b or ld.fidelity(cam, back).max_px < SAME_MAP_TOL_PX
        return
    assert (b.registry_name, b.direction, b.layout(), b.center) == (
        a.registry_name,
        a.direction,
        a.layout(),
        a.center,
    )
    np.testing.assert_allclose(b.params, a.params, rtol=rel, atol=0.0)


@pytest.mark.parametrize("source", list(SOURCES))
@pytest.mark.parametrize("fmt", WRITABLE)
def test_written_and_read_back_is_the_same_camera(fmt: str, source: str, tmp_path: Path) -> None:
    cam = ld.convert(SOURCES[source], fmt).camera
    path = _file(tmp_path, fmt)
    ld.write(cam, path, format=fmt)
    back = ld.read(path, format=fmt)
    rel = PARAM_REL_TOL.get(fmt, EXACT_REL)
    _same_model(cam, back, rel)
    assert back.units == cam.units and back.skew == pytest.approx(cam.skew, rel=rel, abs=0.0)
    if fmt in NO_IMAGE_SIZE:
        _same_map_rescaled(cam, back)
        return
    assert back.size == cam.size
    k_back = (back.fx, back.fy, back.cx, back.cy)
    np.testing.assert_allclose(k_back, (cam.fx, cam.fy, cam.cx, cam.cy), rtol=rel, atol=0.0)
    assert back.unit_px == cam.unit_px or (
        back.unit_px is not None
        and cam.unit_px is not None
        and math.isclose(back.unit_px, cam.unit_px, rel_tol=rel)
    )


def _same_map_rescaled(cam: ld.Camera, back: ld.Camera) -> None:
    k = back.unit_px / cam.unit_px
    assert back.fx / back.unit_px == pytest.approx(cam.fx / cam.unit_px, rel=RATIO_REL)

    def to_back(q: np.ndarray) -> np.ndarray:
        return (q - [cam.cx, cam.cy]) * k + [back.cx, back.cy]

    q = cam.frame_grid(GRID_POINTS).reshape(-1, 2)
    ideal = np.asarray(cam.undistort_pixels(q))
    got = np.asarray(back.undistort_pixels(to_back(q)))
    assert np.abs(got - to_back(ideal)).max() / k < RESCALED_MAP_TOL_PX


def test_every_writable_format_is_in_the_suite() -> None:
    # The list comes from the registry; this pins that it is the registry's whole list of
    # writers (a format whose rows hide its writer would drop out unseen).
    from lensdist.formats import table

    assert WRITABLE == [f.name for f in table().values() if f.writable]
    assert len(WRITABLE) >= 15 and "opencv-yaml" in WRITABLE and "colmap-bin" in WRITABLE
