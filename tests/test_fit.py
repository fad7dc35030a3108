"""``ld.fit``: exact recovery where the family contains the truth, conditioning to order 20,
unknown centre and homography, nested families never fitting worse than what they
contain, and refusing underdetermined fits. The papers' tables are in test_studies.py."""

from __future__ import annotations

import importlib

import numpy as np
import pytest
import scipy.linalg
from _fixtures import LEFT_D_TYPED, LEFT_K_TYPED

import lensdist as ld
from lensdist.studies import grompone, mallon

# ``lensdist.fit`` the attribute is the function: the module is imported by its name.
fit_module = importlib.import_module("lensdist.fit")

U = grompone.grid()  # 5104 points of the 1761 × 1174 image (Sec. 3.1)
C = grompone.CENTER
#: A fit of the family that generated the data recovers it to round-off of kilopixel
#: coordinates: ~1e-13 relative, so 1e-9 px leaves room for the solver's conditioning.
EXACT_PX = 1e-9
#: Nonlinear fits stop on LM's relative tolerance; the residual is below a nanopixel.
LM_EXACT_PX = 1e-8


def _data(name: str, table: int = 2) -> np.ndarray:
    return grompone.distorted(name, U, table)


def _same_params(got, want, rtol):
    """Relative agreement, except for coefficients that are zero in the truth: those must
    come out at round-off of the pixel coordinates (1e-9)."""
    got, want = np.asarray(got), np.asarray(want)
    zero = want == 0
    assert np.all(np.abs(got[zero]) < 1e-9), got[zero]
    np.testing.assert_allclose(got[~zero], want[~zero], rtol=rtol)


@pytest.mark.parametrize(
    ("family", "order", "name"),
    [("radial", 4, "R4"), ("radial", 2, "R2"), ("polynomial", 3, "P3"), ("polynomial", 4, "P4")],
)
def test_linear_families_recover_their_own_distortion(family, order, name):
    res = ld.fit(family, U, _data(name), order=order, center=C)
    assert res.max_error < EXACT_PX
    want = grompone.DISTORTIONS[name][1]
    _same_params(res.model.params, want, 1e-7)
    assert res.model.direction == "distortion"
    np.testing.assert_allclose(res.distort(U), _data(name), atol=EXACT_PX)


def test_polynomial_is_stable_to_order_20():
    # The order-4 truth inside an order-20 fit: 462 unknowns, monomials up to 880^20.
    res = ld.fit("polynomial", U, _data("P4"), order=20, center=C)
    assert res.max_error < 1e-7
    res = ld.fit("polynomial", _data("R4"), U, order=20, direction="correction", center=C)
    assert (
        res.mean_error
        < ld.fit(
            "polynomial", _data("R4"), U, order=15, direction="correction", center=C
        ).mean_error
    )


@pytest.mark.parametrize(
    ("family", "order", "name"),
    [("division", 4, "D4"), ("division", 2, "D2"), ("rational", 2, "Ra2")],
)
def test_nonlinear_families_recover_their_own_distortion(family, order, name):
    res = ld.fit(family, U, _data(name), order=order, center=C)
    assert res.max_error < LM_EXACT_PX
    p = res.model.params
    want = np.array(grompone.DISTORTIONS[name][1])
    if family == "rational":
        p = p / p[-1]
    _same_params(p, want, 1e-5)


def test_fov_recovers_itself():
    res = ld.fit("fov", U, _data("F3"), order=3, center=C)
    assert res.max_error < 1e-6
    np.testing.assert_allclose(res.model.params, grompone.DISTORTIONS["F3"][1], rtol=1e-5)


def test_unknown_centre_is_found():
    # Sec. 3.2: from (50, 50) px off, LM finds the true centre of a radial distortion.
    d = _data("R4")
    start = (C[0] + 50, C[1] + 50)
    res = ld.fit("radial", U, d, order=4, center="fit", center_init=start)
    assert res.max_error < LM_EXACT_PX
    np.testing.assert_allclose(res.model.center, C, atol=1e-6)


def test_unknown_homography_is_found():
    # Sec. 4: an unknown homography between the point sets.
    h = np.array([[1.01, 0.02, -3.0], [-0.01, 0.99, 2.0], [1e-6, -2e-6, 1.0]])
    d = _data("R2")
    w = h[2, 0] * d[:, 0] + h[2, 1] * d[:, 1] + 1
    dh = np.column_stack([(d @ h[0, :2] + h[0, 2]) / w, (d @ h[1, :2] + h[1, 2]) / w])
    res = ld.fit("radial", U, dh, order=2, center=C, homography=True)
    # k0 and the homography share a scale, so only their composition is determined.
    assert res.max_error < 1e-6
    assert res.homography is not None and res.homography.shape == (3, 3)
    without = ld.fit("radial", U, dh, order=2, center=C)
    assert without.mean_error > 1e4 * res.mean_error


