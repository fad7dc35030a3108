"""``ld.lensfun_camera(..., semantics="0.3")`` and ``ld.lensfun_find_lens`` against Lensfun
itself: lensfunpy (1.18) bundles Lensfun 0.3.4 and its database (``lensfunpy/db_files``),
which is read here from the installed package, every lens of it."""

from __future__ import annotations

import importlib.resources
import struct
from collections import defaultdict
from functools import cache
from pathlib import Path

import lensfunpy
import numpy as np
import pytest

import lensdist as ld

#: The issue's bound. Lensfun computes in float32 (terms, NormScale, coordinates ~3000 px:
#: ~3e-4 px per rounding, a few 1e-3 px after the polynomial); lensdist in float64.
LENSFUN_FLOAT32_TOL_PX = 0.01
#: Lenses of lensfunpy's database with a distortion calibration (lensfunpy 1.18.0): the
#: test must have compared every one of them.
LENSFUNPY_LENSES_WITH_DISTORTION = 1267
#: Lens names (maker, model) with entries at several crop factors in that database (the
#: issue's 82), and the (name, camera crop factor) cases the selection test compares.
LENSFUNPY_NAMES_AT_SEVERAL_CROPS = 82
LENSFUNPY_SELECTIONS_CHECKED = 781
#: A 24 MP 3:2 frame (the issue's 6000 px width: centre 2999.5 in 0.3.4, 2999.25 before)
#: and a 4:3 one for the interpolated focal, with another camera crop factor, so that
#: Lensfun's coordinate_correction (aspect and crop ratios) is exercised too.
FRAME_CALIBRATED = (6000, 4000)
FRAME_INTERPOLATED = (4000, 3000)
#: The camera's crop factor over the lens's for the second case (a smaller sensor).
CROP_RATIO_INTERPOLATED = 1.1
#: 5 × 4 points per frame, corners included.
GRID = (5, 4)


def _f32(x: float) -> float:
    return float(struct.unpack("f", struct.pack("f", x))[0])


@cache
def _db_dir() -> Path:
    return Path(str(importlib.resources.files("lensfunpy") / "db_files"))


@cache
def _oracle() -> lensfunpy.Database:
    return lensfunpy.Database()


def _key(maker: str, model: str, crop: float, mounts) -> tuple:
    # Lensfun keeps a model's trailing space ("LEICA DG NOCTICRON 42.5/F1.2 "); lensdist
    # strips it: names are compared with runs of spaces collapsed, as Lensfun compares.
    return (maker, " ".join(model.split()), _f32(crop), tuple(mounts))


def _grid(w: int, h: int) -> np.ndarray:
    xs = np.linspace(0, w - 1, GRID[0])
    ys = np.linspace(0, h - 1, GRID[1])
    return np.array([(x, y) for y in ys for x in xs])


def _lensfun_source_positions(lens, focal: float, crop: float, size) -> np.ndarray:
    w, h = size
    mod = lensfunpy.Modifier(lens, crop, w, h)
    # scale=1: no automatic scaling; distortion only.
    mod.initialize(focal, 8.0, 1000.0, 1.0, flags=lensfunpy.ModifyFlags.DISTORTION)
    out = []
    for x, y in _grid(w, h):
        res = mod.apply_geometry_distortion(x, y, 1, 1)
        assert res is not None, (lens.model, focal)
        out.append(res[0, 0])
    return np.asarray(out, dtype=np.float64)


def _cases():
    """(lensdist's lens, lensfunpy's lens) for every lensfunpy lens with a distortion
    calibration, matched by maker, model, crop factor and mounts (unique in the
    database)."""
    mine = {
        _key(x.maker, x.model, x.crop_factor, x.mounts): x for x in ld.lensfun_lenses(_db_dir())
    }
    pairs = []
    for lens in _oracle().lenses:
        if not lens.calib_distortion:
            continue
        pairs.append((mine[_key(lens.maker, lens.model, lens.crop_factor, lens.mounts)], lens))
    return pairs


