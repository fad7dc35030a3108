"""The Lensfun XML database (format "lensfun"), ``ld.lensfun_camera`` and the poly3, poly5,
ptlens models."""

from __future__ import annotations

import math
from dataclasses import replace
from pathlib import Path

import cv2
import lensfunpy
import numpy as np
import pytest
from _fixtures import DATA_FORMATS
from hypothesis import given, settings
from hypothesis import strategies as st

import lensdist as ld
from lensdist.formats import lensfun as lf
from lensdist.formats._io import dumps

DATA = DATA_FORMATS / "lensfun"
PENTAX_V1 = DATA / "slr-pentax.v1.excerpt.xml"
PENTAX_V2 = DATA / "slr-pentax.v2.excerpt.xml"
CANON_V1 = DATA / "compact-canon.v1.excerpt.xml"
CANON_V2 = DATA / "compact-canon.v2.excerpt.xml"
SAMPLES = [PENTAX_V1, PENTAX_V2, CANON_V1, CANON_V2]

#: The issue's bound for Lensfun master's printed regression values: they are float32
#: results printed to 8 digits (~1e-4 px at 1000 px); lensdist reproduces them to 1e-4 px.
MASTER_REGRESSION_TOL_PX = 0.002
#: Lensfun (lensfunpy) computes in float32: coordinates ~4000 px hold ~3e-4 px, a few
#: 1e-3 px after its polynomial; the issue's bound against Lensfun itself.
LENSFUN_F32_TOL_PX = 0.01
#: float64 evaluations of one formula written two ways (Horner vs powers), or a map and
#: its Newton inverse: a few ulps of coordinates ~1000 px.
SAME_FORMULA_TOL_PX = 1e-9
#: cv2.projectPoints computes in double too; the same polynomial, other rounding order.
OPENCV_TOL_PX = 1e-8

PTS = np.array([[0.0, 0.0], [751.0, 497.0], [810.0, 937.0], [1270.0, 100.0]])

# lensfun/lensfun tests/test_modifier_regression.cpp as it is on master today (@ 1c8b8f07;
# its values changed on 2019-06-21, "Adjusted unit tests to new mathematics"):
# lfModifier(lens, focal, crop, 1500, 1000), ApplyGeometryDistortion of PTS.
REGRESSION = [
    (
        PENTAX_V2,
        "smc Pentax-DA 50-200mm f/4-5.6 DA ED",
        80.89,
        1.534,
        [
            (-14.016061, -9.3409109),
            (751.0, 497.0),
            (810.27203, 938.96729),
            (1275.1655, 96.035286),
        ],
    ),
    (
        CANON_V2,
        "Canon PowerShot G12 & compatibles (Standard)",
        10.89,
        4.6,
        [
            (28.805828, 19.197506),
            (751.0, 497.0),
            (809.50531, 933.42279),
            (1260.1396, 107.56808),
        ],
    ),
    (
        PENTAX_V2,
        "Pentax-F 28-80mm f/3.5-4.5",
        30.89,
        1.534,
        [
            (29.019449, 19.339846),
            (750.99969, 497.00046),
            (808.74231, 927.90521),
            (1255.1388, 111.40639),
        ],
    ),
]


# --- the models ---------------------------------------------------------------------


def test_models_are_registered_with_lensfuns_formulas():
    rng = np.random.default_rng(1)
    p = rng.uniform(-1.5, 1.5, (50, 2))
    r = np.hypot(*p.T)[:, None]
    m3 = ld.model("poly3", [0.007697])
    m5 = ld.model("poly5", [-0.030571633, 0.004658548])
    mt = ld.model("ptlens", [-0.00951146, 0.0384678, -0.0644029])
    k1 = 0.007697
    np.testing.assert_allclose(m3.direct(p), p * (1 - k1 + k1 * r**2), atol=1e-15)
    np.testing.assert_allclose(
        m5.direct(p), p * (1 - 0.030571633 * r**2 + 0.004658548 * r**4), atol=1e-15
    )
    a, b, c = -0.00951146, 0.0384678, -0.0644029
    np.testing.assert_allclose(
        mt.direct(p), p * (a * r**3 + b * r**2 + c * r + 1 - a - b - c), atol=1e-15
    )
    assert mt.param_names == ("a", "b", "c") and m3.param_names == ("k1",)
    assert m3.param_units == ("1",) and mt.param_units == ("1", "1", "1")
    assert m5.param_units == ("L^-2", "L^-4")
    assert m3.direction == "distortion"
    # r = 1 is a fixed point of poly3 and ptlens (Hugin's d normalization).
    np.testing.assert_allclose(mt.direct([[0.6, 0.8]]), [[0.6, 0.8]], atol=1e-15)


def test_poly3_and_ptlens_cannot_be_rescaled_but_poly5_can():
    with pytest.raises(ValueError, match="cannot be rescaled"):
        ld.model("ptlens", [0.01, 0.0, 0.0]).rescaled(2.0)
    m5 = ld.model("poly5", [-0.03, 0.004]).rescaled(2.0)
    np.testing.assert_allclose(m5.params, [-0.03 / 4, 0.004 / 16], rtol=1e-15)


