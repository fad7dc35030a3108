"""ld.Camera: its pixel convention against OpenCV, the unit systems, exact re-expression
and the fidelity measure."""

import cv2
import numpy as np
import pytest
from _fixtures import LEFT_D, LEFT_K, left_camera

import lensdist as ld
from lensdist.formats._represent import fit_camera, represent

#: OpenCV's own calibration of its sample chessboard images (tests/_fixtures.py).
K_LEFT = LEFT_K
D_LEFT = list(LEFT_D)
#: Agreement with OpenCV: its iterative undistortPoints at 1e-15 converges to round-off of
#: pixel coordinates ~500 (5e-14) times the iteration's error growth; 1e-9 px is far below
#: any visible difference and far above round-off.
OPENCV_TOL_PX = 1e-9
#: A re-expression in other units is exact up to one rounding per parameter and per
#: coordinate: errors of 1e-10 px would already mean a wrong power of the scale.
EXACT_TOL_PX = 1e-10


def test_k_and_to_opencv():
    cam = left_camera()
    K, D = cam.to_opencv()
    assert K.tolist() == [[K_LEFT[0], 0, K_LEFT[2]], [0, K_LEFT[1], K_LEFT[3]], [0, 0, 1]]
    assert D.tolist() == D_LEFT


def test_pixels_against_opencv():
    cam = left_camera()
    K, D = cam.to_opencv()
    uv = np.array([[0.0, 0.0], [639.0, 479.0], [320.5, 10.25], [600.0, 240.0]])
    crit = (cv2.TERM_CRITERIA_COUNT | cv2.TERM_CRITERIA_EPS, 200, 1e-15)
    ref = cv2.undistortPoints(uv.reshape(-1, 1, 2), K, D, P=K, criteria=crit).reshape(-1, 2)
    ideal = cam.undistort_pixels(uv)
    assert np.abs(ideal - ref).max() < OPENCV_TOL_PX
    # and back: projectPoints of the ideal rays gives the distorted pixels
    rays = np.c_[cam.to_normalized(ideal), np.ones(len(uv))]
    proj, _ = cv2.projectPoints(rays, np.zeros(3), np.zeros(3), K, D)
    assert np.abs(cam.distort_pixels(ideal) - proj.reshape(-1, 2)).max() < OPENCV_TOL_PX
    assert np.abs(proj.reshape(-1, 2) - uv).max() < OPENCV_TOL_PX


def test_new_camera_for_ideal_pixels():
    cam = left_camera()
    new = ld.Camera((800, 600), 400.0, 410.0, 400.0, 300.0)
    uv = np.array([[12.0, 33.0], [500.0, 400.0]])
    K, D = cam.to_opencv()
    crit = (cv2.TERM_CRITERIA_COUNT | cv2.TERM_CRITERIA_EPS, 200, 1e-15)
    ref = cv2.undistortPoints(uv.reshape(-1, 1, 2), K, D, P=new.K, criteria=crit).reshape(-1, 2)
    got = cam.undistort_pixels(uv, new)
    assert np.abs(got - ref).max() < OPENCV_TOL_PX
    assert np.abs(cam.distort_pixels(got, new) - uv).max() < OPENCV_TOL_PX


def test_skew_is_part_of_k():
    cam = ld.Camera((100, 80), 100.0, 90.0, 50.0, 40.0, skew=2.5)
    assert cam.K[0, 1] == 2.5
    uv = np.array([[70.0, 10.0]])
    xy = cam.to_normalized(uv)
    assert np.allclose(cam.K @ [*xy[0], 1.0], [70.0, 10.0, 1.0], rtol=0, atol=1e-12)
    assert np.allclose(cam.from_normalized(xy), uv, rtol=0, atol=1e-12)


