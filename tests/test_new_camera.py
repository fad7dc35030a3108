"""ld.new_camera: "crop" has only valid pixels and is the largest such image, "full" keeps
every source pixel and is the smallest such image, "same" is the camera's K; on OpenCV's
sample camera (against cv2.getOptimalNewCameraMatrix), strong barrel, pincushion, folds in
the frame (distortion and correction models), fisheyes past 90° and every camera file of
tests/data/formats."""

from __future__ import annotations

import dataclasses
import functools
import math
from pathlib import Path

import cv2
import numpy as np
import pytest
from _fixtures import LEFT_YML
from hypothesis import given, settings
from hypothesis import strategies as st

import lensdist as ld
from lensdist.formats.photomodeler import read_report
from lensdist.image.new_camera import CLIP_HALF_ANGLE_DEG, TAP_INSET_PX

ROOT = Path(__file__).resolve().parent.parent
DATA = ROOT / "tests" / "data" / "formats"

#: A crop's sources stay CROP_MARGIN_PX / 2 plus four float32 half-ulps inside the frame
#: precisely so that the float32 map needs no slack: none is allowed.
MAP_SLACK_PX = 0.0
#: A full image holds its region FULL_MARGIN_PX / 2 inside its edges: no slack either.
FULL_SLACK_PX = 0.0
#: The crop is the largest: a focal length this much shorter (the image zoomed out about its
#: centre) has invalid pixels; the full image is the smallest: this much longer loses
#: source pixels.
MAXIMAL_ZOOM = 1.001
#: A source point has an ideal position when its undistortion maps back onto it this
#: closely (px): exact inverses agree to ~1e-11 px; a correction formula past its fold lands
#: on another sheet, pixels away.
ROUNDTRIP_PX = 1e-6
#: Frames up to this many pixels (640 × 480 and the like) are checked at every pixel
#: centre, larger ones on a grid of GRID_POINTS (plus every border pixel either way, where
#: the extremes lie: the interior maps inside the image of the border).
EVERY_PIXEL_MAX = 400_000
GRID_POINTS = 100_000
#: The fixture sweep's output images are at most this many pixels (the camera's aspect):
#: the properties do not depend on the size, and full-size maps of 18 Mpx frames would
#: take the sweep minutes.
SWEEP_MAX_PIXELS = 300_000


# --- the properties ------------------------------------------------------------------


def zoomed(new: ld.Camera, k: float) -> ld.Camera:
    """``new`` with its focal length × k about its image centre."""
    mx, my = (new.width - 1) / 2, (new.height - 1) / 2
    return ld.Camera(
        new.size, new.fx * k, new.fy * k, mx + (new.cx - mx) * k, my + (new.cy - my) * k
    )


def pixel_grid(w: int, h: int) -> np.ndarray:
    return np.stack(np.meshgrid(np.arange(w, dtype=float), np.arange(h, dtype=float)), axis=-1)


def affine(f, p: np.ndarray) -> np.ndarray:
    """The affine map ``f`` (a function of (N, 2) points) applied to (..., 2) points at
    once, from its images of three points (the grids are large)."""
    o, ex, ey = f(np.array([[0.0, 0.0], [1.0, 0.0], [0.0, 1.0]]))
    return o + p[..., :1] * (ex - o) + p[..., 1:] * (ey - o)


def normalized_radius(cam: ld.Camera, new: ld.Camera, p: np.ndarray) -> np.ndarray:
    return np.hypot(*np.moveaxis(affine(new.to_normalized, p), -1, 0))


def past_fold(cam: ld.Camera, new: ld.Camera, p: np.ndarray) -> np.ndarray:
    """Ideal pixels of ``new`` outside the invertible disk of a distortion model: the map's
    direct formula still gives them a source (a ghost of a point inside the fold)."""
    m = cam.model
    if m is None or m.direction != "distortion" or not math.isfinite(m.invertible_radius):
        return np.zeros(p.shape[:-1], bool)
    xy = affine(lambda v: cam.to_model(cam.from_normalized(new.to_normalized(v))), p)
    c = np.zeros(2) if m.center is None else np.asarray(m.center)
    return np.hypot(*np.moveaxis(xy - c, -1, 0)) >= m.invertible_radius


