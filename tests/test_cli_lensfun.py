"""Lensfun from the command line, as a photographer uses it: ``undistort-images --lensfun``
takes each photo's lens from its EXIF; ``info DB#LENS`` and ``convert --image-size`` see a
lens at a focal length and image size.

The oracle is Lensfun itself: lensfunpy (in the test extra) bundles Lensfun 0.3.4 and its
database (``lensfunpy/db_files``), which these tests use as the database — its camera and
lens search (``find_cameras``, ``find_lenses``) for the choice, its ``Modifier`` for the
correction. The photos are small generated images with real EXIF written by Pillow.
"""

from __future__ import annotations

import json
from pathlib import Path

import lensfunpy
import numpy as np
import pytest
from _fixtures import DATA_FORMATS
from hypothesis import given
from hypothesis import strategies as st
from PIL import Image, TiffImagePlugin

import lensdist as ld
from lensdist.cli import main
from lensdist.image.lensfun_photos import LensfunPhotos, PhotoLens, lensfun_photo_camera

DB = str(Path(lensfunpy.__file__).parent / "db_files")
DATA = DATA_FORMATS / "lensfun"
EF24105 = "Canon EF 24-105mm f/4L IS USM"  # calibrated at crop factors 1.0 and 1.611
#: Lensfun stores crop factors as C floats: 1.611 reads back as 1.6109999418…
FLOAT32_REL = 1e-6
#: Lensfun's float32 arithmetic in `ApplyGeometryDistortion` is ~3e-3 px on a 6000 px
#: frame (the issue's bound for semantics "0.3" against lensfunpy).
LENSFUN_PX = 0.01
SIZE = (60, 40)  # photos small enough to write and undistort in milliseconds


def _photo(path: Path, size: tuple[int, int] = SIZE, **tags: object) -> Path:
    """A photo with the EXIF a camera writes: Make, Model (first IFD); FocalLength,
    FocalLengthIn35mmFilm, LensMake, LensModel (Exif IFD)."""
    w, h = size
    rng = np.random.default_rng(len(path.name))
    im = Image.fromarray(rng.integers(0, 256, (h, w, 3), dtype=np.uint8))
    ex = Image.Exif()
    for tag, key in ((271, "make"), (272, "model")):
        if key in tags:
            ex[tag] = tags[key]
    sub = ex.get_ifd(0x8769)
    if "focal" in tags:
        sub[37386] = TiffImagePlugin.IFDRational(tags["focal"])
    if "focal35" in tags:
        sub[41989] = tags["focal35"]
    if "lens" in tags:
        sub[42036] = tags["lens"]
    if "lens_make" in tags:
        sub[42035] = tags["lens_make"]
    if path.suffix == ".tif":
        # TIFF keeps EXIF as tags of its own IFDs: written by lensdist from the block.
        arr = np.array(im)
        ld.write_image(path, arr, ld.ImageMeta("tiff", exif=ex.tobytes()))
    else:
        im.save(path, exif=ex.tobytes())
    return path


@pytest.fixture(scope="module")
def lfdb() -> lensfunpy.Database:
    return lensfunpy.Database(load_common=False)  # the bundled files only: DB itself


def _lensfun_choice(lfdb: lensfunpy.Database, make: str, model: str, lens: str) -> tuple:
    cam = lfdb.find_cameras(make, model)[0]
    return cam, lfdb.find_lenses(cam, None, lens)[0]


@pytest.fixture(scope="module")
def batch(tmp_path_factory: pytest.TempPathFactory) -> tuple[Path, int, str]:
    """One batch over photos that cover the cases; the tests below read its outcome."""
    tmp = tmp_path_factory.mktemp("lensfun")
    src = tmp / "photos"
    src.mkdir()
    ef = dict(lens=EF24105, focal=50.0)
    _photo(src / "aps_c.png", make="Canon", model="Canon EOS 7D", focal35=80, **ef)
    _photo(src / "full.jpg", make="Canon", model="Canon EOS 5D Mark II", focal35=50, **ef)
    _photo(src / "unknown_body.tif", make="Foo", model="Bar 1", focal35=80, **ef)
    _photo(src / "no_lens.png", make="Canon", model="Canon EOS 5D Mark II", focal=50.0)
    _photo(src / "no_crop.png", make="Foo", model="Bar 1", **ef)
    _photo(src / "bad_lens.png", make="Canon", model="Canon EOS 7D", lens="No Such 1mm", focal=1.0)
    no_cal = dict(lens="Sigma 80-400mm f/4.5-5.6 EX DG OS", focal=80.0)  # TCA, vignetting
    _photo(src / "no_cal.png", make="Canon", model="Canon EOS 5D Mark II", **no_cal)
    import contextlib
    import io

    err = io.StringIO()
    with contextlib.redirect_stderr(err):
        rc = main(["undistort-images", "--lensfun", DB, str(src), "-o", str(tmp / "out")])
    return tmp, rc, err.getvalue()


