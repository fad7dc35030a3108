"""Frame-optimal inverses and the residual report, on Drap & Lefèvre's two cameras
(Tables 1, 3, 5; Fig. 4) and on OpenCV's sample camera (with decentering)."""

from __future__ import annotations

import importlib
import math

import numpy as np
import pytest
import scipy.linalg
from _fixtures import LEFT_D_TYPED, LEFT_K_TYPED
from threadpoolctl import threadpool_info

import lensdist as ld
from lensdist.studies import drap

fit_module = importlib.import_module("lensdist.fit")
inverse_fit_module = importlib.import_module("lensdist.inverse_fit")

D700_FRAME = drap.d700_frame()  # Sec. 4.2: 36 × 24 mm, pixel 0.008459 mm

#: The issue's targets for the D700's frame-optimal inverse, max over the full frame.
MAX_PX_4_COEFFS = 0.05
MAX_PX_9_COEFFS = 1e-4

P32_K, P32_FOCAL_MM = drap.P32_K, drap.P32_FOCAL_MM
p32_frame = drap.p32_frame  # Table 5, in focal-normalized units (see drap.P32_FOCAL_MM)
d700 = drap.d700  # Table 1's coefficients as the correction model PhotoModeler made


def _printed_series() -> ld.Brown:
    return drap.printed_series(drap.D700_K, drap.TABLE_1_INVERSE)


def test_frame_geometry():
    f = D700_FRAME
    assert f.corner_radius == pytest.approx(math.hypot(18, 12), rel=1e-15)
    assert f.size_px == pytest.approx((36 / 0.008459, 24 / 0.008459))
    g = f.grid(100, 100)
    assert g.shape == (100, 100, 2)
    assert g[0, 0].tolist() == [-18.0, -12.0] and g[-1, -1].tolist() == [18.0, 12.0]
    p = p32_frame()
    # The eccentric centre: the farthest corner is the top-right one, 57.82 mm away.
    assert p.corner_radius * P32_FOCAL_MM == pytest.approx(57.816, abs=1e-3)
    far = p.corners()[np.argmax(np.hypot(*p.corners().T))]
    assert far[0] > 0 and far[1] < 0


@pytest.mark.parametrize(
    ("n", "limit"), [(4, MAX_PX_4_COEFFS), (9, MAX_PX_9_COEFFS)], ids=["k1-k4", "k1-k9"]
)
def test_d700_frame_optimal_inverse(n, limit):
    minimax, rep = ld.fit_inverse(d700(), D700_FRAME, n, criterion="minimax")
    _, rep_lsq = ld.fit_inverse(d700(), D700_FRAME, n, criterion="lsq")
    assert isinstance(minimax, ld.Brown) and minimax.direction == "distortion"
    assert len(minimax.k) == n and not minimax.p
    assert rep.max_px <= limit
    # Minimax beats least squares on the max, least squares wins on the mean.
    assert rep.max_px < rep_lsq.max_px and rep_lsq.mean_px < rep.mean_px
    series = ld.inverse_report(d700(), ld.series_inverse(d700(), n), D700_FRAME)
    assert series.max_px > 1000 * rep.max_px
    assert rep.share_below_0_2px == 1.0 and rep.n_failed == 0
    assert rep.mean_px <= rep.p99_px <= rep.max_px


def test_d700_nine_coefficient_lsq_meets_the_target_too():
    _, rep = ld.fit_inverse(d700(), D700_FRAME, 9)
    assert rep.max_px <= MAX_PX_9_COEFFS


