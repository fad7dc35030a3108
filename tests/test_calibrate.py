"""ld.calibrate against cv2.calibrateCamera on OpenCV's own chessboard images, and its
API: model specs, fix / skew / init, the camera it writes, and every degenerate input
giving an error that names the view and field (or a flagged result)."""

from __future__ import annotations

from pathlib import Path

import cv2  # a test dependency (pyproject's [test] extra): the oracle here
import numpy as np
import pytest
from test_calibrate_scenes import SIZE, scene, target, values

import lensdist as ld
from lensdist.calib import parse_model

ROOT = Path(__file__).resolve().parents[1]
LEFT = sorted((ROOT / "examples" / "left").glob("left*.jpg"))

#: OpenCV's sample board: 9 × 6 inner corners, 25 mm squares.
BOARD, SQUARE_MM = (9, 6), 25.0

#: Ours may not be worse than OpenCV's RMS by more than this (px): both minimize the same
#: sum of squares; 1e-4 px is far below the corners' own precision (~0.05 px).
RMS_SLACK_PX = 1e-4
#: Intrinsics agree within 0.1 % (the issue's bound; they agree to ~1e-9 in practice, as
#: both reach the same minimum).
INTRINSICS_REL = 1e-3
#: Distortion coefficients agree within this (dimensionless): the same minimum, reached
#: by two stopping rules (OpenCV's is DBL_EPSILON on the step, ours 1e-10 px).
DISTORTION_ABS = 1e-5


@pytest.fixture(scope="module")
def left():
    """Corners of every left*.jpg, detected and refined as OpenCV's calibration sample
    does, and OpenCV's own calibration of them (rms, K, D)."""
    obj = np.zeros((BOARD[0] * BOARD[1], 3), np.float32)
    obj[:, :2] = np.mgrid[0 : BOARD[0], 0 : BOARD[1]].T.reshape(-1, 2) * SQUARE_MM
    criteria = (cv2.TERM_CRITERIA_EPS + cv2.TERM_CRITERIA_MAX_ITER, 30, 0.001)
    objs, imgs = [], []
    for path in LEFT:
        gray = cv2.imread(str(path), cv2.IMREAD_GRAYSCALE)
        found, corners = cv2.findChessboardCorners(gray, BOARD)
        assert found, path.name
        imgs.append(cv2.cornerSubPix(gray, corners, (11, 11), (-1, -1), criteria))
        objs.append(obj)
    rms, k, d, _, _ = cv2.calibrateCamera(objs, imgs, SIZE, None, None)
    return objs, imgs, rms, k, d.ravel()


def test_the_fixture_has_every_image():
    assert len(LEFT) == 13


def test_matches_opencv_on_its_chessboard_images(left):
    objs, imgs, rms_cv, k_cv, d_cv = left
    cal = ld.calibrate(objs, imgs, SIZE, model="brown", layout={"k": 3, "p": 2}, skew=False)
    assert cal.converged
    assert cal.rms_px <= rms_cv + RMS_SLACK_PX
    k, d = cal.camera.to_opencv()
    for i, j in ((0, 0), (1, 1), (0, 2), (1, 2)):
        assert k[i, j] == pytest.approx(k_cv[i, j], rel=INTRINSICS_REL)
    assert k[0, 1] == 0.0
    np.testing.assert_allclose(d, d_cv, atol=DISTORTION_ABS)
    # OpenCV's rms is sqrt(Σ squared distances / points); the objective is the sum itself.
    n = sum(len(i) for i in imgs)
    assert cal.objective == pytest.approx(cal.rms_px**2 * n, rel=1e-12)
    assert len(cal.poses) == len(cal.residuals) == len(cal.per_view_rms) == len(imgs)
    assert np.sqrt(np.mean([np.sum(r**2) for r in cal.residuals]) * len(imgs) / n) == (
        pytest.approx(cal.rms_px, rel=1e-12)
    )


def test_poses_match_opencv(left):
    objs, imgs, *_ = left
    cal = ld.calibrate(objs, imgs, SIZE, skew=False)
    _, _, _, rvecs, tvecs = cv2.calibrateCamera(objs, imgs, SIZE, None, None)
    for pose, rv, tv in zip(cal.poses, rvecs, tvecs, strict=True):
        # The same minimum: the poses agree far below a millimetre and a millidegree.
        np.testing.assert_allclose(pose.rvec, rv.ravel(), atol=1e-6)
        np.testing.assert_allclose(pose.t, tv.ravel(), atol=1e-4)
        np.testing.assert_allclose(pose.R, cv2.Rodrigues(rv)[0], atol=1e-6)