def test_each_photo_gets_the_lens_lensfun_finds_for_its_exif(batch, lfdb) -> None:
    tmp, rc, err = batch
    lines = err.splitlines()
    assert rc == 3, err  # some failed, the batch went on
    assert sorted(p.name for p in (tmp / "out").glob("*.*") if p.suffix != ".yml") == [
        "aps_c.png",
        "full.jpg",
        "unknown_body.tif",
    ]
    # Canon EOS 7D: crop 1.62 from its Lensfun camera entry; Lensfun offers it the APS-C
    # calibration (1.611) of the lens, the 5D Mark II (crop 1) the full-frame one.
    for name, model, crop in (("aps_c", "Canon EOS 7D", 1.62), ("full", "Canon EOS 5D Mark II", 1)):
        cam, lens = _lensfun_choice(lfdb, "Canon", model, EF24105)
        (note,) = [ln for ln in lines if f"{name}." in ln and "note:" in ln]
        assert (
            f"'{lens.model}'" in note
            and f"calibrated at crop factor {lens.crop_factor:.4g}" in note
        )
        assert f"crop factor {cam.crop_factor:.4g} (Lensfun camera Canon / {model})" in note
        assert cam.crop_factor == pytest.approx(crop, rel=FLOAT32_REL)
    (note,) = [ln for ln in lines if "unknown_body" in ln]
    assert "crop factor 1.6 (EXIF FocalLengthIn35mmFilm 80 / FocalLength 50)" in note
    failed = {ln.split("failed: ")[1].split(":")[0]: ln for ln in lines if "failed:" in ln}
    assert set(failed) == {
        str(tmp / "photos" / n)
        for n in ("no_lens.png", "no_crop.png", "bad_lens.png", "no_cal.png")
    }
    assert failed[str(tmp / "photos" / "no_cal.png")].endswith(
        "Lensfun's lens for 'Sigma 80-400mm f/4.5-5.6 EX DG OS' is 'Sigma 80-400mm f/4.5-5.6 "
        "EX DG OS', which has no distortion calibration"
    )
    # A body that takes interchangeable lenses names none without LensModel.
    no_lens = failed[str(tmp / "photos" / "no_lens.png")]
    assert "no LensModel in its EXIF (" in no_lens and no_lens.endswith("): give --lens")
    assert "give --crop" in failed[str(tmp / "photos" / "no_crop.png")]
    assert "no lens named like 'No Such 1mm'" in failed[str(tmp / "photos" / "bad_lens.png")]
    assert "crop_factor=" not in err and "lens=" not in err  # CLI flags, not Python keywords


def test_written_image_is_the_lensfun_camera_of_the_photo(batch) -> None:
    tmp, _, _ = batch
    cam = ld.lensfun_camera(DB, EF24105, 50.0, SIZE, 1.62, maker="Canon", semantics="0.3")
    img, _ = ld.read_image(tmp / "photos" / "aps_c.png")
    out, _ = ld.read_image(tmp / "out" / "aps_c.png")
    assert np.array_equal(out, ld.undistort_image(img, cam))
    # …and the other calibration for the full-frame body, on its own output camera file.
    cams = [ld.read(p) for p in sorted((tmp / "out").glob("*.yml"))]
    assert len(cams) == 3 and len({c.name for c in cams}) == 3
    full = ld.lensfun_camera(DB, EF24105, 50.0, SIZE, 1.0, semantics="0.3")
    assert sorted(c.fx for c in cams) == pytest.approx(sorted([full.fx, cam.fx, 50 / 0.6 * 1.6]))


