"""The Brown–Conrady family (see docs/models.md#brown for the formula)."""

from __future__ import annotations

from collections.abc import Iterable, Mapping, Sequence
from dataclasses import dataclass, field
from typing import Any, ClassVar

import numpy as np
from numpy.typing import NDArray

from .arrays import as_coeffs
from .base import Model, check_direction
from .family import family_of

#: Lengths of an OpenCV distortion vector.
OPENCV_LENGTHS = (4, 5, 8, 12, 14)

#: The core's groups, in the order of ``Brown.params``.
GROUPS = ("k", "d", "p", "s", "tilt")

#: The layout ``ld.model("brown", params)`` reads from the count alone: OpenCV's vector
#: lengths as the same groups in the core's order, and 1 to 3 values as a purely radial
#: model (PhotoModeler's and Drap & Lefèvre's k1..k3); the Rust registry's table
#: (``registry::INFERRED_LAYOUTS``, via ``lensdist.model.family``). Any other layout
#: needs ``layout=``.
INFERRED_LAYOUTS: dict[int, dict[str, int]] = {
    n: dict(layout) for n, layout in family_of("brown").inferred
}


def full_layout(layout: Mapping[str, int]) -> dict[str, int]:
    """``layout`` with every group present (absent ones 0); unknown groups are an error."""
    unknown = sorted(set(layout) - set(GROUPS))
    if unknown:
        raise ValueError(f"brown layout: unknown groups {unknown}; the groups are {list(GROUPS)}")
    out = {}
    for g in GROUPS:
        n = layout.get(g, 0)
        if isinstance(n, bool) or not isinstance(n, int | np.integer) or n < 0:
            raise ValueError(f"brown layout: {g} must be a count >= 0, got {n!r}")
        out[g] = int(n)
    return out


def infer_layout(n: int) -> dict[str, int]:
    """The layout of ``n`` Brown parameters in the core's order (see ``INFERRED_LAYOUTS``)."""
    if n not in INFERRED_LAYOUTS:
        raise ValueError(
            f"brown: the layout of {n} parameters is ambiguous; give layout= "
            "(e.g. layout={'k': 4, 'p': 4}); only 1, 2, 3 (k), 4 (k2 p2), 5 (k3 p2), "
            "8 (k3 d3 p2), 12 (+ s4) and 14 (+ tilt) are inferred"
        )
    return full_layout(INFERRED_LAYOUTS[n])


