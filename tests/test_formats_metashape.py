"""Metashape's standalone <calibration> XML and project cameras.xml (lensdist.formats.metashape)."""

from __future__ import annotations

from dataclasses import replace
from pathlib import Path

import cv2
import numpy as np
import pytest
from _fixtures import DATA_FORMATS
from hypothesis import given
from hypothesis import strategies as st

import lensdist as ld
from lensdist.formats import _io
from lensdist.formats.metashape import metashape_image_cameras

DATA = DATA_FORMATS / "metashape"
STANDALONE = sorted(DATA.glob("hwiyoung_*_calib_*.xml"))

#: Two double-precision evaluations of the same formula (ours through the core, the
#: manual's in numpy) differ by rounding only: a few ulps of a ~1e3 px coordinate.
FORMULA_TOL_PX = 1e-9
#: cv2 evaluates the same model in double precision; cv2.undistortPoints runs a fixed 5
#: fixed-point steps, which leave up to ~6e-4 px at this lens's corners.
CV2_PROJECT_TOL_PX = 1e-9
CV2_UNDISTORT_TOL_PX = 2e-3
#: ld.fidelity of a camera against itself: an exact inverse and a forward map, each good
#: to ~1e-13 px.
SELF_FIDELITY_PX = 1e-9


def metashape_project(cal: dict[str, float], w: int, h: int, xyz: np.ndarray) -> np.ndarray:
    """Appendix C of Metashape's manual, literally: camera points → Metashape pixels
    (origin at the image corner)."""
    g = {
        k: cal.get(k, 0.0)
        for k in ("f", "cx", "cy", "b1", "b2", "k1", "k2", "k3", "k4", "p1", "p2", "p3", "p4")
    }
    x, y = xyz[:, 0] / xyz[:, 2], xyz[:, 1] / xyz[:, 2]
    r2 = x * x + y * y
    radial = 1 + g["k1"] * r2 + g["k2"] * r2**2 + g["k3"] * r2**3 + g["k4"] * r2**4
    mult = 1 + g["p3"] * r2 + g["p4"] * r2**2
    xd = x * radial + (g["p1"] * (r2 + 2 * x * x) + 2 * g["p2"] * x * y) * mult
    yd = y * radial + (g["p2"] * (r2 + 2 * y * y) + 2 * g["p1"] * x * y) * mult
    u = w * 0.5 + g["cx"] + xd * g["f"] + xd * g["b1"] + yd * g["b2"]
    v = h * 0.5 + g["cy"] + yd * g["f"]
    return np.stack([u, v], axis=-1)


def ideal_pixels(cam: ld.Camera, xyz: np.ndarray) -> np.ndarray:
    return np.asarray(cam.from_normalized(xyz[:, :2] / xyz[:, 2:]))


def cloud(n: int = 200, spread: float = 0.5) -> np.ndarray:
    rng = np.random.default_rng(7)
    return np.column_stack([rng.uniform(-spread, spread, (n, 2)), np.ones(n)])


# --- the real samples -----------------------------------------------------------------


def test_standalone_sample_values() -> None:
    cam = ld.read(DATA / "hwiyoung_MappingLocalization_calib_lcam.xml")
    assert _io.detect(DATA / "hwiyoung_MappingLocalization_calib_lcam.xml").name == "metashape"
    assert cam.size == (1384, 1032)
    assert cam.fx == cam.fy == 1278.27004761879825
    assert cam.cx == (1384 - 1) / 2 + -10.21222021
    assert cam.cy == (1032 - 1) / 2 + -12.57474453
    assert isinstance(cam.model, ld.Brown)
    assert cam.model.k == (-0.17759609150540318, 0.15681000753497404, -0.08057988377985598)
    # Metashape's p1 is OpenCV's p2.
    assert cam.model.p == (-8.50563182421899e-05, 0.00039689851424900256)
    assert cam.convention == "metashape" and cam.units == "normalized"


@pytest.mark.parametrize("path", STANDALONE, ids=lambda p: p.name)
def test_standalone_write_back_same_digits(path: Path, tmp_path: Path) -> None:
    cam = ld.read(path)
    text = _io.dumps(cam, "metashape")
    assert text == path.read_text()
    out = tmp_path / path.name
    ld.write(cam, out, "metashape")
    again = ld.read(out)
    assert again == cam
    assert out.read_text() == path.read_text()