def crop_valid(
    cam: ld.Camera, new: ld.Camera, clip: bool = False, interpolation: str = "nearest"
) -> np.ndarray:
    """(H, W): whether each pixel of ``new`` has a source in the frame, per the map, with
    every tap of ``interpolation`` inside it ("nearest": the pixel-corner frame)."""
    m = ld.undistort_map(cam, new).astype(np.float64)
    w, h = cam.size
    taps = TAP_INSET_PX[interpolation]
    lo, s = -0.5 + taps - MAP_SLACK_PX, MAP_SLACK_PX - taps
    with np.errstate(invalid="ignore"):
        ok = (m[..., 0] >= lo) & (m[..., 0] <= w - 0.5 + s)
        ok &= (m[..., 1] >= lo) & (m[..., 1] <= h - 0.5 + s)
    p = pixel_grid(*new.size)
    ok &= ~past_fold(cam, new, p)
    if clip:
        ok &= normalized_radius(cam, new, p) < math.tan(math.radians(CLIP_HALF_ANGLE_DEG))
    return ok


def assert_crop(
    cam: ld.Camera, new: ld.Camera, clip: bool = False, interpolation: str = "bilinear"
) -> None:
    """Every pixel of the map has a source inside the frame (none NaN) with all the taps
    of ``interpolation`` (the crop's default: bilinear, [0, w − 1] × [0, h − 1]), and
    zoomed out by 0.1 % some pixel has none (or, for a clipped region, lies past the
    clip)."""
    m = ld.undistort_map(cam, new)
    assert not np.isnan(m).any()
    w, h = cam.size
    lo = -0.5 + TAP_INSET_PX[interpolation] - MAP_SLACK_PX
    assert m[..., 0].min() >= lo and m[..., 0].max() <= w - 1 - lo
    assert m[..., 1].min() >= lo and m[..., 1].max() <= h - 1 - lo
    assert crop_valid(cam, new, interpolation=interpolation).all()
    assert not crop_valid(cam, zoomed(new, 1 / MAXIMAL_ZOOM), clip, interpolation).all()


def frame_points(cam: ld.Camera, clip: bool = False) -> np.ndarray:
    """Every pixel centre of the distorted frame (a dense grid for large frames), its
    pixel-corner border every half pixel, and the points where the region ends inside the
    frame (the fold's circle, the clip's)."""
    w, h = cam.size
    inner = (
        pixel_grid(w, h).reshape(-1, 2)
        if w * h <= EVERY_PIXEL_MAX
        else cam.frame_grid(GRID_POINTS).reshape(-1, 2)
    )
    xs, ys = np.linspace(-0.5, w - 0.5, 2 * w + 1), np.linspace(-0.5, h - 0.5, 2 * h + 1)
    border = np.concatenate(
        [
            np.column_stack([xs, np.full_like(xs, -0.5)]),
            np.column_stack([xs, np.full_like(xs, h - 0.5)]),
            np.column_stack([np.full_like(ys, -0.5), ys]),
            np.column_stack([np.full_like(ys, w - 0.5), ys]),
        ]
    )
    return np.concatenate([inner, border, circle_points(cam, clip)])


def circle_points(cam: ld.Camera, clip: bool) -> np.ndarray:
    """Points of the frame just inside the fold (10⁻⁹ of its radius) or the clip circle:
    what a full image must reach where its region ends on such a circle, which pixel
    centres only approach (a pixel 0.5 px inside the fold may lie ~10 px inside it ideally)."""
    m = cam.model
    ring = np.column_stack([np.cos(t := np.linspace(0, 2 * np.pi, 20_000)), np.sin(t)])
    if clip:
        n = ring * math.tan(math.radians(CLIP_HALF_ANGLE_DEG)) * (1 - 1e-9)
        q = np.asarray(cam.distort_pixels(cam.from_normalized(n)))
    elif m is None or not math.isfinite(m.invertible_radius):
        return np.empty((0, 2))
    else:
        c = np.zeros(2) if m.center is None else np.asarray(m.center)
        ring = c + m.invertible_radius * (1 - 1e-9) * ring
        if m.direction == "distortion":
            q = np.asarray(cam.distort_pixels(cam.from_model(ring)))
        else:
            q = cam.from_model(ring)
    w, h = cam.size
    inside = (q[:, 0] >= -0.5) & (q[:, 0] <= w - 0.5) & (q[:, 1] >= -0.5) & (q[:, 1] <= h - 0.5)
    return q[inside]


def ideal_points(cam: ld.Camera, q: np.ndarray, clip: bool) -> np.ndarray:
    """The normalized ideal points of the source points that have one (inside the clip
    where there is one)."""
    p = np.asarray(cam.undistort_pixels(q))
    ok = np.isfinite(p).all(axis=-1)
    back = np.asarray(cam.distort_pixels(np.where(ok[:, None], p, 0.0)))
    ok &= np.hypot(*(back - q).T) <= ROUNDTRIP_PX
    n = cam.to_normalized(p[ok])
    if clip:
        n = n[np.hypot(*n.T) < math.tan(math.radians(CLIP_HALF_ANGLE_DEG))]
    return n