def test_table_3_full_frame_shares():
    # Table 3: 10,000 pixels (a 100 × 100 grid over the frame), 9344 below 0.2 px and 9732
    # below 1 px — reproduced exactly with the table's own b7 and the residual taken on
    # frame points through the correction model, then the inverse.
    rep = ld.inverse_report(d700(), _printed_series(), D700_FRAME, grid=D700_FRAME.grid(100, 100))
    assert rep.n_points == 10_000
    assert round(rep.share_below_0_2px * 10_000) == 9344
    assert round(rep.share_below_1px * 10_000) == 9732
    # With Appendix C's b7 the series is worse, and it warns that the corners lie past
    # the series' radius of convergence.
    formula = ld.inverse_report(
        d700(), ld.series_inverse(d700(), 9), D700_FRAME, grid=D700_FRAME.grid(100, 100)
    )
    assert formula.share_below_1px < rep.share_below_1px
    assert formula.past_convergence and "radius of convergence" in str(formula.series_warning())
    assert formula.inverse_input_radius > formula.convergence_radius


#: Fig. 4a (k1..k4, along X from the CoD to the frame border): "The maximum residual is
#: close to 4 pixels"; Fig. 4b (k1..k9): "less than 0.07 pixel on the frame border". Read
#: off a plot, so bands rather than digits: we get 3.65 px and 0.096 px (0.26 px with the
#: formula's b7).
FIG_4A_BAND = (3.0, 4.5)
FIG_4B_MAX = 0.1


def test_fig_4_residuals_along_x():
    x = np.column_stack([np.linspace(0, 18, 1001), np.zeros(1001)])
    s4 = ld.series_inverse(d700(), 4)
    e4 = ld.inverse_report(d700(), s4, D700_FRAME, grid=x)
    assert FIG_4A_BAND[0] < e4.max_px < FIG_4A_BAND[1]
    e9 = ld.inverse_report(d700(), _printed_series(), D700_FRAME, grid=x)
    assert e9.max_px < FIG_4B_MAX
    assert e9.worst_point[0] == 18.0  # the border, as Fig. 4 shows


def test_p32_eccentric_centre():
    m = ld.Brown(k=P32_K, direction="correction")
    frame = p32_frame()
    inverse, rep = ld.fit_inverse(m, frame, 9, criterion="minimax")
    assert rep.max_px < 1e-6
    # The series converges on this frame (radius 1.2467 against a reach of 0.974), but
    # nine terms leave a tenth of a pixel in the farthest corner.
    series = ld.inverse_report(m, ld.series_inverse(m, 9), frame)
    assert not series.warnings and not series.past_convergence
    assert series.inverse_input_radius < series.convergence_radius
    assert 0.01 < series.max_px < 1.0
    # The five fiducial marks of Table 5 (mm from the centre, y up; "left" is printed as
    # (−37.5, 37.5), read as (−37.5, 0)) survive the round trip at sub-micropixel level.
    fid = np.array(list(drap.P32_FIDUCIALS_MM.values())) * [1, -1] / P32_FOCAL_MM
    back = inverse.distort(m.undistort(fid))
    assert np.max(np.hypot(*(back - fid).T)) / frame.pixel < 1e-6


def test_decentering_is_fitted_too():
    # OpenCV's sample camera (samples/data/left_intrinsics.yml) on its 640 × 480 frame.
    f, _, cx, cy = LEFT_K_TYPED
    m = ld.Brown.from_opencv(LEFT_D_TYPED)
    frame = ld.Frame(640 / f, 480 / f, center=(cx / f, cy / f), pixel_size=1 / f)
    lsq, rep = ld.fit_inverse(m, frame, 5)
    _, rep_mm = ld.fit_inverse(m, frame, 5, criterion="minimax")
    assert lsq.direction == "correction" and len(lsq.p) == 2
    # The correction's decentering opposes the distortion's.
    assert np.all(np.sign(lsq.p) == -np.sign(m.p))
    assert rep_mm.max_px < rep.max_px
    # Brown's form cannot hold the exact inverse of decentering (the inverse has cross
    # terms p·k r⁴ … of its own): this camera keeps 0.05 px mean, 0.17 px minimax max at
    # the corners however many radial terms. Without p1, p2 it is much worse.
    assert rep.mean_px < 0.2 and rep_mm.max_px < 1.0
    radial_only = ld.Brown(k=lsq.k, direction="correction")
    assert ld.inverse_report(m, radial_only, frame).mean_px > 2 * rep.mean_px