def test_brown_and_kannala_brandt_are_linear_and_exact():
    rng = np.random.default_rng(3)
    x = rng.uniform(-0.6, 0.6, (2000, 2))
    brown = ld.Brown.from_opencv(LEFT_D_TYPED)
    res = ld.fit("brown", x, brown.distort(x), order=3)
    np.testing.assert_allclose(res.model.params, brown.params, rtol=1e-9, atol=1e-15)
    kb = ld.model("kannala_brandt", [-0.0139, 0.0478, -0.0467, 0.0093])
    res = ld.fit("kannala_brandt", x * 3, kb.distort(x * 3), order=4)
    np.testing.assert_allclose(res.model.params, kb.params, rtol=1e-8, atol=1e-13)


@pytest.mark.parametrize("name", ["ma3", "ma6", "ma8", "ma9", "mallon5", "fitzgibbon"])
def test_fixed_size_families(name):
    params = {
        "ma3": [-0.0215, -0.1566],
        "ma6": [-0.0174, 0.1702],
        "ma8": [1.6457, 1.6115, 0.4054],
        "ma9": [1.2790, -0.0119, 1.5478],
        "mallon5": [-0.2, -0.05, 0.02, 0.01, -0.18, -0.06],
        "fitzgibbon": [-0.2],
    }[name]
    truth = ld.model(name, params)
    rng = np.random.default_rng(5)
    x = rng.uniform(-0.5, 0.5, (3000, 2))
    res = ld.fit(name, x, truth.direct(x), direction=truth.direction)
    assert res.max_error < 1e-10
    np.testing.assert_allclose(res.model.params, params, rtol=1e-6, atol=1e-9)


def test_bad_input():
    with pytest.raises(ValueError, match=r"^fit: unknown model 'nope'"):
        ld.fit("nope", U, U)
    with pytest.raises(ValueError, match="must match"):
        ld.fit("radial", U, U[:-1])
    bad = U.copy()
    bad[3, 0] = np.nan
    with pytest.raises(ValueError, match="NaN"):
        ld.fit("radial", bad, U)
    with pytest.raises(ValueError, match="fixed set"):
        ld.fit("ma8", U, U, order=3)
    with pytest.raises(ValueError, match="order"):
        ld.fit("radial", U, U, order=0)
    with pytest.raises(ValueError, match="center"):
        ld.fit("radial", U, U, center="guess")


def test_table_3_radial_and_division_find_the_centre():
    # Sec. 3.2: "for the radial model and the division model, the LM could still find the
    # true distortion center, and the minimized error was the same as when the distortion
    # center was known" — Table 3's R and D rows equal Table 2's.
    d = _data("R4")
    start = (C[0] + grompone.CENTER_OFFSET[0], C[1] + grompone.CENTER_OFFSET[1])
    for family in ("radial", "division"):
        known = ld.fit(family, d, U, order=4, direction="correction", center=C)
        found = ld.fit(
            family, d, U, order=4, direction="correction", center="fit", center_init=start
        )
        assert found.mean_error == pytest.approx(known.mean_error, rel=0.05)
        assert np.hypot(*(np.asarray(found.model.center) - C)) < 0.5


# --------------------------------------------------------------------------- nesting

#: Mallon & Whelan's Fig. 2 level where eq. 5 from its algebraic start alone ended worse
#: than eq. 4 (D̄ 3.55e-4 against 2.41e-4, the issue's 3.4e-4 against 2.3e-4).
ISSUE_K1 = -0.15


def _mallon_noisy(k1: float) -> tuple[np.ndarray, np.ndarray]:
    """The study's Fig. 2 data at level ``k1``: (noisy distorted points, ideal points)."""
    pts, _ = mallon.grid()
    for level, _, _, d_obs in mallon.levels(noise=True):
        if abs(level - k1) < 1e-12:  # LEVELS come from linspace
            return d_obs, pts
    raise AssertionError(f"no Fig. 2 level {k1}")


def test_mallon5_never_fits_worse_than_mallon4_on_noisy_data():
    d_obs, pts = _mallon_noisy(ISSUE_K1)
    eq5 = ld.fit("mallon5", d_obs, pts, direction="correction")
    eq4 = ld.fit("mallon4", d_obs, pts, direction="correction")
    # Exact, not approximate: eq. 4's own fit, embedded in eq. 5, is one of eq. 5's
    # candidates, and its cost is evaluated the same way.
    assert eq5.mean_error <= eq4.mean_error
    # ... and here eq. 5's extra freedom buys something real: the noise floor is
    # σ√2 = 2.2e-4 and eq. 4 sits 9 % above it.
    assert eq5.mean_error < 0.99 * eq4.mean_error