def full_inside(new: ld.Camera, n: np.ndarray) -> np.ndarray:
    p = new.from_normalized(n)
    w, h = new.size
    lo, s = -0.5 - FULL_SLACK_PX, FULL_SLACK_PX
    return (p[:, 0] >= lo) & (p[:, 0] <= w - 0.5 + s) & (p[:, 1] >= lo) & (p[:, 1] <= h - 0.5 + s)


def assert_full(cam: ld.Camera, new: ld.Camera, clip: bool = False) -> None:
    """Every point of the frame with an ideal position lands inside the new image, and
    zoomed in by 0.1 % some does not."""
    n = ideal_points(cam, frame_points(cam, clip), clip)
    assert len(n) > 0
    assert full_inside(new, n).all()
    assert not full_inside(zoomed(new, MAXIMAL_ZOOM), n).all()


def is_clipped(region: ld.ValidRegion) -> bool:
    return any("clipped" in w for w in region.warnings)


def assert_roi(cam: ld.Camera, new: ld.Camera, region: ld.ValidRegion) -> None:
    """The ROI lies in the image and every pixel of it has a valid source."""
    x, y, w, h = region.roi
    assert 0 <= x and 0 <= y and x + w <= new.width and y + h <= new.height and w * h > 0
    assert crop_valid(cam, new)[y : y + h, x : x + w].all()


# --- cameras ----------------------------------------------------------------------------


def opencv_camera() -> ld.Camera:
    return ld.read(LEFT_YML)


def barrel_camera() -> ld.Camera:
    # Strong barrel with decentering and an off-centre principal point; no fold in the frame.
    m = ld.Brown(k=[-0.4, 0.15, -0.02], p=[0.0015, -0.001])
    return ld.Camera((800, 600), 520.0, 523.0, 405.2, 296.1, model=m)


def pincushion_camera() -> ld.Camera:
    return ld.Camera((800, 600), 600.0, 600.0, 397.4, 302.6, model=ld.Brown(k=[0.25, 0.08]))


def corner_fold_camera() -> ld.Camera:
    # k1 = −1 folds at r = 1/√3 (distorted radius 0.385, 346 px at f = 900): inside the
    # corners (400 px from the centre), outside the edges (≤ 320 px).
    return ld.Camera((640, 480), 900.0, 900.0, 319.5, 239.5, model=ld.Brown(k=[-1.0]))


def all_fold_camera() -> ld.Camera:
    # docs/images.md's camera: the fold (192 px) lies inside the whole border.
    return ld.Camera((640, 480), 500.0, 500.0, 319.5, 239.5, model=ld.Brown(k=[-1.0]))


def correction_fold_camera() -> ld.Camera:
    # A correction formula r(1 − 0.8 r²) folds at r = 0.645 (323 px): past it lie the corners.
    m = ld.Brown(k=[-0.8], direction="correction")
    return ld.Camera((640, 480), 500.0, 500.0, 319.5, 239.5, model=m)


def photomodeler_camera() -> ld.Camera:
    # The report's Nikon D300 (ezwelty/glimpse's tests read it with this size).
    cams = read_report(DATA / "photomodeler" / "glimpse_tests_CalibrationReport.txt", (4288, 2848))
    return cams["NIKON D300 [28.00]"]


def fisheye_camera() -> ld.Camera:
    # RealSense T265 (Kannala–Brandt): the 90° circle lies inside the frame's left and
    # right edges, so most of the border has no pinhole image.
    return ld.read_all(DATA / "kalibr" / "open_vins_rs_t265_kalibr_imucam_chain.yaml")["cam0"]


CAMERAS = {
    "opencv": opencv_camera,
    "barrel": barrel_camera,
    "pincushion": pincushion_camera,
    "corner-fold": corner_fold_camera,
    "all-fold": all_fold_camera,
    "correction-fold": correction_fold_camera,
    "photomodeler": photomodeler_camera,
    "fisheye": fisheye_camera,
}


def small(cam: ld.Camera) -> tuple[int, int] | None:
    w, h = cam.size
    if w * h <= SWEEP_MAX_PIXELS:
        return None
    k = math.sqrt(w * h / SWEEP_MAX_PIXELS)
    return (round(w / k), round(h / k))


