"""Every registered model by name: ``ld.model(name, params)`` and the registry's facts."""

from __future__ import annotations

from collections.abc import Sequence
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
    return {
        name: ModelInfo(name, summary, tuple(keys), direction)
        for name, summary, keys, direction in _core.models()
    }


def model(
    name: str,
    params: Sequence[float],
    direction: str | None = None,
    center: Sequence[float] | None = None,
    layout: dict[str, int] | None = None,
) -> Model:
    """The registered model ``name`` with parameter vector ``params`` (in the order of
    docs/models.md), its default direction unless ``direction`` is given, and an optional
    centre of distortion in the caller's coordinates.

    The layout follows from the count for every model but ``brown``, whose ``params`` are
    read as OpenCV's 4, 5, 8, 12 or 14 coefficients (``ld.Brown`` takes the general form).
    """
    info = registry().get(name)
    if info is None:
        raise ValueError(f"unknown model {name!r}; the registered models are {list(registry())}")
    d = check_direction(direction or info.default_direction)
    values = as_coeffs(params, f"{name} params")
    if name == "brown":
        if center is not None:
            raise ValueError("brown: give normalized coordinates; a centre is not supported here")
        return Brown.from_opencv(values, direction=d)
    counts = dict(layout) if layout is not None else _core.layout_for(name, len(values))
    c = None if center is None else tuple(as_coeffs(center, f"{name} center"))
    return RegistryModel(name, counts, values, d, c)  # type: ignore[arg-type]
