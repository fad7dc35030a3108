"""A verdict is a promise: CONVERGED means exact and on the principal branch, in any unit.

The property test runs every registered model, with its example parameters perturbed at
random, at unit scales from 1e-8 to 1e8; the cases after it are the ones the independent
verification of issue #9 found, each of which failed before the fix.
"""

from __future__ import annotations

import re

import numpy as np
import pytest
from _fixtures import LEFT_D_TYPED, LEFT_MATRIX_TYPED
from hypothesis import HealthCheck, assume, given, settings
from hypothesis import strategies as st

import lensdist as ld
from lensdist import Status, _core
from lensdist._model import RegistryModel

#: |f(x) − q| of a CONVERGED point, relative to |q| + |x|: the core's acceptance (1e-11
#: when Newton stalls at the round-off floor of evaluating f), with margin for evaluating
#: f once more here.
RESIDUAL_TOL = 1e-10
#: How far a CONVERGED preimage may lie from the point it came from, relative to |x| + |q|:
#: the residual tolerance over the smallest singular value of J, which stays above 1e-2
#: inside 0.9 of the domain for these examples.
PREIMAGE_TOL = 1e-8
#: Domains at other unit scales agree with λ × the unit-scale domain to this (relative):
#: the scan grid is the same in every unit, so only bisection's last ulps differ.
DOMAIN_SCALE_TOL = 1e-9
#: "Inside the domain": points up to this fraction of the radius must converge.
INSIDE = 0.9
#: Newton steps from a start inside the disk to a preimage inside it (6 for the FOV cases;
#: quadratic convergence, a few halvings of the trust region first).
MAX_STEPS_FROM_INSIDE = 10

CASES = [
    (name, label, direction, layout, params, radius)
    for name in ld.models()
    for (label, direction, layout, params, radius) in _core.examples(name)
]


def _unit_power(unit: str) -> int | None:
    """The power n of a parameter in L^n, or None when it does not scale with length (an
    angle: Kannala–Brandt's θ, OpenCV's tilt)."""
    m = re.fullmatch(r"L\^(-?\d+)", unit)
    return int(m.group(1)) if m else None


def _scaled(model: RegistryModel, lam: float) -> RegistryModel | None:
    """The same lens in a unit λ times smaller: coordinates ×λ, a parameter in L^n ×λ^n."""
    powers = [_unit_power(u) for u in model.param_units]
    vals = np.array(model.params)
    if any(p is None and v != 0.0 for p, v in zip(powers, vals, strict=True)):
        return None
    scaled = [v * lam ** (p or 0) for p, v in zip(powers, vals, strict=True)]
    return RegistryModel(model.name, model.layout(), scaled, model.direction)


def _check_verdicts(model: RegistryModel, x_true: np.ndarray, reach: float) -> np.ndarray:
    """Inverts f(x_true) and checks every CONVERGED answer; returns the statuses. Points
    within INSIDE × ``reach`` (the domain radius, or the example's radius where the model
    never folds) must converge to x_true."""
    R = model.invertible_radius
    q = model.direct(x_true)
    keep = np.isfinite(q).all(axis=1)
    x, info = model.inverse(q, return_info=True)
    ok = info.converged & keep
    assert not (info.converged & ~keep).any(), "a point with no value converged"
    if ok.any():
        f = model.direct(x[ok])
        scale = np.hypot(*q[ok].T) + np.hypot(*x[ok].T)
        assert np.all(np.hypot(*(f - q[ok]).T) <= RESIDUAL_TOL * scale), "residual"
        assert np.all(np.hypot(*x[ok].T) <= R), "a CONVERGED point past the domain"
    assert np.isnan(x[~info.converged]).all(), "a flagged point that is not NaN"
    inside = np.hypot(*x_true.T) <= INSIDE * min(R, reach)
    assert info.converged[inside & keep].all(), info.summary()
    err = np.hypot(*(x[inside] - x_true[inside]).T)
    scale = np.hypot(*x_true[inside].T) + np.hypot(*q[inside].T)
    assert np.all(err <= PREIMAGE_TOL * scale), "not the principal preimage"
    return info.status