def test_residuals_are_observed_minus_projected(left):
    objs, imgs, *_ = left
    cal = ld.calibrate(objs, imgs, SIZE, skew=False)
    k, d = cal.camera.to_opencv()
    for v, pose in enumerate(cal.poses):
        proj = cv2.projectPoints(objs[v].astype(np.float64), pose.rvec, pose.t, k, d)[0]
        expected = imgs[v].reshape(-1, 2) - proj.reshape(-1, 2)
        np.testing.assert_allclose(cal.residuals[v], expected, atol=1e-9)


def test_skew_is_estimated_when_free(left):
    objs, imgs, rms_cv, *_ = left
    cal = ld.calibrate(objs, imgs, SIZE)
    # One more free parameter: never a worse fit than OpenCV's zero-skew one.
    assert cal.rms_px <= rms_cv + RMS_SLACK_PX
    assert cal.camera.skew != 0.0
    assert cal.std["skew"] > 0


def test_camera_writes_and_reads_back(left, tmp_path):
    objs, imgs, *_ = left
    cam = ld.calibrate(objs, imgs, SIZE, skew=False).camera
    assert cam.size == SIZE and cam.units == "normalized"
    path = tmp_path / "left.yml"
    ld.write(cam, path)
    back = ld.read(path)
    np.testing.assert_allclose(back.K, cam.K, rtol=1e-12)
    np.testing.assert_allclose(back.to_opencv()[1], cam.to_opencv()[1], rtol=1e-12, atol=1e-15)


def test_init_starts_lm_from_a_camera(left):
    objs, imgs, rms_cv, k_cv, d_cv = left
    init = ld.Camera(SIZE, k_cv[0, 0], k_cv[1, 1], k_cv[0, 2], k_cv[1, 2],
                     model=ld.Brown.from_opencv(d_cv))  # fmt: skip
    cal = ld.calibrate(objs, imgs, SIZE, skew=False, init=init)
    assert cal.rms_px <= rms_cv + RMS_SLACK_PX
    # The same minimum as from Zhang's start.
    zhang = ld.calibrate(objs, imgs, SIZE, skew=False)
    np.testing.assert_allclose(values(cal), values(zhang), rtol=1e-7, atol=1e-9)


def test_fix_holds_parameters(left):
    objs, imgs, rms_cv, k_cv, _ = left
    init = ld.Camera(SIZE, k_cv[0, 0], k_cv[1, 1], k_cv[0, 2], 240.0)
    cal = ld.calibrate(objs, imgs, SIZE, skew=False, fix=("k3", "cy"), init=init)
    i_k3, i_cy = cal.param_names.index("k3"), cal.param_names.index("cy")
    assert cal.camera.model.params[2] == 0.0
    assert cal.camera.cy == 240.0
    assert cal.std["k3"] == 0.0 and cal.std["cy"] == 0.0
    assert not cal.covariance[i_k3].any() and not cal.covariance[:, i_cy].any()
    assert cal.rms_px > rms_cv  # two fewer freedoms


def test_param_names_and_covariance_shape(left):
    objs, imgs, *_ = left
    cal = ld.calibrate(objs, imgs, SIZE, model="brown:k3p2", skew=False)
    assert cal.param_names == ("fx", "fy", "skew", "cx", "cy", "k1", "k2", "k3", "p1", "p2")
    assert cal.covariance.shape == (10, 10)
    np.testing.assert_array_equal(cal.covariance, cal.covariance.T)
    # A covariance: positive definite over the free parameters.
    free = [i for i, n in enumerate(cal.param_names) if n != "skew"]
    assert np.all(np.linalg.eigvalsh(cal.covariance[np.ix_(free, free)]) > 0)
    assert set(cal.std) == set(cal.param_names)
    assert cal.std["skew"] == 0.0 and all(cal.std[n] > 0 for n in ("fx", "k1", "p2"))


# --------------------------------------------------------------------------- model specs


@pytest.mark.parametrize(
    ("spec", "expected"),
    [
        ("brown:k3p2", ("brown", {"k": 3, "p": 2})),
        ("brown", ("brown", {"k": 3, "p": 2})),
        ("brown:k3d3p2", ("brown", {"k": 3, "d": 3, "p": 2})),
        ("ma9", ("ma9", None)),
        ("kannala_brandt:k4", ("kannala_brandt", {"k": 4})),
        ("rational:a6b6c6", ("rational", {"a": 6, "b": 6, "c": 6})),
    ],
)
def test_parse_model(spec, expected):
    assert parse_model(spec) == expected