@pytest.mark.parametrize("k1", [round(float(k), 2) for k in mallon.LEVELS[mallon.LEVELS < 0]])
def test_mallon5_contains_every_mallon_form_at_every_fig_2_level(k1):
    d_obs, pts = _mallon_noisy(k1)
    eq5 = ld.fit("mallon5", d_obs, pts, direction="correction").mean_error
    for inner in ("mallon2", "mallon3", "mallon4", "fitzgibbon"):
        assert eq5 <= ld.fit(inner, d_obs, pts, direction="correction").mean_error, inner


#: Linear least squares with a known centre is exact, so a linear container is compared
#: with what it contains up to the solver's round-off on these O(1) coordinates, not
#: exactly: 1e-12 relative of D̄.
LINEAR_ROUNDOFF_REL = 1e-12


def _barrel_pairs(center=(0.0, 0.0)):
    """Mallon's grid distorted by k1 = −0.3, k2 = −0.15 (a strong barrel), with σ = 1e-4
    noise on the distorted points: (ideal, distorted)."""
    pts, _ = mallon.grid()
    pts = pts + center
    d = ld.model("brown", [-0.3, -0.15, 0.0, 0.0], center=center).distort(pts)
    rng = np.random.default_rng(17)
    return pts, d + rng.normal(0.0, 1e-4, d.shape)


def _nestings():
    """Every direct containment the fit enforces: (family, order, contained, its order)."""
    out = []
    for family, order in [
        ("mallon5", None),
        ("ma0", None),
        ("ma3", None),
        ("ma6", None),
        ("ma7", None),
        ("ma8", None),
        ("ma9", None),
        ("radial", 1),
        ("radial", 2),
        ("radial", 4),
        ("division", 1),
        ("division", 2),
        ("division", 3),
        ("brown", 1),
        ("brown", 2),
        ("kannala_brandt", 2),
        ("polynomial", 3),
        ("rational", 2),
        ("fov", 2),
    ]:
        for inner, inner_order, _ in fit_module._contained(family, order or 0):
            out.append((family, order, inner, inner_order or None))
    return out


@pytest.mark.parametrize(("family", "order", "inner", "inner_order"), _nestings())
@pytest.mark.parametrize("direction", ["distortion", "correction"])
def test_a_family_never_fits_worse_than_one_it_contains(
    family, order, inner, inner_order, direction
):
    u, d = _barrel_pairs()
    src, dst = (u, d) if direction == "distortion" else (d, u)
    outer = ld.fit(family, src, dst, order=order, direction=direction)
    contained = ld.fit(inner, src, dst, order=inner_order, direction=direction)
    exact = family in fit_module.LINEAR
    slack = LINEAR_ROUNDOFF_REL * contained.mean_error if exact else 0.0
    assert outer.mean_error <= contained.mean_error + slack


@pytest.mark.parametrize(
    ("family", "order", "inner", "inner_order"),
    [("mallon5", None, "mallon4", None), ("radial", 3, "radial", 2), ("division", 2, "ma7", None)],
)
def test_nesting_holds_with_an_unknown_centre(family, order, inner, inner_order):
    u, d = _barrel_pairs(center=(0.03, -0.02))
    kw = {"direction": "correction", "center": "fit", "center_init": (0.0, 0.0)}
    outer = ld.fit(family, d, u, order=order, **kw)
    contained = ld.fit(inner, d, u, order=inner_order, **kw)
    assert outer.mean_error <= contained.mean_error


def test_the_nesting_table_has_no_cycle():
    # Each fit solves what it contains first: a cycle would recurse forever.
    seen: dict[tuple[str, int], int] = {}

    def depth(family, order, stack=()):
        key = (family, order)
        assert key not in stack, f"cycle through {key}"
        if key not in seen:
            inner = fit_module._contained(family, order)
            seen[key] = 1 + max((depth(f, o, (*stack, key)) for f, o, _ in inner), default=0)
        return seen[key]

    for family in ld.models():
        depth(family, 0 if fit_module._orders(family, None) == [0] else 6)


