"""What a conversion drops, for every reader that keeps a file's other fields (issue #21:
Kalibr's rig extrinsics were dropped silently; ROS's rectified camera, ORB-SLAM's stereo
rectification and IMU extrinsics and VINS' camera-IMU extrinsics were too)."""

from __future__ import annotations

from contextlib import nullcontext
from pathlib import Path

import pytest
from _fixtures import DATA_FORMATS
from test_outputs import OPENCV_EXTRAS

import lensdist as ld
from lensdist.cli import main
from lensdist.formats._io import dumps, read_all_as

ROS = DATA_FORMATS / "ros" / "aellaboudy_calibration-exercise_ost.yaml"
#: A camera_info whose P is [K | 0] and whose R is the identity: nothing beyond the camera.
ROS_PLAIN = DATA_FORMATS / "ros" / "zengletian1491_rgbd_tm_camera_info.yaml"
ORB_STEREO = DATA_FORMATS / "orbslam" / "ORB_SLAM2_Stereo_EuRoC.yaml"
VINS = DATA_FORMATS / "camodocal" / "VINS-Mono_euroc_config.yaml"
#: Pixels of the fidelity grid: the conversions here are exact, any grid shows it.
SAMPLES = 2_000


def first(path: Path) -> tuple[str, ld.Camera]:
    # The plain camera_info says rational_polynomial with 5 coefficients: a warning says so.
    with pytest.warns(UserWarning) if path == ROS_PLAIN else nullcontext():
        fmt, cams = read_all_as(path)
    return fmt.name, next(iter(cams.values()))


def test_ros_projection_matrix_is_dropped_by_other_formats_only() -> None:
    """camera_calibration's P is the rectified camera (fx 425.05 where K has 484.97): gone in
    an OpenCV file, kept (the file written back as read) in a ROS one."""
    fmt, cam = first(ROS)
    assert cam.source["extras"]["projection_matrix"][0] == "425.053711"
    assert "rectification_matrix" not in cam.source["extras"]  # the identity
    assert ld.convert(cam, "opencv-yaml", max_points=SAMPLES).dropped == ("projection_matrix",)
    back = ld.convert(cam, fmt, max_points=SAMPLES)
    assert back.exact and back.dropped == ()
    assert dumps(back.camera, "ros") == dumps(cam, "ros")
    _, plain = first(ROS_PLAIN)
    assert ld.convert(plain, "opencv-yaml", max_points=SAMPLES).dropped == ()


def test_orbslam_stereo_settings_are_dropped_by_other_formats_only() -> None:
    """ORB-SLAM2's EuRoC stereo file: its rectification (LEFT.R, LEFT.P, …) and baseline
    (Camera.bf) go with a conversion to OpenCV, nothing with one to ORB-SLAM2."""
    fmt, cam = first(ORB_STEREO)
    dropped = ld.convert(cam, "opencv-yaml", max_points=SAMPLES).dropped
    assert {"Camera.bf", "LEFT.R", "LEFT.P", "RIGHT.R", "RIGHT.P", "ThDepth"} <= set(dropped)
    assert len(dropped) == 23
    assert ld.convert(cam, fmt, max_points=SAMPLES).dropped == ()


def test_vins_extrinsics_are_dropped_by_other_formats_only() -> None:
    """VINS-Mono's camera-IMU extrinsics go with a conversion to OpenCV, not to CamOdoCal."""
    fmt, cam = first(VINS)
    dropped = ld.convert(cam, "opencv-yaml", max_points=SAMPLES).dropped
    assert dropped[3:6] == ("estimate_extrinsic", "extrinsicRotation", "extrinsicTranslation")
    assert ld.convert(cam, fmt, max_points=SAMPLES).dropped == ()


def test_cli_lists_ros_drop(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    out = tmp_path / "cam.yml"
    argv = ["convert", str(ROS), "--to", "opencv-yaml", "--samples", str(SAMPLES), "-o", str(out)]
    assert main(argv) == 0
    err = capsys.readouterr().err
    assert "lensdist convert: dropped: projection_matrix (opencv-yaml has no place for them)" in err
    assert "425.053711" not in out.read_text()


def test_metashape_covariance_is_dropped() -> None:
    """A Metashape sensor's covariance (its calibration's uncertainty): no written format
    holds it, Metashape's calibration file included."""
    cams = ld.read_all(DATA_FORMATS / "metashape" / "bitbyt3r_metashape-automation_cameras.xml")
    cam = next(iter(cams.values()))
    assert len(cam.source["extras"]["covariance"]["coeffs"]) == 49  # 7 × 7: f, b1, b2, …
    for fmt in ("opencv-yaml", "metashape", "colmap"):
        assert ld.convert(cam, fmt, max_points=SAMPLES).dropped == ("covariance",), fmt


def test_mrcal_extrinsics_are_dropped_by_other_formats_only() -> None:
    """mrcal's cam0.opencv8 has a pose (rt_fromref, not all zeros): kept in a mrcal file,
    dropped by others; a reference camera's zeros are no field to lose."""
    cam = ld.read(DATA_FORMATS / "mrcal" / "cam0.opencv8.cameramodel")
    assert any(cam.source["extras"]["extrinsics"])
    assert ld.convert(cam, "opencv-yaml", max_points=SAMPLES).dropped == ("extrinsics",)
    assert ld.convert(cam, "mrcal", max_points=SAMPLES).dropped == ()
    ref = ld.read(DATA_FORMATS / "mrcal" / "reference.opencv4.cameramodel")
    assert ld.convert(ref, "opencv-yaml", max_points=SAMPLES).dropped == ()


def test_the_sample_camera_in_code_and_in_its_file(
    left_camera: ld.Camera, formats_data: Path
) -> None:
    """OpenCV's sample camera made in code (conftest's fixture) has no other fields: a
    conversion drops nothing. Read from OpenCV's own file, the same camera comes with the
    calibration's record (board, frames, per-view errors and poses), which COLMAP drops."""
    assert ld.convert(left_camera, "colmap", max_points=SAMPLES).dropped == ()
    read = ld.read(formats_data / "opencv" / "left_intrinsics.yml")
    assert read == ld.Camera(**{**_fields(left_camera), "name": read.name})
    assert ld.convert(read, "colmap", max_points=SAMPLES).dropped == tuple(OPENCV_EXTRAS)
    assert OPENCV_EXTRAS[0] == "nframes" and len(OPENCV_EXTRAS) == 9


def _fields(c: ld.Camera) -> dict[str, object]:
    return {k: getattr(c, k) for k in ("size", "fx", "fy", "cx", "cy", "model")}
