"""ld.calibrate on synthetic scenes with a known camera: exact recovery without noise for
several families of the zoo (distortion and correction ones), estimates consistent with
their reported standard deviations under noise, the projection uncertainty against a
Monte Carlo over noise draws, and every registered family running or flagging."""

from __future__ import annotations

import numpy as np
import pytest
from test_calibrate_scenes import K_TRUE, SIZE, scene, values

import lensdist as ld

#: The families and true parameters of the synthetic tests: OpenCV's five, Ma's #0 and
#: #9 (Table III's k), the division model (d0 is fixed at 1: a scale), an order-2
#: rational model (its degree ≤ 1 terms fixed at the identity: K's and the poses'), the
#: equidistant fisheye with four terms, and two correction families (their projection is
#: the core's exact inverse, their Jacobians the implicit-function ones).
TRUTHS = {
    "brown": ld.Brown(k=[-0.25, 0.1, -0.02], p=[0.001, -0.0005]),
    "ma0": ld.model("ma0", [-0.23, 0.19]),
    "ma9": ld.model("ma9", [1.2790, -0.0119, 1.5478]),
    "division": ld.model("division", [1.0, 0.02, 0.15, -0.05]),
    "rational": ld.model(
        "rational",
        [0.01, -0.02, 0.005, 1, 0, 0, 0.003, 0.01, -0.01, 0, 1, 0, 0.2, 0.01, 0.18, 0, 0, 1],
    ),
    "kannala_brandt": ld.model("kannala_brandt", [0.05, -0.02, 0.01, 0.003]),
    "fitzgibbon": ld.model("fitzgibbon", [0.2]),
    "mallon4": ld.model("mallon4", [0.2, 0.05]),
}

#: Noise-free views are fitted to round-off: every parameter within this of the truth,
#: relative to max(|value|, 1) (LM stops when a step moves the projections by < 1e-10 px;
#: the parameters then sit ~1e-12 from the truth, the k's of weak terms ~1e-11).
NOISELESS_REL = 1e-8

#: Pixel noise of the noisy scenes (σ per coordinate) and the seeds of their draws.
NOISE_PX = 0.1
SEEDS = (10, 11, 12)
#: Every estimate within 3 reported σ of the truth, on each of the fixed seeds: for a
#: right σ each parameter passes with probability 99.73 %.
Z_MAX = 3.0
#: ... and the mean z² over a family's parameters and seeds near 1: a σ twice too large
#: gives ~0.25, twice too small ~4. (Correlated parameters make it scatter more than a
#: χ² mean of 30–50 independent terms would: 0.4–1.5 seen on these seeds.)
MEAN_Z2 = (0.3, 2.5)


def _truth(name):
    m = TRUTHS[name]
    return np.concatenate([K_TRUE, m.params])


@pytest.mark.parametrize("name", list(TRUTHS))
def test_noiseless_recovery(name):
    m = TRUTHS[name]
    obj, imgs, poses = scene(m)
    cal = ld.calibrate(obj, imgs, SIZE, model=name, layout=m.layout())
    assert cal.converged and cal.warnings == ()
    assert cal.camera.model.direction == m.direction
    err = np.abs(values(cal) - _truth(name)) / np.maximum(np.abs(_truth(name)), 1.0)
    assert err.max() < NOISELESS_REL, dict(zip(cal.param_names, err, strict=True))
    assert cal.rms_px < 1e-9
    for pose, (r, t) in zip(cal.poses, poses, strict=True):
        np.testing.assert_allclose(pose.R, r, atol=1e-10)
        np.testing.assert_allclose(pose.t, t, atol=1e-10)


@pytest.mark.parametrize("name", list(TRUTHS))
def test_noisy_estimates_are_within_their_reported_std(name):
    m = TRUTHS[name]
    z = []
    for seed in SEEDS:
        obj, imgs, _ = scene(m, noise=NOISE_PX, seed=seed)
        cal = ld.calibrate(obj, imgs, SIZE, model=name, layout=m.layout())
        free = np.array([cal.std[n] > 0 for n in cal.param_names])
        # The gauge parameters (division's d0, the rational's degree ≤ 1) are fixed.
        assert free.sum() == len(cal.param_names) - len(ld.calib._families.gauge(name, m.layout()))
        sd = np.array([cal.std[n] for n in cal.param_names])
        zs = (values(cal) - _truth(name))[free] / sd[free]
        assert np.abs(zs).max() < Z_MAX, (
            seed,
            dict(zip(np.array(cal.param_names)[free], zs, strict=True)),
        )
        z.extend(zs)
        # The RMS is the noise's: σ √2 per point, less the freedoms the fit takes up.
        n = sum(len(i) for i in imgs)
        dof = 2 * n - free.sum() - 6 * len(imgs)
        assert cal.rms_px == pytest.approx(NOISE_PX * np.sqrt(dof / n), rel=0.1)
    assert MEAN_Z2[0] < np.mean(np.square(z)) < MEAN_Z2[1]


