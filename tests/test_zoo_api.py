"""``ld.model`` / ``ld.registry`` and the closed-form inverses against independent roots."""

from __future__ import annotations

import numpy as np
import pytest
from _fixtures import LEFT_D_TYPED, LEFT_RADIAL_TYPED

import lensdist as ld
from lensdist import _core
from lensdist.brown import infer_layout

#: Closed forms polish their roots with Newton on the cubic: round-off of O(1) radii.
CLOSED_FORM_TOL = 1e-13


def test_registry_lists_every_model_with_its_default_direction():
    reg = ld.registry()
    assert list(reg) == ld.models()
    assert reg["mallon5"].default_direction == "correction"
    assert reg["fitzgibbon"].default_direction == "correction"
    assert reg["ma8"].default_direction == "distortion"
    assert all(info.summary for info in reg.values())


def test_model_builds_from_a_parameter_vector():
    m = ld.model("polynomial", np.zeros(2 * 15))  # order 4: 15 monomials per axis
    assert m.layout() == {"a": 15, "b": 15}
    assert m.param_names[:3] == ("a1", "a2", "a3")
    # Five values are k1 k2 k3 p1 p2, the core's order (OpenCV's goes through from_opencv).
    b = ld.model("brown", [*LEFT_RADIAL_TYPED, *LEFT_D_TYPED[2:4]])
    assert isinstance(b, ld.Brown) and b.k == LEFT_RADIAL_TYPED
    fov = ld.model("fov", [1.0, 0.5, 0.1])
    assert fov.param_names == ("k0", "omega", "k2")
    assert fov.param_units == ("L^-0", "rad", "L^-2")  # ω: the view angle at r = 1


@pytest.mark.parametrize(
    ("name", "params", "message"),
    [
        ("nope", [1.0], "unknown model"),
        ("polynomial", [0.0] * 7, "not 2"),
        ("ma8", [1.0, 2.0], "^ma8: expected 3 parameters, got 2$"),
        ("division", [0.0, 1.0], "d0 must not be 0"),
        ("fov", [1.0, 0.0], "ω must not be 0"),
        ("radial", [1.0, float("nan")], r"params\[1\] is nan"),
    ],
)
def test_model_errors_name_the_problem(name, params, message):
    with pytest.raises(ValueError, match=message):
        ld.model(name, params)


def test_centre_is_a_change_of_coordinates():
    c = (880.5, 587.0)
    m = ld.model("radial", [1.0, 0.25e-4, -0.5e-7], center=c)
    at_origin = ld.model("radial", [1.0, 0.25e-4, -0.5e-7])
    p = np.array([[100.0, 50.0], [1700.0, 1100.0]])
    np.testing.assert_allclose(m.distort(p), at_origin.distort(p - c) + c, rtol=0, atol=1e-12)
    np.testing.assert_allclose(m.undistort(m.distort(p)), p, rtol=0, atol=1e-9)
    np.testing.assert_allclose(m.jacobian(p), at_origin.jacobian(p - c), rtol=1e-15)


def _numpy_root(coeffs_desc, rd):
    roots = np.roots(coeffs_desc)
    real = roots[np.abs(roots.imag) < 1e-9].real
    real = real[real >= 0]
    return real[np.argmin(np.abs(real - rd))]


@pytest.mark.parametrize(
    ("name", "k", "poly"),
    [
        # r' = r f(r)  ⇔  r N(r) − r' D(r) = 0, descending coefficients in r
        ("ma2", [-0.1984], lambda k, rd: [k[0], 0.0, 1.0, -rd]),
        ("ma3", [-0.0215, -0.1566], lambda k, rd: [k[1], k[0], 1.0, -rd]),
        ("ma8", [1.6457, 1.6115, 0.4054], lambda k, rd: [k[0] - rd * k[2], 1.0 - rd * k[1], -rd]),
        ("ma9", [1.2790, -0.0119, 1.5478], lambda k, rd: [k[0], -rd * k[2], 1.0 - rd * k[1], -rd]),
    ],
)
def test_ma_closed_form_takes_the_papers_root(name, k, poly):
    m = ld.model(name, k)
    rd = np.linspace(0.01, 0.6, 25)
    q = np.column_stack([rd, np.zeros_like(rd)])
    back, info = m.undistort(q, return_info=True)
    assert (info.iterations == 0).all() and info.converged.all()
    want = np.array([_numpy_root(poly(k, r), r) for r in rd])
    np.testing.assert_allclose(back[:, 0], want, rtol=0, atol=CLOSED_FORM_TOL)


