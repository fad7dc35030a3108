"""The registry's names: what the core registers (``ld.registry()``), each model's line,
and the one error for a name it does not have — a leaf of the model layer, so that the
family table and the lookups ask it without importing each other."""

from __future__ import annotations

import difflib
import functools
from dataclasses import dataclass

from .. import _core


@dataclass(frozen=True)
class ModelInfo:
    """A registry line: the name, a one-line summary, the layout groups and the direction
    the model's formula is usually given in."""

    name: str
    summary: str
    layout_keys: tuple[str, ...]
    default_direction: str


def registry() -> dict[str, ModelInfo]:
    return dict(_registry())


@functools.cache
def _registry() -> dict[str, ModelInfo]:
    # The core's table is fixed for the process: built once, not once per model made (a
    # reader of many cameras makes many).
    return {
        name: ModelInfo(name, summary, tuple(keys), direction)
        for name, summary, keys, direction in _core.models()
    }


#: How many close names an unknown model's message suggests; difflib's similarity cut-off
#: (0.6, its default) keeps "brwn" → "brown" and "ma10" → "ma0", "ma1" without listing the
#: whole zoo for a name that is like none.
CLOSE_MATCHES = 3


def unknown_model(name: str, what: str = "") -> ValueError:
    """The one error for a model name the registry does not have, whoever asks (``what``
    is the asking function, as in ``"fit: unknown model 'brwn'"``): the quoted name first,
    then the close matches, then every registered name."""
    names = list(_registry())
    close = difflib.get_close_matches(str(name), names, n=CLOSE_MATCHES)
    hint = f" (did you mean {' or '.join(repr(c) for c in close)}?)" if close else ""
    prefix = f"{what}: " if what else ""
    return ValueError(f"{prefix}unknown model {name!r}{hint}; the registered models are {names}")


def model_info(name: str, what: str = "") -> ModelInfo:
    """The registry line of ``name``; :func:`unknown_model`'s error when there is none."""
    info = _registry().get(name)
    if info is None:
        raise unknown_model(name, what)
    return info
