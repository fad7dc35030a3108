"""What many test files share: the data paths and OpenCV's sample camera.

Plain constants imported by name (``from _fixtures import FORMATS_DATA, LEFT_D``), not
pytest fixtures in conftest.py, because most uses are at module level — in
``@pytest.mark.parametrize`` lists, in other module constants, in the argument lists of
subprocess calls — where a fixture cannot reach; a fixture would need a second spelling
of the same fact for those. Test files already import each other this way (pytest puts
``tests/`` on ``sys.path``: there is no ``tests/__init__.py``).
"""

from __future__ import annotations

from collections.abc import Callable
from pathlib import Path
from typing import Any

import lensdist as ld
from lensdist.formats import FormatError

#: The repository root, ``tests/`` and the files beside the tests.
ROOT = Path(__file__).resolve().parent.parent
TESTS = ROOT / "tests"
DATA = TESTS / "data"
#: One folder per tool (``DATA_FORMATS / "colmap"``), the camera files of each format.
DATA_FORMATS = DATA / "formats"
EXAMPLES = ROOT / "examples"
#: Where the lensdist under test was imported from (the source tree with its built core, or
#: site-packages after pip install: a clean clone's python/ has no core), for the
#: PYTHONPATH of child processes.
PACKAGE_ROOT = Path(ld.__file__).resolve().parent.parent

# --- OpenCV's sample camera ---------------------------------------------------------------
# OpenCV's own calibration of its sample chessboard images, samples/data/left_intrinsics.yml
# (as in examples/left_intrinsics.yml and tests/data/formats/opencv/left_intrinsics.yml).

#: The file as the README uses it.
LEFT_YML = EXAMPLES / "left_intrinsics.yml"
#: The same file among the format samples (byte for byte the same).
LEFT_YML_DATA = DATA_FORMATS / "opencv" / "left_intrinsics.yml"
#: Its image size, (width, height).
LEFT_SIZE = (640, 480)
#: fx, fy, cx, cy as the file holds them.
LEFT_K = (535.91573396163199, 535.91573396163199, 342.28315473308373, 235.57082909788173)
#: Its five distortion coefficients in OpenCV's order (k1, k2, p1, p2, k3), as in the file.
LEFT_D = (
    -2.6637260909660682e-01,
    -3.8588898922304653e-02,
    1.7831947042852964e-03,
    -2.8122100441115472e-04,
    2.3839153080878486e-01,
)
#: The same camera rounded as the README prints it and the command-line tests type it
#: (``--K 535.9157 535.9157 342.2832 235.5708 --opencv -0.266373 …``): the figures the
#: tests assert were computed from these, so they stay as typed.
LEFT_K_TYPED = (535.9157, 535.9157, 342.2832, 235.5708)
LEFT_D_TYPED = (-0.266373, -0.038589, 0.001783, -0.000281, 0.238392)
#: Its radial terms as typed, k1 k2 k3.
LEFT_RADIAL_TYPED = (LEFT_D_TYPED[0], LEFT_D_TYPED[1], LEFT_D_TYPED[4])
#: K as typed, a 3 × 3 camera matrix.
LEFT_MATRIX_TYPED = (
    (LEFT_K_TYPED[0], 0.0, LEFT_K_TYPED[2]),
    (0.0, LEFT_K_TYPED[1], LEFT_K_TYPED[3]),
    (0.0, 0.0, 1.0),
)


def left_camera(**kw) -> ld.Camera:
    """The sample camera at the file's full precision; ``kw`` goes to ``ld.Camera``."""
    fx, fy, cx, cy = LEFT_K
    return ld.Camera(LEFT_SIZE, fx, fy, cx, cy, model=ld.Brown.from_opencv(LEFT_D), **kw)


def answer_or_error(read: Callable[[], Any]) -> Any:
    """``read()``'s answer, or its ``FormatError`` as text: what two ways of reading one
    file are compared by (the same cameras, or the same words naming file, line, field)."""
    try:
        return read()
    except FormatError as e:
        return f"FormatError: {e}"