def test_photo_camera_matches_lensfun_modifier(lfdb) -> None:
    """The whole chain — crop factor from the camera entry, the lens Lensfun picks for it,
    the focal interpolated, the photo's own size — against lensfunpy's Modifier."""
    w, h = 6000, 4000
    photo = PhotoLens("IMG_0001.CR2.jpg", (w, h), "Canon", "Canon EOS 7D", None, EF24105, 58.0)
    choice = lensfun_photo_camera(DB, photo)
    cam, lens = _lensfun_choice(lfdb, "Canon", "Canon EOS 7D", EF24105)
    assert (choice.lens_model, choice.crop_factor) == (lens.model, pytest.approx(cam.crop_factor))
    mod = lensfunpy.Modifier(lens, cam.crop_factor, w, h)
    mod.initialize(58.0, 4.0, 10.0, scale=1.0, flags=lensfunpy.ModifyFlags.DISTORTION)
    # One pixel per call, as the issue asks: along a row Lensfun adds the pixel step to a
    # float32 coordinate, which drifts by ~0.15 px across a 6000 px row.
    ys, xs = np.mgrid[0:h:500, 0:w:500]
    ideal = np.column_stack([xs.ravel(), ys.ravel()]).astype(np.float64)
    ideal = np.vstack([ideal, [[w - 1, h - 1], [w - 1, 0], [0, h - 1]]])  # the corners
    want = np.array([mod.apply_geometry_distortion(x, y, 1, 1)[0, 0] for x, y in ideal], np.float64)
    got = choice.camera.distort_pixels(ideal)
    assert np.abs(got - ideal).max() > 10  # the lens moves the corners by 20 px here
    assert np.abs(got - want).max() <= LENSFUN_PX


def test_overrides_take_the_place_of_the_exif(tmp_path: Path, capsys) -> None:
    src = _photo(tmp_path / "p.png", make="Foo", model="Bar", focal=35.0)
    rc = main(
        ["undistort-images", "--lensfun", DB, str(src), "-o", str(tmp_path / "o"),
         "--lens", EF24105, "--focal", "70", "--crop", "1.62", "--lensfun-semantics", "master"]
    )  # fmt: skip
    err = capsys.readouterr().err
    assert rc == 0, err
    assert "at 70 mm (--focal), crop factor 1.62 (--crop)" in err and "semantics master" in err
    cam = ld.lensfun_camera(DB, EF24105, 70.0, SIZE, 1.62, semantics="master")
    img, _ = ld.read_image(src)
    assert np.array_equal(ld.read_image(tmp_path / "o" / "p.png")[0], ld.undistort_image(img, cam))


def test_lensfun_flags_need_the_database(tmp_path: Path, capsys) -> None:
    src = _photo(tmp_path / "p.png", make="Canon", model="Canon EOS 7D", lens=EF24105, focal=50.0)
    assert main(["undistort-images", str(src), "-o", str(tmp_path / "o"), "--lens", "X"]) == 2
    assert "--lens: only with --lensfun DB" in capsys.readouterr().err
    assert main(["distort-images", "--lensfun", DB, str(src), "-o", str(tmp_path / "o")]) == 2
    assert "--lensfun is for undistort-images" in capsys.readouterr().err
    missing = str(tmp_path / "nothing")
    assert (
        main(["undistort-images", "--lensfun", missing, str(src), "-o", str(tmp_path / "o")]) == 2
    )
    (line,) = capsys.readouterr().err.splitlines()
    assert missing in line and "no such file or folder" in line
    assert not (tmp_path / "o").exists()  # stopped before any work


def test_info_names_a_lens_at_a_focal_and_size(capsys) -> None:
    spec = f"{DB}#{EF24105}"
    args = ["info", spec, "--focal", "58", "--image-size", "600", "400", "--crop", "1.62"]
    assert main([*args, "--json"]) == 0
    (d,) = json.loads(capsys.readouterr().out)["cameras"]
    want = ld.lensfun_camera(DB, EF24105, 58.0, (600, 400), 1.62, semantics="0.3")
    assert d["name"] == f"{EF24105} @ 58 mm"  # the lens's own name, the maker once
    assert d["size"] == [600, 400] and d["fx"] == want.fx and d["cx"] == want.cx
    assert d["model"]["params"] == dict(
        zip(want.model.param_names, want.model.params.tolist(), strict=True)
    )
    # Without --crop the name is two calibrations: the error says which flag decides.
    assert main(["info", spec, "--focal", "58"]) == 2
    err = capsys.readouterr().err
    assert "give --crop" in err and "crop_factor=" not in err
    assert main(["info", spec, "--crop", "1.62"]) == 2
    assert "give the focal length (--focal" in capsys.readouterr().err


