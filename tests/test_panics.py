"""No Rust panic reaches Python as ``pyo3_runtime.PanicException`` (issue #21, point 4).

Outputs the core cannot allocate are NumPy's ``MemoryError``, before any kernel runs; any
other panic in the core is a ``RuntimeError`` naming it, from the bindings' one boundary.
The allocation cases run in a child process under an address-space limit (``ulimit -v``),
so the machine's memory is never at stake and a crash would show as the child's exit code.
"""

from __future__ import annotations

import json
import resource
import subprocess
import sys

import pytest

import lensdist as ld
from lensdist import _core

#: The child's address-space limit, the issue's ``ulimit -v 1500000`` (KiB): room for
#: Python, NumPy and the extension, not for a 20000 × 15000 map (2.4 GB of float32).
ADDRESS_SPACE = 1_500_000 * 1024

CHILD = """
import json
import numpy as np
import lensdist as ld

big = ld.Camera(size=(20000, 15000), fx=9000.0, fy=9000.0, cx=10000.0, cy=7500.0,
                model=ld.Brown(k=[-0.1, 0.02]))
small = ld.Camera(size=(64, 48), fx=60.0, fy=60.0, cx=32.0, cy=24.0, model=ld.Brown(k=[-0.1]))
# An output 60000 x 40000 (2.4 GB) from a small image: the fused remap allocates it.
huge = ld.Camera(size=(60000, 40000), fx=60.0, fy=60.0, cx=30000.0, cy=20000.0)
# (k1 > 0: no fold anywhere, so the camera is valid over its whole wide frame.)
huge_lens = ld.Camera(size=(60000, 40000), fx=60.0, fy=60.0, cx=30000.0, cy=20000.0,
                      model=ld.Brown(k=[0.01]))
image = np.zeros((48, 64), np.uint8)
calls = {
    "undistort_map": lambda: ld.undistort_map(big),
    "distort_map": lambda: ld.distort_map(big),
    "undistort_image": lambda: ld.undistort_image(image, small, huge),
    # (distort_image's image is the pinhole's; its output the lens camera's frame.)
    "distort_image": lambda: ld.distort_image(image, huge_lens, small.pinhole()),
}
out = {}
for name, call in calls.items():
    try:
        call()
        out[name] = [False, "returned", ""]
    except BaseException as e:  # what reaches Python, whatever it is
        kind = type(e).__module__ + "." + type(e).__name__
        out[name] = [isinstance(e, MemoryError), kind, str(e)]
# Memory is back after each failure: a small call still works in the same process.
out["after"] = float(ld.undistort_map(small)[0, 0, 0])
print(json.dumps(out))
"""


def _limit_address_space() -> None:
    resource.setrlimit(resource.RLIMIT_AS, (ADDRESS_SPACE, ADDRESS_SPACE))


def test_outputs_that_do_not_fit_are_memory_errors() -> None:
    proc = subprocess.run(
        [sys.executable, "-c", CHILD],
        capture_output=True,
        text=True,
        preexec_fn=_limit_address_space,
        timeout=300,
    )
    assert proc.returncode == 0, proc.stderr[-3000:]
    got = json.loads(proc.stdout)
    for name in ("undistort_map", "distort_map", "undistort_image", "distort_image"):
        is_memory_error, kind, message = got[name]
        # (NumPy raises its own subclass of MemoryError.)
        assert is_memory_error, (name, kind, message)
    # NumPy's message names the shape and the bytes it could not have.
    assert "(15000, 20000, 2)" in got["undistort_map"][2], got["undistort_map"][2]
    assert "(40000, 60000, 1)" in got["undistort_image"][2], got["undistort_image"][2]
    assert "PanicException" not in proc.stderr and "panicked" not in proc.stderr, proc.stderr[
        -3000:
    ]
    small = ld.Camera(size=(64, 48), fx=60.0, fy=60.0, cx=32.0, cy=24.0, model=ld.Brown(k=[-0.1]))
    assert got["after"] == float(ld.undistort_map(small)[0, 0, 0])


def test_a_panic_in_the_core_is_a_runtime_error() -> None:
    with pytest.raises(RuntimeError, match=r"^lensdist core failed: boom at 21$"):
        _core._test_panic("boom at 21")
    # The interpreter and the extension carry on.
    assert ld.Brown(k=[-0.1]).distort([[0.1, 0.0]])[0, 0] == pytest.approx(0.1 * (1 - 0.1 * 0.01))
