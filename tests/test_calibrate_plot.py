"""The ``lensdist calibrate --plot`` figure (issue #20): outlier views in a colour no view
has, residual arrows inside the frame panel, and one smallest uncertainty figure — the
text report's — in the panel's title and at the foot of its colour scale."""

from __future__ import annotations

import numpy as np
import pytest
from matplotlib.colors import to_rgb
from test_calibrate_scenes import SIZE, scene

import lensdist as ld
from lensdist._plotting import _pyplot
from lensdist.calib import plot
from lensdist.calib._report import uncertainty_line, uncertainty_summary

#: The outlier colour and a view colour differ by at least this (RGB distance in [0, 1]³;
#: matplotlib's tab20 red, #d62728, is 0.19 from pure red and was a view colour).
COLOUR_APART = 0.3


@pytest.fixture(scope="module")
def with_outlier():
    """30 views, one of them (3 % of the points) bent by a 3 px wave: an outlier (a smooth
    image still, so not refused) whose residuals, ~10× the p95, are drawn capped."""
    obj, imgs, _ = scene(ld.Brown(k=[-0.2, 0.05]), views=30, noise=0.1, seed=3)
    imgs[5] = imgs[5] + np.column_stack([0 * imgs[5][:, 0], 3 * np.sin(imgs[5][:, 0] / 60)])
    cal = ld.calibrate(obj, imgs, SIZE, layout={"k": 2})
    assert cal.outlier_views == (5,)
    return cal, imgs


@pytest.mark.parametrize("n", [1, 13, 40])
def test_no_view_has_the_outlier_colour(n):
    red = np.array(to_rgb(plot.OUTLIER_COLOUR))
    d = np.linalg.norm(plot.view_colours(n)[:, :3] - red, axis=1)
    assert d.min() > COLOUR_APART


def test_arrows_stay_inside_the_frame(with_outlier):
    cal, imgs = with_outlier
    drawn, scale, shortened = plot.arrows(cal, imgs)
    w, h = cal.camera.size
    for o, d, r in zip(imgs, drawn, cal.residuals, strict=True):
        tips = o + d
        assert np.all(tips >= -0.5) and np.all(tips <= np.array([w, h]) - 0.5)
        # Shortened along their own direction, never lengthened.
        cross = d[:, 0] * r[:, 1] - d[:, 1] * r[:, 0]
        assert np.allclose(cross, 0.0, atol=1e-9 * np.abs(r).max() ** 2 / scale)
        assert np.all(np.hypot(*d.T) <= np.hypot(*r.T) / scale * (1 + 1e-12))
    assert shortened > 0  # the outlier's arrows are capped
    longest = max(np.hypot(*d.T).max() for d in drawn)
    assert longest <= plot.ARROW_MAX_SHARE * w * (1 + 1e-12)


def test_one_smallest_uncertainty_figure(with_outlier):
    cal, imgs = with_outlier
    plt = _pyplot()
    fig, ax = plt.subplots()
    try:
        levels = plot._uncertainty(fig, ax, cal, imgs)
        title = ax.get_title(loc="left")
    finally:
        plt.close(fig)
    mid, _ = uncertainty_summary(cal)
    assert title.replace("\n", " ") == uncertainty_line(cal)
    assert levels[0] == mid
    line = ld.calib._report.summary_lines  # the text report's last line is the same one
    assert uncertainty_line(cal) in line(cal, [], "brown:k2", False)[-1]