@pytest.mark.parametrize("centred", [False, True], ids=["free", "centred"])
@pytest.mark.parametrize("name", list(CAMERAS))
def test_crop_is_valid_and_largest(name: str, centred: bool) -> None:
    cam = CAMERAS[name]()
    new, region = ld.new_camera(
        cam, "crop", size=small(cam), center_principal_point=centred, return_region=True
    )
    assert new.model is None and new.skew == 0.0
    assert new.fx / new.fy == pytest.approx(cam.fx / cam.fy, rel=1e-12)
    assert_crop(cam, new, clip=is_clipped(region))
    assert region.roi == (0, 0, *new.size)
    if centred:
        assert (new.cx, new.cy) == ((new.width - 1) / 2, (new.height - 1) / 2)


@pytest.mark.parametrize("centred", [False, True], ids=["free", "centred"])
@pytest.mark.parametrize("name", list(CAMERAS))
def test_full_keeps_every_source_pixel_and_is_smallest(name: str, centred: bool) -> None:
    cam = CAMERAS[name]()
    new, region = ld.new_camera(
        cam, "full", size=small(cam), center_principal_point=centred, return_region=True
    )
    assert new.model is None and new.skew == 0.0
    assert new.fx / new.fy == pytest.approx(cam.fx / cam.fy, rel=1e-12)
    assert_full(cam, new, clip=is_clipped(region))
    assert_roi(cam, new, region)


# --- OpenCV -----------------------------------------------------------------------------


def opencv_new(cam: ld.Camera, alpha: float, centred: bool) -> ld.Camera:
    K, D = cam.to_opencv()
    N, _ = cv2.getOptimalNewCameraMatrix(
        K, D, cam.size, alpha, cam.size, centerPrincipalPoint=centred
    )
    return ld.Camera(cam.size, N[0, 0], N[1, 1], N[0, 2], N[1, 2])


def test_crop_against_opencv() -> None:
    # OpenCV's sample camera (fx, fy; ours keep fx = fy). OpenCV's grid runs over the pixel
    # centres 0 … w − 1, the frame a bilinear crop (ours by default) keeps its taps in:
    #   free:    OpenCV fx 479.79, fy 503.85 (stretched: its grid fits each axis alone),
    #            and its map reads at y = −0.12, past that frame (a tap in the border);
    #            ours 504.14, all taps inside.
    #   centred: OpenCV f 523.554, valid; ours 523.552: a little more of the scene.
    # For "nearest" the frame is the pixel-corner one, where ours are 502.948 (taller
    # than OpenCV's rectangle: 479 px / 502.95 = 0.9524 normalized units against 0.9507)
    # and 522.502 (0.2 % more of the scene than OpenCV's centred crop).
    cam = opencv_camera()
    free = opencv_new(cam, 0.0, False)
    assert crop_valid(cam, free).all()  # inside the pixel-corner frame
    assert not crop_valid(cam, free, interpolation="bilinear").all()
    for centred in (False, True):
        cv = opencv_new(cam, 0.0, centred)
        for interpolation in ("nearest", "bilinear"):
            ours = ld.new_camera(
                cam, "crop", center_principal_point=centred, interpolation=interpolation
            )
            if crop_valid(cam, cv, interpolation=interpolation).all():
                # The largest square-pixel rectangle inside OpenCV's valid one has f =
                # max(fx, fy); ours is at least as large.
                assert ours.fy <= max(cv.fx, cv.fy) * (1 + 1e-12)
            assert_crop(cam, ours, interpolation=interpolation)
    centred_cv = opencv_new(cam, 0.0, True)
    assert crop_valid(cam, centred_cv, interpolation="bilinear").all()
    nearest = ld.new_camera(cam, "crop", center_principal_point=True, interpolation="nearest")
    assert nearest.fx < centred_cv.fx * (1 - 1e-3)  # the same shape, 0.2 % larger


def test_full_against_opencv() -> None:
    # OpenCV's sample camera: OpenCV's free alpha = 1 camera (fx 468.626, fy 469.263)
    # leaves 6 points of the frame's pixel-corner border outside its image (its 9 × 9 grid
    # runs over the pixel centres, which all stay in), while ours (f 468.620) keeps every
    # one; its centred one (f 437.841) keeps all but is looser than ours (437.888).
    cam = opencv_camera()
    n = ideal_points(cam, frame_points(cam), clip=False)
    for centred in (False, True):
        cv = opencv_new(cam, 1.0, centred)
        ours = ld.new_camera(cam, "full", center_principal_point=centred)
        assert_full(cam, ours)
        if full_inside(cv, n).all():
            assert ours.fy >= min(cv.fx, cv.fy) * (1 - 1e-12)


# --- folds, correction models, fisheyes ------------------------------------------------