@pytest.mark.parametrize("path", STANDALONE, ids=lambda p: p.name)
def test_standalone_matches_manual_formula(path: Path) -> None:
    cam = ld.read(path)
    raw = {k: float(v) for k, v in cam.source["raw"].items() if k not in ("projection", "date")}
    xyz = cloud()
    expect = metashape_project(raw, *cam.size, xyz) - 0.5  # Metashape's corner origin → OpenCV's
    got = np.asarray(cam.distort_pixels(ideal_pixels(cam, xyz)))
    assert np.abs(got - expect).max() < FORMULA_TOL_PX
    back = np.asarray(cam.undistort_pixels(expect))
    assert np.abs(back - ideal_pixels(cam, xyz)).max() < 1e-7


def test_opencv_oracle() -> None:
    cam = ld.read(DATA / "hwiyoung_MappingLocalization_calib_rcam.xml")
    K, D = cam.to_opencv()
    xyz = cloud()
    proj, _ = cv2.projectPoints(xyz, np.zeros(3), np.zeros(3), K, D)
    raw = {k: float(v) for k, v in cam.source["raw"].items() if k not in ("projection", "date")}
    manual = metashape_project(raw, *cam.size, xyz) - 0.5
    assert np.abs(proj.reshape(-1, 2) - manual).max() < CV2_PROJECT_TOL_PX
    ours = np.asarray(cam.undistort_pixels(manual))
    und = cv2.undistortPoints(manual.reshape(-1, 1, 2), K, D, P=K).reshape(-1, 2)
    assert np.abs(ours - und).max() < CV2_UNDISTORT_TOL_PX
    # Our exact inverse, distorted again by OpenCV, lands on the manual's pixel.
    ideal = np.column_stack([np.asarray(cam.to_normalized(ours)), np.ones(len(ours))])
    again, _ = cv2.projectPoints(ideal, np.zeros(3), np.zeros(3), K, D)
    assert np.abs(again.reshape(-1, 2) - manual).max() < 1e-7


def test_project_15_b1_b2_against_manual() -> None:
    path = DATA / "bitbyt3r_metashape-automation_cameras.xml"
    cams = ld.read_all(path)
    assert _io.detect(path).name == "metashape-project"
    assert len(cams) == 94
    cam = cams["Canon EOS REBEL T5i (37mm) (0)"]
    assert cam.size == (5184, 3456)
    assert cam.fy == 8397.0800252741
    assert cam.fx == 8397.0800252741 + 0.256163863908223
    assert cam.skew == -22.8315524998528
    assert cam.cx == (5184 - 1) / 2 and cam.cy == (3456 - 1) / 2
    assert cam.pixel_pitch_mm == (0.0043839988425926, 0.0043839988425926)
    assert cam.model.k == (-0.0603472625149708, 0.184858521842878)
    assert cam.model.p == (0.00126022593561743, -0.00119014441157678)
    assert cam.source["class"] == "adjusted"
    assert cam.source["covariance"]["params"] == ["f", "b1", "b2", "k1", "k2", "p1", "p2"]
    raw = {k: float(v) for k, v in cam.source["raw"].items()}
    xyz = cloud(spread=0.25)
    expect = metashape_project(raw, *cam.size, xyz) - 0.5
    got = np.asarray(cam.distort_pixels(ideal_pixels(cam, xyz)))
    assert np.abs(got - expect).max() < FORMULA_TOL_PX


def test_project_20_and_image_cameras() -> None:
    cams = ld.read_all(DATA / "lab336_4DGS-Preprocess_cameras.xml")
    assert len(cams) == 47
    assert all(n.startswith("unknown (") for n in cams)  # 47 sensors all labelled "unknown"
    c0 = cams["unknown (0)"]
    assert c0.fx == 2856.9524860679976
    assert c0.cx == (4224 - 1) / 2 + 3.1437666644205513
    assert c0.cy == (2240 - 1) / 2 + 10.928669663959289
    assert c0.model.k == (0.053295306997250054, -0.064655168915133746) and c0.model.p == ()
    assert c0.pixel_pitch_mm is None


def test_project_initial_and_nominal_sensors() -> None:
    path = DATA / "hwiyoung_MappingLocalization_cameras.xml"
    cams = ld.read_all(path)
    assert list(cams) == ["train_L", "train_R", "test_L", "test_R"]
    assert cams["train_L"].source["class"] == "initial"
    assert cams["train_L"].cy == (1032 - 1) / 2 + 12.57474453
    nominal = cams["test_L"]
    assert nominal.source["calibration"] == "nominal"
    assert nominal.fx == 8.25 / 0.00645 and nominal.model is None
    images = metashape_image_cameras(path)
    assert len(images) == 120
    assert images["018864_L"] == cams["train_L"] and images["018864_R"] == cams["train_R"]