# Derandomized: the same 300 cases in every run, so CI cannot turn red by luck; widen
# max_examples locally to explore further.
@settings(
    max_examples=300,
    deadline=None,
    derandomize=True,
    suppress_health_check=[HealthCheck.too_slow],
)
@given(
    case=st.sampled_from(CASES),
    log_scale=st.floats(-8, 8),
    perturb=st.lists(st.floats(-0.2, 0.2), min_size=64, max_size=64),
    seed=st.integers(0, 2**32 - 1),
)
def test_converged_means_exact_and_principal_at_every_scale(case, log_scale, perturb, seed):
    name, _, direction, layout, params, radius = case
    vals = [v * (1 + e) for v, e in zip(params, perturb, strict=False)]
    try:
        base = RegistryModel(name, layout, vals, direction)
    except ValueError:
        assume(False)
    lam = 10.0**log_scale
    model = _scaled(base, lam)
    if model is None:  # angles do not change with the unit: the model at its own scale
        model, lam = base, 1.0
    R1, R = base.invertible_radius, model.invertible_radius
    if np.isfinite(R1):
        assert R == pytest.approx(lam * R1, rel=DOMAIN_SCALE_TOL)
    else:
        assert R == np.inf
    rng = np.random.default_rng(seed)
    n = 64
    reach = min(radius, R1) if np.isfinite(R1) else radius
    t = rng.uniform(0, 2 * np.pi, n)
    u = rng.uniform(0, 2.0, n)  # inside the domain and past it
    x1 = reach * u[:, None] * np.column_stack([np.cos(t), np.sin(t)])
    status1 = _check_verdicts(base, x1, reach)
    status = _check_verdicts(model, lam * x1, lam * reach)
    # The same verdict for the same point, wherever the frame's corner lies in the units.
    assert np.array_equal(status, status1)


def _det(model: RegistryModel, x: np.ndarray) -> np.ndarray:
    j = model.jacobian(x)
    return j[..., 0, 0] * j[..., 1, 1] - j[..., 0, 1] * j[..., 1, 0]


#: Rays and radii of the brute-force determinant scan that checks every domain.
SCAN_RAYS, SCAN_RADII = 720, 2000


@pytest.mark.parametrize("case", CASES, ids=[f"{c[0]}/{c[1]}" for c in CASES])
def test_domain_against_a_brute_force_determinant_scan(case):
    name, _, direction, layout, params, radius = case
    model = RegistryModel(name, layout, params, direction)
    R = model.invertible_radius
    end = model._core_model().domain_end()
    t = np.linspace(0, 2 * np.pi, SCAN_RAYS, endpoint=False)
    rays = np.column_stack([np.cos(t), np.sin(t)])
    top = R if np.isfinite(R) else 4 * radius
    r = top * np.linspace(0, 1, SCAN_RADII + 1)[1:-1]
    inside = (r[:, None, None] * rays[None]).reshape(-1, 2)
    assert np.all(_det(model, inside) > 0), "det J ≤ 0 inside the domain"
    if np.isfinite(R) and R < end:
        # The fold itself: just past R the determinant is not positive on some ray.
        past = (R * (1 + np.geomspace(1e-9, 1e-2, 200))[:, None, None] * rays[None]).reshape(-1, 2)
        assert np.any(~(_det(model, past) > 0)), "no fold just past the domain radius"
    elif np.isfinite(R):
        assert R == end


# --------------------------------------------------------------------- the found cases


def test_fov_domain_ends_at_the_pole():
    # tan(ω r) ends at ω r = π/2: the distortion model folds nowhere before it.
    m = ld.model("fov", [1, 1, -0.2, 0.4])
    assert m.invertible_radius == pytest.approx(np.pi / 2, rel=1e-15)
    x, info = m.undistort(m.distort([[1.2566, 0]]), return_info=True)
    assert info.converged.all()
    # Its target lies past the pole, so the careful path starts inside the disk, not on
    # the pole (43 steps from there).
    assert info.iterations[0] <= MAX_STEPS_FROM_INSIDE
    np.testing.assert_allclose(x, [[1.2566, 0]], rtol=1e-13)
    c = ld.model("fov", [0.1, 0.9], direction="correction")
    assert c.invertible_radius == pytest.approx(np.pi / 2 / 0.9, rel=1e-15)
    # undistort applies the formula at 1.4 (inside its pole); distort must return 1.4,
    # not 4.85 on the next branch of tan.
    back, info = c.distort(c.undistort([[1.4, 0]]), return_info=True)
    assert info.converged.all() and info.iterations[0] <= MAX_STEPS_FROM_INSIDE
    np.testing.assert_allclose(back, [[1.4, 0]], rtol=1e-13)
    # Past the pole the formula repeats itself; the model does not.
    y, info = c.undistort([[1.8, 0]], return_info=True)
    assert np.isnan(y).all() and info.status[0] == Status.OUTSIDE_DOMAIN