def test_fold_bounds_the_region() -> None:
    cam = corner_fold_camera()
    R = cam.model.invertible_radius
    crop, region = ld.new_camera(cam, "crop", return_region=True)
    assert region.n_invalid_border > 0 and len(region.warnings) == 1
    assert "past the fold" in region.warnings[0]
    # The region lies inside the fold's circle (radius R in normalized units here)…
    assert normalized_radius(cam, crop, region.polygon).max() < R
    # …and reaches it: arcs of the circle close the gaps of the border walk.
    assert normalized_radius(cam, crop, region.polygon).max() > R * (1 - 1e-6)
    # A symmetric lens gets a symmetric crop, free principal point or not.
    assert (crop.cx, crop.cy) == pytest.approx((319.5, 239.5), abs=1e-6)
    centred = ld.new_camera(cam, "crop", center_principal_point=True)
    assert centred.fx == pytest.approx(crop.fx, rel=1e-9)
    # The full image holds the disk as far as the frame reaches, no more.
    full = ld.new_camera(cam, "full")
    assert full.fx > crop.fx * 0.5


def test_whole_border_past_the_fold() -> None:
    # Every border sample lies past the fold: the region is the fold's disk, and the crop
    # the rectangle inscribed in it: its corner pixels at radius R.
    cam = all_fold_camera()
    R = cam.model.invertible_radius
    crop, region = ld.new_camera(cam, "crop", return_region=True)
    assert region.n_invalid_border == region.n_border
    corner = np.array([[0.0, 0.0], [crop.width - 1.0, crop.height - 1.0]])
    assert normalized_radius(cam, crop, corner) == pytest.approx([R, R], rel=1e-6)
    full, fregion = ld.new_camera(cam, "full", return_region=True)
    # The disk touches the full image's top and bottom edges.
    assert fregion.polygon[:, 1].min() == pytest.approx(-0.5, abs=1e-2)
    assert fregion.polygon[:, 1].max() == pytest.approx(full.height - 0.5, abs=1e-2)


def test_correction_fold_lies_in_the_distorted_image() -> None:
    cam = correction_fold_camera()
    _, region = ld.new_camera(cam, "crop", return_region=True)
    assert region.n_invalid_border > 0
    assert "distorted normalized coordinates" in region.warnings[0]


def test_fisheye_past_90_degrees_is_clipped() -> None:
    cam = fisheye_camera()
    full, region = ld.new_camera(cam, "full", return_region=True)
    assert is_clipped(region) and region.n_invalid_border > region.n_border // 2
    # The clip circle bounds the full image.
    r = normalized_radius(cam, full, region.polygon).max()
    assert r == pytest.approx(math.tan(math.radians(CLIP_HALF_ANGLE_DEG)), rel=1e-6)


def test_unclipped_fisheye_reports_nothing() -> None:
    # UZH-FPV's fisheye reaches ~82° at the corners but every border point has an image.
    cam = ld.read_all(DATA / "kalibr" / "open_vins_uzhfpv_indoor_kalibr_imucam_chain.yaml")["cam0"]
    full, region = ld.new_camera(cam, "full", return_region=True)
    assert region.n_invalid_border == 0 and region.warnings == ()
    assert_full(cam, full)


# --- every camera file ------------------------------------------------------------------

