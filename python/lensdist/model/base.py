"""What every model shares: evaluation, inversion, Jacobians and the invertible domain,
all run by the Rust core from the model's registry name, layout and parameter vector."""

from __future__ import annotations

import math
import re
from abc import ABC, abstractmethod
from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field
from typing import Any, ClassVar, Literal, overload

import numpy as np
from numpy.typing import NDArray

from .. import _core
from .arrays import Points, as_coeffs, as_points, resolve_threads
from .info import PointInfo

DIRECTIONS = ("distortion", "correction")
Affine = tuple[float, float, float, float, float, float]

#: Newton steps allowed per point; inside the domain it needs 3 to 6.
DEFAULT_MAX_ITERATIONS = 100


def compose(outer: Affine | None, inner: Affine | None) -> Affine | None:
    """The affine map ``outer ∘ inner`` (``None`` is the identity)."""
    if inner is None:
        return outer
    if outer is None:
        return inner
    a, b = outer, inner
    return (
        a[0] * b[0] + a[1] * b[3],
        a[0] * b[1] + a[1] * b[4],
        a[0] * b[2] + a[1] * b[5] + a[2],
        a[3] * b[0] + a[4] * b[3],
        a[3] * b[1] + a[4] * b[4],
        a[3] * b[2] + a[4] * b[5] + a[5],
    )


def shift(dx: float, dy: float) -> Affine:
    return (1.0, 0.0, dx, 0.0, 1.0, dy)


#: ``CoreModel.param_specs()`` by (family, direction, sorted layout), filled as models
#: are made (a handful of layouts in any process).
_PARAM_SPECS: dict[tuple[str, str, tuple[tuple[str, int], ...]], tuple[tuple[str, str], ...]] = {}


def check_direction(direction: str) -> str:
    if direction not in DIRECTIONS:
        raise ValueError(f'direction must be "distortion" or "correction", got {direction!r}')
    return direction


