"""Readers that make millions of objects run with Python's cyclic garbage collector paused.

The collector runs every ~700 new container objects and walks the older generations as
they grow: a reader building a tree of millions of scalars, or 700,000 cameras, spends a
quarter or more of its time there (200,000 COLMAP cameras of their own: 13.1 s → 9.9 s),
finding nothing, since what a reader makes has no cycles to free. The collector's state is
restored on the way out, exceptions included; reference counting frees memory as always.
"""

from __future__ import annotations

import functools
import gc
from collections.abc import Callable
from typing import ParamSpec, TypeVar

P = ParamSpec("P")
R = TypeVar("R")


def without_gc(fn: Callable[P, R]) -> Callable[P, R]:
    """``fn`` with the cyclic collector paused while it runs (nested calls keep it paused)."""

    @functools.wraps(fn)
    def run(*args: P.args, **kwargs: P.kwargs) -> R:
        was = gc.isenabled()
        gc.disable()
        try:
            return fn(*args, **kwargs)
        finally:
            if was:
                gc.enable()

    return run