#: Every camera file of tests/data/formats with its number of cameras.
FIXTURES = {
    "camodocal/VINS-Mono_3dm_config.yaml": 1,
    "camodocal/VINS-Mono_euroc_config.yaml": 1,
    "camodocal/VINS-Mono_realsense_fisheye_config.yaml": 1,
    "colmap/5697526_NeRF-TensoRF_cameras.txt": 80,
    "colmap/plaxxma_Incremental-SfM_cameras.txt": 1,
    "colmap/vork_StatueOfLiberty_cameras.txt": 1,
    "colmap/vork_blowtorch_cameras.txt": 1,
    "colmap/yDing121_video_sfm_mvs_cameras.txt": 1,
    "kalibr/open_vins_euroc_mav_kalibr_imucam_chain.yaml": 2,
    "kalibr/open_vins_kaist_kalibr_imucam_chain.yaml": 2,
    "kalibr/open_vins_rs_t265_kalibr_imucam_chain.yaml": 2,
    "kalibr/open_vins_tum_vi_kalibr_imucam_chain.yaml": 2,
    "kalibr/open_vins_uzhfpv_indoor_kalibr_imucam_chain.yaml": 2,
    "lensfun/compact-canon.v1.excerpt.xml": 5,
    "lensfun/compact-canon.v2.excerpt.xml": 5,
    "lensfun/slr-pentax.v1.excerpt.xml": 13,
    "lensfun/slr-pentax.v2.excerpt.xml": 13,
    "metashape/bitbyt3r_metashape-automation_cameras.xml": 94,
    "metashape/hwiyoung_MappingLocalization_calib_lcam.xml": 1,
    "metashape/hwiyoung_MappingLocalization_calib_lcam2.xml": 1,
    "metashape/hwiyoung_MappingLocalization_calib_rcam.xml": 1,
    "metashape/hwiyoung_MappingLocalization_calib_rcam2.xml": 1,
    "metashape/hwiyoung_MappingLocalization_cameras.xml": 4,
    "metashape/lab336_4DGS-Preprocess_cameras.xml": 47,
    "mrcal/cam0.opencv8.cameramodel": 1,
    "mrcal/figueroa-opencv8-0.excerpt.cameramodel": 1,
    "mrcal/reference.opencv4.cameramodel": 1,
    "opencv/left_intrinsics.yml": 1,
    "opencv/stereo_intrinsics.yml": 2,
    "opensfm/berlin_reconstruction_cameras.excerpt.json": 1,
    "orbslam/ORB_SLAM2_Monocular_TUM1.yaml": 1,
    "orbslam/ORB_SLAM2_Stereo_EuRoC.yaml": 3,
    "orbslam/ORB_SLAM3_Monocular_EuRoC_old.yaml": 1,
    "orbslam/ORB_SLAM3_Stereo_TUM-VI.yaml": 2,
    "photomodeler/glimpse_tests_CalibrationReport.txt": 1,
    "pix4d/easyidp_maize_calibrated_camera_parameters_EXCERPT.txt": 1,
    "pix4d/easyidp_maize_pix4d_calibrated_internal_camera_parameters.cam": 1,
    "ros/aellaboudy_calibration-exercise_ost.yaml": 1,
    "ros/enomoto-yohei_2_calibrationdata_ost.yaml": 1,
    "ros/tui-abdul_lidar_cam_calib_ost.yaml": 1,
    "ros/zengletian1491_rgbd_tm_camera_info.yaml": 1,
}
#: Files with more cameras are swept on four of them: the first, the last and the two whose
#: fold lies nearest the frame (relative to the corner's radius), where the region is least
#: trivial; reading all of them is checked.
SWEEP_PER_FILE = 4


@functools.cache
def read_fixture(rel: str) -> dict[str, ld.Camera]:
    path = DATA / rel
    if rel.startswith("photomodeler/"):
        return dict(read_report(path, image_size=(4288, 2848)))  # see photomodeler_camera
    return ld.read_all(path)


def fold_margin(cam: ld.Camera) -> float:
    m = cam.model
    if m is None:
        return math.inf
    c = np.zeros(2) if m.center is None else np.asarray(m.center)
    corners = cam.to_model(np.array(list(cam.landmarks().values()))) - c
    return m.invertible_radius / float(np.hypot(*corners.T).max())


def sweep() -> list[tuple[str, str]]:
    out: list[tuple[str, str]] = []
    seen: list[ld.Camera] = []
    for rel in FIXTURES:
        cams = read_fixture(rel)
        names = list(cams)
        if len(names) > SWEEP_PER_FILE:
            nearest = sorted(names[1:-1], key=lambda n: fold_margin(cams[n]))
            names = [names[0], names[-1], *nearest[: SWEEP_PER_FILE - 2]]
        # A camera another file already holds (Lensfun's v1 and v2 files, Pix4D's two
        # files of one calibration) is swept once.
        names = [n for n in names if cams[n] not in seen]
        seen += [cams[n] for n in names]
        out += [(rel, n) for n in names]
    return out


@pytest.mark.parametrize("rel", list(FIXTURES))
def test_every_fixture_reads(rel: str) -> None:
    assert len(read_fixture(rel)) == FIXTURES[rel]


def test_the_fixture_list_is_complete() -> None:
    on_disk = {str(p.relative_to(DATA)) for p in DATA.glob("*/*") if p.is_file()}
    assert on_disk == set(FIXTURES)


@pytest.mark.parametrize(("rel", "name"), sweep())
def test_every_fixture_camera(rel: str, name: str) -> None:
    cam = read_fixture(rel)[name]
    full, region = ld.new_camera(cam, "full", size=small(cam), return_region=True)
    assert_full(cam, full, clip=is_clipped(region))
    assert_roi(cam, full, region)
    assert bool(region.warnings) == (region.n_invalid_border > 0)
    crop = ld.new_camera(cam, "crop", size=small(cam))
    assert_crop(cam, crop, clip=is_clipped(region))


# --- "same", scale, size, the principal point ----------------------------------------