def test_models_invert():
    m = ld.model("ptlens", [-0.00951146, 0.0384678, -0.0644029])
    p = np.array([[0.3, -1.2], [1.5, 1.0]])
    np.testing.assert_allclose(m.inverse(m.direct(p)), p, atol=1e-12)


# --- reading ------------------------------------------------------------------------


def test_pentax_v2_values_as_printed():
    cams = ld.read_all(PENTAX_V2)
    assert len(cams) == 13
    c = cams["Pentax-F 28-80mm f/3.5-4.5 @ 36 mm"]
    assert c.model is not None and c.model.registry_name == "ptlens"
    assert c.model.params.tolist() == [-0.00951146, 0.0384678, -0.0644029]
    assert c.size == (3000, 2000) and c.unit_px == 1000.0
    assert (c.cx, c.cy) == (1499.5, 999.5)
    # crop factor 1.526, aspect 3:2: half the short side is 12 mm / 1.526.
    pitch = math.hypot(36, 24) / 1.526 / math.hypot(1.5, 1) / 2 / 1000
    assert c.pixel_pitch_mm == (pitch, pitch)
    assert c.fx == 36 / pitch == c.fy
    d = cams["smc Pentax-DA 50-200mm f/4-5.6 DA ED @ 50 mm"]
    assert d.model is not None and d.model.registry_name == "poly3"
    assert d.model.params.tolist() == [-0.004038]
    assert c.convention == "lensfun" and c.units == "scaled"


def test_canon_v2_aspect_ratio_4_3_and_poly5():
    cams = ld.read_all(CANON_V2)
    c = cams["Canon PowerShot G12 & compatibles (Standard) @ 6.1 mm"]
    assert c.model is not None and c.model.registry_name == "poly5"
    assert c.model.params.tolist() == [-0.030571633, 0.004658548]
    assert c.size == (round(2000 * 4 / 3), 2000)
    pitch = math.hypot(36, 24) / 4.63 / math.hypot(4 / 3, 1) / 2 / 1000
    assert c.pixel_pitch_mm == (pitch, pitch)


@pytest.mark.parametrize(("v1", "v2"), [(PENTAX_V1, PENTAX_V2), (CANON_V1, CANON_V2)])
def test_versions_1_and_2_give_the_same_cameras(v1, v2):
    assert ld.read_all(v1) == ld.read_all(v2)


@pytest.mark.parametrize("path", SAMPLES, ids=lambda p: p.name)
def test_detected_written_and_read_back(path, tmp_path):
    cams = ld.read_all(path)
    assert ld.read(path, name=next(iter(cams))) == next(iter(cams.values()))
    out = tmp_path / "db.xml"
    ld.write(cams, out, format="lensfun")
    back = ld.read_all(out)
    assert back == cams
    assert dumps(back, "lensfun") == out.read_text()
    assert '<lensdatabase version="2">' in out.read_text()


def test_written_file_keeps_the_files_digits(tmp_path):
    cams = ld.read_all(PENTAX_V2)
    text = dumps(cams, "lensfun")
    assert 'focal="50" k1="-0.004038"' in text
    assert 'a="0.00103457" b="-0.0104385" c="-0.00251646"' in text
    assert "<cropfactor>1.526</cropfactor>" in text


def test_real_focal_v1_element_and_v2_attribute(tmp_path):
    v2 = tmp_path / "v2.xml"
    v2.write_text(
        '<lensdatabase version="2"><lens><maker>M</maker><model>L</model>'
        "<cropfactor>2</cropfactor><calibration>"
        '<distortion model="poly5" focal="10" real-focal="9.5" k1="0.01" k2="0"/>'
        "</calibration></lens></lensdatabase>"
    )
    v1 = tmp_path / "v1.xml"
    v1.write_text(
        '<lensdatabase version="1"><lens><maker>M</maker><model>L</model>'
        "<cropfactor>2</cropfactor><calibration>"
        '<distortion model="poly5" focal="10" k1="0.01" k2="0"/>'
        '<real-focal-length focal="10" real-focal="9.5"/>'
        "</calibration></lens></lensdatabase>"
    )
    a, b = ld.read(v2), ld.read(v1)
    assert a == b
    assert a.focal_mm == pytest.approx(9.5, rel=1e-15)
    assert ld.read_all(tmp_path / "v2.xml") == ld.read_all(tmp_path / "v2.xml")
    out = tmp_path / "o.xml"
    ld.write(a, out, format="lensfun")
    assert 'real-focal="9.5"' in out.read_text() and ld.read(out) == a


