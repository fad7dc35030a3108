"""Every registered model by name: ``ld.model(name, params)`` and the registry's facts."""

from __future__ import annotations

from collections.abc import Mapping, Sequence

from .. import _core
from .arrays import as_coeffs
from .base import Model, RegistryModel, check_direction
from .brown import Brown

# The names' facts live in .names (a leaf the family table asks too); here for the callers
# of ``lensdist.zoo``'s names.
from .names import (
    CLOSE_MATCHES,
    ModelInfo,
    _registry,
    model_info,
    registry,
    unknown_model,
)


def describe(value: object) -> str:
    """What ``value`` is, for a message saying it is the wrong thing: a model by its registry
    name ("a eucm model": the class behind ``ld.model`` is no concern of the caller's), any
    other value by its type ("list")."""
    if isinstance(value, Model):
        return f"a {value.registry_name} model"
    return type(value).__name__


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


__all__ = [
    "CLOSE_MATCHES",
    "ModelInfo",
    "_registry",
    "describe",
    "model",
    "model_info",
    "registry",
    "unknown_model",
]
