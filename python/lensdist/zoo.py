"""Every registered model by name: ``ld.model(name, params)`` and the registry's facts."""

from __future__ import annotations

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
    info = _registry().get(name)
    if info is None:
        raise ValueError(f"unknown model {name!r}; the registered models are {list(registry())}")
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