@pytest.mark.parametrize(
    ("spec", "message"),
    [
        ("nope", "unknown model 'nope'"),
        ("brown:k3x", "could not read 'x'"),
        ("brown:k3k2", "group 'k' given twice"),
        ("", "expected a string"),
    ],
)
def test_parse_model_errors(spec, message):
    with pytest.raises(ValueError, match=message):
        parse_model(spec)


# ------------------------------------------------------------------------ degenerate input


@pytest.fixture(scope="module")
def views():
    obj, imgs, _ = scene(ld.Brown(k=[-0.2, 0.05], p=[0.0, 0.0]), views=6, noise=0.05)
    return obj, imgs


def test_nan_point_names_view_and_row(views):
    obj, imgs = views
    bad = [i.copy() for i in imgs]
    bad[3][17, 1] = np.nan
    with pytest.raises(ValueError, match=r"view 3: image_points\[3\] row 17 .*not finite"):
        ld.calibrate(obj, bad, SIZE)
    objs = [obj.copy() for _ in imgs]
    objs[2][5, 0] = np.inf
    with pytest.raises(ValueError, match=r"view 2: object_points\[2\] row 5"):
        ld.calibrate(objs, imgs, SIZE)


def test_mismatched_counts_name_view_and_both_counts(views):
    obj, imgs = views
    objs = [obj] * len(imgs)
    imgs = [*imgs[:4], imgs[4][:-1], imgs[5]]
    with pytest.raises(ValueError, match=r"view 4: object_points\[4\] has 88 points but "
                       r"image_points\[4\] has 87"):  # fmt: skip
        ld.calibrate(objs, imgs, SIZE)
    with pytest.raises(ValueError, match=r"object_points has 2 views but image_points has 6"):
        ld.calibrate([obj, obj], views[1], SIZE)


def test_too_few_points(views):
    obj, imgs = views
    objs = [obj] * len(imgs)
    objs[1], imgs = obj[:3], [imgs[0], imgs[1][:3], *imgs[2:]]
    with pytest.raises(ValueError, match=r"view 1: 3 points; a view needs at least 4"):
        ld.calibrate(objs, imgs, SIZE)


def test_collinear_points(views):
    obj, imgs = views
    row = slice(0, 11)  # the target's first row of points
    objs = [obj] * len(imgs)
    objs[2] = obj[row]
    imgs = [*imgs[:2], imgs[2][row], *imgs[3:]]
    with pytest.raises(ValueError, match=r"view 2: the points of object_points\[2\] are collinear"):
        ld.calibrate(objs, imgs, SIZE)


def test_non_planar_target(views):
    obj, imgs = views
    lifted = obj.copy()
    lifted[7, 2] = 0.01
    with pytest.raises(ValueError, match=r"view 0: object_points row 7 has Z = 0.01"):
        ld.calibrate(lifted, imgs, SIZE)


def test_bad_arguments(views):
    obj, imgs = views
    with pytest.raises(ValueError, match=r"image_size: expected two positive integers"):
        ld.calibrate(obj, imgs, (640.0, 480))
    with pytest.raises(ValueError, match=r"image_points\[1\]: expected shape \(N, 2\)"):
        ld.calibrate(obj, [imgs[0], imgs[1][:, :1], *imgs[2:]], SIZE)
    with pytest.raises(ValueError, match=r"fix: unknown parameter 'k9'.*'k1', 'k2'"):
        ld.calibrate(obj, imgs, SIZE, layout={"k": 2}, fix=("k9",))
    with pytest.raises(ValueError, match=r"unknown model 'browm'"):
        ld.calibrate(obj, imgs, SIZE, model="browm")
    with pytest.raises(ValueError, match=r"init: expected an ld.Camera"):
        ld.calibrate(obj, imgs, SIZE, init=np.eye(3))
    with pytest.raises(ValueError, match=r"gives a layout and so does"):
        ld.calibrate(obj, imgs, SIZE, model="brown:k2", layout={"k": 3})


def test_one_view_is_flagged_and_keeps_the_centre(views):
    obj, imgs = views
    cal = ld.calibrate(obj, imgs[1:2], SIZE, layout={"k": 1})  # a view tilted 29°
    assert any(w.startswith("1 view: ") and "point at the image centre" in w for w in cal.warnings)
    assert (cal.camera.cx, cal.camera.cy) == ((SIZE[0] - 1) / 2, (SIZE[1] - 1) / 2)
    assert cal.camera.skew == 0.0
    # fx, fy and k1 are still measured: the truth (800, 810) within a few per cent
    # (the centre is 2.5 px and 1.5 px off the truth, and that biases them).
    assert cal.camera.fx == pytest.approx(800, rel=0.03)
    assert cal.camera.fy == pytest.approx(810, rel=0.03)