def test_bad_input():
    with pytest.raises(ValueError, match=r"Frame\.width"):
        ld.Frame(-1, 2)
    with pytest.raises(ValueError, match=r"Frame\.center"):
        ld.Frame(1, 2, center=(1, 2, 3))
    with pytest.raises(ValueError, match=r"Frame\.pixel_size"):
        ld.Frame(1, 2, pixel_size=0)
    with pytest.raises(ValueError, match="n_coeffs"):
        ld.fit_inverse(d700(), D700_FRAME, 0)
    with pytest.raises(ValueError, match="criterion"):
        ld.fit_inverse(d700(), D700_FRAME, 3, criterion="l1")  # type: ignore[arg-type]
    with pytest.raises(TypeError, match=r"ld\.Frame"):
        ld.fit_inverse(d700(), (36, 24), 3)  # type: ignore[arg-type]
    with pytest.raises(ValueError, match="series_inverse"):
        ld.series_inverse(ld.Brown(k=[0.1], p=[0.01, 0.0]), 5)
    with pytest.raises(ValueError, match="opposite direction"):
        ld.inverse_report(d700(), d700(), D700_FRAME)
    # A barrel lens whose fold lies inside the frame: no inverse exists at the corners.
    folds = ld.Brown(k=[-0.3])
    with pytest.raises(ValueError, match="fold"):
        ld.fit_inverse(folds, ld.Frame(3, 2), 4)


def test_series_report_warns_past_the_radius_of_convergence():
    # Sec. 5.2: the D700's frame corner (21.63 mm) maps to 22.89 mm in the series' domain,
    # past its radius of convergence 22.04 mm: the report itself says so, not only the CLI.
    rep = ld.inverse_report(d700(), ld.series_inverse(d700(), 9), D700_FRAME)
    assert rep.inverse_input_radius == pytest.approx(22.8875, abs=1e-4)
    assert rep.convergence_radius == pytest.approx(22.0366, abs=1e-4)
    assert rep.series_warning() in rep.warnings
    assert any("radius of convergence" in w for w in rep.warnings)
    assert rep.as_dict()["warnings"] == list(rep.warnings)
    # Every order of the series, and the paper's own table (its misprinted b7 included).
    for n in (1, 4):
        assert ld.inverse_report(d700(), ld.series_inverse(d700(), n), D700_FRAME).warnings
    assert ld.inverse_report(d700(), _printed_series(), D700_FRAME).warnings


def test_fitted_inverse_reports_no_series_warning():
    # The fit is not a series: used past the series' radius it is still exact to 1e-5 px.
    inv, rep = ld.fit_inverse(d700(), D700_FRAME, 9)
    assert rep.past_convergence and not rep.warnings
    assert not ld.inverse_report(d700(), inv, D700_FRAME).warnings


def test_fit_inverse_runs_on_one_blas_thread(monkeypatch):
    seen = []
    solve = inverse_fit_module._solve

    def spy(a, y):
        seen.extend(p["num_threads"] for p in threadpool_info() if p["user_api"] == "blas")
        return solve(a, y)

    monkeypatch.setattr(inverse_fit_module, "_solve", spy)
    ld.fit_inverse(d700(), D700_FRAME, 4)
    assert seen and set(seen) == {1}


def test_nine_coefficients_need_no_qr(monkeypatch):
    # The D700's 9-coefficient design has cond ≈ 1.4e6 after equilibration: the corrected
    # semi-normal equations settle in three steps, and QR (what two steps fell back to,
    # 140 of the solve's 280 ms on one thread) is never run.
    calls = []
    lstsq = scipy.linalg.lstsq

    def spy(*a, **k):
        calls.append(1)
        return lstsq(*a, **k)

    monkeypatch.setattr(scipy.linalg, "lstsq", spy)
    _, rep = ld.fit_inverse(d700(), D700_FRAME, 9)
    assert calls == []
    assert rep.max_px <= MAX_PX_9_COEFFS