def test_convert_image_size_takes_effect_for_lensfun(tmp_path: Path, capsys) -> None:
    src = DATA / "slr-pentax.v1.excerpt.xml"
    name = "Pentax-F 28-80mm f/3.5-4.5 @ 50 mm"
    out = tmp_path / "c.yml"
    args = ["convert", f"{src}#{name}", "--to", "opencv-yaml", "-o", str(out), "--force"]
    assert main([*args, "--image-size", "1500", "1000"]) == 0, capsys.readouterr().err
    got = ld.read(out)
    want = ld.lensfun_camera(
        src, "Pentax-F 28-80mm f/3.5-4.5", 50.0, (1500, 1000), 1.526, semantics="0.3"
    )
    assert got.size == (1500, 1000)
    assert (got.fx, got.cx, got.cy) == pytest.approx((want.fx, want.cx, want.cy), rel=1e-12)


def test_per_image_source_reads_the_database_once_per_question(tmp_path: Path) -> None:
    photos = LensfunPhotos(DB)
    paths = [
        _photo(tmp_path / f"{i}.png", make="Canon", model="Canon EOS 7D", lens=EF24105, focal=50.0)
        for i in range(3)
    ]
    cams = [photos.image_camera(str(p)) for p in paths]
    assert cams[0] is cams[1] is cams[2]  # one camera, one output camera file
    assert len(photos.notes) == 3


#: Lens names as cameras write them into EXIF LensModel, on their bodies (Make, Model):
#: rarely Lensfun's own names — the search has to find them as Lensfun does.
EXIF_NAMES = (
    ("Canon", "Canon EOS 7D", "EF24-105mm f/4L IS USM"),
    ("Canon", "Canon EOS 5D Mark II", "EF24-105mm f/4L IS USM"),
    ("Canon", "Canon EOS 7D", "EF-S18-135mm f/3.5-5.6 IS"),
    ("NIKON CORPORATION", "NIKON D700", "AF-S Nikkor 24-70mm f/2.8G ED"),
    ("NIKON CORPORATION", "NIKON D90", "18.0-105.0 mm f/3.5-5.6"),  # none: Lensfun finds none
    ("SONY", "ILCE-7M3", "FE 24-70mm F2.8 GM"),
    ("Canon", "Canon PowerShot G12", ""),  # a compact: no LensModel, one lens on its mount
)


def _ranked(hits: list, n: int = 3) -> list[tuple[str, float, int]]:
    return [(x.model, round(float(x.crop_factor), 4), int(x.score)) for x in hits[:n]]


@pytest.fixture(scope="module")
def search_db():
    from lensdist.formats import lensfun_search

    return lensfun_search.load(DB)


def test_search_ranks_exif_names_as_lensfun_does(lfdb, search_db) -> None:
    from lensdist.formats.lensfun_search import find_lenses

    for make, model, name in EXIF_NAMES:
        cam = lfdb.find_cameras(make, model)[0]
        want = _ranked(lfdb.find_lenses(cam, None, name or None))
        got = [
            (x.model, round(x.crop, 4), s)
            for s, x in find_lenses(search_db, name, crop_factor=cam.crop_factor, mount=cam.mount)[
                :3
            ]
        ]
        assert got == want, (model, name)


def test_search_finds_each_lens_by_its_own_name_on_a_body_of_its_mount(lfdb, search_db) -> None:
    """Every 25th lens of the database, searched by its own name from a camera of one of
    its mounts: the same ranking (first three, with scores) as Lensfun's."""
    from lensdist.formats.lensfun_search import find_lenses

    bodies: dict[str, list] = {}
    for c in lfdb.cameras:
        bodies.setdefault(c.mount, []).append(c)
    checked = 0
    for lens in lfdb.lenses[::25]:
        cams = [c for m in lens.mounts for c in bodies.get(m, [])]
        cams = [c for c in cams if c.crop_factor >= lens.crop_factor * 0.96]
        if not cams:
            continue
        cam = cams[0]
        want = _ranked(lfdb.find_lenses(cam, None, lens.model))
        got = [
            (x.model, round(x.crop, 4), s)
            for s, x in find_lenses(
                search_db, lens.model, crop_factor=cam.crop_factor, mount=cam.mount
            )[:3]
        ]
        assert got == want, (cam.model, lens.model)
        checked += 1
    assert checked >= 30  # the sample is not empty by accident