def test_same_is_the_cameras_k() -> None:
    cam = opencv_camera()
    assert ld.new_camera(cam, "same") == cam.pinhole()
    half = ld.new_camera(cam, "same", size=(320, 240))
    # Resized about the pixel-corner origin: the frame's edges stay its edges.
    assert (half.fx, half.fy) == (cam.fx / 2, cam.fy / 2)
    assert (half.cx, half.cy) == ((cam.cx + 0.5) / 2 - 0.5, (cam.cy + 0.5) / 2 - 0.5)
    c = ld.new_camera(cam, "same", center_principal_point=True)
    assert (c.fx, c.cx, c.cy) == (cam.fx, 319.5, 239.5)
    z = ld.new_camera(cam, "same", scale=2.0)
    assert z.fx == 2 * cam.fx and z.cx == pytest.approx(319.5 + 2 * (cam.cx - 319.5))
    same, region = ld.new_camera(cam, "same", return_region=True)
    # The sample camera's barrel: the undistorted frame reaches past the same K's image.
    assert region.polygon[:, 0].min() < -0.5 and region.polygon[:, 0].max() > 639.5
    assert_roi(cam, same, region)


def test_scale_zooms_about_the_image_centre() -> None:
    cam = barrel_camera()
    crop = ld.new_camera(cam, "crop")
    tight = ld.new_camera(cam, "crop", scale=1.1)
    assert tight.fx == pytest.approx(1.1 * crop.fx, rel=1e-12)
    centre = np.array([[(crop.width - 1) / 2, (crop.height - 1) / 2]])
    assert np.allclose(crop.to_normalized(centre), tight.to_normalized(centre), atol=1e-12)
    assert crop_valid(cam, tight).all()  # zoomed in, a crop stays valid
    assert not crop_valid(cam, ld.new_camera(cam, "crop", scale=0.99)).all()
    full = ld.new_camera(cam, "full", scale=0.5)
    assert full.fx == pytest.approx(0.5 * ld.new_camera(cam, "full").fx, rel=1e-12)


@pytest.mark.parametrize("size", [(320, 240), (1000, 400), (300, 900)])
def test_other_sizes(size: tuple[int, int]) -> None:
    cam = barrel_camera()
    for centred in (False, True):
        crop = ld.new_camera(cam, "crop", size=size, center_principal_point=centred)
        assert crop.size == size
        assert_crop(cam, crop)
        full = ld.new_camera(cam, "full", size=size, center_principal_point=centred)
        assert_full(cam, full)


#: A fill value no pixel of the test image (values in [0, 1)) comes near: an output pixel
#: that takes any weight from the border differs between this fill and 0 by that weight
#: × 1e4, far past float32 round-off of values below 1.
FAR_FILL = 1e4
#: The old crop (the pixel-corner frame, now ``interpolation="nearest"``) remapped
#: bilinearly: this many edge pixels of OpenCV's sample camera read past the frame, half
#: fill at x = −0.5 (measured with FAR_FILL; the issue counted 178).
OLD_CROP_BILINEAR_FILL_PIXELS = 179


def fill_pixels(cam: ld.Camera, new: ld.Camera, interpolation: str) -> int:
    """Pixels of the undistorted image (constant border) that take a share of the fill."""
    img = np.random.default_rng(7).random((cam.height, cam.width), dtype=np.float32)
    kw = {"interpolation": interpolation, "border": "constant"}
    a = ld.undistort_image(img, cam, new, fill=0.0, **kw)
    b = ld.undistort_image(img, cam, new, fill=FAR_FILL, **kw)
    return int((a != b).sum())


@pytest.mark.parametrize("interpolation", ["nearest", "bilinear", "bicubic", "lanczos3"])
def test_crop_pixels_never_touch_the_fill(interpolation: str) -> None:
    # fit="crop" means only valid pixels for the kernel that resamples it: every tap of
    # every output pixel lies inside the frame, so a constant border never shows.
    cam = opencv_camera()
    assert (
        fill_pixels(cam, ld.new_camera(cam, "crop", interpolation=interpolation), interpolation)
        == 0
    )
    # The same through undistort_image's own "crop" (it fits for its interpolation).
    img = np.random.default_rng(7).random((cam.height, cam.width), dtype=np.float32)
    kw = {"interpolation": interpolation, "border": "constant"}
    a = ld.undistort_image(img, cam, "crop", fill=0.0, **kw)
    b = ld.undistort_image(img, cam, "crop", fill=FAR_FILL, **kw)
    assert np.array_equal(a, b)


#: Property examples for the crop's taps: each fits four crops of a small frame.
TAP_EXAMPLES = 15