class Model(ABC):
    """Base of the model dataclasses.

    A *distortion* model's own formula maps ideal → distorted points (OpenCV, Metashape,
    COLMAP); a *correction* model's maps distorted → ideal (PhotoModeler). ``distort`` and
    ``undistort`` pick the formula or its exact inverse accordingly.
    """

    registry_name: ClassVar[str]
    direction: str
    #: The centre of distortion in the caller's coordinates; ``None`` is the origin. The
    #: model's formula runs on coordinates relative to it.
    center: tuple[float, float] | None = None

    # What each model class gives (Brown from its groups, RegistryModel from its fields);
    # the rest of the class is built on these two. Abstract: a class without them cannot
    # be made.
    @abstractmethod
    def layout(self) -> dict[str, int]:
        """The size of each parameter group, as the core's registry names them."""

    @property
    @abstractmethod
    def params(self) -> NDArray[np.float64]:
        """The parameter vector, in the core's order."""

    def _spec(self) -> tuple[str, str, dict[str, int], list[float]]:
        return (self.registry_name, self.direction, self.layout(), [float(v) for v in self.params])

    def _validate(self) -> None:
        # The core checks the layout; its message names the group at fault. The built
        # model is kept: every later call reuses it instead of rebuilding it.
        spec = self._spec()
        try:
            kernel = _core.CoreModel(*spec)
        except (ValueError, OverflowError) as e:
            # The core's message names the model and the group at fault, in the user's
            # terms; the Python class (Brown, RegistryModel) is no concern of theirs.
            raise ValueError(str(e)) from None
        object.__setattr__(self, "_kernel", kernel)
        # The names and units depend on the family, direction and layout only: asked of the
        # core once per layout, not once per model (a file of many cameras makes many).
        key = (spec[0], spec[1], tuple(sorted(spec[2].items())))
        specs = _PARAM_SPECS.get(key)
        if specs is None:
            specs = _PARAM_SPECS[key] = tuple(kernel.param_specs())
        object.__setattr__(self, "_param_specs", specs)

    def _core_model(self) -> Any:
        kernel = self.__dict__.get("_kernel")
        if kernel is None:  # unpickled: the built model does not travel
            kernel = _core.CoreModel(*self._spec())
            object.__setattr__(self, "_kernel", kernel)
        return kernel

    def __getstate__(self) -> dict[str, Any]:
        return {k: v for k, v in self.__dict__.items() if k != "_kernel"}

    @property
    def param_names(self) -> tuple[str, ...]:
        """Names of ``params``, in order."""
        return tuple(n for n, _ in self._param_specs_cached)

    @property
    def param_units(self) -> tuple[str, ...]:
        """Units of ``params``, with L the unit of the coordinates (normalized, mm, px)."""
        return tuple(u for _, u in self._param_specs_cached)

    def rescaled(self, lam: float) -> Model:
        """The same lens in coordinates ``lam`` times larger (mm instead of normalized
        units: ``lam`` = f in mm): a parameter in L^n is multiplied by ``lam``^-n… read
        from its unit, so the result maps ``lam·x`` to ``lam·f(x)``. Exact up to one
        rounding per parameter. Raises ``ValueError`` for a model with a parameter that does
        not scale with length and is non-zero (an angle, Lensfun's normalized terms)."""
        if not (isinstance(lam, int | float) and math.isfinite(lam) and lam > 0):
            raise ValueError(f"rescaled: expected a positive finite scale, got {lam!r}")
        powers = []
        for name, unit, v in zip(self.param_names, self.param_units, self.params, strict=True):
            m = re.fullmatch(r"L\^(-?\d+)", unit)
            if m is None:
                if v != 0.0:
                    raise ValueError(
                        f"{self.registry_name}: {name} (unit {unit}) does not scale with the "
                        "coordinates' unit, so the model cannot be rescaled exactly"
                    )
                powers.append(0)
            else:
                powers.append(int(m.group(1)))
        # A parameter in L^n multiplies x^-n... with x' = lam·x it becomes k·lam^n.
        values = [float(v) * float(lam) ** p for p, v in zip(powers, self.params, strict=True)]
        center = None if self.center is None else (self.center[0] * lam, self.center[1] * lam)
        return self._rebuilt(values, center)

    def _rebuilt(self, values: list[float], center: tuple[float, float] | None) -> Model:
        """The same family, direction and layout with other parameters and centre (what
        ``ld.model(m.name, values, m.direction, center, m.layout())`` makes)."""
        return RegistryModel(self.registry_name, self.layout(), values, self.direction, center)

    @property
    def _param_specs_cached(self) -> tuple[tuple[str, str], ...]:
        specs: tuple[tuple[str, str], ...] = self.__dict__["_param_specs"]
        return specs

    @property
    def invertible_radius(self) -> float:
        """Radius of the largest centred disk on which the model's own formula is
        invertible (its Jacobian determinant stays positive), in the model's units; past it
        lies the fold. ``inf`` when it never folds."""
        # The built model computes it once and keeps it.
        return float(self._core_model().invertible_radius())

    # --- maps -----------------------------------------------------------------------------

    @overload
    def direct(
        self, xy: Any, *, return_info: Literal[False] = ..., threads: int | None = ...
    ) -> Points: ...
    @overload
    def direct(
        self, xy: Any, *, return_info: Literal[True], threads: int | None = ...
    ) -> tuple[Points, PointInfo]: ...
    def direct(
        self, xy: Any, *, return_info: bool = False, threads: int | None = None
    ) -> Points | tuple[Points, PointInfo]:
        """The model's own formula applied to ``(..., 2)`` points."""
        return self._map(xy, inverse=False, return_info=return_info, threads=threads)

    @overload
    def inverse(
        self, xy: Any, *, return_info: Literal[False] = ..., threads: int | None = ...
    ) -> Points: ...
    @overload
    def inverse(
        self, xy: Any, *, return_info: Literal[True], threads: int | None = ...
    ) -> tuple[Points, PointInfo]: ...
    def inverse(
        self, xy: Any, *, return_info: bool = False, threads: int | None = None
    ) -> Points | tuple[Points, PointInfo]:
        """The exact inverse of the model's formula; NaN where there is no preimage inside
        the invertible domain (see ``info``)."""
        return self._map(xy, inverse=True, return_info=return_info, threads=threads)

    @overload
    def distort(
        self, xy: Any, *, return_info: Literal[False] = ..., threads: int | None = ...
    ) -> Points: ...
    @overload
    def distort(
        self, xy: Any, *, return_info: Literal[True], threads: int | None = ...
    ) -> tuple[Points, PointInfo]: ...
    def distort(
        self, xy: Any, *, return_info: bool = False, threads: int | None = None
    ) -> Points | tuple[Points, PointInfo]:
        """Ideal → distorted, ``(..., 2)`` float64 in the model's units (normalized
        coordinates for OpenCV-style models)."""
        inverse = self.direction == "correction"
        return self._map(xy, inverse=inverse, return_info=return_info, threads=threads)

    @overload
    def undistort(
        self, xy: Any, *, return_info: Literal[False] = ..., threads: int | None = ...
    ) -> Points: ...
    @overload
    def undistort(
        self, xy: Any, *, return_info: Literal[True], threads: int | None = ...
    ) -> tuple[Points, PointInfo]: ...
    def undistort(
        self, xy: Any, *, return_info: bool = False, threads: int | None = None
    ) -> Points | tuple[Points, PointInfo]:
        """Distorted → ideal, ``(..., 2)`` float64; NaN where the point has no ideal
        position inside the invertible domain."""
        inverse = self.direction == "distortion"
        return self._map(xy, inverse=inverse, return_info=return_info, threads=threads)

    def jacobian(self, xy: Any, wrt: str = "point", threads: int | None = None) -> Points:
        """Jacobian of the model's own formula: ``(..., 2, 2)`` with respect to the point
        (``wrt="point"``) or ``(..., 2, P)`` with respect to ``params`` (``wrt="params"``)."""
        flat, shape = as_points(xy)
        if self.center is not None:
            flat = flat - np.asarray(self.center)
        out = self._core_model().jacobian(flat, wrt, resolve_threads(threads))
        cols = 2 if wrt == "point" else len(self.params)
        return np.asarray(out).reshape((*shape[:-1], 2, cols))

    def _map_image(
        self,
        width: int,
        height: int,
        *,
        inverse: bool,
        threads: int | None,
        pre: Affine | None = None,
        post: Affine | None = None,
        max_iterations: int = DEFAULT_MAX_ITERATIONS,
    ) -> tuple[NDArray[np.float32], int]:
        """What :meth:`_map` gives every pixel (column, row) of a ``width`` × ``height``
        image, as a float32 (height, width, 2) array, built by the core row by row; and the
        number of NaN pixels."""
        nthreads = resolve_threads(threads)
        if self.center is not None:
            cx, cy = self.center
            pre = compose(shift(-cx, -cy), pre)
            post = compose(post, shift(cx, cy))
        return self._core_model().map_image(
            width, height, inverse, nthreads, pre=pre, post=post, max_iterations=max_iterations
        )

    def _remap_image(
        self,
        src: NDArray[Any],
        width: int,
        height: int,
        *,
        inverse: bool,
        threads: int | None,
        pre: Affine | None,
        post: Affine | None,
        resample: tuple[str, float, str, float],
        max_iterations: int = DEFAULT_MAX_ITERATIONS,
    ) -> tuple[NDArray[Any], int]:
        """``src`` ((H, W, C)) resampled at what :meth:`_map_image` gives each pixel of a
        ``width`` × ``height`` image, the map computed chunk by chunk in the core (never
        whole in memory); and the number of pixels with no source. ``resample`` is
        (interpolation, cubic_a, border, fill)."""
        nthreads = resolve_threads(threads)
        if self.center is not None:
            cx, cy = self.center
            pre = compose(shift(-cx, -cy), pre)
            post = compose(post, shift(cx, cy))
        return self._core_model().remap_image(
            src, width, height, inverse, nthreads, pre, post, max_iterations, *resample
        )

    def _map(
        self,
        xy: Any,
        *,
        inverse: bool,
        return_info: bool,
        threads: int | None,
        pre: Affine | None = None,
        post: Affine | None = None,
        what: str = "xy",
        max_iterations: int = DEFAULT_MAX_ITERATIONS,
    ) -> Points | tuple[Points, PointInfo]:
        flat, shape = as_points(xy, what)
        nthreads = resolve_threads(threads)
        if self.center is not None:
            cx, cy = self.center
            pre = compose(shift(-cx, -cy), pre)
            post = compose(post, shift(cx, cy))
        kernel = self._core_model()
        if inverse:
            out, flags = kernel.inverse(
                flat, nthreads, max_iterations, pre=pre, post=post, with_info=return_info
            )
        else:
            out, flags = kernel.direct(flat, nthreads, pre=pre, post=post, with_info=return_info)
        result = out.reshape(shape)
        if not return_info:
            return result
        lead = shape[:-1]
        status, iterations, residual = flags
        info = PointInfo(
            status=status.reshape(lead),
            iterations=iterations.reshape(lead),
            residual=residual.reshape(lead),
        )
        return result, info


