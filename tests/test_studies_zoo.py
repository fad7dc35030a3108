"""``ld.convert_model`` and the Mallon & Whelan and Ma, Chen & Moore studies."""

from __future__ import annotations

import csv
import io

import numpy as np
import pytest

import lensdist as ld
from lensdist.cli import main
from lensdist.studies import ma, mallon

#: OpenCV's sample camera (samples/data/left_intrinsics.yml) on its 640 × 480 frame.
F, CX, CY = 535.9157, 342.2832, 235.5708
LEFT = ld.Brown.from_opencv([-0.266373, -0.038589, 0.001783, -0.000281, 0.238392])
FRAME = ld.Frame(640 / F, 480 / F, center=(CX / F, CY / F), pixel_size=1 / F)


def test_convert_to_the_same_family_is_exact():
    c = ld.convert_model(LEFT, "brown", FRAME, order=3)
    assert c.max_px < 1e-10
    np.testing.assert_allclose(c.model.params, LEFT.params, rtol=1e-9, atol=1e-15)


def test_convert_across_directions_uses_the_exact_inverse():
    # A correction polynomial fitted to OpenCV's distortion model: its undistort must
    # agree with the exact inverse to the reported error.
    c = ld.convert_model(LEFT, "polynomial", FRAME, order=10, direction="correction")
    assert c.model.direction == "correction"
    p = FRAME.grid(40, 30).reshape(-1, 2)
    err = np.hypot(*(c.model.undistort(p) - LEFT.undistort(p)).T) / FRAME.pixel
    assert err.max() <= c.max_px * 1.01
    assert c.mean_px <= c.p99_px <= c.max_px
    # The decentering makes a radial target worse than a polynomial one.
    radial = ld.convert_model(LEFT, "radial", FRAME, order=6, direction="correction")
    assert radial.mean_px > c.mean_px


def test_convert_reports_a_fold_in_the_frame():
    folds = ld.Brown(k=[-0.3])
    with pytest.raises(ValueError, match="fold"):
        ld.convert_model(folds, "polynomial", ld.Frame(3, 2), order=3)


def test_mallon_fig_1_ordering():
    # Fig. 1: eq. 5 is orders of magnitude better than eqs. 2 and 4 at strong barrel; all
    # three are exact without distortion.
    rows = mallon.run()
    at = {(r.k1, r.model): r.mean_perimeter_error for r in rows}
    assert at[(-0.5, "eq5")] * 10 < at[(-0.5, "eq4")] < at[(-0.5, "eq2")]
    assert all(at[(0.0, m)] < 1e-15 for m in mallon.MODELS)
    # Sub-pixel on a 640-px image over the whole range for eq. 5, the paper's claim.
    assert max(r.mean_perimeter_error for r in rows if r.model == "eq5") * 640 < 0.5


def test_mallon_cli_csv(tmp_path):
    out = tmp_path / "m.csv"
    png = tmp_path / "m.png"
    assert main(["study", "mallon", "--format", "csv", "-o", str(out), "--plot", str(png)]) == 0
    rows = list(csv.DictReader(io.StringIO(out.read_text())))
    assert list(rows[0]) == list(mallon.CSV_COLUMNS)
    assert {r["model"] for r in rows} == {"eq2", "eq4", "eq5"}
    assert {float(r["noise_sigma"]) > 0 for r in rows} == {True, False}
    assert png.read_bytes()[:4] == b"\x89PNG"


def test_ma_models_undistort_in_closed_form():
    rows = ma.run()
    for r in rows:
        # #1–#9 take no Newton step; #0 (the polynomial) has no closed form.
        assert (r.iterations == 0) == (r.model != "ma0"), r
        # The undistortion inverts the fitted model exactly, so its error is the fit's.
        assert r.undistort_mean < 3 * r.fit_mean + 1e-15
    best = {
        k: min((r for r in rows if r.k1 == k and r.model != "ma0"), key=lambda r: r.fit_mean)
        for k in ma.LEVELS
    }
    # Sec. III: the last rational models (#8, #9) are the best non-iterative ones.
    assert {b.model for b in best.values()} <= {"ma8", "ma9", "ma6", "ma7"}
    assert main(["study", "ma", "--format", "csv"]) == 0
