"""Image batches: ld.undistort_images / ld.distort_images and the undistort-images and
distort-images commands — outputs equal to ld.undistort_image on the decoded input, a rerun
resumes, a bad image fails alone, projects map images to their cameras by name."""

from __future__ import annotations

import os
from dataclasses import replace
from pathlib import Path

import numpy as np
import pycolmap
import pytest
from _fixtures import DATA

import lensdist as ld
import lensdist.image._task as task
import lensdist.image.batch as batch
from lensdist.cli import main
from lensdist.cli.undistort_images import EXIT_FAILED_IMAGES
from lensdist.formats.metashape import metashape_image_cameras

W, H = 64, 48
#: A small camera with strong barrel distortion, so that undistortion moves every pixel.
CAM = ld.Camera((W, H), 60.0, 60.0, 31.5, 23.5, model=ld.Brown(k=[-0.25, 0.05]), name="small")
#: A camera read back from its file maps pixels as the original to round-off.
ROUND_TRIP_TOL_PX = 1e-9
#: A second camera of the same frame for the projects.
CAM2 = ld.Camera((W, H), 52.0, 52.5, 32.0, 24.0, model=ld.Brown(k=[0.1], p=[0.002, -0.001]))


def picture(seed: int, channels: int = 3, dtype: type = np.uint8) -> np.ndarray:
    rng = np.random.default_rng(seed)
    y, x = np.mgrid[0:H, 0:W]
    base = 0.5 + 0.45 * np.sin(x / (3.0 + seed)) * np.cos(y / 4.0)
    img = np.stack([np.roll(base, 5 * c, 1) for c in range(channels)], -1)
    img = img + rng.normal(0, 0.02, img.shape)
    img = np.clip(img, 0, 1) * np.iinfo(dtype).max
    out = np.round(img).astype(dtype)
    return out[..., 0] if channels == 1 else out


def make_images(folder: Path, n: int, ext: str = ".png") -> list[Path]:
    folder.mkdir(parents=True, exist_ok=True)
    paths = []
    for i in range(n):
        p = folder / f"img{i:02d}{ext}"
        ld.write_image(p, picture(i))
        paths.append(p)
    return paths


def contents(folder: Path) -> dict[str, bytes]:
    return {p.name: p.read_bytes() for p in sorted(folder.iterdir()) if p.is_file()}


def test_outputs_equal_undistort_image_on_the_decoded_input(tmp_path):
    images = make_images(tmp_path / "in", 3)
    r = ld.undistort_images(images, CAM, tmp_path / "out", jobs=2)
    assert r.ok and len(r.written) == 3 and not r.skipped
    for p in images:
        src, _ = ld.read_image(p)
        got, _ = ld.read_image(tmp_path / "out" / p.name)
        assert np.array_equal(got, ld.undistort_image(src, CAM))
    # The camera of the outputs beside them: the pinhole of the same K, zero distortion.
    assert r.cameras == (str(tmp_path / "out" / "camera.yml"),)
    assert ld.read(r.cameras[0]) == CAM.pinhole()
    assert r.images_per_second > 0 and "written 3, skipped 0, failed 0" in r.summary()


def test_formats_and_metadata_are_kept(tmp_path):
    src = tmp_path / "in"
    src.mkdir()
    m = ld.ImageMeta("jpeg", icc_profile=b"\0" * 128, xmp=b"<x:xmpmeta/>", dpi=(72.0, 72.0))
    ld.write_image(src / "a.jpg", picture(0), m, quality=80)
    ld.write_image(src / "b.tif", picture(1, 1, np.uint16))
    ld.write_image(src / "c.png", picture(2, 4))
    r = ld.undistort_images(src, CAM, tmp_path / "out")
    assert r.ok and sorted(Path(p).name for p in r.written) == ["a.jpg", "b.tif", "c.png"]
    _, m_in = ld.read_image(src / "a.jpg")
    _, m_out = ld.read_image(tmp_path / "out" / "a.jpg")
    assert m_out.jpeg is not None and m_out.jpeg.qtables == m_in.jpeg.qtables  # quality kept
    assert (m_out.icc_profile, m_out.xmp, m_out.dpi) == (m_in.icc_profile, m_in.xmp, m_in.dpi)
    b, _ = ld.read_image(tmp_path / "out" / "b.tif")
    assert b.dtype == np.uint16
    assert np.array_equal(b, ld.undistort_image(ld.read_image(src / "b.tif")[0], CAM))
    c, _ = ld.read_image(tmp_path / "out" / "c.png")
    assert c.shape == (H, W, 4)


def test_distort_images_inverts_the_camera(tmp_path):
    images = make_images(tmp_path / "ideal", 2)
    r = ld.distort_images(images, CAM, tmp_path / "out", jobs=1)
    assert r.ok
    for p in images:
        got, _ = ld.read_image(tmp_path / "out" / p.name)
        assert np.array_equal(got, ld.distort_image(ld.read_image(p)[0], CAM))
    # The camera of distorted outputs is the camera (OpenCV's file adds p1 = p2 = 0).
    assert ld.fidelity(CAM, ld.read(r.cameras[0])).max_px < ROUND_TRIP_TOL_PX


