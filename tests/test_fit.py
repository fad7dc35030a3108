"""``ld.fit``: exact recovery where the family contains the truth, conditioning to order 20,
unknown centre and homography, and Grompone von Gioi et al.'s Table 2 cells."""

from __future__ import annotations

import csv
import io
import math

import numpy as np
import pytest

import lensdist as ld
from lensdist.cli import main
from lensdist.studies import grompone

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
    brown = ld.Brown.from_opencv([-0.266373, -0.038589, 0.001783, -0.000281, 0.238392])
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
    with pytest.raises(ValueError, match="unknown family"):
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


#: Cells of Table 2 (known centre) our fits must match within the study's factor: the
#: radial, division and polynomial rows on the radial, division and polynomial columns.
TABLE_2_ROWS = [("R", 4), ("D", 2), ("D", 4), ("P", 3), ("P", 8), ("P", 15)]
TABLE_2_COLUMNS = ["R2", "D4", "P4"]


def test_table_2_cells_match_the_paper():
    paper = grompone._parse(grompone.PAPER[2])
    rows = {(lab, o): i for i, (lab, _, o) in enumerate(grompone.CORRECTIONS)}
    for name in TABLE_2_COLUMNS:
        d = _data(name)
        for lab, order in TABLE_2_ROWS:
            family = next(f for lb, f, o in grompone.CORRECTIONS if lb == lab and o == order)
            res = ld.fit(family, d, U, order=order, direction="correction", center=C)
            mean, _ = paper[rows[(lab, order)]][grompone.COLUMNS.index(name)]
            ratio = max(res.mean_error / mean, mean / res.mean_error)
            assert ratio < grompone.FACTOR, f"{lab}{order} on {name}: {res.mean_error} vs {mean}"


def test_study_grompone_csv(tmp_path):
    out = tmp_path / "t4.csv"
    assert main(["study", "grompone", "--table", "4", "--format", "csv", "-o", str(out)]) == 0
    rows = list(csv.DictReader(io.StringIO(out.read_text())))
    assert list(rows[0]) == list(grompone.CSV_COLUMNS)
    assert len(rows) == len(grompone.CORRECTIONS) * len(grompone.COLUMNS)
    # Sec. 3.4: with tangential distortion the radial models stay near 1e+0 px while the
    # order-15 polynomial reaches 1e-7 px or better.
    keys = ("correction", "correction_order", "distortion", "distortion_order")
    cell = {tuple(r[k] for k in keys): r for r in rows}
    assert float(cell[("R", "4", "R", "4")]["mean_px"]) > 1.0
    assert float(cell[("P", "15", "R", "4")]["mean_px"]) < 0.05
    assert float(cell[("P", "15", "P", "3")]["mean_px"]) < 1e-6
    assert all(math.isfinite(float(r["mean_px"])) for r in rows)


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