@dataclass(frozen=True)
class Brown(Model):
    """Brown–Conrady in OpenCV's term order, as a distortion or a correction model.

    ``k`` radial numerator k1..kn (any n); ``p`` decentering p1, p2 (OpenCV's order), or
    p1..p4 with Metashape's (1 + p3 r² + p4 r⁴) multiplier; ``denominator`` OpenCV's
    rational terms k4, k5, k6 (here d1, d2, d3); ``s`` thin prism s1..s4; ``tilt`` OpenCV's
    τx, τy in radians. Coordinates are in the model's units (normalized for OpenCV).
    """

    k: Sequence[float] = ()
    p: Sequence[float] = ()
    denominator: Sequence[float] = ()
    s: Sequence[float] = ()
    tilt: Sequence[float] = ()
    direction: str = "distortion"
    _param_specs: Any = field(default=None, init=False, repr=False, compare=False)

    registry_name: ClassVar[str] = "brown"

    def __post_init__(self) -> None:
        for name in ("k", "p", "denominator", "s", "tilt"):
            object.__setattr__(self, name, as_coeffs(getattr(self, name), f"Brown.{name}"))
        check_direction(self.direction)
        self._validate()

    def _spec(self) -> tuple[str, str, dict[str, int], list[float]]:
        # ``params`` without its NumPy array: this runs for every Brown model made.
        values = [*self.k, *self.denominator, *self.p, *self.s, *self.tilt]
        return (self.registry_name, self.direction, self.layout(), values)

    @property
    def name(self) -> str:
        """The registry name, as ``RegistryModel.name``: ``ld.model(m.name, m.params) == m``."""
        return self.registry_name

    def layout(self) -> dict[str, int]:
        return {
            "k": len(self.k),
            "d": len(self.denominator),
            "p": len(self.p),
            "s": len(self.s),
            "tilt": len(self.tilt),
        }

    @property
    def params(self) -> NDArray[np.float64]:
        """k1..kn, d1..dm, p1, p2[, p3, p4], s1..s4, τx, τy — the core's order."""
        return np.array([*self.k, *self.denominator, *self.p, *self.s, *self.tilt], np.float64)

    def _rebuilt(self, values: list[float], center: tuple[float, float] | None) -> Model:
        # As ld.model("brown", …): the dataclass without a centre, a registry model with one.
        if center is None:
            return Brown.from_params(values, self.layout(), direction=self.direction)
        return super()._rebuilt(values, center)

    @classmethod
    def from_params(
        cls,
        params: Sequence[float],
        layout: Mapping[str, int] | None = None,
        direction: str = "distortion",
    ) -> Brown:
        """From the core's vector ``k…, d…, p…, s…, τx, τy`` (the order of ``params``);
        ``layout`` gives the group sizes, inferred from the count when omitted."""
        c = as_coeffs(params, "brown params")
        counts = infer_layout(len(c)) if layout is None else full_layout(layout)
        if sum(counts.values()) != len(c):
            given = {g: n for g, n in counts.items() if n}
            raise ValueError(
                f"brown: expected {sum(counts.values())} parameters, got {len(c)} "
                f"(the layout {given})"
            )
        groups: dict[str, tuple[float, ...]] = {}
        i = 0
        for g in GROUPS:
            groups[g], i = c[i : i + counts[g]], i + counts[g]
        return cls(
            k=groups["k"],
            denominator=groups["d"],
            p=groups["p"],
            s=groups["s"],
            tilt=groups["tilt"],
            direction=direction,
        )

    @classmethod
    def from_opencv(cls, coeffs: Any, direction: str = "distortion") -> Brown:
        """From OpenCV's ``(k1, k2, p1, p2[, k3[, k4, k5, k6[, s1, s2, s3, s4[, τx, τy]]]])``,
        flat or as the (N, 1) / (1, N) array ``cv2.calibrateCamera`` and
        ``cv2.FileStorage`` return."""
        c = as_coeffs(_opencv_vector(coeffs), "opencv coefficients")
        if len(c) not in OPENCV_LENGTHS:
            raise ValueError(
                f"opencv coefficients: expected 4, 5, 8, 12 or 14 values, got {len(c)}"
            )
        k = c[0:2] + c[4:5]
        return cls(
            k=k,
            p=c[2:4],
            denominator=c[5:8],
            s=c[8:12],
            tilt=c[12:14],
            direction=direction,
        )

    def to_opencv(self) -> tuple[float, ...]:
        """The shortest OpenCV vector (4, 5, 8, 12 or 14 values) equal to this model."""
        if len(self.k) > 3 or len(self.denominator) not in (0, 3) or len(self.p) == 4:
            raise ValueError(
                "Brown.to_opencv: OpenCV has at most k1..k3, exactly three denominator "
                f"terms and no p3/p4; this model has k={len(self.k)}, "
                f"denominator={len(self.denominator)}, p={len(self.p)}"
            )
        k = (*self.k, 0.0, 0.0, 0.0)[:3]
        p = self.p or (0.0, 0.0)
        full = (k[0], k[1], p[0], p[1], k[2], *(self.denominator or (0.0,) * 3))
        full = (*full, *(self.s or (0.0,) * 4), *(self.tilt or (0.0, 0.0)))
        for n in OPENCV_LENGTHS:
            if not any(full[n:]):
                return tuple(full[:n])
        return tuple(full)


def _browns_like(proto: Brown, rows: Iterable[tuple[tuple[float, ...], ...]]) -> list[Brown]:
    """Models like ``proto`` (its direction and group sizes) with each row's ``(k, d, p, s,
    tilt)`` tuples of floats, without ``__post_init__``: for a reader that has made
    ``proto`` with the constructor (which had the core check its layout) and checked that
    every value is a finite float of the same group sizes — all the core checks of a Brown
    model. The core's kernel is built when a model is first used (``_core_model``)."""
    new = object.__new__
    direction = proto.direction
    specs = proto.__dict__["_param_specs"]
    out = []
    for k, d_, p, s, tilt in rows:
        m = new(Brown)
        d = m.__dict__
        d["k"] = k
        d["p"] = p
        d["denominator"] = d_
        d["s"] = s
        d["tilt"] = tilt
        d["direction"] = direction
        d["_param_specs"] = specs
        out.append(m)
    return out


def _opencv_vector(coeffs: Any) -> Any:
    """OpenCV hands its distortion vector out as a column or a row: flatten those, and
    only those, so a 2-D array of anything else is not silently read as one."""
    try:
        arr = np.asarray(coeffs, dtype=np.float64)
    except (TypeError, ValueError):
        return coeffs  # as_coeffs names the problem
    if arr.ndim == 2:
        if 1 not in arr.shape:
            raise ValueError(
                "opencv coefficients: expected a flat vector or an (N, 1) / (1, N) array, "
                f"got shape {arr.shape}"
            )
        return arr.ravel()
    return arr