def test_center_offset_is_in_half_short_sides(tmp_path):
    f = tmp_path / "c.xml"
    f.write_text(
        '<lensdatabase version="2"><lens><maker>M</maker><model>L</model>'
        '<center x="0.01" y="-0.02"/><cropfactor>1</cropfactor><calibration>'
        '<distortion model="ptlens" focal="20" a="0.01" b="-0.02" c="0.005"/>'
        "</calibration></lens></lensdatabase>"
    )
    c = ld.read(f)
    assert (c.cx, c.cy) == (1499.5 + 0.01 * 1000, 999.5 - 0.02 * 1000)
    cam = ld.lensfun_camera(f, lens="L", focal=20, image_size=(1500, 1000), crop_factor=1.0)
    assert (cam.cx, cam.cy) == (749.5 + 0.01 * 999 / 2, 499.5 - 0.02 * 999 / 2)
    out = tmp_path / "o.xml"
    ld.write(c, out, format="lensfun")
    assert ld.read(out) == c


# --- ld.lensfun_camera: Lensfun's regression values -----------------------------------


@pytest.mark.parametrize(("db", "lens", "focal", "crop", "expected"), REGRESSION)
def test_master_regression_values(db, lens, focal, crop, expected):
    cam = ld.lensfun_camera(db, lens=lens, focal=focal, image_size=(1500, 1000), crop_factor=crop)
    got = np.asarray(cam.distort_pixels(PTS))
    assert np.abs(got - np.array(expected)).max() <= MASTER_REGRESSION_TOL_PX
    # and back: the corrected pixel of each source position.
    np.testing.assert_allclose(cam.undistort_pixels(got), PTS, atol=1e-9)


def test_the_regression_holds_from_version_1_files_too():
    _, lens, focal, crop, expected = REGRESSION[2]
    cam = ld.lensfun_camera(
        PENTAX_V1, lens=lens, focal=focal, image_size=(1500, 1000), crop_factor=crop
    )
    assert np.abs(np.asarray(cam.distort_pixels(PTS)) - expected).max() <= MASTER_REGRESSION_TOL_PX


def _hermite(y1, y2, y3, y4, t):
    # Lensfun's _lf_interpolate, written from its documentation (auxfun.cpp).
    m2 = (y3 - y2) if y1 is None else (y3 - y1) / 2
    m3 = (y3 - y2) if y4 is None else (y4 - y2) / 2
    h00, h10 = 2 * t**3 - 3 * t**2 + 1, t**3 - 2 * t**2 + t
    h01, h11 = -2 * t**3 + 3 * t**2, t**3 - t**2
    return h00 * y2 + h10 * m2 + h01 * y3 + h11 * m3


def test_master_ptlens_by_hand():
    # Pentax-F 28-80mm at 30.89 mm: between the 28 and 36 mm calibrations, the 50 mm one
    # the next neighbour above, none below 28; terms interpolated as term × focal.
    cal = {
        28: (0.00103457, -0.0104385, -0.00251646),
        36: (-0.00951146, 0.0384678, -0.0644029),
        50: (0.000214314, 0.00652746, -0.0189032),
    }
    f = 30.89
    t = (f - 28) / (36 - 28)
    a, b, c = (
        _hermite(None, cal[28][i] * 28, cal[36][i] * 36, cal[50][i] * 50, t) / f for i in range(3)
    )
    d = 1 - a - b - c
    w, h, crop, lcrop = 1500, 1000, 1.534, 1.526
    # master's NormScale: hypot(36, 24) / crop / hypot(Width + 1, Height + 1) / RealFocal
    # with Width = w − 1, against hugin_scale_in_millimeters (mod-coord.cpp).
    unit = crop * math.hypot(w, h) / (2 * lcrop * math.hypot(1.5, 1))
    cx, cy = (w - 1) / 2, (h - 1) / 2
    x, y = (PTS[:, 0] - cx) / unit, (PTS[:, 1] - cy) / unit
    r = np.hypot(x, y)
    s = 1 + (a / d**4) * r**3 + (b / d**3) * r**2 + (c / d**2) * r
    expect = np.stack([cx + x * s * unit, cy + y * s * unit], axis=1)
    cam = ld.lensfun_camera(
        PENTAX_V2, lens="Pentax-F 28-80mm f/3.5-4.5", focal=f, image_size=(w, h), crop_factor=crop
    )
    np.testing.assert_allclose(cam.distort_pixels(PTS), expect, atol=SAME_FORMULA_TOL_PX)
    fam, terms, _, exact = lf.interpolate_distortion(
        lf._find(lf._load(PENTAX_V2), "Pentax-F 28-80mm f/3.5-4.5", None, None, PENTAX_V2)[
            1
        ].entries,
        f,
    )
    assert fam == "ptlens" and exact is None
    np.testing.assert_allclose(terms, (a, b, c), rtol=1e-14)


def test_exact_focal_and_one_sided_interpolation():
    entries = lf._find(lf._load(PENTAX_V2), "Pentax-F 28-80mm f/3.5-4.5", None, None, "db")[
        1
    ].entries
    assert lf.interpolate_distortion(entries, 50.0)[1] == (0.000214314, 0.00652746, -0.0189032)
    assert lf.interpolate_distortion(entries, 20.0)[1] == (0.00103457, -0.0104385, -0.00251646)
    assert lf.interpolate_distortion(entries, 90.0)[1] == (-0.0033906, 0.0165939, -0.0253379)