@dataclass(frozen=True)
class RegistryModel(Model):
    """Any registered model from its registry name, layout and flat parameter vector —
    what the generic test suite and conversions use when no named dataclass is needed."""

    name: str
    layout_counts: Mapping[str, int]
    values: Sequence[float]
    direction: str = "distortion"
    center: tuple[float, float] | None = None
    _param_specs: Any = field(default=None, init=False, repr=False, compare=False)

    def __post_init__(self) -> None:
        object.__setattr__(self, "layout_counts", dict(self.layout_counts))
        object.__setattr__(self, "values", as_coeffs(self.values, f"{self.name} params"))
        check_direction(self.direction)
        if self.center is not None:
            c = as_coeffs(self.center, f"{self.name} center")
            if len(c) != 2:
                raise ValueError(f"{self.name} center: expected (cx, cy), got {len(c)} values")
            object.__setattr__(self, "center", (c[0], c[1]))
        self._validate()

    @property
    def registry_name(self) -> str:  # type: ignore[override]
        return self.name

    def layout(self) -> dict[str, int]:
        return dict(self.layout_counts)

    @property
    def params(self) -> NDArray[np.float64]:
        return np.array(self.values, np.float64)

    def __hash__(self) -> int:
        return hash(
            (self.name, tuple(sorted(self.layout_counts.items())), self.values, self.center)
        )
