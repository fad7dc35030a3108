"""The inverse at the edges of float64 (issue #21, point 6): exact, or flagged — never a
wrong CONVERGED.

CONVERGED means the returned point x passed |f(x) − q| ≤ 1e-11 (|q| + |x|), and
``info.residual`` is that |f(x) − q|, the same quantity for every model and every path
(closed form, Newton, the block kernels); docs/inversion.md states the definition. The
cases are the ones the fuzzer of issue #21 found, each of which failed before the fix:
Fitzgibbon with λ < 0 answering (0, 0) for |q| ≥ 1.4e154, Ma's closed forms answering
(0, 0) for |q| = 1e-200, points next to a fold or pole CONVERGED with residuals of 1e-4
(|q| + |x|) reported as 0, and a domain scan that returned 0 when its first determinant
overflowed.
"""

from __future__ import annotations

import numpy as np
import pytest

import lensdist as ld
from lensdist import Status, _core
from lensdist._model import RegistryModel

#: The core's acceptance, relative to |q| + |x| (docs/inversion.md, "Verdicts").
ACCEPT_TOL = 1e-11
#: ``info.residual`` and |f(x) − q| evaluated here by the direct map's batch kernel: two
#: evaluations of f, each within a few ulps of |q| + |x|.
SAME_RESIDUAL_TOL = 1e-13
#: At |q| = 1e-200 every model is its linear part: a CONVERGED x equals its source to this.
TINY_TOL = 1e-12
#: Distances from the domain's boundary (relative to its radius) of the near-fold points:
#: the issue's |x|/R > 1 − 1e-11, and either side of it.
NEAR_FOLD = [1e-9, 1e-11, 1e-12, 1e-13]

CASES = [
    (name, label, direction, layout, params)
    for name in ld.models()
    for (label, direction, layout, params, _) in _core.examples(name)
]


def _check_honest(model: RegistryModel, q: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Inverts q and holds every verdict to its promise; returns (x, converged)."""
    x, info = model.inverse(q, return_info=True)
    ok = info.converged
    assert np.isnan(x[~ok]).all(), "a flagged point that is not NaN"
    if ok.any():
        f = model.direct(x[ok])
        true = np.hypot(*(f - q[ok]).T)
        scale = np.hypot(*q[ok].T) + np.hypot(*x[ok].T)
        worst = np.argmax(true / scale)
        assert np.all(true <= ACCEPT_TOL * scale), (
            f"CONVERGED with |f(x) − q| = {true[worst]:.3e} at |q| = {scale[worst]:.3e}"
        )
        gap = np.abs(info.residual[ok] - true)
        assert np.all(gap <= SAME_RESIDUAL_TOL * scale), (
            f"reported residual {info.residual[ok][np.argmax(gap / scale)]:.3e}, "
            f"the point's is {true[np.argmax(gap / scale)]:.3e}"
        )
    return x, ok


@pytest.mark.parametrize("case", CASES, ids=lambda c: f"{c[0]}-{c[1]}")
def test_points_next_to_a_fold_or_pole_are_exact_or_flagged(case):
    name, _, direction, layout, params = case
    model = RegistryModel(name, layout, params, direction)
    R = model.invertible_radius
    t = np.linspace(0, 2 * np.pi, 16, endpoint=False) + 0.05
    ray = np.column_stack([np.cos(t), np.sin(t)])
    reach = R if np.isfinite(R) else 1.0
    xs = np.concatenate([reach * (1 - d) * ray for d in NEAR_FOLD])
    q = model.direct(xs)
    _check_honest(model, q[np.isfinite(q).all(axis=1)])


@pytest.mark.parametrize("case", CASES, ids=lambda c: f"{c[0]}-{c[1]}")
def test_tiny_and_huge_targets_are_exact_or_flagged(case):
    name, _, direction, layout, params = case
    model = RegistryModel(name, layout, params, direction)
    t = np.linspace(0, 2 * np.pi, 12, endpoint=False) + 0.1
    ray = np.column_stack([np.cos(t), np.sin(t)])
    x_tiny = 1e-200 * ray
    q_tiny = model.direct(x_tiny)
    x, ok = _check_honest(model, q_tiny)
    # Far inside every domain: never a flag. Where the model fixes the centre (all but a
    # polynomial with a constant term, whose targets are then that constant), it is its
    # linear part there and the answer the point itself, never the centre.
    assert ok.all(), name
    if np.all(np.hypot(*q_tiny.T) < 1e-150):
        np.testing.assert_allclose(x, x_tiny, rtol=TINY_TOL, atol=0)
    for s in [1e10, 1.4e154, 1e200, 1e300]:
        _check_honest(model, s * ray)


def test_fitzgibbon_with_a_pole_never_answers_the_centre():
    # λ < 0: the preimage of any target lies just inside the pole at 1/√−λ. Up to ~1e5
    # float64 can evaluate f there to the tolerance; farther out the answer is a flag.
    model = RegistryModel("fitzgibbon", {"lambda": 1}, [-0.2], "correction")
    scales = np.array([10.0, 1e3, 1e10, 1e100, 1.4e154, 1e200, 1e307])
    q = scales[:, None] * np.array([0.6, 0.8])
    x, ok = _check_honest(model, q)
    assert ok[:2].all()
    qn = np.hypot(*q[ok].T)
    np.testing.assert_allclose(
        np.hypot(*x[ok].T), 2 * qn / (1 + np.sqrt(1 + 0.8 * qn**2)), rtol=1e-12
    )
    assert np.all(np.hypot(*x[ok].T) < 1 / np.sqrt(0.2))
    assert not (x[ok] == 0).all(axis=1).any(), x
    assert set(model.inverse(q[2:], return_info=True)[1].status) <= {
        Status.NOT_CONVERGED,
        Status.OUTSIDE_DOMAIN,
    }


@pytest.mark.parametrize("ident", range(1, 10))
def test_ma_closed_forms_invert_tiny_targets(ident):
    name = f"ma{ident}"
    (_, direction, layout, params, _) = _core.examples(name)[0]
    model = RegistryModel(name, layout, params, direction)
    q = np.array([[1e-200, 0.0], [6e-201, -8e-201], [0.0, 3e-300]])
    x, ok = _check_honest(model, q)
    assert ok.all()
    np.testing.assert_allclose(x, q, rtol=TINY_TOL, atol=0)


def test_domain_scan_survives_an_overflowing_determinant():
    # k2 = 4e-292 sends the scan to ~1e145, where r⁴ overflows at its first sample. The
    # disk ends where float64 stops evaluating det J (3 k1² r⁴ past 1e308: r ≈ 2.4e77).
    model = ld.Brown(k=[0.25, 4e-292])
    assert 1e70 < model.invertible_radius < 1e78
    # (Newton from the target takes ~log(|q|/|x|)/log(3/2) steps on this cubic: points out
    # to 1e4 are within the 100 allowed.)
    x_true = np.array([[0.3, -0.4], [60.0, 80.0], [6e3, -8e3]])
    x, ok = _check_honest(model, model.distort(x_true))
    assert ok.all()
    np.testing.assert_allclose(x, x_true, rtol=1e-12)