def test_embeddings_reproduce_the_contained_model():
    # Each embedding maps the contained model's parameters to the same function.
    rng = np.random.default_rng(8)
    x = rng.uniform(-0.5, 0.5, (50, 2))
    for family, order, inner, inner_order in _nestings():
        n_inner = fit_module.n_params(inner, inner_order or 0)
        theta = rng.uniform(-0.05, 0.05, n_inner)
        if inner in ("radial", "division"):
            theta[0] = 1.0
        if inner == "fov":
            theta[:2] = [1.0, 0.5]
        if inner == "polynomial":
            theta = fit_module._identity("polynomial", inner_order, 1.0) + theta
        embed = next(e for f, o, e in fit_module._contained(family, order or 0) if f == inner)
        a = fit_module._build(inner, theta, "distortion", None).direct(x)
        b = fit_module._build(family, embed(theta), "distortion", None).direct(x)
        np.testing.assert_allclose(b, a, rtol=0, atol=1e-14, err_msg=f"{inner} in {family}")


# ----------------------------------------------------------------- underdetermined


@pytest.mark.parametrize(
    ("family", "order", "n_points", "message"),
    [
        # 3 points, 6 equations, 12 unknowns
        ("polynomial", 2, 3, r"polynomial of order 2 has 12 unknowns .* give 6 equations"),
        ("radial", 4, 2, r"radial of order 4 has 5 unknowns .* give 4 equations"),
        ("mallon5", None, 2, r"mallon5 has 6 unknowns .* give 4 equations"),
    ],
)
def test_fewer_equations_than_unknowns_is_an_error(family, order, n_points, message):
    rng = np.random.default_rng(2)
    x = rng.uniform(-0.5, 0.5, (n_points, 2))
    with pytest.raises(ValueError, match=message):
        ld.fit(family, x, x * 1.01, order=order)


def test_the_centre_and_homography_count_as_unknowns():
    x = np.random.default_rng(4).uniform(-0.5, 0.5, (4, 2))
    # 8 equations: radial order 4 alone (5) fits, with its centre (7) too, with a
    # homography (5 + 8 = 13) not.
    ld.fit("radial", x, x * 1.01, order=4)
    ld.fit("radial", x, x * 1.01, order=4, center="fit")
    with pytest.raises(ValueError, match=r"13 unknowns \(5 parameters \+ 8 for the homography\)"):
        ld.fit("radial", x, x * 1.01, order=4, homography=True)


def test_repeated_points_count_once():
    x = np.random.default_rng(5).uniform(-0.5, 0.5, (3, 2))
    many = np.repeat(x, 100, axis=0)  # 300 pairs, 3 distinct points, 6 equations
    with pytest.raises(ValueError, match=r"300 point pairs give 6 equations .*3 distinct"):
        ld.fit("polynomial", many, many, order=2)


def test_all_points_identical_is_an_error():
    same = np.tile([[0.25, -0.125]], (40, 1))
    with pytest.raises(
        ValueError, match=r"all 40 src points are the same point \(0\.25, -0\.125\)"
    ):
        ld.fit("fitzgibbon", same, same * 0.9, direction="correction")
    with pytest.raises(ValueError, match="same point"):
        ld.fit("radial", same, same, order=1)
    # −0.0 is 0.0: still one point.
    signed = np.array([[0.0, 1.0], [-0.0, 1.0]] * 5)
    with pytest.raises(ValueError, match="all 10 src points are the same point"):
        ld.fit("radial", signed, signed, order=1)


def test_exactly_determined_fits_still_run():
    # As many equations as unknowns is a fit, not an error: ma8's 3 unknowns from 2 points.
    truth = ld.model("ma8", [1.6457, 1.6115, 0.4054])
    x = np.array([[0.3, 0.1], [-0.2, 0.4]])
    res = ld.fit("ma8", x, truth.direct(x))
    assert res.max_error < 1e-8


# ------------------------------------------------------------------------- solver


def test_csne_settles_without_qr_below_cond_1e7(monkeypatch):
    # cond ≈ 1.4e6 after equilibration (the D700's 9-coefficient inverse): three
    # refinement steps settle, where two did not and QR was run after them for nothing.
    s = np.linspace(0.0, 1.0, 4000)
    a = np.column_stack([s**i for i in range(1, 10)])
    y = a @ np.linspace(1.0, -1.0, 9)
    calls = []
    monkeypatch.setattr(scipy.linalg, "lstsq", lambda *a, **k: calls.append(1))
    x = fit_module._solve(a, y)
    assert calls == []
    np.testing.assert_allclose(a @ x, y, rtol=0, atol=1e-12)


# ------------------------------------------------------------- the minimax criterion

