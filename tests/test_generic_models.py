"""The shared suite, Python side: every registered model × its example parameter sets
(from the core's registry) × centre, domain border and random points."""

from __future__ import annotations

import numpy as np
import pytest
from _fixtures import LEFT_D_TYPED
from hypothesis import given
from hypothesis import strategies as st

import lensdist as ld
from lensdist import Status, _core
from lensdist._model import RegistryModel

#: Round trips are exact to this in normalized units (the issue's bound), scaled by the
#: example radius for models in mm.
ROUND_TRIP_TOL = 1e-12
#: Central differences with h = 1e-6 · scale: truncation h² plus cancellation eps/h.
CENTRAL_DIFF_TOL = 1e-7
#: "The border of the invertible domain": a point exactly on the fold is singular.
BORDER = 0.999

CASES = [
    (name, label, RegistryModel(name, layout, params, direction), radius)
    for name in ld.models()
    for (label, direction, layout, params, radius) in _core.examples(name)
]
IDS = [f"{n}/{label}" for n, label, _, _ in CASES]


def test_every_registered_model_has_examples():
    assert ld.models()[0] == "brown" and len(ld.models()) == len(set(ld.models()))
    for name in ld.models():
        assert _core.examples(name), name


def _radius(model, radius):
    return min(radius, BORDER * model.invertible_radius)


def _fixed_points(radius):
    t = np.linspace(0, 2 * np.pi, 48, endpoint=False)
    border = radius * np.column_stack([np.cos(t), np.sin(t)])
    g = np.linspace(-radius, radius, 9) / np.sqrt(2)
    grid = np.stack(np.meshgrid(g, g), axis=-1).reshape(-1, 2)
    return np.vstack([[0.0, 0.0], border, grid])


@pytest.mark.parametrize(("name", "label", "model", "radius"), CASES, ids=IDS)
def test_round_trip_centre_border_grid(name, label, model, radius):
    r = _radius(model, radius)
    x = _fixed_points(r)
    tol = ROUND_TRIP_TOL * max(1.0, r)
    y = model.direct(x)
    back, info = model.inverse(y, return_info=True)
    assert info.converged.all(), info.summary()
    assert np.abs(back - x).max() <= tol
    # The user-facing names pick the right way round for either direction.
    if model.direction == "distortion":
        np.testing.assert_array_equal(model.distort(x), y)
        np.testing.assert_array_equal(model.undistort(y), back)
    else:
        np.testing.assert_array_equal(model.undistort(x), y)
        np.testing.assert_array_equal(model.distort(y), back)


@pytest.mark.parametrize(("name", "label", "model", "radius"), CASES, ids=IDS)
def test_jacobians_against_central_differences(name, label, model, radius):
    r = _radius(model, radius)
    x = _fixed_points(r)[::5]
    # At the centre, maps with odd powers of |p| are only C¹ (central differences are off
    # by O(h f'(0))): that point gets a smaller step.
    centre = np.all(x == 0, axis=1, keepdims=True)
    h = np.where(centre, 1e-8, 1e-6) * max(1.0, r)
    j = model.jacobian(x, wrt="point")
    assert j.shape == (len(x), 2, 2)
    for col in range(2):
        e = np.zeros((1, 2))
        e[0, col] = 1.0
        fd = (model.direct(x + h * e) - model.direct(x - h * e)) / (2 * h)
        scale = max(1.0, np.abs(j).max())
        assert np.abs(fd - j[:, :, col]).max() <= CENTRAL_DIFF_TOL * scale
    jp = model.jacobian(x, wrt="params")
    assert jp.shape == (len(x), 2, len(model.params))
    pscale = max(1.0, np.abs(jp).max(initial=0.0))
    for i, v in enumerate(model.params):
        hp = 1e-6 * max(abs(v), 1e-3)
        shifted = []
        for d in (hp, -hp):
            vals = model.params.copy()
            vals[i] += d
            shifted.append(RegistryModel(name, model.layout(), vals, model.direction).direct(x))
        fd = (shifted[0] - shifted[1]) / (2 * hp)
        assert np.abs(fd - jp[:, :, i]).max() <= CENTRAL_DIFF_TOL * pscale, model.param_names[i]