def test_camera_file_and_format(tmp_path):
    ld.write(CAM, tmp_path / "cam.json", format="opencv-json")
    images = make_images(tmp_path / "in", 1)
    r = ld.undistort_images(images, tmp_path / "cam.json", tmp_path / "out")
    assert [Path(p).name for p in r.cameras] == ["camera.json"]  # the input's format
    r = ld.undistort_images(images, CAM, tmp_path / "out2", camera_format="colmap")
    assert [Path(p).name for p in r.cameras] == ["cameras.txt"]
    assert next(iter(ld.read_all(r.cameras[0]).values())).model is None
    with pytest.raises(ValueError, match="unknown format"):
        ld.undistort_images(images, CAM, tmp_path / "out3", camera_format="nope")


def test_rerun_skips_and_a_subset_run_resumes(tmp_path):
    images = make_images(tmp_path / "in", 4)
    ld.undistort_images(images, CAM, tmp_path / "full")
    first = ld.undistort_images(images[:2], CAM, tmp_path / "part")
    rest = ld.undistort_images(images, CAM, tmp_path / "part")
    assert len(first.written) == 2
    assert rest.skipped == tuple(str(tmp_path / "part" / p.name) for p in images[:2])
    assert len(rest.written) == 2
    assert contents(tmp_path / "part") == contents(tmp_path / "full")


def test_interrupted_batch_resumes_to_the_same_files(tmp_path, monkeypatch):
    images = make_images(tmp_path / "in", 5)
    ld.undistort_images(images, CAM, tmp_path / "whole", jobs=1)
    real = task.write_image
    calls = {"n": 0}

    def interrupt_after_two(path, array, meta=None, **kw):
        if calls["n"] == 2:
            raise KeyboardInterrupt  # as a Ctrl-C in the middle of the batch
        calls["n"] += 1
        real(path, array, meta, **kw)

    monkeypatch.setattr(task, "write_image", interrupt_after_two)
    with pytest.raises(KeyboardInterrupt):
        ld.undistort_images(images, CAM, tmp_path / "resumed", jobs=1)
    assert sorted(contents(tmp_path / "resumed")) == ["camera.yml", "img00.png", "img01.png"]
    monkeypatch.setattr(task, "write_image", real)
    r = ld.undistort_images(images, CAM, tmp_path / "resumed", jobs=3)
    assert len(r.skipped) == 2 and len(r.written) == 3
    assert contents(tmp_path / "resumed") == contents(tmp_path / "whole")
    # overwrite writes all again, the same bytes.
    r = ld.undistort_images(images, CAM, tmp_path / "resumed", overwrite=True)
    assert len(r.written) == 5 and contents(tmp_path / "resumed") == contents(tmp_path / "whole")


def test_interrupt_on_threads_leaves_only_whole_files(tmp_path, monkeypatch):
    images = make_images(tmp_path / "in", 6)
    ld.undistort_images(images, CAM, tmp_path / "whole")
    real = task.write_image
    calls = {"n": 0}

    def interrupt_third(path, array, meta=None, **kw):
        calls["n"] += 1
        if calls["n"] == 3:
            raise KeyboardInterrupt
        real(path, array, meta, **kw)

    monkeypatch.setattr(task, "write_image", interrupt_third)
    with pytest.raises(KeyboardInterrupt):
        ld.undistort_images(images, CAM, tmp_path / "cut", jobs=2)
    whole = contents(tmp_path / "whole")
    cut = contents(tmp_path / "cut")
    # Whatever finished is complete and right; nothing half-written or temporary is left.
    assert 1 <= len(cut) < len(whole) and all(whole[n] == b for n, b in cut.items())
    monkeypatch.setattr(task, "write_image", real)
    r = ld.undistort_images(images, CAM, tmp_path / "cut", jobs=2)
    assert len(r.skipped) == len(cut) - 1 and contents(tmp_path / "cut") == whole


