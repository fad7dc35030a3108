"""``ld.Camera``: an image frame, a pinhole matrix and a distortion model in the units its
tool uses — what every camera file of ``lensdist.formats`` is read into and written from.

Pixel convention (everywhere in lensdist): OpenCV's — the centre of the top-left pixel is
(0, 0), x right, y down; the image spans (−0.5, −0.5) … (W − 0.5, H − 0.5). Readers convert
a tool's own origin (COLMAP's and Metashape's pixel corner, MATLAB's 1-based centres) on the
way in and writers back on the way out.

The model's coordinates (``units``), from a pixel (u, v):

* ``"normalized"``: K⁻¹ (u, v, 1) — focal-normalized, skew included (OpenCV, COLMAP, ROS,
  Metashape, Kalibr, mrcal, OpenSfM after its own rescaling);
* ``"mm"``: ((u − cx)·pitch_x, (v − cy)·pitch_y) — millimetres on the sensor from the
  principal point (PhotoModeler, Pix4D's .cam);
* ``"pixels"``: (u − cx, v − cy);
* ``"scaled"``: ((u − cx), (v − cy)) / ``unit_px`` — any other length, given in pixels
  (Lensfun's half short edge of the calibration sensor).

A tool whose y axis points up, or whose p1/p2 trade places, is handled by its reader and
writer as a parameter mapping (a sign or an order), so the model here always sees x right,
y down.
"""

from __future__ import annotations

import math
from collections.abc import Iterable, Mapping
from dataclasses import dataclass, field, replace
from typing import Any

import numpy as np
from numpy.typing import NDArray

from ._camera_checks import CameraError, check_frame, check_size
from .model.arrays import Points, as_points
from .model.base import Affine, Model, compose
from .model.brown import Brown
from .model.info import PointInfo
from .pixels import Intrinsics, _to_normalized, _to_pixels

UNITS = ("normalized", "mm", "pixels", "scaled")

#: Two focal lengths (or pitches) closer than this, relative, are taken as one scale when a
#: model is moved between unit systems: files print 6–17 digits, and a camera whose fx and
#: fy agree to 1e-12 is square for any purpose a pixel can measure.
SQUARE_TOL = 1e-12