def _legacy_ptlens(a, b, c, w, h, crop, lcrop, laspect, centre_extent):
    """Lensfun 0.3.x's lfModifier and ModifyCoord_Dist_PTLens, written from its code
    (libs/lensfun/modifier.cpp and mod-coord.cpp at v0.3.2 and v0.3.4): the file's terms as
    they are, NormScale = 2 / size · coordinate_correction and the centre Width / size in
    normalized units, with Width, Height = ``centre_extent(w, h)``; 0.3.2 also scales by
    size − 1 where 0.3.4's size is already min(w − 1, h − 1)."""
    ew, eh, span = centre_extent(w, h)
    size = min(ew, eh)
    cc = lcrop / crop * math.hypot(laspect, 1) / math.hypot(max(ew, eh) / size, 1)
    ns = 2 / span * cc
    cxn, cyn = ew / size * cc, eh / size * cc
    x, y = PTS[:, 0] * ns - cxn, PTS[:, 1] * ns - cyn
    r = np.hypot(x, y)
    f = a * r**3 + b * r**2 + c * r + 1 - a - b - c
    return np.stack([(x * f + cxn) / ns, (y * f + cyn) / ns], axis=1)


def test_semantics_0_3_and_0_3_2_differ_by_d_for_ptlens():
    db, lens, focal, crop, _ = REGRESSION[2]
    w, h = 1500, 1000
    new = ld.lensfun_camera(db, lens=lens, focal=focal, image_size=(w, h), crop_factor=crop)
    got = {}
    for sem, extent in (
        ("0.3", lambda w, h: (w - 1, h - 1, min(w - 1, h - 1))),  # 085aaeca: pixel centres
        ("0.3.2", lambda w, h: (w, h, min(w, h) - 1)),
    ):
        cam = ld.lensfun_camera(
            db, lens=lens, focal=focal, image_size=(w, h), crop_factor=crop, semantics=sem
        )
        assert cam.model is not None and cam.model.registry_name == "ptlens"
        expect = _legacy_ptlens(*cam.model.params, w, h, crop, 1.526, 1.5, extent)
        got[sem] = np.asarray(cam.distort_pixels(PTS))
        np.testing.assert_allclose(got[sem], expect, atol=SAME_FORMULA_TOL_PX)
    dx = np.abs(got["0.3"] - np.asarray(new.distort_pixels(PTS)))[:, 0]
    assert 16.0 < dx[0] < 17.0  # the corner, in x: master divides d out of the terms
    # 0.3.2 against 0.3.4: their extents differ by a pixel in 1000 (0.0086 px here).
    assert 0.005 < np.abs(got["0.3"] - got["0.3.2"]).max() < 0.1


def test_lens_matching():
    cam = ld.lensfun_camera(
        PENTAX_V2, lens="smc pentax-da  50-200mm f/4-5.6 DA ED", focal=80.89,
        image_size=(1500, 1000), crop_factor=1.534,
    )  # fmt: skip
    assert cam.name.startswith("smc Pentax-DA 50-200mm")
    assert ld.lensfun_camera(
        CANON_V2, lens="fixed lens", focal=10, image_size=(400, 300), crop_factor=4.6,
        maker="canon",
    ).model is not None  # fmt: skip
    # The folder holds the v1 and the v2 excerpt: the same lens twice.
    with pytest.raises(ld.FormatError, match=r"2 lenses match.*holds this lens twice"):
        ld.lensfun_camera(DATA, lens="Pentax-F 28-80mm f/3.5-4.5", focal=30, image_size=(10, 10),
                          crop_factor=1.55)  # fmt: skip
    with pytest.raises(ld.FormatError, match="no lens named"):
        ld.lensfun_camera(PENTAX_V2, lens="Nikkor", focal=30, image_size=(10, 10), crop_factor=1.5)
    with pytest.raises(ld.FormatError, match="no lens named"):
        ld.lensfun_camera(
            PENTAX_V2, lens="Pentax-F 28-80mm f/3.5-4.5", maker="Canon", focal=30,
            image_size=(10, 10), crop_factor=1.5,
        )  # fmt: skip
    with pytest.raises(
        ValueError, match=r"calibrated at crop factor 1\.526.*smaller crop factor 1"
    ):
        ld.lensfun_camera(
            PENTAX_V2, lens="Pentax-F 28-80mm f/3.5-4.5", focal=30, image_size=(10, 10),
            crop_factor=1.0,
        )  # fmt: skip
    with pytest.raises(ValueError, match="semantics"):
        ld.lensfun_camera(PENTAX_V2, lens="x", focal=30, image_size=(10, 10), crop_factor=1,
                          semantics="0.4")  # fmt: skip