def test_photo_with_the_cameras_own_lens_name_and_a_compact(tmp_path: Path, capsys) -> None:
    src = tmp_path / "in"
    src.mkdir()
    _photo(
        src / "7d.png",
        make="Canon",
        model="Canon EOS 7D",
        lens="EF24-105mm f/4L IS USM",
        focal=50.0,
    )
    _photo(src / "g12.png", make="Canon", model="Canon PowerShot G12", focal=10.89)
    assert main(["undistort-images", "--lensfun", DB, str(src), "-o", str(tmp_path / "o")]) == 0
    err = capsys.readouterr().err
    assert f"7d.png: Lensfun lens '{EF24105}' (Canon, calibrated at crop factor 1.611)" in err
    assert "g12.png: Lensfun lens 'Canon PowerShot G12 & compatibles (Standard)'" in err


NAME_CHARS = "abcDEF 0123456789.-/+*()&"


@given(st.text(NAME_CHARS, max_size=30), st.text(NAME_CHARS, max_size=30))
def test_fuzzy_score_rules(name: str, more: str) -> None:
    """Lensfun's word match: a name scores 100 against itself; adding words to the
    database name keeps it found (every EXIF word is still there) but scores it lower."""
    from lensdist.formats.lensfun_search import fuzzy_score, words

    w = words(name)
    if not w:
        assert fuzzy_score(w, name) == 0  # nothing to match: Lensfun rejects it
        return
    assert fuzzy_score(w, name) == 100
    longer = f"{name} {more}"
    extra = len(words(longer)) - len(w)
    assert 0 < fuzzy_score(w, longer) <= 100
    if extra:
        assert fuzzy_score(w, longer) == 200 * len(w) // (2 * len(w) + extra)


def test_info_image_size_applies_to_every_entry_of_a_database_file(capsys) -> None:
    src = DATA / "slr-pentax.v1.excerpt.xml"
    assert main(["info", str(src), "--json"]) == 0
    nominal = json.loads(capsys.readouterr().out)["cameras"]
    assert main(["info", str(src), "--image-size", "1500", "1000", "--json"]) == 0
    sized = json.loads(capsys.readouterr().out)["cameras"]
    assert [d["name"] for d in sized] == [d["name"] for d in nominal]  # every entry, by name
    assert {tuple(d["size"]) for d in nominal} == {(3000, 2000)}  # what ld.read gives
    assert {tuple(d["size"]) for d in sized} == {(1500, 1000)}
    pentax = next(d for d in sized if d["name"] == "Pentax-F 28-80mm f/3.5-4.5 @ 36 mm")
    want = ld.lensfun_camera(
        src, "Pentax-F 28-80mm f/3.5-4.5", 36.0, (1500, 1000), 1.526, semantics="0.3"
    )
    assert (pentax["fx"], pentax["cx"], pentax["unit_px"]) == (want.fx, want.cx, want.unit_px)


def test_exif_as_cameras_write_it(tmp_path: Path) -> None:
    """Padded ASCII (Canon pads LensModel with NULs and spaces) reads as the name; a
    FocalLength of 0 (EXIF's "unknown") is no focal length, and the photo says so."""
    from lensdist.image.lensfun_photos import read_photo_lens

    p = _photo(
        tmp_path / "p.jpg",
        make="Canon ",
        model="Canon EOS 7D\0\0",
        lens="EF24-105mm f/4L IS USM\0\0\0   ",
        focal=0.0,
        focal35=0,
    )
    info = read_photo_lens(p)
    assert (info.make, info.model, info.lens_model) == (
        "Canon",
        "Canon EOS 7D",
        "EF24-105mm f/4L IS USM",
    )
    assert info.size == SIZE and info.focal_length is None and info.focal_length_35mm is None
    with pytest.raises(ld.ImageFileError, match=r"p\.jpg: no FocalLength in its EXIF: give focal="):
        lensfun_photo_camera(DB, p)