@dataclass(frozen=True)
class Camera:
    """A camera: ``size`` = (width, height) in pixels, the pinhole ``fx``, ``fy``, ``cx``,
    ``cy`` (pixels, OpenCV's origin) and ``skew`` (K[0, 1]), a distortion ``model`` (any of
    the zoo, either direction; ``None`` for a pinhole) working in ``units``, the pixel pitch
    in mm when known, a ``name`` and the ``convention`` (tool) it was read from.

    ``source`` keeps the file's own values (e.g. Metashape's cx offset, PhotoModeler's
    focal in mm) so that writing back to the same format reproduces the file's digits.
    Neither it nor ``convention`` takes part in equality: two cameras are equal when they
    map every pixel alike and carry the same name, whichever file they came from.
    """

    size: tuple[int, int]
    fx: float
    fy: float
    cx: float
    cy: float
    skew: float = 0.0
    model: Model | None = None
    units: str = "normalized"
    unit_px: float | None = None
    pixel_pitch_mm: tuple[float, float] | None = None
    name: str = ""
    convention: str = field(default="lensdist", compare=False)
    source: Mapping[str, Any] | None = field(default=None, compare=False, repr=False)

    def __post_init__(self) -> None:
        object.__setattr__(self, "size", check_size(self.size))
        for name in ("fx", "fy", "cx", "cy", "skew"):
            v = getattr(self, name)
            if isinstance(v, bool) or not isinstance(v, int | float | np.floating):
                raise CameraError(name, f"expected a number, got {v!r}")
            if not math.isfinite(v):
                raise CameraError(name, f"expected a finite number, got {v!r}")
            object.__setattr__(self, name, float(v))
        for name in ("fx", "fy"):
            if getattr(self, name) <= 0.0:
                raise CameraError(name, f"must be positive, got {getattr(self, name)!r}")
        if self.model is not None and not isinstance(self.model, Model):
            raise CameraError("model", f"expected an lensdist model, got {self.model!r}")
        if self.units not in UNITS:
            raise CameraError("units", f"expected one of {UNITS}, got {self.units!r}")
        if self.pixel_pitch_mm is not None:
            pp = tuple(float(v) for v in self.pixel_pitch_mm)
            if len(pp) != 2 or not all(math.isfinite(v) and v > 0 for v in pp):
                raise CameraError(
                    "pixel_pitch_mm", f"expected two positive numbers, got {self.pixel_pitch_mm!r}"
                )
            object.__setattr__(self, "pixel_pitch_mm", pp)
        if self.units == "mm" and self.pixel_pitch_mm is None:
            raise CameraError("pixel_pitch_mm", 'units "mm" need pixel_pitch_mm', full=False)
        if self.units == "scaled":
            u = self.unit_px
            if u is None or not (math.isfinite(u) and u > 0):
                raise CameraError(
                    "unit_px", f'units "scaled" need a positive unit_px, got {u!r}', full=False
                )
            object.__setattr__(self, "unit_px", float(u))
        elif self.unit_px is not None:
            raise CameraError("unit_px", f'only for units "scaled", not {self.units!r}')
        # Last: what no camera can be, given all of the above (_camera_checks).
        check_frame(self)

    # --- geometry ---------------------------------------------------------------------

    @property
    def width(self) -> int:
        return self.size[0]

    @property
    def height(self) -> int:
        return self.size[1]

    @property
    def K(self) -> NDArray[np.float64]:
        """The 3×3 pinhole matrix [[fx, skew, cx], [0, fy, cy], [0, 0, 1]]."""
        return np.array([[self.fx, self.skew, self.cx], [0.0, self.fy, self.cy], [0, 0, 1.0]])

    @property
    def sensor_size_mm(self) -> tuple[float, float] | None:
        """Width × height of the image on the sensor in mm, when the pitch is known."""
        if self.pixel_pitch_mm is None:
            return None
        return (self.width * self.pixel_pitch_mm[0], self.height * self.pixel_pitch_mm[1])

    @property
    def focal_mm(self) -> float | None:
        """fx in mm (fx × pitch_x), when the pitch is known."""
        return None if self.pixel_pitch_mm is None else self.fx * self.pixel_pitch_mm[0]

    def _model_affine(self) -> Affine:
        """Pixel → the model's coordinates."""
        if self.units == "normalized":
            return self._pixels_to_normalized()
        if self.units == "mm":
            assert self.pixel_pitch_mm is not None
            sx, sy = self.pixel_pitch_mm
        elif self.units == "pixels":
            sx = sy = 1.0
        else:
            assert self.unit_px is not None
            sx = sy = 1.0 / self.unit_px
        return (sx, 0.0, -sx * self.cx, 0.0, sy, -sy * self.cy)

    def _pixel_affine(self) -> Affine:
        """The model's coordinates → pixels (the inverse of ``_model_affine``)."""
        if self.units == "normalized":
            return self._normalized_to_pixels()
        a = self._model_affine()
        return (1 / a[0], 0.0, self.cx, 0.0, 1 / a[4], self.cy)

    def _intrinsics(self) -> Intrinsics:
        return (self.fx, self.skew, self.cx, self.fy, self.cy)

    def _normalized_to_pixels(self) -> Affine:
        return _to_pixels(self._intrinsics())

    def _pixels_to_normalized(self) -> Affine:
        # pixels' K⁻¹, which also refuses a K whose inverse overflows.
        return _to_normalized(self._intrinsics())

    def to_normalized(self, uv: Any) -> Points:
        """Pixels → focal-normalized coordinates K⁻¹(u, v, 1) (no distortion applied)."""
        return _affine(self._pixels_to_normalized(), uv, "uv")

    def from_normalized(self, xy: Any) -> Points:
        """Focal-normalized coordinates → pixels (no distortion applied)."""
        return _affine(self._normalized_to_pixels(), xy, "xy")

    def to_mm(self, uv: Any) -> Points:
        """Pixels → mm on the sensor from the principal point (needs the pixel pitch)."""
        px, py = self._pitch("to_mm")
        return _affine((px, 0.0, -px * self.cx, 0.0, py, -py * self.cy), uv, "uv")

    def from_mm(self, xy: Any) -> Points:
        """mm on the sensor from the principal point → pixels (needs the pixel pitch)."""
        px, py = self._pitch("from_mm")
        return _affine((1 / px, 0.0, self.cx, 0.0, 1 / py, self.cy), xy, "xy")

    def to_model(self, uv: Any) -> Points:
        """Pixels → the model's coordinates (``units``)."""
        return _affine(self._model_affine(), uv, "uv")

    def from_model(self, xy: Any) -> Points:
        """The model's coordinates → pixels."""
        return _affine(self._pixel_affine(), xy, "xy")

    def _pitch(self, what: str) -> tuple[float, float]:
        if self.pixel_pitch_mm is None:
            raise ValueError(f"Camera.{what}: the camera {self.name!r} has no pixel pitch")
        return self.pixel_pitch_mm

    # --- (un)distortion of pixels -----------------------------------------------------

    def undistort_pixels(
        self,
        uv: Any,
        new_camera: Camera | None = None,
        *,
        return_info: bool = False,
        threads: int | None = None,
    ) -> Points | tuple[Points, PointInfo]:
        """Distorted pixels → ideal pixels of the pinhole ``new_camera`` (this camera's K
        when omitted): exact, NaN and a flag where a point has no ideal position."""
        inverse, pre, post = self._undistort_transform(new_camera)
        if self.model is None:
            return _pinhole(compose(post, pre), uv, return_info, identity=new_camera is None)
        return self.model._map(
            uv,
            inverse=inverse,
            return_info=return_info,
            threads=threads,
            pre=pre,
            post=post,
            what="uv",
        )

    def distort_pixels(
        self,
        uv: Any,
        ideal_camera: Camera | None = None,
        *,
        return_info: bool = False,
        threads: int | None = None,
    ) -> Points | tuple[Points, PointInfo]:
        """Ideal pixels (of the pinhole ``ideal_camera``, this camera's K when omitted) →
        distorted pixels of this camera: the inverse of :meth:`undistort_pixels`."""
        inverse, pre, post = self._distort_transform(ideal_camera)
        if self.model is None:
            return _pinhole(compose(post, pre), uv, return_info, identity=ideal_camera is None)
        return self.model._map(
            uv,
            inverse=inverse,
            return_info=return_info,
            threads=threads,
            pre=pre,
            post=post,
            what="uv",
        )

    def _undistort_transform(self, new_camera: Camera | None) -> tuple[bool, Affine, Affine]:
        """(inverse, pre, post) of :meth:`undistort_pixels`: whether the model's inverse
        runs, and the affine maps before and after it (pixels → model → ideal pixels)."""
        post = self._pixel_affine()
        if new_camera is not None:
            post = _compose(
                new_camera._normalized_to_pixels(), _compose(self._pixels_to_normalized(), post)
            )
        inverse = self.model is not None and self.model.direction == "distortion"
        return inverse, self._model_affine(), post

    def _distort_transform(self, ideal_camera: Camera | None) -> tuple[bool, Affine, Affine]:
        """(inverse, pre, post) of :meth:`distort_pixels` (ideal pixels → model → pixels)."""
        pre = self._model_affine()
        if ideal_camera is not None:
            pre = _compose(
                pre, _compose(self._normalized_to_pixels(), ideal_camera._pixels_to_normalized())
            )
        inverse = self.model is not None and self.model.direction == "correction"
        return inverse, pre, self._pixel_affine()

    # --- views of the same camera -----------------------------------------------------

    def pinhole(self) -> Camera:
        """The same K without distortion (the camera of an undistorted image)."""
        return replace(self, model=None, units="normalized", unit_px=None, source=None)

    def frame_grid(self, max_points: int = 250_000) -> NDArray[np.float64]:
        """A regular (ny, nx, 2) grid of pixels over the whole image, its outer edges
        (−0.5 … W − 0.5) included, at about ``max_points`` points (at most one per pixel)."""
        w, h = self.size
        n = min(float(max_points), float(w + 1) * float(h + 1))
        nx = max(2, min(w + 1, round(math.sqrt(n * w / h))))
        ny = max(2, min(h + 1, round(n / nx)))
        out = np.empty((ny, nx, 2))
        # Broadcast into place: np.stack of np.meshgrid built two full grids first (5 ms of
        # the 35 ms a conversion's fidelity took).
        out[:, :, 0] = np.linspace(-0.5, w - 0.5, nx)
        out[:, :, 1] = np.linspace(-0.5, h - 0.5, ny)[:, None]
        return out

    def landmarks(self) -> dict[str, tuple[float, float]]:
        """The image's corners and edge midpoints (pixel-edge coordinates), by name."""
        w, h = self.width - 0.5, self.height - 0.5
        mx, my = (self.width - 1) / 2, (self.height - 1) / 2
        return {
            "top-left": (-0.5, -0.5),
            "top": (mx, -0.5),
            "top-right": (w, -0.5),
            "right": (w, my),
            "bottom-right": (w, h),
            "bottom": (mx, h),
            "bottom-left": (-0.5, h),
            "left": (-0.5, my),
        }

    def model_scale(self) -> tuple[float, float]:
        """Model units per pixel along x and y (1/fx, 1/fy for normalized cameras)."""
        a = self._model_affine()
        return (abs(a[0]), abs(a[4]))

    def with_units(self, units: str, unit_px: float | None = None) -> Camera:
        """The same camera with its model expressed in other ``units``: exact (each
        parameter rescaled by its power of length) when the two unit systems differ by one
        scale — square pixels in focal terms and no skew for a move to or from
        ``"normalized"``. Raises ``ValueError`` when they do not (then fit: ``ld.convert``)."""
        if units not in UNITS:
            raise ValueError(f"with_units: expected one of {UNITS}, got {units!r}")
        if units == self.units and unit_px == self.unit_px:
            return self
        target = replace(self, units=units, unit_px=unit_px, model=None, source=None)
        if self.model is None:
            return target
        ax, ay = self.model_scale()
        bx, by = target.model_scale()
        lx, ly = bx / ax, by / ay
        if abs(lx - ly) > SQUARE_TOL * max(lx, ly) or (
            self.skew != 0.0 and "normalized" in (units, self.units)
        ):
            raise ValueError(
                f"Camera {self.name!r}: {self.units} → {units} is not one scale (x ×{lx:.12g}, "
                f"y ×{ly:.12g}, skew {self.skew:g}); the model must be refitted"
            )
        return replace(target, model=self.model.rescaled(lx))

    def to_opencv(self) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
        """(K, D) for OpenCV: D has 4, 5, 8, 12 or 14 coefficients for a Brown distortion
        model (``cv2.undistortPoints``, ``cv2.projectPoints``), or OpenCV fisheye's k1..k4
        for a Kannala–Brandt one (``cv2.fisheye``); ``ValueError`` when the model has no
        OpenCV form (convert it first)."""
        cam = self if self.units == "normalized" else self.with_units("normalized")
        m = cam.model
        if m is None:
            return cam.K, np.zeros(5)
        if m.direction != "distortion":
            raise ValueError(
                f"Camera {self.name!r}: OpenCV models map ideal → distorted; this one is a "
                "correction model (convert it with ld.convert)"
            )
        if m.center is not None:
            raise ValueError(f"Camera {self.name!r}: OpenCV has no centre of distortion")
        if m.registry_name == "kannala_brandt" and len(m.params) <= 4:
            return cam.K, np.array([*m.params, 0.0, 0.0, 0.0, 0.0][:4])
        if m.registry_name != "brown":
            raise ValueError(
                f"Camera {self.name!r}: OpenCV has no {m.registry_name} model "
                "(convert it with ld.convert)"
            )
        b = m if isinstance(m, Brown) else Brown.from_params(m.params.tolist(), m.layout())
        return cam.K, np.array(b.to_opencv())