def test_a_corrupt_image_fails_alone(tmp_path):
    images = make_images(tmp_path / "in", 3, ".jpg")
    data = images[1].read_bytes()
    images[1].write_bytes(data[: len(data) // 3])  # a truncated JPEG
    (tmp_path / "in" / "small.png").parent.mkdir(exist_ok=True)
    ld.write_image(tmp_path / "in" / "small.png", np.zeros((10, 10), np.uint8))
    r = ld.undistort_images(tmp_path / "in", CAM, tmp_path / "out", jobs=2)
    assert [Path(p).name for p in r.written] == ["img00.jpg", "img02.jpg"]
    assert [Path(p).name for p, _ in r.failed] == ["img01.jpg", "small.png"]
    why = dict(r.failed)
    assert str(images[1]) in why[str(images[1])] and "cannot decode" in why[str(images[1])]
    assert "10 × 10" in why[str(tmp_path / "in" / "small.png")]
    assert not r.ok and "failed 2 of 4" in r.summary()
    assert not (tmp_path / "out" / "img01.jpg").exists()


def test_refusals_before_any_work(tmp_path):
    images = make_images(tmp_path / "in", 2)
    other = make_images(tmp_path / "other", 1)
    with pytest.raises(ValueError, match="both be written"):
        ld.undistort_images([images[0], other[0]], CAM, tmp_path / "out")
    with pytest.raises(ValueError, match="its own input"):
        ld.undistort_images(images, CAM, tmp_path / "in")
    (tmp_path / "empty").mkdir()
    with pytest.raises(ValueError, match="no images"):
        ld.undistort_images(tmp_path / "empty", CAM, tmp_path / "out2")
    with pytest.raises(ValueError, match="interpolation"):
        ld.undistort_images(images, CAM, tmp_path / "out", interpolation="cubic-ish")
    # A second run with another new camera would mix two cameras in one folder: refused.
    ld.undistort_images(images, CAM, tmp_path / "out")
    new = ld.Camera((W, H), 40.0, 40.0, 31.5, 23.5)
    with pytest.raises(ValueError, match="describes other output cameras"):
        ld.undistort_images(images, CAM, tmp_path / "out", new_camera=new)
    r = ld.undistort_images(images, CAM, tmp_path / "out", new_camera=new, overwrite=True)
    assert len(r.written) == 2
    assert ld.read(r.cameras[0]) == replace(new, name=CAM.name)  # named after the camera


def test_new_camera_fits(tmp_path):
    images = make_images(tmp_path / "in", 1)
    new = ld.Camera((32, 24), 30.0, 30.0, 15.5, 11.5)
    r = ld.undistort_images(images, CAM, tmp_path / "given", new_camera=new)
    got, _ = ld.read_image(r.written[0])
    assert got.shape == (24, 32, 3)
    assert np.array_equal(got, ld.undistort_image(ld.read_image(images[0])[0], CAM, new))
    with pytest.raises(ValueError, match="pinhole"):
        ld.undistort_images(images, CAM, tmp_path / "bad", new_camera=CAM)
    with pytest.raises(ValueError, match="new_camera"):
        ld.undistort_images(images, CAM, tmp_path / "bad", new_camera="wide")


# --- projects -------------------------------------------------------------------------

METASHAPE = """<?xml version="1.0" encoding="UTF-8"?>
<document version="1.4.0"><chunk label="c"><sensors>
<sensor id="0" label="left" type="frame"><resolution width="64" height="48"/>
<calibration type="frame" class="adjusted"><resolution width="64" height="48"/>
<f>60</f><k1>-0.25</k1><k2>0.05</k2></calibration></sensor>
<sensor id="1" label="right" type="frame"><resolution width="64" height="48"/>
<calibration type="frame" class="adjusted"><resolution width="64" height="48"/>
<f>52</f><cx>0.5</cx><cy>0.25</cy><k1>0.1</k1></calibration></sensor>
</sensors><cameras>
<camera id="0" sensor_id="0" label="L_0001"/>
<camera id="1" sensor_id="1" label="R_0001.png"/>
<camera id="2" sensor_id="0" label="L_0002.jpg"/>
</cameras></chunk></document>
"""


def test_metashape_project_maps_images_by_label(tmp_path):
    project = tmp_path / "cameras.xml"
    project.write_text(METASHAPE)
    by_label = metashape_image_cameras(project)
    src = tmp_path / "in"
    src.mkdir()
    # Labels with or without an ending: matched by file name, else by stem.
    for name in ("L_0001.png", "R_0001.png", "L_0002.png", "stray.png"):
        ld.write_image(src / name, picture(len(name)))
    r = ld.undistort_images(src, project, tmp_path / "out")
    assert [Path(p).name for p, _ in r.failed] == ["stray.png"]
    assert "no camera" in r.failed[0][1]
    for name, label in (
        ("L_0001.png", "L_0001"),
        ("R_0001.png", "R_0001.png"),
        ("L_0002.png", "L_0002.jpg"),
    ):
        cam = by_label[label]
        got, _ = ld.read_image(tmp_path / "out" / name)
        assert np.array_equal(got, ld.undistort_image(ld.read_image(src / name)[0], cam))
    # Metashape's project is read-only: one opencv-yaml file per sensor.
    assert sorted(Path(p).name for p in r.cameras) == ["left.yml", "right.yml"]
    assert ld.read(tmp_path / "out" / "right.yml") == by_label["R_0001.png"].pinhole()


def test_real_metashape_project_resolves_names(tmp_path):
    path = DATA / "formats" / "metashape" / "hwiyoung_MappingLocalization_cameras.xml"
    cams = ld.read_all(path)
    src = batch._source(path)
    assert src.kind == "metashape"
    assert src.lookup(str(tmp_path / "018864_L.jpg")) == cams["train_L"]
    assert src.lookup(str(tmp_path / "sub" / "018864_R.png")) == cams["train_R"]
    with pytest.raises(ld.ImageFileError, match="no camera"):
        src.lookup(str(tmp_path / "999999_L.jpg"))


def test_real_pix4d_project_resolves_names(tmp_path):
    path = DATA / "formats" / "pix4d" / "easyidp_maize_calibrated_camera_parameters_EXCERPT.txt"
    src = batch._source(path)
    assert src.kind == "pix4d"
    cam = src.lookup(str(tmp_path / "DJI_0954.JPG"))
    assert cam.name == "DJI_0954.JPG" and replace(cam, name="") == replace(ld.read(path), name="")


COLMAP_IMAGES = """# Image list with two lines of data per image:
#   IMAGE_ID, QW, QX, QY, QZ, TX, TY, TZ, CAMERA_ID, NAME
#   POINTS2D[] as (X, Y, POINT3D_ID)
1 1 0 0 0 0 0 0 1 a.png
10.5 12.25 7 40.0 30.0 -1
2 0.9 0.1 0 0 1 2 3 2 sub/b.png

3 1 0 0 0 0 0 0 1 c.png
32.0 24.0 8
"""


def colmap_model(tmp_path: Path) -> Path:
    d = tmp_path / "sparse"
    d.mkdir()
    ld.write({"1": CAM, "2": CAM2}, d / "cameras.txt")
    (d / "images.txt").write_text(COLMAP_IMAGES)
    (d / "points3D.txt").write_text("# 3D point list\n7 1 2 3 255 0 0 0.5 1 0\n")
    return d


def test_colmap_project_maps_images_and_writes_a_pinhole_model(tmp_path):
    d = colmap_model(tmp_path)
    src = tmp_path / "images"
    (src / "sub").mkdir(parents=True)
    for rel in ("a.png", "sub/b.png", "c.png"):
        ld.write_image(src / rel, picture(len(rel)))
    paths = [src / "a.png", src / "sub" / "b.png", src / "c.png"]
    cams = ld.read_all(d / "cameras.txt")
    for spec in (d, d / "cameras.txt"):  # the model folder, or its cameras.txt
        out = tmp_path / f"out-{Path(spec).name}"
        r = ld.undistort_images(paths, spec, out)
        assert r.ok, r.failed
        # Each output under its images.txt name, subfolder included.
        for p, cid in zip(paths, ("1", "2", "1"), strict=True):
            got, _ = ld.read_image(out / p.relative_to(src))
            assert np.array_equal(got, ld.undistort_image(ld.read_image(p)[0], cams[cid]))
        assert sorted(Path(p).name for p in r.cameras) == [
            "cameras.txt",
            "images.txt",
            "points3D.txt",
        ]
        model = ld.read_all(out / "cameras.txt")
        assert model == {"1": cams["1"].pinhole(), "2": cams["2"].pinhole()}
        assert ld.read_colmap_images(out / "images.txt") == ld.read_colmap_images(d / "images.txt")
        # The 2-D points move to their ideal positions (COLMAP's origin: the pixel corner).
        pts = (out / "images.txt").read_text().splitlines()[4].split()
        xy = np.array([[10.5, 12.25], [40.0, 30.0]])
        ideal = np.asarray(cams["1"].undistort_pixels(xy - 0.5)) + 0.5
        assert np.array_equal(np.array(pts, float).reshape(2, 3)[:, :2], ideal)
        assert pts[2::3] == ["7", "-1"]
        assert (out / "points3D.txt").read_bytes() == (d / "points3D.txt").read_bytes()


def test_colmap_distort_keeps_images_txt_and_bad_points_are_refused(tmp_path):
    d = colmap_model(tmp_path)
    src = tmp_path / "images"
    src.mkdir()
    ld.write_image(src / "a.png", picture(1))
    r = ld.distort_images([src / "a.png"], d, tmp_path / "out")
    assert r.ok
    # Distorted outputs are the frames the model's 2-D points were measured in.
    assert (tmp_path / "out" / "images.txt").read_bytes() == (d / "images.txt").read_bytes()
    assert ld.read_all(tmp_path / "out" / "cameras.txt") == ld.read_all(d / "cameras.txt")
    (d / "images.txt").write_text("1 1 0 0 0 0 0 0 1 a.png\n10.5 12.25\n")
    with pytest.raises(ld.FormatError, match="POINTS2D") as e:
        ld.undistort_images([src / "a.png"], d, tmp_path / "out2")
    assert f"{d / 'images.txt'}:2" in str(e.value)


RIG_IMAGES = """# a rig: two cameras, image names with folders (COLMAP's image_path-relative NAME)
1 1 0 0 0 0 0 0 1 left/0001.png
10.5 12.25 7
2 1 0 0 0 1 0 0 2 right/0001.png
20.0 22.0 7
3 1 0 0 0 2 0 0 1 0002.png

"""


def rig_model(tmp_path: Path) -> tuple[Path, Path]:
    d = tmp_path / "sparse" / "0"
    d.mkdir(parents=True)
    ld.write({"1": CAM, "2": CAM2}, d / "cameras.txt")
    (d / "images.txt").write_text(RIG_IMAGES)
    images = tmp_path / "images"
    for i, rel in enumerate(("left/0001.png", "right/0001.png", "0002.png")):
        (images / rel).parent.mkdir(parents=True, exist_ok=True)
        ld.write_image(images / rel, picture(i))
    return d, images


def test_colmap_rig_images_in_subfolders(tmp_path, capsys):
    # undistort-images sparse/0 images/ -o out finds every image of the model under
    # images/, subfolders included, and writes each under its name: the output
    # images.txt names the files written.
    d, images = rig_model(tmp_path)
    ld.write_image(images / "right" / "unregistered.png", picture(9))  # not in the model
    out = tmp_path / "out"
    rc = main(["undistort-images", str(d), str(images), "-o", str(out)])
    err = capsys.readouterr().err
    assert rc == 0, err
    assert "written 3, skipped 0, failed 0 of 3" in err
    assert "1 image file(s) under" in err and "unregistered.png" in err  # a note, left out
    cams = ld.read_all(d / "cameras.txt")
    for rel, cid in (("left/0001.png", "1"), ("right/0001.png", "2"), ("0002.png", "1")):
        got, _ = ld.read_image(out / rel)
        assert np.array_equal(got, ld.undistort_image(ld.read_image(images / rel)[0], cams[cid]))
    named = ld.read_colmap_images(out / "images.txt")
    assert sorted(named) == ["0002.png", "left/0001.png", "right/0001.png"]
    assert all((out / name).is_file() for name in named)
    assert not (out / "right" / "unregistered.png").exists()
    # Files given one by one land under their names too.
    r = ld.undistort_images([images / "right" / "0001.png"], d, tmp_path / "one")
    assert r.written == (str(tmp_path / "one" / "right" / "0001.png"),)


def test_colmap_image_missing_from_the_folder_fails_by_name(tmp_path):
    d, images = rig_model(tmp_path)
    (images / "right" / "0001.png").unlink()
    r = ld.undistort_images(images, d, tmp_path / "out")
    assert len(r.written) == 2 and [Path(p).name for p, _ in r.failed] == ["0001.png"]
    assert "listed in" in r.failed[0][1] and "images.txt" in r.failed[0][1]
    # A folder under which none of the model's images lies is the wrong one: said so.
    with pytest.raises(ValueError, match="image_path"):
        ld.undistort_images(images / "left", d, tmp_path / "out2")
    assert not (tmp_path / "out2").exists() or not os.listdir(tmp_path / "out2")


def test_colmap_names_that_leave_the_folder_are_refused(tmp_path):
    d, images = rig_model(tmp_path)
    (d / "images.txt").write_text("1 1 0 0 0 0 0 0 1 ../0002.png\n\n")
    with pytest.raises(ld.FormatError, match="not a path inside the image folder"):
        ld.undistort_images(images, d, tmp_path / "out")


def test_colmap_outputs_through_a_linked_subfolder_are_refused(tmp_path):
    # out/left a link to the input folder images/right: right/0001.png would be written
    # over by left/0001.png's output. Refused before anything is written.
    d, images = rig_model(tmp_path)
    out = tmp_path / "out"
    out.mkdir()
    (out / "left").symlink_to(images / "right", target_is_directory=True)
    before = (images / "right" / "0001.png").read_bytes()
    with pytest.raises(ValueError, match="leads out of the output folder"):
        ld.undistort_images(images, d, out, overwrite=True)
    assert (images / "right" / "0001.png").read_bytes() == before
    assert sorted(os.listdir(out)) == ["left"]
    # A linked output file likewise.
    (out / "left").unlink()
    (out / "0002.png").symlink_to(images / "left" / "0001.png")
    with pytest.raises(ValueError, match="leads out of the output folder"):
        ld.undistort_images(images, d, out, overwrite=True)


def test_no_camera_file_when_no_image_succeeded(tmp_path):
    bad = tmp_path / "in"
    bad.mkdir()
    (bad / "a.png").write_bytes(b"\x89PNG\r\n\x1a\n broken")
    r = ld.undistort_images(bad, CAM, tmp_path / "out")
    assert not r.written and len(r.failed) == 1 and r.cameras == ()
    assert os.listdir(tmp_path / "out") == []
    # A COLMAP model with every image failing writes no model either.
    d, images = rig_model(tmp_path)
    for p in images.rglob("*.png"):
        p.write_bytes(b"not an image")
    r = ld.undistort_images(images, d, tmp_path / "colmap-out")
    assert len(r.failed) == 3 and r.cameras == () and os.listdir(tmp_path / "colmap-out") == []


def test_batch_crop_holds_for_its_interpolation(tmp_path):
    images = make_images(tmp_path / "in", 1)
    for interpolation in ("bilinear", "bicubic"):
        out = tmp_path / interpolation
        r = ld.undistort_images(
            images, CAM, out, new_camera="crop", interpolation=interpolation, fill=255
        )
        got, _ = ld.read_image(r.written[0])
        src, _ = ld.read_image(images[0])
        want = ld.undistort_image(src, CAM, "crop", interpolation=interpolation, fill=255)
        assert np.array_equal(got, want)
        new = ld.new_camera(CAM, "crop", interpolation=interpolation)
        assert ld.read(r.cameras[0]) == replace(new, name=CAM.name)


def test_real_colmap_cameras_resolve_names(tmp_path):
    d = tmp_path / "model"
    d.mkdir()
    fixture = DATA / "formats" / "colmap" / "5697526_NeRF-TensoRF_cameras.txt"
    (d / "cameras.txt").write_bytes(fixture.read_bytes())
    (d / "images.txt").write_text(
        "1 1 0 0 0 0 0 0 3 frame_003.jpg\n\n2 1 0 0 0 0 0 0 80 frames/frame_080.jpg\n\n"
    )
    cams = ld.read_all(fixture)
    src = batch._source(d / "cameras.txt")
    assert src.kind == "colmap"
    assert src.lookup(str(tmp_path / "x" / "frame_003.jpg")) == cams["3"]
    assert src.lookup(str(tmp_path / "frames" / "frame_080.jpg")) == cams["80"]


def test_a_camera_file_with_several_cameras_needs_a_name(tmp_path):
    ld.write({"1": CAM, "2": CAM2}, tmp_path / "cameras.txt")
    images = make_images(tmp_path / "in", 1)
    with pytest.raises(ld.FormatError, match="holds 2 cameras"):
        ld.undistort_images(images, tmp_path / "cameras.txt", tmp_path / "out")
    r = ld.undistort_images(images, f"{tmp_path / 'cameras.txt'}#2", tmp_path / "out")
    got, _ = ld.read_image(r.written[0])
    cam2 = ld.read_all(tmp_path / "cameras.txt")["2"]
    assert np.array_equal(got, ld.undistort_image(ld.read_image(images[0])[0], cam2))


def test_progress_bar_on_stderr(tmp_path, capsys):
    images = make_images(tmp_path / "in", 2)
    ld.undistort_images(images, CAM, tmp_path / "out", progress=True)
    err = capsys.readouterr().err
    assert "2/2" in err and "img/s" in err
    ld.undistort_images(images, CAM, tmp_path / "out2")
    assert capsys.readouterr().err == ""  # the API is quiet unless asked


# --- the command line ------------------------------------------------------------------


def test_cli_undistort_and_distort_images(tmp_path, capsys):
    images = make_images(tmp_path / "in", 3)
    ld.write(CAM, tmp_path / "cam.yml")
    args = ["undistort-images", str(tmp_path / "cam.yml"), str(tmp_path / "in")]
    assert main([*args, "-o", str(tmp_path / "out"), "--jobs", "2"]) == 0
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and "written 3, skipped 0, failed 0 of 3" in err[0]
    assert "images/s" in err[0] and "camera.yml" in err[0]
    r = ld.undistort_images(images, CAM, tmp_path / "api")
    assert contents(tmp_path / "out") == contents(tmp_path / "api")
    assert main([*args, "-o", str(tmp_path / "out"), "--quiet"]) == 0  # all skipped
    assert capsys.readouterr().err == ""
    d = ["distort-images", str(tmp_path / "cam.yml"), *map(str, images), "-o"]
    assert main([*d, str(tmp_path / "dist"), "--interpolation", "nearest"]) == 0
    got, _ = ld.read_image(tmp_path / "dist" / "img00.png")
    src, _ = ld.read_image(images[0])
    assert np.array_equal(got, ld.distort_image(src, CAM, interpolation="nearest"))
    assert r.ok


def test_cli_failures_are_one_line_each_and_exit_3(tmp_path, capsys):
    images = make_images(tmp_path / "in", 2, ".jpg")
    bad = tmp_path / "in" / "broken.jpg"
    bad.write_bytes(images[0].read_bytes()[:200])
    ld.write(CAM, tmp_path / "cam.yml")
    rc = main(
        [
            "undistort-images",
            str(tmp_path / "cam.yml"),
            str(tmp_path / "in"),
            "-o",
            str(tmp_path / "out"),
        ]
    )
    assert rc == EXIT_FAILED_IMAGES
    err = capsys.readouterr().err.strip().splitlines()
    failed = [line for line in err if ": failed: " in line]
    assert len(failed) == 1 and str(bad) in failed[0] and "Traceback" not in "".join(err)
    assert "written 2, skipped 0, failed 1 of 3" in err[-1]
    assert sorted(os.listdir(tmp_path / "out")) == ["camera.yml", "img00.jpg", "img01.jpg"]


def test_cli_says_overwrite_as_a_flag(tmp_path, capsys):
    # The library says "use overwrite=True"; the command line names its flag.
    images = make_images(tmp_path / "in", 1)
    ld.undistort_images(images, CAM, tmp_path / "out")
    ld.write(CAM, tmp_path / "cam.yml")
    args = ["undistort-images", str(tmp_path / "cam.yml"), str(images[0]), "-o"]
    assert main([*args, str(tmp_path / "out"), "--fit", "full"]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and "use --overwrite" in err[0] and "overwrite=True" not in err[0]
    with pytest.raises(ValueError, match=r"use overwrite=True"):
        ld.undistort_images(images, CAM, tmp_path / "out", new_camera="full")


@pytest.mark.parametrize(
    ("extra", "match"),
    [
        (["--jobs", "0"], "--jobs"),
        (["--fit", "wide"], "--fit"),
        (["--camera-format", "nope"], "unknown format"),
        (["--threads", "5000"], "threads"),
    ],
)
def test_cli_usage_errors_exit_2(extra, match, tmp_path, capsys):
    make_images(tmp_path / "in", 1)
    ld.write(CAM, tmp_path / "cam.yml")
    args = ["undistort-images", str(tmp_path / "cam.yml"), str(tmp_path / "in"), "-o"]
    try:
        rc = main([*args, str(tmp_path / "out"), *extra])
    except SystemExit as e:  # argparse's own refusals end here, with the same one line
        rc = e.code
    err = capsys.readouterr().err.strip().splitlines()
    assert rc == 2 and len(err) == 1 and match in err[0]


def test_cli_errors_exit_2_in_one_line(tmp_path, capsys):
    make_images(tmp_path / "in", 1)
    cases = [
        ([str(tmp_path / "missing.yml"), str(tmp_path / "in")], "missing.yml"),
        ([str(DATA / "left01_corners.csv"), str(tmp_path / "in")], "left01_corners.csv"),
        ([str(tmp_path / "in" / "img00.png"), str(tmp_path / "in")], "img00.png"),
    ]
    for args, match in cases:
        rc = main(["undistort-images", *args, "-o", str(tmp_path / "out")])
        err = capsys.readouterr().err.strip().splitlines()
        assert rc == 2 and len(err) == 1 and match in err[0], err
        assert err[0].startswith("lensdist undistort-images: error: ")


def test_progress_bar_shows_on_a_terminal_that_reports_no_size():
    # A pseudo-terminal with no size (what `script` or `docker exec -t` give) says 0
    # columns; the bar must still show its count, rate and ETA there.
    import fcntl
    import pty
    import struct
    import termios

    master, slave = pty.openpty()
    fcntl.ioctl(slave, termios.TIOCSWINSZ, struct.pack("HHHH", 0, 0, 0, 0))
    assert os.get_terminal_size(slave).columns == 0
    with os.fdopen(slave, "w") as tty:
        bar = batch._progress(3, True, "undistort", file=tty)
        bar.update(1)
        bar.close()
    # A pseudo-terminal hands its output over in pieces: read until it has no more.
    chunks = []
    while True:
        try:
            chunk = os.read(master, 65536)
        except OSError:  # EIO: the other end is closed and drained (Linux)
            break
        if not chunk:
            break
        chunks.append(chunk)
    shown = b"".join(chunks).decode()
    os.close(master)
    assert "1/3" in shown and "img/s" in shown
    assert max(len(line) for line in shown.replace("\r", "\n").splitlines()) <= (
        batch.FALLBACK_COLUMNS
    )


# --- a binary COLMAP model (the mapper's default: sparse/0/*.bin) -----------------------

#: (image id, camera id, name): camera 0 is legal and kept.
BIN_IMAGES = ((1, 0, "left/0001.png"), (2, 7, "right/0001.png"), (5, 0, "left/0002.png"))


def binary_model(tmp_path: Path) -> tuple[Path, Path]:
    """sparse/0 as COLMAP's mapper writes it (cameras, images, points3D, rigs, frames as
    .bin, by pycolmap), cameras 0 and 7, and its images under images/left, images/right."""
    rec = pycolmap.Reconstruction()
    for cid, model, params in (
        (0, "OPENCV", [50.0, 52.0, 32.0, 24.0, -0.1, 0.02, 0.001, -0.001]),
        (7, "SIMPLE_RADIAL", [55.0, 31.0, 23.5, 0.05]),
    ):
        rec.add_camera_with_trivial_rig(
            pycolmap.Camera(model=model, width=W, height=H, params=params, camera_id=cid)
        )
    for iid, cid, name in BIN_IMAGES:
        xy = ((10.0 + iid, 20.5), (40.25, 30.0 + iid), (2.0, 3.0))
        pts = pycolmap.Point2DList([pycolmap.Point2D(np.array(p)) for p in xy])
        image = pycolmap.Image(name=name, camera_id=cid, image_id=iid, points2D=pts)
        q = np.array([0.1 * iid, 0.2, -0.3, 1.0])
        pose = pycolmap.Rigid3d(pycolmap.Rotation3d(q / np.linalg.norm(q)), np.array([iid, 2, 3.5]))
        rec.add_image_with_trivial_frame(image, pose)
    pid = rec.add_point3D(np.array([0.0, 0.0, 5.0]), pycolmap.Track())
    rec.add_observation(pid, pycolmap.TrackElement(1, 0))
    d = tmp_path / "sparse" / "0"
    d.mkdir(parents=True)
    rec.write_binary(str(d))
    images = tmp_path / "images"
    for i, (_, _, name) in enumerate(BIN_IMAGES):
        (images / name).parent.mkdir(parents=True, exist_ok=True)
        ld.write_image(images / name, picture(i))
    return d, images


def _check_output_model(d: Path, out: Path) -> pycolmap.Reconstruction:
    """pycolmap reads the output: every image on its camera, names and poses as they
    were, the cameras pinhole; returns it."""
    before, after = pycolmap.Reconstruction(str(d)), pycolmap.Reconstruction(str(out))
    assert sorted(after.images) == sorted(before.images)
    for iid, im in after.images.items():
        was = before.images[iid]
        assert (im.camera_id, im.name) == (was.camera_id, was.name)
        assert (out / im.name).is_file()
        a, b = im.cam_from_world(), was.cam_from_world()
        assert np.array_equal(a.rotation.quat, b.rotation.quat)
        assert np.array_equal(a.translation, b.translation)
        assert [p.point3D_id for p in im.points2D] == [p.point3D_id for p in was.points2D]
    assert sorted(after.cameras) == [0, 7]
    assert {c.model.name for c in after.cameras.values()} <= {"PINHOLE", "SIMPLE_PINHOLE"}
    assert after.num_points3D() == before.num_points3D() == 1
    return after


def test_colmap_binary_model_undistorts_as_a_text_one(tmp_path, capsys):
    d, images = binary_model(tmp_path)
    assert sorted(p.name for p in d.iterdir()) == [
        "cameras.bin",
        "frames.bin",
        "images.bin",
        "points3D.bin",
        "rigs.bin",
    ]
    # The same model as text, the form lensdist read before: the reference.
    text = tmp_path / "sparse" / "text"
    text.mkdir()
    pycolmap.Reconstruction(str(d)).write_text(str(text))
    ref = ld.undistort_images(images, text, tmp_path / "ref")
    assert ref.ok and len(ref.written) == 3

    out = tmp_path / "out"
    rc = main(["undistort-images", str(d), str(images), "-o", str(out)])
    err = capsys.readouterr().err
    assert rc == 0, err
    assert "written 3, skipped 0, failed 0 of 3" in err
    # The output model mirrors the input's form: binary in, binary out, nothing as text.
    assert sorted(p.name for p in out.iterdir() if p.is_file()) == [
        "cameras.bin",
        "frames.bin",
        "images.bin",
        "points3D.bin",
        "rigs.bin",
    ]
    for name in ("points3D.bin", "rigs.bin", "frames.bin"):
        assert (out / name).read_bytes() == (d / name).read_bytes()
    # A rerun finds the same model beside its images and resumes.
    assert main(["undistort-images", str(d), str(images), "-o", str(out)]) == 0
    assert "written 0, skipped 3, failed 0 of 3" in capsys.readouterr().err
    after = _check_output_model(d, out)
    # Images, cameras and 2-D points exactly as from the text model.
    cams = ld.read_all(d / "cameras.bin")
    for _, cid, name in BIN_IMAGES:
        got, _ = ld.read_image(out / name)
        assert np.array_equal(got, ld.read_image(tmp_path / "ref" / name)[0])
        assert np.array_equal(
            got, ld.undistort_image(ld.read_image(images / name)[0], cams[str(cid)])
        )
    assert ld.read_all(out / "cameras.bin") == ld.read_all(tmp_path / "ref" / "cameras.txt")
    from_text = pycolmap.Reconstruction(str(tmp_path / "ref"))
    for iid, im in after.images.items():
        want = np.array([p.xy for p in from_text.images[iid].points2D])
        got_xy = np.array([p.xy for p in im.points2D])
        # pycolmap's images.txt holds the input points to 17 significant digits.
        assert np.allclose(got_xy, want, rtol=0, atol=1e-9)
        was = cams[str(im.camera_id)]
        xy = np.array([p.xy for p in pycolmap.Reconstruction(str(d)).images[iid].points2D])
        ideal = np.asarray(was.undistort_pixels(xy - 0.5, was.pinhole())) + 0.5
        assert np.array_equal(got_xy, ideal)

    # The Python API, and its cameras.bin given in place of the folder, write the same.
    for spec in (d, d / "cameras.bin"):
        again = tmp_path / f"api-{spec.name}"
        r = ld.undistort_images(images, spec, again)
        assert r.ok and len(r.written) == 3
        for name in ("cameras.bin", "images.bin"):
            assert (again / name).read_bytes() == (out / name).read_bytes()
    # Distorting keeps images.bin as it was (the frames its points were measured in).
    r = ld.distort_images(images, d, tmp_path / "dist")
    assert r.ok
    assert (tmp_path / "dist" / "images.bin").read_bytes() == (d / "images.bin").read_bytes()


def test_colmap_truncated_images_bin_is_one_line_naming_it(tmp_path, capsys):
    d, images = binary_model(tmp_path)
    data = (d / "images.bin").read_bytes()
    (d / "images.bin").write_bytes(data[:-5])
    rc = main(["undistort-images", str(d), str(images), "-o", str(tmp_path / "out")])
    err = capsys.readouterr().err.strip()
    assert rc != 0
    line = [ln for ln in err.splitlines() if "images.bin" in ln]
    assert len(line) == 1 and "truncated at byte" in line[0] and "image 3 (id" in line[0]
    assert not (tmp_path / "out").exists() or not any((tmp_path / "out").iterdir())