@pytest.mark.parametrize(("name", "label", "model", "radius"), CASES, ids=IDS)
def test_points_past_the_fold_are_flagged(name, label, model, radius):
    R = model.invertible_radius
    if not np.isfinite(R):
        # Nothing folds: the domain test is the radial fold check below.
        assert R == np.inf
        return
    t = np.linspace(0, 2 * np.pi, 97)
    rr = R * np.linspace(1.01, 2.0, 97)
    x = np.column_stack([rr * np.cos(t), rr * np.sin(t)])
    y, dinfo = model.direct(x, return_info=True)
    # Past where the model ends (FOV's pole) the direct map itself has no value, and says so.
    ends = np.hypot(*x.T) > model._core_model().domain_end()
    assert np.array_equal(np.isnan(y).any(axis=1), ends)
    assert np.all(dinfo.status[ends] == Status.OUTSIDE_DOMAIN)
    y, x = y[~ends], x[~ends]
    back, info = model.inverse(y, return_info=True)
    ok = info.converged
    # Either the preimage inside the domain, or NaN with a flag — never the folded point.
    assert np.all(np.hypot(*back[ok].T) <= R)
    assert np.abs(model.direct(back[ok]) - y[ok]).max(initial=0) <= 1e-10 * max(1.0, R)
    assert np.isnan(back[~ok]).all()
    assert info.n_outside_domain + info.n_not_converged == np.count_nonzero(~ok)


def test_k1_fold_at_closed_form_radius():
    # r(1 + k1 r²) is monotonic up to 1 + 3 k1 r² = 0.
    k1 = -0.3
    m = ld.Brown(k=[k1])
    assert m.invertible_radius == pytest.approx(np.sqrt(-1 / (3 * k1)), rel=1e-12)
    r_fold = m.invertible_radius
    g_max = r_fold * (1 + k1 * r_fold**2)
    out, info = m.undistort([[g_max * 1.001, 0.0], [0.5, 0.1]], return_info=True)
    assert info.status.tolist() == [ld.Status.OUTSIDE_DOMAIN, ld.Status.CONVERGED]
    assert np.isnan(out[0]).all() and np.isfinite(out[1]).all()


@pytest.mark.parametrize(("name", "label", "model", "radius"), CASES, ids=IDS)
def test_threads_do_not_change_results(name, label, model, radius):
    rng = np.random.default_rng(3)
    x = rng.uniform(-1, 1, (20_000, 2)) * _radius(model, radius) / np.sqrt(2)
    y = model.direct(x)
    np.testing.assert_array_equal(model.inverse(y, threads=1), model.inverse(y, threads=2))
    np.testing.assert_array_equal(model.direct(x, threads=1), model.direct(x))


@pytest.mark.parametrize(("name", "label", "model", "radius"), CASES, ids=IDS)
def test_non_finite_input_is_nan_and_counted(name, label, model, radius):
    pts = np.array([[np.nan, 0.1], [0.1, np.inf], [0.01, 0.02], [-np.inf, np.nan]])
    out, info = model.inverse(pts, return_info=True)
    assert info.n_non_finite == 3
    assert np.isnan(out[[0, 1, 3]]).all() and np.isfinite(out[2]).all()
    _, dinfo = model.direct(pts, return_info=True)
    assert dinfo.n_non_finite == 3


def test_any_leading_shape():
    m = ld.Brown.from_opencv(LEFT_D_TYPED)
    x = np.random.default_rng(0).uniform(-0.5, 0.5, (3, 4, 5, 2))
    d, info = m.distort(x, return_info=True)
    assert d.shape == x.shape and info.status.shape == (3, 4, 5)
    np.testing.assert_allclose(m.undistort(d), x, atol=ROUND_TRIP_TOL, rtol=0)
    # A Fortran-ordered or strided view is accepted too.
    xf = np.asfortranarray(x.reshape(-1, 2))
    np.testing.assert_array_equal(m.distort(xf), m.distort(x.reshape(-1, 2)))
    assert m.distort(x[0, 0, 0]).shape == (2,)


@given(
    u=st.floats(0.0, 1.0),
    t=st.floats(0.0, 2 * np.pi),
    case=st.sampled_from(CASES),
)
def test_random_points_round_trip(u, t, case):
    _, _, model, radius = case
    r = _radius(model, radius) * np.sqrt(u)
    x = np.array([[r * np.cos(t), r * np.sin(t)]])
    back, info = model.inverse(model.direct(x), return_info=True)
    assert info.converged.all()
    assert np.abs(back - x).max() <= ROUND_TRIP_TOL * max(1.0, radius)


@given(
    k=st.lists(st.floats(-0.5, 0.5), min_size=1, max_size=4),
    p=st.lists(st.floats(-0.01, 0.01), min_size=2, max_size=2),
    u=st.floats(0.0, 1.0),
    t=st.floats(0.0, 2 * np.pi),
)
def test_random_brown_models_round_trip_inside_their_domain(k, p, u, t):
    m = ld.Brown(k=k, p=p)
    r = min(1.0, BORDER * m.invertible_radius) * np.sqrt(u)
    x = np.array([r * np.cos(t), r * np.sin(t)])
    back, info = m.undistort(m.distort(x), return_info=True)
    assert info.converged.all()
    assert np.abs(back - x).max() <= ROUND_TRIP_TOL
