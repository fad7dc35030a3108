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
#: The names LENSDIST_SIMD takes for each level (``scalar``: the issue's name for the path
#: without AVX, the same kernel as ``baseline``).
NAMES = {
    "scalar": "baseline",
    "baseline": "baseline",
    "sse2": "baseline",
    "avx2": "avx2",
    "avx512": "avx512",
}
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


def _child(level: str, q: np.ndarray) -> subprocess.CompletedProcess[str]:
    env = dict(os.environ, LENSDIST_SIMD=level)
    return subprocess.run(
        [sys.executable, "-c", CHILD],
        input=json.dumps(q.tolist()),
        env=env,
        capture_output=True,
        text=True,
        check=True,
    )


def _run(level: str, q: np.ndarray) -> dict:
    return json.loads(_child(level, q).stdout)


def test_simd_names_an_instruction_set() -> None:
    assert ld.simd() in LEVELS


@pytest.mark.parametrize("level", ["scalar", *LEVELS])
def test_every_instruction_set_gives_the_same_inverse(level: str) -> None:
    rng = np.random.default_rng(7)
    q = rng.uniform(-1.2, 1.2, (997, 2))  # not a multiple of any block width
    q[3] = np.nan
    q[100] = [500.0, 0.0]  # its preimages lie past the fold (radius 189)
    got = _run(level, q)
    # The cap never raises the level above what the CPU has.
    assert LEVELS.index(got["simd"]) <= LEVELS.index(NAMES[level])
    ref = _run("avx512", q)
    assert got["converged"] == ref["converged"]
    conv = np.array(ref["converged"])
    assert not conv[3] and not conv[100] and conv.sum() == len(q) - 2
    a, b = np.array(got["x"]), np.array(ref["x"])
    assert np.abs(a[conv] - b[conv]).max() <= SAME_POINT_TOL
    assert (a[~conv] == 1e300).all()


def test_an_unknown_name_is_reported_and_caps_nothing() -> None:
    # A typo (or the wrong case) must not silently run another path than the one asked
    # for: the core says so once on stderr and runs the widest, as with no cap at all.
    q = np.array([[0.1, 0.2], [0.3, -0.4]])
    bad = _child("AVX2", q)
    assert bad.stderr.count("LENSDIST_SIMD") == 1, bad.stderr
    assert (
        'lensdist: warning: LENSDIST_SIMD="AVX2" is not one of scalar, baseline, sse2, avx2, avx512'
        in bad.stderr
    )
    # (The widest, as an empty value gives it: this process may run under a cap itself.)
    assert json.loads(bad.stdout)["simd"] == _run("", q)["simd"]
    # A known name says nothing.
    assert "LENSDIST_SIMD" not in _child("scalar", q).stderr