def test_every_lens_of_lensfun_0_3_4_at_a_calibrated_and_an_interpolated_focal():
    worst = (0.0, None)
    n = 0
    for mine, lens in _cases():
        focals = mine.calibrated_focals
        # The second case lies between the first two calibrations (Lensfun's spline), or
        # beyond the only one (its nearest entry).
        f_interp = (focals[0] + focals[1]) / 2 if len(focals) > 1 else focals[0] * 1.25
        for focal, size, crop in (
            (focals[0], FRAME_CALIBRATED, mine.crop_factor),
            (f_interp, FRAME_INTERPOLATED, mine.crop_factor * CROP_RATIO_INTERPOLATED),
        ):
            want = _lensfun_source_positions(lens, focal, crop, size)
            cam = ld.lensfun_camera(_db_dir(), mine, focal, size, crop, semantics="0.3")
            got = np.asarray(cam.distort_pixels(_grid(*size)))
            err = float(np.abs(got - want).max())
            if not err <= worst[0]:
                worst = (err, (mine.maker, mine.model, focal, size, crop))
        n += 1
    assert n == LENSFUNPY_LENSES_WITH_DISTORTION
    assert worst[0] <= LENSFUN_FLOAT32_TOL_PX, worst


def test_lensfun_0_3_2_is_another_version():
    # The Sigma 4.5mm circular fisheye at 4.5 mm, 6000 × 4000: 0.3.2's frame extent (w, h
    # instead of w − 1, h − 1) moves the corner by pixels; 0.3.4 holds to the float32 bound.
    [(mine, lens)] = [
        (m, x) for m, x in _cases() if m.model == "Sigma 4.5mm f/2.8 EX DC HSM circular fisheye"
    ]
    want = _lensfun_source_positions(lens, 4.5, mine.crop_factor, FRAME_CALIBRATED)
    err = {}
    for sem in ("0.3", "0.3.2"):
        cam = ld.lensfun_camera(_db_dir(), mine, 4.5, FRAME_CALIBRATED, mine.crop_factor,
                                semantics=sem)  # fmt: skip
        err[sem] = np.abs(np.asarray(cam.distort_pixels(_grid(*FRAME_CALIBRATED))) - want).max()
    assert err["0.3"] <= LENSFUN_FLOAT32_TOL_PX
    assert err["0.3.2"] > 1.0


def test_the_0_3_2_centre_is_a_quarter_pixel_off():
    # The figure: on a 6000 px frame 0.3.4's centre is 2999.5, 0.3.2's 2999.25.
    mine, _ = _cases()[0]
    f = mine.calibrated_focals[0]
    new = ld.lensfun_camera(_db_dir(), mine, f, (6000, 4000), mine.crop_factor, semantics="0.3")
    old = ld.lensfun_camera(_db_dir(), mine, f, (6000, 4000), mine.crop_factor,
                            semantics="0.3.2")  # fmt: skip
    assert (new.cx, new.cy) == (2999.5, 1999.5)
    assert old.cx == pytest.approx(2999.25, abs=1e-9)


# --- selection --------------------------------------------------------------------------


def _first_named(found, model: str):
    """lensfunpy's best-ranked lens of exactly this name (its fuzzy search also returns
    others: "… IS II USM" for "… IS USM")."""
    same = [x for x in found if " ".join(x.model.split()) == " ".join(model.split())]
    return same[0] if same else None


def _lensfun_0_3_4_drops(mine) -> set[tuple]:
    """The lenses Lensfun 0.3.4 drops while loading (`lfDatabase::AddLens` is
    `_lf_ptr_array_insert_unique` with `_lf_lens_compare`: same name and crop factors
    within 0.01, truncated): the earlier of two such entries in file order."""
    seen: dict[tuple, tuple] = {}
    dropped = set()
    for x in mine:
        k = (x.maker.casefold(), " ".join(x.model.casefold().split()))
        for other in seen.get(k, ()):
            if int((_f32(other.crop_factor) - _f32(x.crop_factor)) * 100) == 0:
                dropped.add(_key(other.maker, other.model, other.crop_factor, other.mounts))
        seen[k] = (*seen.get(k, ()), x)
    return dropped


def test_lensdist_holds_the_lenses_lensfun_holds():
    mine = ld.lensfun_lenses(_db_dir())
    theirs = {_key(x.maker, x.model, x.crop_factor, x.mounts) for x in _oracle().lenses}
    ours = {_key(x.maker, x.model, x.crop_factor, x.mounts) for x in mine}
    assert theirs <= ours
    # lensdist keeps every <lens>, as Lensfun master does; 0.3.4 drops these (one in the
    # 0.3.4 database: "smc Pentax-DA 55-300mm f/4-5.8 ED" at 1.53 under the one at 1.522).
    assert ours - theirs == _lensfun_0_3_4_drops(mine)
    assert len(ours - theirs) == 1