def test_adjusted_preferred_over_initial(tmp_path: Path) -> None:
    p = tmp_path / "cameras.xml"
    p.write_text(
        """<?xml version="1.0"?>
<document version="2.0.0"><chunk label="c"><sensors>
<sensor id="0" label="cam" type="frame"><resolution width="100" height="80"/>
<calibration type="frame" class="initial"><resolution width="100" height="80"/>
<f>90</f></calibration>
<calibration type="frame" class="adjusted"><resolution width="100" height="80"/>
<f>95.5</f><k1>0.1</k1></calibration>
</sensor></sensors>
<cameras><camera id="0" sensor_id="0" label="a.jpg"/></cameras></chunk></document>
"""
    )
    cam = ld.read(p)
    assert cam.fx == 95.5 and cam.model.k == (0.1,)
    assert metashape_image_cameras(p) == {"a.jpg": cam}


def test_p3_p4_and_k4_against_manual(tmp_path: Path) -> None:
    cal = dict(
        f=1500.0,
        cx=3.25,
        cy=-2.5,
        b1=0.75,
        b2=-0.125,
        k1=-0.12,
        k2=0.05,
        k3=-0.01,
        k4=0.002,
        p1=4e-4,
        p2=-3e-4,
        p3=0.2,
        p4=-0.05,
    )
    body = "".join(f"<{k}>{v!r}</{k}>" for k, v in cal.items())
    p = tmp_path / "cal.xml"
    p.write_text(
        f"<calibration><projection>frame</projection><width>2000</width><height>1500</height>{body}</calibration>"
    )
    cam = ld.read(p)
    assert cam.model.p == (-3e-4, 4e-4, 0.2, -0.05) and cam.model.k == (-0.12, 0.05, -0.01, 0.002)
    xyz = cloud(spread=0.6)
    expect = metashape_project(cal, 2000, 1500, xyz) - 0.5
    got = np.asarray(cam.distort_pixels(ideal_pixels(cam, xyz)))
    assert np.abs(got - expect).max() < FORMULA_TOL_PX
    assert ld.read_all(p) == ld.read_all(_roundtrip(cam, tmp_path))


def test_legacy_schema(tmp_path: Path) -> None:
    legacy = tmp_path / "legacy.xml"
    legacy.write_text(
        "<calibration><projection>frame</projection><width>1384</width><height>1032</height>"
        "<fx>1280.5</fx><fy>1278.25</fy><cx>681.75</cx><cy>503.5</cy><skew>0.5</skew>"
        "<k1>-0.17</k1><k2>0.15</k2><k3>-0.08</k3><p1>4e-4</p1><p2>-8e-05</p2></calibration>"
    )
    current = tmp_path / "current.xml"
    current.write_text(
        "<calibration><projection>frame</projection><width>1384</width><height>1032</height>"
        "<f>1278.25</f><cx>-10.25</cx><cy>-12.5</cy><b1>2.25</b1><b2>0.5</b2>"
        "<k1>-0.17</k1><k2>0.15</k2><k3>-0.08</k3><p1>4e-4</p1><p2>-8e-05</p2></calibration>"
    )
    a, b = ld.read(legacy), ld.read(current)
    assert a.source["schema"] == "legacy" and b.source["schema"] == "offset"
    assert (a.fx, a.fy, a.cx, a.cy, a.skew) == (1280.5, 1278.25, 681.25, 503.0, 0.5)
    assert replace(a, name="x") == replace(b, name="x")
    text = _io.dumps(a, "metashape")
    assert "<fx>1280.5</fx>" in text and "<skew>0.5</skew>" in text and "<f>" not in text
    assert ld.read(_roundtrip(a, tmp_path)) == a


def test_represent_exact_and_fitted() -> None:
    cam = ld.read(DATA / "hwiyoung_MappingLocalization_calib_lcam.xml")
    conv = ld.convert(cam, "metashape")
    assert conv.exact and conv.camera == cam and conv.fidelity.max_px < SELF_FIDELITY_PX
    rational = ld.Camera(
        size=(1384, 1032),
        fx=1278.0,
        fy=1278.0,
        cx=690.0,
        cy=510.0,
        model=ld.Brown.from_opencv([-0.2, 0.1, 1e-4, -2e-4, 0.0, 0.05, 0.01, 0.0]),
    )
    fitted = ld.convert(rational, "metashape")
    assert not fitted.exact
    assert fitted.camera.model.layout()["k"] == 4 and fitted.camera.model.layout()["p"] == 2
    assert fitted.fidelity.max_px < 0.05
    with pytest.raises(ld.NotRepresentable):
        _io.dumps(rational, "metashape")