#: Monte Carlo draws of the noise on one scene's poses, and the factor within which the
#: spread they show must match the reported one: with 40 draws a standard deviation is
#: estimated to ~1/√80 ≈ 11 %, so 1.4 is ~3.5 of those.
DRAWS = 40
MC_FACTOR = 1.4


@pytest.fixture(scope="module")
def monte_carlo():
    m = TRUTHS["brown"]
    obj, clean, _ = scene(m, views=12)
    uv = np.array([[5.0, 5.0], [319.5, 239.5], [634.0, 240.0], [320.0, 474.0], [600.0, 60.0]])
    cals, undist = [], []
    for k in range(DRAWS):
        rng = np.random.default_rng(100 + k)
        imgs = [c + rng.normal(scale=NOISE_PX, size=c.shape) for c in clean]
        cal = ld.calibrate(obj, imgs, SIZE, layout=m.layout())
        cam = cal.camera
        undist.append(ld.undistort_pixels(uv, cam.K, cam.model))
        cals.append(cal)
    return uv, cals, np.array(undist)


def test_projection_uncertainty_matches_monte_carlo(monte_carlo):
    uv, cals, undist = monte_carlo
    spread = np.sqrt(undist.var(axis=0, ddof=1).sum(axis=-1))  # sqrt(σu² + σv²) per point
    predicted = np.mean([c.projection_uncertainty(uv) for c in cals], axis=0)
    assert predicted.shape == (len(uv),)
    ratio = predicted / spread
    assert np.all((1 / MC_FACTOR < ratio) & (ratio < MC_FACTOR)), ratio
    # The corners are less certain than the centre, where only K's errors act.
    assert predicted[0] > 2 * predicted[1]
    # Any leading shape, and a pinhole's own K as the ideal camera.
    assert cals[0].projection_uncertainty(uv.reshape(5, 1, 2)).shape == (5, 1)


def test_reported_std_matches_monte_carlo(monte_carlo):
    _, cals, _ = monte_carlo
    est = np.array([values(c) for c in cals])
    for i, name in enumerate(cals[0].param_names):
        reported = np.mean([c.std[name] for c in cals])
        ratio = reported / est[:, i].std(ddof=1)
        assert 1 / MC_FACTOR < ratio < MC_FACTOR, (name, ratio)


def test_covariance_is_the_schur_complement_of_the_full_problem():
    # σ²(JᵀJ)⁻¹ over all unknowns, poses included, restricted to the camera's: the
    # marginal covariance the Schur complement gives.
    from lensdist.calib import _lm

    m = ld.Brown(k=[-0.2, 0.05])
    obj, imgs, _ = scene(m, views=4, noise=NOISE_PX, seed=5)
    cal = ld.calibrate(obj, imgs, SIZE, layout=m.layout())
    calib = __import__("lensdist.calib.calibrate", fromlist=["_Problem"])
    fam = ld.calib._projection.Family("brown", m.layout(), "distortion")
    prob = calib._Problem(fam, [np.column_stack([obj[:, :2], obj[:, 2]])] * 4, imgs, 1)
    st = _lm.State(
        values(cal),
        np.array([p.R for p in cal.poses]),
        np.array([p.t for p in cal.poses]),
    )
    e, cache = prob.evaluate(st)
    j = prob.jacobian(st, cache)  # (na + 6, M, 2)
    na = len(cal.param_names)
    dense = np.zeros((2 * len(e), na + 6 * 4))
    dense[:, :na] = j[:na].reshape(na, -1).T
    for v in range(4):
        rows = np.repeat(prob.view_of == v, 2)
        dense[rows, na + 6 * v : na + 6 * v + 6] = j[na:].reshape(6, -1).T[rows]
    dof = dense.shape[0] - dense.shape[1]
    full = np.linalg.inv(dense.T @ dense) * cal.objective / dof
    np.testing.assert_allclose(cal.covariance, full[:na, :na], rtol=1e-6)


@pytest.mark.parametrize("name", ld.models())
def test_every_family_calibrates_or_says_why(name):
    # No family is skipped: each runs on a Brown lens in its default layout, and either
    # fits it (families that can represent k1, k2 to well under the noise) or flags why.
    obj, imgs, _ = scene(ld.Brown(k=[-0.2, 0.05]), views=8, noise=0.05, seed=2)
    cal = ld.calibrate(obj, imgs, SIZE, model=name)
    assert np.isfinite(cal.rms_px) and cal.camera.model.registry_name == name
    assert (cal.converged and cal.rms_px < 0.3) or cal.warnings
