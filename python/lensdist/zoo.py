"""Every registered model by name: ``ld.model(name, params)`` and the registry's facts."""

from __future__ import annotations

import difflib
import functools
from collections.abc import Mapping, Sequence
from dataclasses import dataclass

from . import _core
from ._arrays import as_coeffs
from ._model import Model, RegistryModel, check_direction
from .brown import Brown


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


def describe(value: object) -> str:
    """What ``value`` is, for a message saying it is the wrong thing: a model by its registry
    name ("a eucm model": the class behind ``ld.model`` is no concern of the caller's), any
    other value by its type ("list")."""
    if isinstance(value, Model):
        return f"a {value.registry_name} model"
    return type(value).__name__


def model_info(name: str, what: str = "") -> ModelInfo:
    """The registry line of ``name``; :func:`unknown_model`'s error when there is none."""
    info = _registry().get(name)
    if info is None:
        raise unknown_model(name, what)
    return info


def model(
    name: str,
    params: Sequence[float],
    direction: str | None = None,
    center: Sequence[float] | None = None,
    layout: Mapping[str, int] | None = None,
) -> Model:
    """The registered model ``name`` with parameter vector ``params`` in the core's order
    (docs/models.md), its default direction unless ``direction`` is given, and an optional
    centre of distortion in the caller's coordinates: ``model(m.name, m.params,
    m.direction, m.center, m.layout()) == m`` for every model.

    The layout follows from the count unless ``layout`` is given. For ``brown`` the count
    is read as a radial model (1 to 3 values) or as the groups of OpenCV's 4, 5, 8, 12 or
    14 coefficients in the core's order (k…, d…, p…, s…, τx, τy); other counts need
    ``layout``, and OpenCV's own order goes through ``ld.Brown.from_opencv``.
    """
    info = model_info(name)
    d = check_direction(direction or info.default_direction)
    values = as_coeffs(params, f"{name} params")
    c = None if center is None else tuple(as_coeffs(center, f"{name} center"))
    if name == "brown":
        b = Brown.from_params(values, layout, direction=d)
        if c is None:
            return b
        # Brown's dataclass has no centre; a registry model carries it (as ld.fit does).
        return RegistryModel("brown", b.layout(), values, d, c)  # type: ignore[arg-type]
    counts = dict(layout) if layout is not None else _core.layout_for(name, len(values))
    return RegistryModel(name, counts, values, d, c)  # type: ignore[arg-type]