def test_opencv_projects_the_poly5_camera():
    # poly5 in the unit U is OpenCV's k1 = k1/U², k2 = k2/U⁴ with fx = fy = U: the
    # principal point and pixel origin are the same in both.
    db, lens, focal, crop, _ = REGRESSION[1]
    cam = ld.lensfun_camera(db, lens=lens, focal=focal, image_size=(1500, 1000), crop_factor=crop)
    assert cam.model is not None and cam.model.registry_name == "poly5"
    k1, k2 = cam.model.params
    u = cam.unit_px
    K = np.array([[u, 0, cam.cx], [0, u, cam.cy], [0, 0, 1.0]])
    x = (PTS - [cam.cx, cam.cy]) / u
    obj = np.hstack([x, np.ones((len(x), 1))])
    proj, _ = cv2.projectPoints(obj, np.zeros(3), np.zeros(3), K, np.array([k1, k2, 0, 0, 0]))
    np.testing.assert_allclose(cam.distort_pixels(PTS), proj.reshape(-1, 2), atol=OPENCV_TOL_PX)


def test_convert_to_lensfun():
    # A 0.3-semantics camera is a ptlens camera already: exact.
    old = ld.lensfun_camera(
        PENTAX_V2, lens="Pentax-F 28-80mm f/3.5-4.5", focal=30.89, image_size=(600, 400),
        crop_factor=1.534, semantics="0.3",
    )  # fmt: skip
    conv = ld.convert(old, "lensfun")
    assert conv.exact and conv.camera == old and conv.fidelity.max_px < SAME_FORMULA_TOL_PX
    # Master's d-rescaled one has linear term 1, which ptlens (linear term 1 − a − b − c)
    # holds at another focal length, this one over d = 1 − a − b − c: fitted, and exact to
    # the rounding of the maps.
    new = replace(old, model=ld.model("radial", [1.0, -0.02, 0.01, -0.004]))
    fit = ld.convert(new, "lensfun")
    assert not fit.exact and fit.camera.model is not None
    assert fit.camera.model.registry_name == "ptlens"
    assert fit.fidelity == ld.fidelity(new, fit.camera)
    assert fit.fidelity.max_px < SAME_FORMULA_TOL_PX
    a, b, c = fit.camera.model.params
    assert fit.camera.fx == pytest.approx(new.fx / (1 - a - b - c), rel=1e-9)


# --- writing: properties ---------------------------------------------------------------


@st.composite
def entries(draw):
    family = draw(st.sampled_from(["poly3", "poly5", "ptlens"]))
    n = len(lf.TERMS[family])
    terms = draw(st.lists(st.floats(-0.05, 0.05), min_size=n, max_size=n))
    width = draw(st.integers(2000, 4000))  # aspect = width / 2000: a nominal image
    aspect = width / lf.NOMINAL_SHORT_PX
    crop = draw(st.floats(0.5, 8.0))
    focal = draw(st.floats(4.0, 400.0))
    center = (draw(st.floats(-0.05, 0.05)), draw(st.floats(-0.05, 0.05)))
    return family, terms, aspect, crop, focal, center


@settings(max_examples=60, deadline=None)
@given(entries())
def test_read_write_identity(entry):
    family, terms, aspect, crop, focal, center = entry
    name = f"Maker Lens {family} @ {focal!r} mm"
    cam = lf._entry_camera("Maker", f"Lens {family}", name, crop, aspect, center, focal, family,
                           terms, None)  # fmt: skip
    text = dumps(cam, "lensfun")
    back = lf._read(text, Path("prop.xml"))
    assert back == {name: cam}
    assert dumps(back, "lensfun") == text


def test_cameras_lensfun_cannot_hold_are_refused():
    pin = ld.Camera(size=(100, 80), fx=90, fy=90, cx=50, cy=40, model=ld.Brown(k=[0.1]))
    with pytest.raises(ld.NotRepresentable, match="brown"):
        dumps(pin, "lensfun")
    c = next(iter(ld.read_all(PENTAX_V2).values()))
    assert c.model is not None
    with pytest.raises(ld.NotRepresentable, match="correction"):
        dumps(replace(c, model=ld.model("ptlens", c.model.params, "correction"), source=None),
              "lensfun")  # fmt: skip


# --- malformed files ------------------------------------------------------------------

GOOD = (
    '<lensdatabase version="2">\n<lens>\n<maker>M</maker>\n<model>L</model>\n'
    "<cropfactor>1.5</cropfactor>\n<calibration>\n"
    '<distortion model="poly3" focal="20" k1="0.01"/>\n'
    "</calibration>\n</lens>\n</lensdatabase>\n"
)