def coefficient(lo: float, hi: float, digits: int) -> st.SearchStrategy[float]:
    """A coefficient as calibrations state it, to ``digits`` decimals. (Subnormal-small
    values such as k2 = 4e-292 are left out: the core's fold scan overflows there and
    reports an invertible radius of 0 — a core issue of its own, not the crop's.)"""
    return st.floats(lo, hi).map(lambda v: round(v, digits))


@settings(max_examples=TAP_EXAMPLES)
@given(
    k1=coefficient(-0.45, 0.35, 4),
    k2=coefficient(-0.1, 0.1, 4),
    p=st.tuples(coefficient(-0.01, 0.01, 5), coefficient(-0.01, 0.01, 5)),
    centre=st.tuples(st.floats(-4.0, 4.0), st.floats(-3.0, 3.0)),
    centred=st.booleans(),
)
def test_crop_taps_hold_on_any_lens(k1, k2, p, centre, centred) -> None:
    # Barrel or pincushion, decentred, off-centre principal point: no crop pixel of any
    # kernel takes a share of the border.
    cam = ld.Camera(
        (80, 60),
        70.0,
        70.0,
        39.5 + centre[0],
        29.5 + centre[1],
        model=ld.Brown(k=[k1, k2], p=list(p)),
    )
    for interpolation in TAP_INSET_PX:
        new = ld.new_camera(
            cam, "crop", center_principal_point=centred, interpolation=interpolation
        )
        assert fill_pixels(cam, new, interpolation) == 0, interpolation


def test_the_pixel_corner_crop_touches_the_fill_when_bilinear() -> None:
    # What the crop was before it held for the taps: the check above catches it.
    cam = opencv_camera()
    old = ld.new_camera(cam, "crop", interpolation="nearest")
    assert fill_pixels(cam, old, "bilinear") == OLD_CROP_BILINEAR_FILL_PIXELS


def test_pinhole_camera() -> None:
    # No distortion: the crop maps the frame's pixel-corner border onto the new image's
    # edge pixel centres — f × (W − 1)/W, as the wider axis binds with fx = fy (OpenCV's
    # alpha = 0, whose grid runs over the pixel centres, gives f) — and the full image the
    # border onto its own pixel-corner border (f, less the margin).
    cam = ld.Camera((640, 480), 500.0, 500.0, 319.5, 239.5)
    # A bilinear crop (the default) keeps its taps in the pixel centres 0 … W − 1: f, as
    # OpenCV's alpha = 0; a nearest crop reads the outer half pixel too.
    assert ld.new_camera(cam, "crop").fx == pytest.approx(500.0, rel=1e-5)
    crop = ld.new_camera(cam, "crop", interpolation="nearest")
    assert crop.fx == pytest.approx(500 * 639 / 640, rel=1e-5)
    # Bicubic and Lanczos-3 read 1 and 2 pixels further each side; the shorter axis
    # binds: f × 479 / 477 and f × 479 / 475.
    for interpolation, span in (("bicubic", 477), ("lanczos3", 475)):
        crop = ld.new_camera(cam, "crop", interpolation=interpolation)
        assert crop.fx == pytest.approx(500 * 479 / span, rel=1e-5)
    full, region = ld.new_camera(cam, "full", return_region=True)
    assert full.fx == pytest.approx(500.0, rel=1e-5)
    assert region.roi == (0, 0, 640, 480) and region.n_invalid_border == 0


def test_valid_region_is_frozen() -> None:
    _, region = ld.new_camera(opencv_camera(), "full", return_region=True)
    assert region.polygon.dtype == np.float64 and region.polygon.shape[1] == 2
    assert region.n_border == 2 * 2 * (640 + 480)  # every half pixel of the border
    with pytest.raises(dataclasses.FrozenInstanceError):
        region.roi = (0, 0, 1, 1)  # type: ignore[misc]
    with pytest.raises(ValueError):
        region.polygon[0, 0] = 0.0
    assert all(isinstance(v, int) for v in region.roi)


def test_bad_arguments() -> None:
    cam = opencv_camera()
    for kwargs in (
        {"fit": "optimal"},
        {"scale": 0.0},
        {"scale": -1.0},
        {"scale": math.nan},
        {"scale": True},
        {"size": (0, 10)},
        {"size": (1.5, 2)},
        {"size": "ab"},
        {"size": (1, 5)},  # a crop needs 2 × 2 pixels
        {"center_principal_point": "yes"},
        {"interpolation": "cubic"},
    ):
        with pytest.raises(ValueError, match="new_camera"):
            ld.new_camera(cam, **kwargs)  # type: ignore[arg-type]
    with pytest.raises(ValueError, match=r"ld\.Camera"):
        ld.new_camera(cam.K)  # type: ignore[arg-type]