#: Chebyshev's theorem: the best approximation of x^(n+1) on [−1, 1] by a polynomial of
#: degree n errs by at most 2^(−n) (the monic T_(n+1) / 2^n equioscillates n + 2 times).
#: Lawson's 60 passes come within 0.4 % of it on 4001 uniform points (measured, n = 3..8).
CHEBYSHEV_REL = 0.01
#: The grid holds ±1 and is dense: its optimum is 2^(−n) to this relative precision.
CHEBYSHEV_GRID_REL = 1e-3


@pytest.mark.parametrize("n", [3, 4, 6])
def test_refine_max_reaches_chebyshevs_bound(n):
    x = np.linspace(-1.0, 1.0, 4001)
    src = np.column_stack([x, np.zeros_like(x)])
    dst = np.column_stack([x ** (n + 1), np.zeros_like(x)])
    lsq = ld.fit("polynomial", src, dst, order=n)
    best = 2.0**-n
    assert lsq.max_error > 1.5 * best  # least squares spends the ends of the interval
    m = fit_module.refine_max(lsq.model, src, dst)
    e = np.hypot(*(m.direct(src) - dst).T).max()
    assert best * (1 - CHEBYSHEV_GRID_REL) <= e <= best * (1 + CHEBYSHEV_REL)
    assert m.layout() == lsq.model.layout() and m.direction == lsq.model.direction


def test_refine_max_lowers_a_nonlinear_fit_and_leaves_round_off_alone():
    # A division model (nonlinear: a denominator) fitted to a radial distortion it cannot
    # hold: the refinement lowers the max by halved linearized steps.
    truth = ld.model("radial", [1.0, 0.0, -0.2, 0.0, 0.05])
    g = np.stack(np.meshgrid(np.linspace(-1, 1, 41), np.linspace(-0.75, 0.75, 31)), -1)
    src = g.reshape(-1, 2)
    dst = truth.direct(src)
    lsq = ld.fit("division", src, dst, order=2)
    m = fit_module.refine_max(lsq.model, src, dst)
    e = np.hypot(*(m.direct(src) - dst).T).max()
    assert e < 0.9 * lsq.max_error
    # Below the floor nothing moves: the same model comes back.
    assert fit_module.refine_max(lsq.model, src, dst, floor=2 * lsq.max_error) is lsq.model


def test_convert_model_criterion():
    # OpenCV's sample camera (samples/data/left_intrinsics.yml), Brown of order 2 (no k3):
    # least squares D∞ 7.38 px, minimax 1.44 px (measured), D̄ 0.56 → 0.99 px.
    f, _, cx, cy = LEFT_K_TYPED
    left = ld.Brown.from_opencv(LEFT_D_TYPED)
    frame = ld.Frame(640 / f, 480 / f, center=(cx / f, cy / f), pixel_size=1 / f)
    lsq = ld.convert_model(left, "brown", frame, order=2)
    assert lsq.criterion == "lsq" and lsq.lsq_max_px is None
    mm = ld.convert_model(left, "brown", frame, order=2, criterion="minimax")
    assert mm.lsq_max_px == pytest.approx(lsq.max_px, rel=1e-12)
    assert mm.lsq_mean_px == pytest.approx(lsq.mean_px, rel=1e-12)
    assert mm.max_px < lsq.max_px / 4 and mm.mean_px > lsq.mean_px
    assert mm.fit.max_error / frame.pixel == pytest.approx(mm.max_px, rel=1e-12)
    with pytest.raises(ValueError, match='convert_model: criterion must be "lsq" or "minimax"'):
        ld.convert_model(left, "brown", frame, order=2, criterion="Minimax")


def test_convert_model_minimax_keeps_least_squares_where_the_refinement_is_worse(monkeypatch):
    # The refinement runs on a 20,000-point subgrid and the result is measured on the full
    # grid: a refined model worse there than least squares is not returned.
    import importlib

    convert_module = importlib.import_module("lensdist.convert")  # ld.convert is a function

    f, _, cx, cy = LEFT_K_TYPED
    left = ld.Brown.from_opencv(LEFT_D_TYPED)
    frame = ld.Frame(640 / f, 480 / f, center=(cx / f, cy / f), pixel_size=1 / f)
    lsq = ld.convert_model(left, "brown", frame, order=2)
    worse = ld.Brown(k=[0.0, 0.0])
    monkeypatch.setattr(convert_module, "refine_max", lambda *a, **kw: worse)
    mm = ld.convert_model(left, "brown", frame, order=2, criterion="minimax")
    assert mm.model is lsq.model or mm.model.params.tolist() == lsq.model.params.tolist()
    assert mm.max_px == pytest.approx(lsq.max_px, rel=1e-12)
    assert mm.max_px <= mm.lsq_max_px