def test_mm_units_are_the_same_lens():
    cam = left_camera(pixel_pitch_mm=(0.006, 0.006))
    mm = cam.with_units("mm")
    assert mm.units == "mm" and mm.model is not None
    # k1 in L^-2: normalized → mm divides by f_mm²
    f_mm = K_LEFT[0] * 0.006
    assert mm.model.k[0] == pytest.approx(D_LEFT[0] / f_mm**2, rel=1e-15)
    uv = cam.frame_grid(2000).reshape(-1, 2)
    assert np.abs(mm.undistort_pixels(uv) - cam.undistort_pixels(uv)).max() < EXACT_TOL_PX
    assert ld.fidelity(cam, mm).max_px < EXACT_TOL_PX
    back = mm.with_units("normalized")
    assert np.allclose(back.model.params, cam.model.params, rtol=1e-14, atol=0)


def test_mm_transforms():
    cam = left_camera(pixel_pitch_mm=(0.005, 0.006))
    uv = np.array([[K_LEFT[2] + 10, K_LEFT[3] - 5]])
    assert np.allclose(cam.to_mm(uv), [[0.05, -0.03]], rtol=0, atol=1e-15)
    assert np.allclose(cam.from_mm(cam.to_mm(uv)), uv, rtol=0, atol=1e-12)
    assert cam.sensor_size_mm == pytest.approx((3.2, 2.88))
    with pytest.raises(ValueError, match="no pixel pitch"):
        left_camera().to_mm(uv)


def test_non_square_units_are_not_an_exact_rescale():
    cam = left_camera(pixel_pitch_mm=(0.005, 0.006))  # fx·pitch_x ≠ fy·pitch_y
    with pytest.raises(ValueError, match="not one scale"):
        cam.with_units("mm")


def test_pinhole_camera_maps_pixels_to_themselves():
    cam = left_camera().pinhole()
    uv = np.array([[1.0, 2.0], [3.0, 4.0]])
    out, info = cam.undistort_pixels(uv, return_info=True)
    assert np.array_equal(out, uv) and info.n_failed == 0
    assert ld.fidelity(cam, cam).max_px == 0.0


def test_fidelity_finds_the_worst_pixel():
    cam = left_camera()
    radial = fit_camera(cam, "brown", "distortion", "normalized", {"k": 1}, criterion="lsq")
    f = ld.fidelity(cam, radial)
    assert 1.0 < f.max_px < 100.0 and f.mean_px < f.p99_px <= f.max_px
    # The worst pixel of a one-term least-squares fit to this barrel lens is a corner of
    # the frame; the minimax fit trades it against the edges (equioscillation), so its
    # worst pixel may lie elsewhere, but never with a larger error.
    assert f.worst in [(-0.5, -0.5), (639.5, -0.5), (-0.5, 479.5), (639.5, 479.5)]
    mm = ld.fidelity(cam, fit_camera(cam, "brown", "distortion", "normalized", {"k": 1}))
    assert mm.max_px < f.max_px


def test_represent_is_exact_within_the_family_and_fits_outside_it():
    cam = left_camera()
    same = represent(cam, "brown", "distortion", "normalized", {"k": 4, "p": 4})
    assert same == cam and not (same.source or {}).get("fitted")
    corr = represent(cam, "brown", "correction", "normalized", {"k": 3, "p": 2})
    assert corr.model.direction == "correction" and corr.source == {"fitted": True}
    # A 3-term correction cannot hold this lens's 5-coefficient distortion at the corners
    # exactly, but must be within a few pixels there and well under one on average.
    f = ld.fidelity(cam, corr)
    assert f.max_px < 5 and f.mean_px < 0.5


@pytest.mark.parametrize(
    "kw, match",
    [
        (dict(size=(0, 480)), "size"),
        (dict(size=(640.5, 480)), "size"),
        (dict(fx=float("nan")), "fx"),
        (dict(fy=0.0), "fy"),
        (dict(units="inches"), "units"),
        (dict(units="mm"), "pixel_pitch_mm"),
        (dict(units="scaled"), "unit_px"),
        (dict(pixel_pitch_mm=(0.0, 1.0)), "pixel_pitch_mm"),
    ],
)
def test_bad_cameras_are_refused_naming_the_field(kw, match):
    args = dict(size=(640, 480), fx=500.0, fy=500.0, cx=320.0, cy=240.0)
    args.update(kw)
    with pytest.raises(ValueError, match=match):
        ld.Camera(**args)