@pytest.mark.parametrize(
    ("text", "match"),
    [
        (GOOD[: len(GOOD) // 2], "not well-formed"),
        (GOOD.replace(' focal="20"', ""), "distortion/focal: missing"),
        (GOOD.replace('focal="20"', 'focal="20mm"'), "distortion/focal: not a number"),
        (GOOD.replace('k1="0.01"', 'k1="x"'), "distortion/k1: not a number"),
        (GOOD.replace('k1="0.01"', 'k1="0.01" k9="1"'), "distortion/k9: unknown attribute"),
        (GOOD.replace('k1="0.01"', 'k1="0.01" a="1"'), "distortion/a: not a poly3 term"),
        (GOOD.replace('"poly3"', '"poly7"'), "unknown model 'poly7'"),
        (GOOD.replace("<cropfactor>1.5", "<cropfactor>big"), "lens/cropfactor: not a number"),
        (GOOD.replace("<model>L</model>", ""), "without a <model>"),
        (GOOD.replace("<maker>", "<brand>").replace("</maker>", "</brand>"), "<brand>"),
        (GOOD.replace('version="2"', 'version="3"'), "version '3'"),
        (GOOD.replace("<calibration>", '<calibration focus="1">'), "calibration/focus"),
        (GOOD.replace("lensdatabase", "lensbase"), "lensbase"),
        (GOOD.replace("<cropfactor>1.5", "<aspect-ratio>3:0</aspect-ratio><cropfactor>1.5"),
         "aspect-ratio"),
    ],
)  # fmt: skip
def test_malformed_files_name_the_file_and_field(tmp_path, text, match):
    f = tmp_path / "bad_lensfun.xml"
    f.write_text(text)
    with pytest.raises(ld.FormatError, match=match) as e:
        ld.read_all(f, format="lensfun")
    assert "bad_lensfun.xml" in str(e.value)


def test_line_numbers_in_errors(tmp_path):
    f = tmp_path / "bad.xml"
    f.write_text(GOOD.replace('k1="0.01"', 'k1="oops"'))
    with pytest.raises(ld.FormatError, match=r"bad\.xml:7: distortion/k1"):
        ld.read_all(f, format="lensfun")


def test_entity_expansion_is_refused(tmp_path):
    bomb = (
        '<?xml version="1.0"?>\n<!DOCTYPE lensdatabase [\n<!ENTITY a "aaaaaaaaaa">\n'
        '<!ENTITY b "&a;&a;&a;&a;&a;&a;&a;&a;&a;&a;">\n]>\n'
        '<lensdatabase version="2"><lens><maker>&b;</maker><model>L</model></lens>'
        "</lensdatabase>\n"
    )
    f = tmp_path / "bomb.xml"
    f.write_text(bomb)
    with pytest.raises(ld.FormatError, match=r"bomb\.xml.*refused"):
        ld.read_all(f, format="lensfun")
    with pytest.raises(ld.FormatError, match=r"bomb\.xml"):
        ld.lensfun_camera(f, lens="L", focal=10, image_size=(10, 10), crop_factor=1)


def test_acm_and_none_entries_are_skipped(tmp_path):
    f = tmp_path / "acm.xml"
    f.write_text(
        GOOD.replace(
            "</calibration>",
            '<distortion model="acm" focal="30" k1="0.1" k2="0" k3="0" k4="0" k5="0"/>\n'
            '<distortion model="none" focal="40"/>\n<tca model="linear" focal="20" kr="1" '
            'kb="1"/>\n</calibration>',
        )
    )
    assert list(ld.read_all(f)) == ["M L @ 20 mm"]


# --- lens and camera lookup, names, sizes -----------------------------------------------


def test_find_lens_reports_what_lensfun_reports():
    x = ld.lensfun_find_lens(PENTAX_V1, "pentax-f  28-80MM f/3.5-4.5")
    assert (x.maker, x.model, x.crop_factor, x.aspect) == (
        "Pentax", "Pentax-F 28-80mm f/3.5-4.5", 1.526, 1.5,
    )  # fmt: skip
    assert x.calibrated_focals == (28.0, 36.0, 50.0, 68.0, 80.0)
    assert x.focal_range == (28.0, 80.0) and x.distortion_model == "ptlens"
    assert x.file == str(PENTAX_V1) and x.line == 3
    # The same, from Lensfun 0.3.4 reading the same file (lensfunpy, this file only).
    alone = lensfunpy.Database(paths=[str(PENTAX_V1)], load_common=False, load_bundled=False)
    [theirs] = [lens for lens in alone.lenses if lens.model == x.model]
    assert (theirs.maker, theirs.min_focal, theirs.max_focal) == (x.maker, *x.focal_range)
    assert sorted(c.focal for c in theirs.calib_distortion) == list(x.calibrated_focals)
    c = ld.lensfun_find_camera(CANON_V1, "canon", "Canon  PowerShot G12")
    assert (c.maker, c.model, c.crop_factor, c.mounts) == (
        "Canon", "Canon PowerShot G12", 4.63, ("canonG12",),
    )  # fmt: skip


def test_the_last_untranslated_model_is_the_name(tmp_path):
    # lensfun/lensfun data/db/slr-nikon.xml has <model>… VR 168</model><model>… VR</model>.
    f = tmp_path / "two_models.xml"
    two = GOOD.replace("<model>L</model>", "<model>L 168</model><model>L</model><mount>M</mount>")
    f.write_text(two.replace('version="2"', 'version="1"'))  # Lensfun 0.3.4 reads 1
    theirs = lensfunpy.Database(paths=[str(f)], load_common=False, load_bundled=False)
    assert [lens.model for lens in theirs.lenses] == ["L"]
    assert ld.lensfun_find_lens(f, "L").model == "L"
    assert list(ld.read_all(f)) == ["M L @ 20 mm"]


def test_a_database_without_distortion_says_so(tmp_path):
    # compact-canon's <camera> with its <lens> taken out: cameras only.
    text = CANON_V1.read_text()
    cut = text[: text.index("    <lens>")] + "</lensdatabase>\n"
    f = tmp_path / "cameras_only.xml"
    f.write_text(cut)
    with pytest.raises(ld.FormatError, match=r"cameras_only\.xml.*no lens with a distortion"):
        ld.read_all(f)
    with pytest.raises(ld.FormatError, match="no lens with a distortion calibration"):
        ld.lensfun_camera(f, "fixed lens", 10, (400, 300), 4.63)
    assert ld.lensfun_find_camera(f, "Canon", "Canon PowerShot G12").crop_factor == 4.63
    # A lens without one, in a database with others, is named.
    g = tmp_path / "no_dist.xml"
    g.write_text(GOOD.replace("</lensdatabase>", "<lens><maker>M</maker><model>K</model>"
                              "<cropfactor>1.5</cropfactor></lens></lensdatabase>"))  # fmt: skip
    assert ld.lensfun_find_lens(g, "K").calibrated_focals == ()
    with pytest.raises(ld.FormatError, match=r"'K'.*has no distortion calibration"):
        ld.lensfun_camera(g, "K", 10, (400, 300), 1.5)


def test_read_names_a_lens_by_its_own_model_name():
    cams = ld.read_all(CANON_V2)
    name = "Canon PowerShot G12 & compatibles (Standard) @ 6.1 mm"
    assert name in cams and not any(n.startswith("Canon Canon") for n in cams)
    assert ld.read(f"{CANON_V2}#{name}") == cams[name]
    # A model that does not contain the maker keeps it in front.
    assert lf._lens_name("Samyang", "8mm f/3.5 Fish-Eye CS") == "Samyang 8mm f/3.5 Fish-Eye CS"


@pytest.mark.parametrize("size", [(4000, 3000), (3001, 1999)])
def test_read_with_an_image_size_is_lensfun_0_3_4_at_that_size(size):
    # ld.read(..., image_size=) gives the image of the calibration camera at that size,
    # as Lensfun 0.3.4 (lensfunpy, reading the same file) corrects it.
    name = "Canon PowerShot G12 & compatibles (Standard) @ 8.108 mm"
    cam = ld.read(CANON_V1, name=name, image_size=size)
    assert cam.size == size and cam.name == name
    theirs = lensfunpy.Database(paths=[str(CANON_V1)], load_common=False, load_bundled=False)
    [lens] = theirs.lenses
    mod = lensfunpy.Modifier(lens, lens.crop_factor, *size)
    mod.initialize(8.108, 4.0, 1000.0, 1.0, flags=lensfunpy.ModifyFlags.DISTORTION)
    w, h = size
    pts = np.array([[0.0, 0.0], [w - 1.0, 0.0], [w / 3, h / 2], [w - 1.0, h - 1.0]])
    want = np.array([mod.apply_geometry_distortion(x, y, 1, 1)[0, 0] for x, y in pts])
    assert np.abs(np.asarray(cam.distort_pixels(pts)) - want).max() <= LENSFUN_F32_TOL_PX
    same = ld.lensfun_camera(CANON_V1, name.split(" @ ")[0], 8.108, size, 4.63, semantics="0.3")
    assert (cam.cx, cam.cy, cam.unit_px, cam.model) == (same.cx, same.cy, same.unit_px, same.model)


def test_a_lens_from_find_lens_is_used_as_it_is(tmp_path):
    x = ld.lensfun_find_lens(PENTAX_V2, "Pentax-F 28-80mm f/3.5-4.5")
    by_name = ld.lensfun_camera(PENTAX_V2, x.model, 30.89, (1500, 1000), 1.534)
    assert ld.lensfun_camera(PENTAX_V2, x, 30.89, (1500, 1000), 1.534) == by_name
    with pytest.raises(ld.FormatError, match="is not in it"):
        ld.lensfun_camera(CANON_V2, x, 30.89, (1500, 1000), 1.534)
    with pytest.raises(ValueError, match="smaller crop factor"):
        ld.lensfun_camera(PENTAX_V2, x, 30.89, (1500, 1000), 1.0)


def test_a_camera_read_at_an_image_size_is_written_with_the_files_texts(tmp_path):
    cams = ld.read_all(PENTAX_V2, image_size=(4000, 3000))
    out = tmp_path / "sized.xml"
    ld.write(cams, out, format="lensfun")
    # The same entries as the nominal reading writes: the file's own digits.
    assert out.read_text() == dumps(ld.read_all(PENTAX_V2), "lensfun")
    assert ld.read_all(out, image_size=(4000, 3000)) == cams


# --- converting to Lensfun: the source camera's own mapping ------------------------------

D300 = DATA.parent / "photomodeler" / "glimpse_tests_CalibrationReport.txt"
D300_SIZE = (4288, 2848)
#: The Nikon D300 PhotoModeler calibration (mm, pitches 5.59733 and 5.59702 µm, Brown k1 k2
#: and a decentering term) converted to Lensfun: its ptlens fit, measured 0.343 px minimax
#: (0.397 px least squares). Nearly all of it is the decentering term, which a radial model
#: cannot hold (the same camera without it: 0.069 px; with square pixels too: 0.023 px).
#: Before the source was fitted itself (it was given a full-frame square pitch and fy = fx
#: first, another lens): 31.8 px either way.
D300_LENSFUN_BOUND_PX = 0.36
D300_LENSFUN_LSQ_BOUND_PX = 0.42
#: A written converted camera read back: the file's shortest round-trip numbers give the
#: same floats at the nominal image, so the map agrees to the rounding of the rescaling.
WRITTEN_BACK_TOL_PX = 1e-9


def _d300():
    return ld.read(D300, image_size=D300_SIZE)


def test_d300_converted_to_lensfun_is_the_source_lens():
    src = _d300()
    assert src.units == "mm" and src.pixel_pitch_mm[0] != src.pixel_pitch_mm[1]
    conv = ld.convert(src, "lensfun")
    cam = conv.camera
    assert not conv.exact and cam.model.registry_name == "ptlens"
    assert cam.fx == cam.fy and cam.pixel_pitch_mm[0] == cam.pixel_pitch_mm[1]
    assert (cam.cx, cam.cy) == (src.cx, src.cy)
    # The fidelity measures the fit only: the fitted camera against the source itself.
    assert conv.fidelity == ld.fidelity(src, cam)
    assert conv.fidelity.max_px < D300_LENSFUN_BOUND_PX
    assert conv.lsq is not None and conv.lsq.max_px < D300_LENSFUN_LSQ_BOUND_PX
    assert ld.convert(src, "lensfun", criterion="lsq").fidelity.max_px < D300_LENSFUN_LSQ_BOUND_PX
    # Square pixels at the geometric mean of the pitches; the sensor (crop factor) follows.
    assert cam.pixel_pitch_mm[0] == pytest.approx(math.sqrt(math.prod(src.pixel_pitch_mm)))
    assert lf._check_writable(cam) is None


def test_a_converted_camera_written_and_read_back_maps_alike(tmp_path):
    cam = ld.convert(_d300(), "lensfun").camera
    out = tmp_path / "d300.xml"
    ld.write(cam, out, format="lensfun")
    [back] = ld.read_all(out).values()
    assert back.model == cam.model and dumps(back, "lensfun") == out.read_text()
    # Lensfun stores no image size: read back at the nominal image, the same map in
    # units of half the short side about the principal point.
    k = back.unit_px / cam.unit_px
    assert back.fx / back.unit_px == pytest.approx(cam.fx / cam.unit_px, rel=1e-15)

    def to_back(q):
        return (q - [cam.cx, cam.cy]) * k + [back.cx, back.cy]

    q = cam.frame_grid(2_000).reshape(-1, 2)
    ideal = np.asarray(cam.undistort_pixels(q))
    got = np.asarray(back.undistort_pixels(to_back(q)))
    assert np.abs(got - to_back(ideal)).max() / k < WRITTEN_BACK_TOL_PX


def test_search_database_is_parsed_once_per_state_of_its_files(tmp_path):
    from lensdist.formats import lensfun_search

    db = tmp_path / "db.xml"
    db.write_bytes(PENTAX_V2.read_bytes())
    first = lensfun_search.load(db)
    assert first.lenses
    assert lensfun_search.load(db) is first  # a batch of photos parses it once
    db.write_bytes(PENTAX_V2.read_bytes() + b"\n")  # a changed file is read again
    again = lensfun_search.load(db)
    assert again is not first
    assert again.lenses == first.lenses


#: Two least-squares fits of the same points, made apart: they agree but for the
#: solver's round-off in an ill-conditioned fit, which moves with BLAS's thread count
#: between the suite's tests (measured: 5e-16 relative in the mean, 2e-8 in the p99 of a
#: fresh-clone CI run).
SAME_FIT_REL = 1e-6


def test_convert_fits_least_squares_once_for_minimax_and_its_baseline(monkeypatch):
    # ld.convert represents by minimax, then by least squares to report beside it: both
    # start from one least-squares fit (the second represent reuses it).
    calls = []
    real = lf._fit_into_now

    def counted(*args, **kwargs):
        calls.append(args[2])
        return real(*args, **kwargs)

    monkeypatch.setattr(lf, "_fit_into_now", counted)
    src = _d300()
    conv = ld.convert(src, "lensfun")
    assert conv.lsq is not None
    assert calls.count("radial") == 1
    lsq = ld.convert(src, "lensfun", criterion="lsq")
    # The baseline is the least-squares conversion's, to SAME_FIT_REL.
    for field in ("mean_px", "rms_px", "p99_px", "max_px"):
        got, want = getattr(conv.lsq, field), getattr(lsq.fidelity, field)
        assert got == pytest.approx(want, rel=SAME_FIT_REL), field
    assert conv.lsq.worst == lsq.fidelity.worst