@dataclass(frozen=True)
class Fidelity:
    """How far camera B is from camera A over A's whole image, in pixels: each pixel of a
    grid over A's frame is undistorted by A and distorted again by B; the error is how
    far it lands from where it started. ``worst`` is the pixel where the error is largest;
    ``n_invalid`` counts grid pixels either camera cannot map (flagged, not measured)."""

    mean_px: float
    rms_px: float
    p99_px: float
    max_px: float
    worst: tuple[float, float]
    n_points: int
    n_invalid: int

    def summary(self) -> str:
        s = (
            f"mean {self.mean_px:.3g} px, p99 {self.p99_px:.3g} px, max {self.max_px:.3g} px "
            f"at ({self.worst[0]:.1f}, {self.worst[1]:.1f}) over {self.n_points} pixels"
        )
        if self.n_invalid:
            s += f"; {self.n_invalid} could not be mapped"
        return s


def fidelity(a: Camera, b: Camera, max_points: int = 250_000) -> Fidelity:
    """:class:`Fidelity` of ``b`` as a stand-in for ``a``."""
    if a.size != b.size:
        raise ValueError(f"fidelity: the cameras' images differ in size: {a.size} and {b.size}")
    p = a.frame_grid(max_points).reshape(-1, 2)
    ideal = a.undistort_pixels(p)
    same_k = (a.fx, a.fy, a.cx, a.cy, a.skew) == (b.fx, b.fy, b.cx, b.cy, b.skew)
    # With the same K the ideal pixels need no change of camera (and none of its rounding).
    back = b.distort_pixels(ideal, ideal_camera=None if same_k else a)
    d = np.asarray(back) - p
    e = np.hypot(d[:, 0], d[:, 1])
    ok = np.isfinite(e)
    n_bad = len(e) - int(np.count_nonzero(ok))
    if n_bad == len(e):
        raise ValueError("fidelity: no pixel of the frame can be mapped by both cameras")
    # Every pixel mapped (an exact conversion's case): the errors as they are, no copies.
    eo = e if n_bad == 0 else e[ok]
    i = int(np.argmax(e if n_bad == 0 else np.where(ok, e, -1.0)))
    return Fidelity(
        mean_px=float(eo.mean()),
        rms_px=float(np.sqrt(np.mean(eo**2))),
        p99_px=float(np.percentile(eo, 99)),
        max_px=float(eo.max()),
        worst=(float(p[i, 0]), float(p[i, 1])),
        n_points=len(p),
        n_invalid=n_bad,
    )