def test_fitzgibbon_closed_form_and_its_limit():
    lam = 0.8
    m = ld.model("fitzgibbon", [lam])
    ru = np.array([0.1, 0.3, 0.5, 0.559, 0.6])  # 4 λ r² > 1 from r = 0.559
    q = np.column_stack([ru, np.zeros_like(ru)])
    d, info = m.distort(q, return_info=True)
    ok = 4 * lam * ru**2 <= 1
    rd = d[ok, 0]
    np.testing.assert_allclose(rd / (1 + lam * rd**2), ru[ok], rtol=0, atol=1e-15)
    assert np.isnan(d[~ok]).all() and (info.n_outside_domain == (~ok).sum())


def _examples():
    for name in ld.models():
        for label, direction, layout, params, _ in _core.examples(name):
            yield pytest.param(name, direction, layout, params, id=f"{name}-{label}")


@pytest.mark.parametrize(("name", "direction", "layout", "params"), list(_examples()))
def test_model_round_trips_through_name_and_params(name, direction, layout, params):
    m = ld.model(name, params, direction=direction, layout=layout)
    assert m.name == name and m.layout() == layout
    np.testing.assert_array_equal(m.params, params)
    assert ld.model(m.name, m.params, direction=m.direction, layout=m.layout()) == m
    if name != "brown" or m.layout() == infer_layout(len(params)):
        assert ld.model(m.name, m.params, direction=m.direction) == m
        if m.direction == ld.registry()[name].default_direction:
            assert ld.model(m.name, m.params) == m
    # The centre travels as a change of coordinates, for every model.
    c = ld.model(name, params, direction=direction, center=CENTER, layout=layout)
    assert c.name == name and c.center == CENTER
    back = ld.model(c.name, c.params, direction=c.direction, center=c.center, layout=c.layout())
    assert back == c
    p = np.array([[0.1, -0.05]]) + CENTER
    np.testing.assert_array_equal(back.distort(p), c.distort(p))


#: Any centre away from the origin, in the example's units.
CENTER = (0.125, -0.0625)


def test_brown_params_are_the_core_order_and_counts_name_their_layout():
    m = ld.Brown.from_opencv(LEFT_D_TYPED)
    assert m.name == "brown" and ld.model("brown", m.params) == m
    assert ld.model("brown", m.params).to_opencv() == m.to_opencv()
    d700 = ld.model("brown", [1.532e-4, -9.656e-8, 7.245e-11], direction="correction")
    assert d700 == ld.Brown(k=[1.532e-4, -9.656e-8, 7.245e-11], direction="correction")
    metashape = ld.Brown(k=[-0.1, 0.02, -0.003, 1e-4], p=[2e-4, -3e-4, 0.05, -0.01])
    assert ld.model("brown", metashape.params, layout={"k": 4, "p": 4}) == metashape
    with pytest.raises(ValueError, match=r"layout of 7 parameters is ambiguous; give layout="):
        ld.model("brown", [0.0] * 7)
    with pytest.raises(ValueError, match=r"expected 8 parameters, got 5"):
        ld.model("brown", [0.0] * 5, layout={"k": 4, "p": 4})
    with pytest.raises(ValueError, match=r"unknown groups \['q'\]"):
        ld.model("brown", [0.0] * 5, layout={"k": 3, "q": 2})