# --- property: read(write(camera)) == camera ------------------------------------------


def _roundtrip(cam: ld.Camera, folder: Path) -> Path:
    p = folder / f"{cam.name or 'camera'}.xml"
    p.write_text(_io.dumps(cam, "metashape"))
    return p


@st.composite
def cameras(draw: st.DrawFn) -> ld.Camera:
    w = draw(st.integers(64, 8000))
    h = draw(st.integers(64, 8000))
    f = draw(st.floats(0.3, 3.0)) * max(w, h)
    fx = f * draw(st.floats(0.98, 1.02))
    cx = draw(st.floats(0.25, 0.75)) * w - 0.5
    cy = draw(st.floats(0.25, 0.75)) * h - 0.5
    skew = draw(st.sampled_from([0.0, draw(st.floats(-5, 5))]))
    nk = draw(st.integers(0, 4))
    k = tuple(draw(st.floats(-0.5, 0.5)) / 4**i for i in range(nk))
    p = tuple(draw(st.floats(-1e-3, 1e-3)) for _ in range(draw(st.sampled_from([0, 2, 4]))))
    model = ld.Brown(k=k, p=p) if (k or p) else None
    return ld.Camera(
        size=(w, h),
        fx=fx,
        fy=f,
        cx=cx,
        cy=cy,
        skew=skew,
        model=model,
        name="prop",
        convention="metashape",
    )


@given(cameras())
def test_property_roundtrip(cam: ld.Camera) -> None:
    import tempfile

    with tempfile.TemporaryDirectory() as d:
        p = _roundtrip(cam, Path(d))
        back = ld.read(p)
        assert back == cam
        assert _io.dumps(back, "metashape") == p.read_text()


# --- malformed files -------------------------------------------------------------------

GOOD = (
    "<calibration>\n<projection>frame</projection>\n<width>100</width>\n<height>80</height>\n"
    "<f>90.5</f>\n<cx>1</cx>\n<cy>2</cy>\n<k1>0.1</k1>\n</calibration>\n"
)

BAD = {
    "truncated": (GOOD[:60], "malformed XML"),
    "missing_f": (GOOD.replace("<f>90.5</f>", ""), "f: missing"),
    "unknown": (GOOD.replace("<k1>", "<k9>0</k9><k1>"), "k9: unknown field"),
    "nan_text": (GOOD.replace("90.5", "ninety"), "f: not a number"),
    "not_finite": (GOOD.replace("90.5", "inf"), "f: not a finite number"),
    "size": (GOOD.replace("<width>100", "<width>10.5"), "width: expected a positive whole number"),
    "fisheye": (GOOD.replace(">frame<", ">fisheye<"), "frame cameras only"),
    "twice": (GOOD.replace("<k1>0.1</k1>", "<k1>0.1</k1><k1>0.2</k1>"), "k1: given twice"),
    "bomb": (
        '<?xml version="1.0"?><!DOCTYPE lolz [<!ENTITY lol "lol"><!ENTITY lol2 "&lol;&lol;&lol;">]>'
        "<calibration><f>&lol2;</f></calibration>",
        "refused",
    ),
}


@pytest.mark.parametrize("case", sorted(BAD))
def test_malformed(case: str, tmp_path: Path) -> None:
    text, message = BAD[case]
    p = tmp_path / f"bad_{case}.xml"
    p.write_text(text)
    with pytest.raises(ld.FormatError) as e:
        ld.read(p, format="metashape")
    assert p.name in str(e.value) and message in str(e.value)


def test_malformed_line_number(tmp_path: Path) -> None:
    p = tmp_path / "line.xml"
    p.write_text(GOOD.replace("<cy>2</cy>", "<cy>two</cy>"))
    with pytest.raises(ld.FormatError) as e:
        ld.read(p)
    assert e.value.line == 7 and e.value.field == "cy"


def test_malformed_project(tmp_path: Path) -> None:
    p = tmp_path / "cameras.xml"
    p.write_text(
        '<document><chunk><sensors><sensor id="3" label="s" type="frame">'
        '<resolution width="10" height="10"/>'
        '<calibration type="frame" class="adjusted"><resolution width="10" height="10"/><f>x</f>'
        "</calibration></sensor></sensors></chunk></document>"
    )
    with pytest.raises(ld.FormatError) as e:
        ld.read_all(p)
    assert "cameras.xml" in str(e.value) and "sensor 3: f: not a number" in str(e.value)
    p.write_text(
        '<document><chunk><sensors><sensor id="0" type="spherical"/></sensors></chunk></document>'
    )
    with pytest.raises(ld.FormatError, match="spherical"):
        ld.read_all(p)