def _compose(outer: Affine, inner: Affine) -> Affine:
    c = compose(outer, inner)
    assert c is not None
    return c


#: The fields ``__post_init__`` neither checks nor converts: a camera that differs from a
#: checked one only in these is as valid as it.
_UNCHECKED_FIELDS = frozenset(("name", "convention", "source"))


def _renamed(camera: Camera, **changes: Any) -> Camera:
    """``camera`` with other ``name`` / ``convention`` / ``source``, without running
    ``__post_init__`` again: a reader of many cameras with the same intrinsics (COLMAP's
    one camera per image) checks the first and gives the others its checked fields."""
    if not _UNCHECKED_FIELDS.issuperset(changes):
        raise ValueError(f"_renamed: {sorted(set(changes) - _UNCHECKED_FIELDS)} are checked")
    out = object.__new__(Camera)
    out.__dict__.update(camera.__dict__)
    out.__dict__.update(changes)
    return out


def _made_like(proto: Camera, rows: Iterable[tuple[Any, ...]]) -> list[Camera]:
    """Cameras like ``proto`` (its skew, units, convention, …) with each row's ``(size, fx,
    fy, cx, cy, model, name, source)``, without ``__post_init__``: for a reader of many
    cameras that has checked the rows with ``_camera_checks.frames_pass`` (the same
    checks, in arrays) and made ``proto`` with the constructor. 700,000 COLMAP cameras of
    their own took 37 s through the constructor one by one."""
    new = object.__new__
    skew, units, convention = proto.skew, proto.units, proto.convention
    unit_px, pitch = proto.unit_px, proto.pixel_pitch_mm
    out = []
    for size, fx, fy, cx, cy, model, name, source in rows:
        c = new(Camera)
        # Set in the fields' order, as __init__ does, so the instances share one key table.
        d = c.__dict__
        d["size"] = size
        d["fx"] = fx
        d["fy"] = fy
        d["cx"] = cx
        d["cy"] = cy
        d["skew"] = skew
        d["model"] = model
        d["units"] = units
        d["unit_px"] = unit_px
        d["pixel_pitch_mm"] = pitch
        d["name"] = name
        d["convention"] = convention
        d["source"] = source
        out.append(c)
    return out


def _affine(a: Affine, xy: Any, what: str) -> Points:
    flat, shape = as_points(xy, what)
    x, y = flat[:, 0], flat[:, 1]
    out = np.empty_like(flat)
    out[:, 0] = a[0] * x + a[1] * y + a[2]
    out[:, 1] = a[3] * x + a[4] * y + a[5]
    return out.reshape(shape)


def _pinhole(
    a: Affine | None, uv: Any, return_info: bool, identity: bool = False
) -> Points | tuple[Points, PointInfo]:
    assert a is not None
    # The same K on both sides: the points themselves, not K·K⁻¹ with its rounding.
    if identity:
        flat, shape = as_points(uv, "uv")
        out = flat.copy().reshape(shape)
    else:
        out = _affine(a, uv, "uv")
    if not return_info:
        return out
    lead = out.shape[:-1]
    finite = np.isfinite(out).all(axis=-1)
    info = PointInfo(
        status=np.where(finite, 0, 1).astype(np.uint8),
        iterations=np.zeros(lead, np.uint32),
        residual=np.zeros(lead),
    )
    return out, info