@pytest.mark.parametrize("s", [1e-10, 1.0, 1e10])
def test_brown_domain_and_verdicts_scale_with_the_unit(s):
    # r (1 − r²/s²) folds at r = s/√3 whatever s is.
    m = ld.Brown(k=[-1 / s**2])
    assert m.invertible_radius == pytest.approx(s / np.sqrt(3), rel=1e-12)
    x = np.column_stack([np.linspace(0, 3 * s, 2001), np.zeros(2001)])
    back, info = m.undistort(m.distort(x), return_info=True)
    # The image of the domain is [0, 2s/(3√3)]: every distorted point up to it converges,
    # and the same ones at every scale (770 of the 2001 lie there).
    assert info.n_failed + 770 == 2001
    ok = info.converged
    assert np.all(np.abs(back[ok, 0]) <= m.invertible_radius)
    np.testing.assert_allclose(m.distort(back[ok]), m.distort(x)[ok], rtol=1e-13, atol=0)


@pytest.mark.parametrize("name", ["mallon3", "mallon4", "mallon5"])
def test_mallon_in_pixels_and_kilopixels(name):
    (_, direction, layout, params, radius) = _core.examples(name)[0]
    kpx = RegistryModel(name, layout, params, direction)
    px = _scaled(kpx, 1000.0)
    assert px is not None
    assert px.invertible_radius == pytest.approx(1000 * kpx.invertible_radius, rel=1e-9)
    t = np.linspace(0, 2 * np.pi, 50)
    r = np.linspace(0, 2 * radius, 50)
    x = r[:, None] * np.column_stack([np.cos(t), np.sin(t)])
    _, i_k = kpx.inverse(kpx.direct(x), return_info=True)
    _, i_p = px.inverse(px.direct(1000 * x), return_info=True)
    np.testing.assert_array_equal(i_p.status, i_k.status)


def test_direct_map_flags_come_from_its_output():
    y, info = ld.Brown(k=[0.1]).distort([[1e200, 0], [0.5, 0]], return_info=True)
    assert np.isnan(y[0]).all() and info.status.tolist() == [Status.OUTSIDE_DOMAIN, 0]
    # OpenCV's rational layout with k4 = −1: a pole of the denominator at r = 1.
    pole = ld.Brown.from_opencv([0, 0, 0, 0, 0, -1, 0, 0])
    y, info = pole.distort([[1.0, 0]], return_info=True)
    assert np.isnan(y).all() and info.status[0] == Status.OUTSIDE_DOMAIN
    # A correction model's undistort is its formula: overflow is no point either.
    c = ld.Brown(k=[1.0], direction="correction")
    y, info = c.undistort([[1e120, 0]], return_info=True)
    assert np.isnan(y).all() and info.status[0] == Status.OUTSIDE_DOMAIN and info.n_failed == 1
    y, info = c.undistort([[np.nan, 0]], return_info=True)
    assert info.status[0] == Status.NON_FINITE


def test_ma8_closed_form_falls_back_to_newton_inside_the_domain():
    (_, direction, layout, params, _) = _core.examples("ma8")[0]
    rng = np.random.default_rng(8)
    for _ in range(20):
        vals = np.array(params) * (1 + rng.uniform(-0.2, 0.2, len(params)))
        m = RegistryModel("ma8", layout, vals, direction)
        R = m.invertible_radius
        reach = R if np.isfinite(R) else 1.0
        r = reach * np.linspace(0.65, 0.95, 31)
        x = np.column_stack([r, np.zeros_like(r)])
        back, info = m.inverse(m.direct(x), return_info=True)
        assert info.converged.all(), (vals, info.summary())
        np.testing.assert_allclose(back, x, rtol=1e-10, atol=0)


# ------------------------------------------------------------ same point, same answer


def test_a_point_gets_the_same_bits_alone_and_in_any_batch():
    m = ld.Brown.from_opencv(LEFT_D_TYPED)
    rng = np.random.default_rng(54)
    q = rng.uniform(-0.6, 0.6, (54, 2))
    batch, info = m.undistort(q, return_info=True)
    for i in range(len(q)):
        one, i1 = m.undistort(q[i : i + 1], return_info=True)
        np.testing.assert_array_equal(one[0], batch[i])
        assert i1.iterations[0] == info.iterations[i]
    # Shifted by one, the points fall in other lanes and blocks.
    shifted, _ = m.undistort(np.vstack([q[-1:], q]), return_info=True)
    np.testing.assert_array_equal(shifted[1:], batch)