def test_two_views_assume_zero_skew(views):
    obj, imgs = views
    cal = ld.calibrate(obj, imgs[2:4], SIZE, layout={"k": 1})
    assert any(w.startswith("2 views: ") and "assume zero skew" in w for w in cal.warnings)
    assert cal.camera.skew == 0.0 and cal.std["skew"] == 0.0


def parallel_views(tilt):
    """Four views of the target, all its planes tilted by ``tilt`` (rad) about the x axis
    and otherwise only rotated in their plane and shifted: Zhang's Sec. 3.3 degenerate
    case (``tilt`` = 0: parallel to the image)."""
    m = ld.Brown(k=[-0.1])
    obj = target()
    imgs = []
    tilt_r = np.array(
        [[1, 0, 0], [0, np.cos(tilt), -np.sin(tilt)], [0, np.sin(tilt), np.cos(tilt)]]
    )
    shifts = ((0, 0, 0.5), (0.05, 0, 0.6), (0, -0.03, 0.55), (0.02, 0.02, 0.5))
    for a, t in zip((0.0, 0.3, -0.5, 1.0), shifts, strict=True):
        r = tilt_r @ np.array([[np.cos(a), -np.sin(a), 0], [np.sin(a), np.cos(a), 0], [0, 0, 1]])
        xc = obj @ r.T + np.array(t)
        xd = m.distort(xc[:, :2] / xc[:, 2:])
        imgs.append(np.column_stack([800 * xd[:, 0] + 320, 800 * xd[:, 1] + 240]))
    return obj, imgs


@pytest.mark.parametrize("tilt", [0.0, 0.4])
def test_parallel_views_are_flagged(tilt):
    cal = ld.calibrate(*parallel_views(tilt), SIZE)
    assert any(
        w.startswith("the 4 views' target planes are (nearly) parallel") and "rank-deficient" in w
        for w in cal.warnings
    )
    # And what follows from it is flagged too: LM wanders along the undetermined focal
    # length (fx came out 7213 and 1402–1759 px for a true 800), until it stops unconverged,
    # in an undetermined direction, or at the distortion's fold (which it may not cross).
    flagged = ("do not determine", "the fit ends at the edge of the model's domain")
    assert not cal.converged or any(w.startswith(flagged) or flagged[0] in w for w in cal.warnings)


def test_outlier_view_is_flagged():
    obj, imgs, _ = scene(ld.Brown(k=[-0.2, 0.05]), views=8, noise=0.1, seed=3)
    rng = np.random.default_rng(7)
    # A bad detection: noise far above the others' (2 px is refused outright as not a
    # smooth image of the target: tests/test_calibrate_inputs.py).
    imgs[5] = imgs[5] + rng.normal(scale=1.0, size=imgs[5].shape)
    cal = ld.calibrate(obj, imgs, SIZE, layout={"k": 2})
    assert cal.outlier_views == (5,)
    assert any(w.startswith("views [5] have an RMS above 3×") for w in cal.warnings)
    clean = ld.calibrate(obj, [*imgs[:5], *imgs[6:]], SIZE, layout={"k": 2})
    assert clean.outlier_views == () and clean.warnings == ()


def test_undetermined_parameters_are_flagged(views):
    # One view of a plane, a pinhole started from init= (so Zhang's one-view rule does
    # not fix the principal point): its homography has 8 degrees of freedom, the pose
    # and fx, fy, cx, cy 10.
    obj, imgs = views
    init = ld.Camera(SIZE, 790.0, 790.0, 320.0, 240.0)
    cal = ld.calibrate(obj, imgs[:1], SIZE, layout={}, skew=False, init=init)
    assert any(w.startswith("the data do not determine a combination of ") for w in cal.warnings)


def test_opencv_layouts_of_points_are_accepted(views):
    # OpenCV's (N, 1, 2) float32 corners and (N, 3) float32 board: the upcast to float64
    # is exact, so the result is that of the same values given as float64 (N, 2).
    obj, imgs = views
    obj32, imgs32 = obj.astype(np.float32), [i.astype(np.float32) for i in imgs]
    a = ld.calibrate(obj32, [i[:, None, :] for i in imgs32], SIZE, layout={"k": 2})
    b = ld.calibrate(
        obj32.astype(np.float64), [i.astype(np.float64) for i in imgs32], SIZE, layout={"k": 2}
    )
    np.testing.assert_array_equal(values(a), values(b))
