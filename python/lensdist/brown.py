"""The Brown–Conrady family (see docs/models.md#brown for the formula)."""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass, field
from typing import Any, ClassVar

import numpy as np
from numpy.typing import NDArray

from ._arrays import as_coeffs
from ._model import Model, check_direction

#: Lengths of an OpenCV distortion vector.
OPENCV_LENGTHS = (4, 5, 8, 12, 14)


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

    @classmethod
    def from_opencv(cls, coeffs: Sequence[float], direction: str = "distortion") -> Brown:
        """From OpenCV's ``(k1, k2, p1, p2[, k3[, k4, k5, k6[, s1, s2, s3, s4[, τx, τy]]]])``."""
        c = as_coeffs(coeffs, "opencv coefficients")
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