def test_crop_factor_selects_as_lensfun_finds_lenses_for_a_camera():
    # Every lens name of the database with several calibrations at different crop factors,
    # for every camera of the database whose mount each of them fits directly (so that
    # Lensfun's mount score is the same for all): the crop factor Lensfun's FindLenses
    # ranks first is the one lensfun_find_lens selects, or neither offers one.
    mine = ld.lensfun_lenses(_db_dir())
    dropped = _lensfun_0_3_4_drops(mine)
    groups = defaultdict(list)
    for x in mine:
        if _key(x.maker, x.model, x.crop_factor, x.mounts) not in dropped:
            groups[(x.maker, " ".join(x.model.split()))].append(x)
    groups = {k: v for k, v in groups.items() if len({_f32(x.crop_factor) for x in v}) > 1}
    assert len(groups) == LENSFUNPY_NAMES_AT_SEVERAL_CROPS
    cameras = defaultdict(dict)
    for c in _oracle().cameras:
        cameras[c.mount].setdefault(_f32(c.crop_factor), c)
    checked = 0
    for (maker, model), members in groups.items():
        common = set.intersection(*(set(x.mounts) for x in members))
        for mount in sorted(common):
            for crop, cam in sorted(cameras.get(mount, {}).items()):
                want = _first_named(_oracle().find_lenses(cam, maker, model), model)
                try:
                    got = ld.lensfun_find_lens(_db_dir(), model, maker=maker, crop_factor=crop)
                except ValueError as e:
                    assert want is None, (model, crop, str(e))
                    continue
                assert want is not None, (model, crop, got.crop_factor)
                assert _f32(got.crop_factor) == _f32(want.crop_factor), (model, crop)
                checked += 1
    assert checked == LENSFUNPY_SELECTIONS_CHECKED


def test_two_crop_factors_of_one_name():
    db = _db_dir()
    name = "Canon EF 24-105mm f/4L IS USM"
    assert ld.lensfun_find_lens(db, name, crop_factor=1.0).crop_factor == 1.0
    aps_c = ld.lensfun_find_lens(db, name, crop_factor=1.611)
    assert aps_c.crop_factor == pytest.approx(1.611) and aps_c.model == name
    for maker in (None, "Canon"):
        with pytest.raises(ld.FormatError, match=r"give crop_factor=") as e:
            ld.lensfun_find_lens(db, name, maker=maker)
        assert "give maker=" not in str(e.value)
        assert "crop factor 1," in str(e.value) and "crop factor 1.611," in str(e.value)
    # and lensfun_camera, which always has the camera's crop factor, takes the APS-C one
    cam = ld.lensfun_camera(db, name, 24, (6000, 4000), 1.611, semantics="0.3")
    assert cam.source is not None and cam.source["model"] == name
    with pytest.raises(ValueError, match=r"smaller crop factor 0\.8"):
        ld.lensfun_find_lens(db, name, crop_factor=0.8)


def test_a_lens_answers_to_the_name_lensfun_reports():
    # <model>… VR 168</model><model>… VR</model>: Lensfun's name is the last one.
    db = _db_dir()
    name = "Nikon AF-P DX Nikkor 10-20mm f/4.5-5.6G VR"
    got = ld.lensfun_find_lens(db, name)
    [d7200] = [c for c in _oracle().cameras if c.model == "Nikon D7200"]
    want = _first_named(_oracle().find_lenses(d7200, None, name), name)
    assert want is not None and got.model == want.model == name
    assert got.crop_factor == pytest.approx(want.crop_factor)
    assert "Nikon AF-P DX Nikkor 10-20mm f/4.5-5.6G VR 168" in got.other_names
    assert got.calibrated_focals == (10.0, 12.0, 14.0, 16.0, 20.0)
    assert got.focal_range == (10.0, 20.0) == (want.min_focal, want.max_focal)


def test_find_camera_as_lensfun_finds_it_from_exif():
    db = _db_dir()
    # EXIF Make/Model as the camera writes them (case and spaces differ from the file).
    cam = ld.lensfun_find_camera(db, "NIKON CORPORATION", "NIKON  D7200")
    [want] = _oracle().find_cameras("NIKON CORPORATION", "NIKON D7200")
    assert (cam.maker, cam.model) == (want.maker, want.model)
    assert cam.crop_factor == pytest.approx(want.crop_factor) and cam.mounts == (want.mount,)
    with pytest.raises(ld.FormatError, match="no camera"):
        ld.lensfun_find_camera(db, "Nikon", "D99999")