def test_left01_corners_take_as_many_steps_alone_as_in_the_file():
    uv = np.loadtxt("tests/data/left01_corners.csv", delimiter=",", skiprows=3)
    K = LEFT_MATRIX_TYPED
    m = ld.Brown.from_opencv(LEFT_D_TYPED)
    out, info = ld.undistort_pixels(uv, K, m, return_info=True)
    for i in range(len(uv)):
        one, i1 = ld.undistort_pixels(uv[i : i + 1], K, m, return_info=True)
        np.testing.assert_array_equal(one[0], out[i])
        assert i1.iterations[0] == info.iterations[i]


def test_direct_map_is_the_same_alone_and_in_a_batch():
    for name in ld.models():
        (_, direction, layout, params, radius) = _core.examples(name)[0]
        m = RegistryModel(name, layout, params, direction)
        x = np.random.default_rng(3).uniform(-0.7 * radius, 0.7 * radius, (37, 2))
        batch = m.direct(x)
        for i in range(len(x)):
            np.testing.assert_array_equal(m.direct(x[i : i + 1])[0], batch[i], err_msg=name)


#: A converged point's residual relative to its target: the tolerance is 1e-14 (|q| + |x|)
#: (1e-11 once the iteration stalls at round-off) with |x| ≤ 16 |q| or weighted by the
#: Jacobian past that, so 1e-9 |q| holds with room to spare — and fails by orders of
#: magnitude for the 5 % residuals a drift off to |x| = 1e23 used to pass.
TARGET_RESIDUAL_TOL = 1e-9


@pytest.mark.parametrize("case", CASES, ids=lambda c: f"{c[0]}-{c[1]}")
def test_targets_past_a_saturating_map_are_flagged_not_converged(case):
    """Fisheyes near 90°, EUCM, double sphere, the unified model and Ma's #4/#8 tend to a
    bound as |x| → ∞: a target past the bound has no preimage. Along rays from 1e-6 to 1e8,
    every CONVERGED point maps back onto its target to 1e-9 of |q|."""
    name, label, direction, layout, params, _ = case
    m = RegistryModel(name, layout, params, direction)
    for ang in (0.0, 0.3, 1.2, 2.5):
        r = np.geomspace(1e-6, 1e8, 300)
        q = np.c_[r * np.cos(ang), r * np.sin(ang)]
        x, info = m.inverse(q, return_info=True)
        ok = info.status == Status.CONVERGED
        res = np.hypot(*(m.direct(x[ok]) - q[ok]).T)
        assert np.all(res <= TARGET_RESIDUAL_TOL * r[ok]), f"{label} at {ang} rad"


def test_kannala_brandt_past_90_degrees_has_no_ideal_point():
    """θ_d(θ) of OpenCV's fisheye reaches θ_d(π/2) ≈ 1.39 for this T265-class lens as the
    pinhole radius tan θ → ∞: a distorted radius past it is behind the camera."""
    m = ld.model("kannala_brandt", [-0.0139, 0.0478, -0.0467, 0.0093])
    theta = np.pi / 2
    bound = theta * (
        1 - 0.0139 * theta**2 + 0.0478 * theta**4 - 0.0467 * theta**6 + 0.0093 * theta**8
    )
    x, info = m.undistort(np.array([[0.98 * bound, 0.0], [1.02 * bound, 0.0]]), return_info=True)
    assert info.status.tolist() == [Status.CONVERGED, Status.OUTSIDE_DOMAIN]
    assert np.isfinite(x[0]).all() and np.isnan(x[1]).all()


def test_fov_refuses_a_rescale_it_cannot_do():
    # tan(ω/2) fixes the unit radius: the lens in units 100× larger is no FOV model with
    # scaled parameters (ω/100 maps 30 to 30.64 where the lens gives 30), so rescaled
    # must refuse rather than return another lens.
    m = ld.model("fov", [0.0, 0.9])
    assert m.param_units[1] == "rad"
    with pytest.raises(ValueError, match=r"omega \(unit rad\) does not scale"):
        m.rescaled(100.0)
