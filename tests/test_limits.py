"""No panic, no leak, no hang: requests past what the core supports are ValueErrors, and
repeated calls do not accumulate threads (issue #9, part 2)."""

from __future__ import annotations

import os
import time

import numpy as np
import pytest

import lensdist as ld
from lensdist._model import RegistryModel


def test_huge_series_order_is_a_value_error():
    with pytest.raises(ValueError, match="order: at most"):
        ld.inverse_series([0.1], 2**62)


def test_huge_symbolic_requests_are_refused_before_any_work():
    with pytest.raises(ValueError, match="order: at most"):
        ld.inverse_series_symbolic(10**9)
    with pytest.raises(ValueError, match="terms"):
        ld.inverse_series_symbolic(200, n_coeffs=6)


@pytest.mark.parametrize("count", [2**63, 2**40, 5000])
def test_huge_layout_counts_are_a_value_error(count):
    with pytest.raises(ValueError, match="layout group"):
        RegistryModel("radial", {"k": count}, [0.1])


def test_absurd_thread_counts_are_a_value_error():
    m = ld.Brown(k=[0.1])
    for threads in (10**6, 1025):
        with pytest.raises(ValueError, match="threads: at most 1024"):
            m.undistort(np.zeros((10, 2)), threads=threads)
        with pytest.raises(ValueError, match="threads: at most 1024"):
            m.jacobian(np.zeros((10, 2)), threads=threads)


def _os_threads() -> int:
    return len(os.listdir("/proc/self/task"))


@pytest.mark.skipif(not os.path.isdir("/proc/self/task"), reason="counts threads through /proc")
def test_distinct_thread_counts_do_not_accumulate_pools():
    m = ld.Brown(k=[0.1, 0.01])
    # Large enough to be split across the pool (small calls run on the caller's thread).
    q = np.random.default_rng(0).uniform(-0.5, 0.5, (40_000, 2))
    base = _os_threads()
    for threads in range(2, 66):
        m.undistort(q, threads=threads)
    # At most 4 pools (62..65 threads) are kept, not the 2,144 threads of every pool ever
    # built; a dropped pool's threads exit on their own, so give them a moment.
    kept = 62 + 63 + 64 + 65
    deadline = time.monotonic() + 10
    while _os_threads() - base > kept and time.monotonic() < deadline:
        time.sleep(0.05)
    assert _os_threads() - base <= kept
