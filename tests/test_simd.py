"""The batch inverse on each vector instruction set the dispatch may pick.

Each instruction set runs its own compiled kernel with its own block width (16 lanes under
AVX-512, 8 otherwise); LENSDIST_SIMD caps the choice, so on one machine every narrower
path can be run and held to the same answers.
"""

from __future__ import annotations

import json
import os
import subprocess
import sys

import numpy as np
import pytest

import lensdist as ld

LEVELS = ["baseline", "avx2", "avx512"]
# Two kernels stop at different round-off-sized iterates (a block may keep its unpolished
# last iterate): both are within the 1e-12 round-trip bound of the exact preimage.
SAME_POINT_TOL = 2e-12

CHILD = """
import json, sys
import numpy as np
import lensdist as ld
q = np.array(json.loads(sys.stdin.read()))
from lensdist import _core
from lensdist._model import RegistryModel
# The Azure Kinect rational camera of the shared Rust suite and the benchmark.
kinect = [e for e in _core.examples("brown") if e[0] == "kinect-rational-8"]
_, direction, layout, params, _ = kinect[0]
m = RegistryModel("brown", layout, params, direction)
x, info = m.undistort(q, return_info=True, threads=1)
print(json.dumps({"simd": ld.simd(), "x": np.nan_to_num(x, nan=1e300).tolist(),
                  "converged": info.converged.tolist()}))
"""


def _run(level: str, q: np.ndarray) -> dict:
    env = dict(os.environ, LENSDIST_SIMD=level)
    out = subprocess.run(
        [sys.executable, "-c", CHILD],
        input=json.dumps(q.tolist()),
        env=env,
        capture_output=True,
        text=True,
        check=True,
    )
    return json.loads(out.stdout)


def test_simd_names_an_instruction_set() -> None:
    assert ld.simd() in LEVELS


@pytest.mark.parametrize("level", LEVELS)
def test_every_instruction_set_gives_the_same_inverse(level: str) -> None:
    rng = np.random.default_rng(7)
    q = rng.uniform(-1.2, 1.2, (997, 2))  # not a multiple of any block width
    q[3] = np.nan
    q[100] = [500.0, 0.0]  # its preimages lie past the fold (radius 189)
    got = _run(level, q)
    # The cap never raises the level above what the CPU has.
    assert LEVELS.index(got["simd"]) <= LEVELS.index(level)
    ref = _run("avx512", q)
    assert got["converged"] == ref["converged"]
    conv = np.array(ref["converged"])
    assert not conv[3] and not conv[100] and conv.sum() == len(q) - 2
    a, b = np.array(got["x"]), np.array(ref["x"])
    assert np.abs(a[conv] - b[conv]).max() <= SAME_POINT_TOL
    assert (a[~conv] == 1e300).all()
