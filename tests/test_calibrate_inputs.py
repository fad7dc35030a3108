"""ld.calibrate refusing observations that are not what they claim (issue #20, point 4):
a view whose corner list is shifted by one against the target, a grid of squares found
as a chessboard (Zhang's own image), corners far noisier than a detector's — each named
by view with what is wrong — and image points outside ``image_size`` warned about."""

from __future__ import annotations

import numpy as np
import pytest
from _fixtures import DATA
from test_calibrate_scenes import SIZE, WIDE_SIZE, scene, wide_scene

import lensdist as ld
from lensdist.calib import _planarity

#: Zhang's image1.gif: his 8 × 8 grid of squares, which OpenCV's detector takes for a
#: 7 × 7 chessboard (tests/data/SOURCES.md).
ZHANG_GIF = DATA / "zhang1998" / "image1.gif"
LENS = ld.Brown(k=[-0.2, 0.05])


@pytest.fixture(scope="module")
def views():
    obj, imgs, _ = scene(LENS, views=6, noise=0.1, seed=3)
    return obj, imgs


@pytest.mark.parametrize(
    ("shift", "how"),
    [(1, "image point i fits target point i + 1"), (-1, "image point i + 1 fits target point i")],
)
def test_a_list_shifted_by_one_names_the_view_and_the_shift(views, shift, how):
    obj, imgs = views
    bad = list(imgs)
    bad[3] = np.roll(imgs[3], -shift, axis=0)
    with pytest.raises(ValueError, match=r"^view 3: its image points are shifted by one") as e:
        ld.calibrate(obj, bad, SIZE, layout={"k": 2})
    assert how in str(e.value) and "start" not in str(e.value)


def test_zhangs_grid_of_squares_taken_for_a_chessboard_is_refused(views):
    det = ld.detect_chessboard(ZHANG_GIF, (7, 7))
    assert det.found and det.image_size == (640, 480)  # a GIF is read
    obj, imgs = views
    board = ld.target_points((7, 7), 1.0)
    with pytest.raises(ValueError, match=r"^view 2: its image points are not a smooth image"):
        ld.calibrate([obj, obj, board, obj], [imgs[0], imgs[1], det.points, imgs[2]], SIZE)
    # The measure itself (the homography RMS there: 5.3 px; the leave-one-out cubic's 9.0).
    rms = _planarity.Checker().misfit(board[:, :2], det.points)[0]
    assert rms > 2 * _planarity.MISFIT_PX


#: The check's bound (px) and the noise it lets through: corner noise of σ px per
#: coordinate gives a leave-one-out RMS of ~2.4 σ (the 12-neighbour cubic's weights).
@pytest.mark.parametrize(("noise", "refused"), [(1.0, False), (2.0, True)])
def test_corners_far_noisier_than_a_detectors_are_refused(views, noise, refused):
    obj, imgs = views
    noisy = list(imgs)
    noisy[4] = imgs[4] + np.random.default_rng(7).normal(scale=noise, size=imgs[4].shape)
    if refused:
        with pytest.raises(ValueError, match=r"^view 4: .* far noisier than a detector's"):
            ld.calibrate(obj, noisy, SIZE, layout={"k": 2})
    else:
        cal = ld.calibrate(obj, noisy, SIZE, layout={"k": 2})
        assert cal.outlier_views == (4,)


def test_wide_angle_views_and_a_turned_board_are_not_refused():
    """The check must not mistake strong distortion, or a board seen upside down (its
    list reversed), for a wrong detection."""
    obj, imgs, _ = wide_scene(ld.model("eucm", [0.6, 1.1]), (305.0, 304.0, 0.0, 321.3, 318.2))
    check = _planarity.Checker()
    worst = max(check.misfit(obj[:, :2], i)[0] for i in imgs)
    assert worst < _planarity.MISFIT_PX / 3
    assert check.problem(obj[:, :2], imgs[0][::-1]) == ""
    cal = ld.calibrate(obj, imgs, WIDE_SIZE, model="eucm", skew=False)
    assert cal.converged and cal.rms_px < 1e-6


def test_points_outside_the_image_warn_and_suggest_the_swap(views):
    obj, imgs = views
    cal = ld.calibrate(obj, imgs, (480, 640), layout={"k": 2})
    (w,) = [w for w in cal.warnings if w.startswith("image points outside the 480 × 640 image")]
    assert "image_size (640, 480) would hold them — are width and height swapped?" in w
    assert "views 0 (" in w
    fine = ld.calibrate(obj, imgs, SIZE, layout={"k": 2})
    assert not any("outside" in w for w in fine.warnings)


def test_a_covariance_that_is_not_finite_is_a_warning_naming_the_parameters(views):
    """No silent NaN: 4 points of one view give 8 equations for the pose's 6 and fx, fy —
    no residual degree of freedom, so no σ² (before issue #20 every std came out NaN
    without a word on OpenCV's own wide-angle corners)."""
    obj, imgs = views
    init = ld.Camera(SIZE, 790.0, 790.0, 322.0, 241.0)
    corners = [0, 10, 77, 87]  # the target's four corners
    cal = ld.calibrate(
        obj[corners], imgs[0][corners], SIZE, layout={}, skew=False, init=init, fix=("cx", "cy")
    )
    assert np.isnan(cal.std["fx"]) and np.isnan(cal.std["fy"]) and cal.std["cx"] == 0.0
    assert (
        "the covariance is not finite for fx, fy: their std is not determined (no residual "
        "degrees of freedom)" in cal.warnings
    )
