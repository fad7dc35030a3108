"""The family table (``lensdist.model.family``, issue #22): one record per family, built
from the Rust registry's count rules and the Python facts, that every module asks instead
of branching on names — and a model that only the table knows fits and converts."""

import importlib

import numpy as np
import pytest

import lensdist as ld
import lensdist.fitting.convert
import lensdist.fitting.fitter
import lensdist.fitting.inverse
import lensdist.fitting.series
from lensdist import _core
from lensdist.calib import _families as calib_families
from lensdist.calib import _plumb_families as plumb_families
from lensdist.model import family as F

#: Counts the test looks for accepted parameter counts up to (the core's COUNT_PROBE).
COUNT_PROBE = 64
#: Points of the fits below; their errors are compared exactly, so any count will do.
N_POINTS = 400


def accepted_counts(name):
    out = []
    for n in range(1, COUNT_PROBE + 1):
        try:
            _core.layout_for(name, n)
            out.append(n)
        except ValueError:
            pass
    return out


def test_every_registered_model_has_one_family_in_registry_order():
    assert list(F.families()) == list(ld.registry())
    for name, fam in F.families().items():
        assert fam.name == fam.model == name
        accepted = accepted_counts(name)
        # The core's fixed count is the only count its layout rule accepts.
        assert fam.fixed_count == (accepted[0] if len(accepted) == 1 else None), name
        assert fam.fewest == (accepted[0] if accepted else None), name


def test_the_table_holds_the_counts_each_module_had():
    fams = F.families()
    assert fams["mallon5"].fixed_count == 6
    assert fams["rad_tan_thin_prism_fisheye"].fixed_count == 12
    assert (fams["unified"].fixed_count, fams["unified"].fewest) == (None, 1)
    assert fams["unified"].ungrouped == 1 and fams["eucm"].ungrouped == 0
    assert [fams["radial"].count(o) for o in (1, 4)] == [2, 5]
    assert [fams["brown"].count(o) for o in (1, 3)] == [3, 5]
    assert fams["kannala_brandt"].count(4) == 4
    assert fams["polynomial"].count(3) == 20 and fams["rational"].count(2) == 18
    assert fams["ma8"].count(0) == 3 and fams["unified"].count(0) == 1
    # ld.fit's, calibration's and the formats' old tables, now read from it.
    fit_module = importlib.import_module("lensdist.fit")
    assert fit_module.LINEAR == {
        "radial",
        "polynomial",
        "brown",
        "kannala_brandt",
        *("ma0", "ma1", "ma2", "ma3", "mallon2"),
    }
    assert fit_module.DEFAULT_ORDER == {
        "brown": 3,
        "radial": 4,
        "division": 4,
        "fov": 3,
        "polynomial": 3,
        "rational": 2,
        "kannala_brandt": 4,
    }
    assert fit_module.TRANSLATION_INVARIANT == {"polynomial", "rational"}
    assert plumb_families.TRANSLATION_INVARIANT == {"polynomial", "rational"}
    assert plumb_families.NOT_RESCALABLE == {"fov"}
    from lensdist.formats.opencv import WIDE

    assert set(WIDE) == {"kannala_brandt", "fov", "double_sphere", "eucm", "unified"}
    from lensdist.brown import INFERRED_LAYOUTS

    assert INFERRED_LAYOUTS[5] == {"k": 3, "p": 2}
    assert INFERRED_LAYOUTS[14] == {"k": 3, "d": 3, "p": 2, "s": 4, "tilt": 2}
    assert sorted(INFERRED_LAYOUTS) == [1, 2, 3, 4, 5, 8, 12, 14]
    assert calib_families.DEFAULT_LAYOUTS["brown"] == {"k": 3, "p": 2}
    assert calib_families.DEFAULT_LAYOUTS["rational"] == {"a": 6, "b": 6, "c": 6}
    assert calib_families.WIDE_STARTS == {"unified": (1.0,), "double_sphere": (-0.3, 0.5)}
    assert calib_families.default_layout("ma9") == {"k": 3}
    assert calib_families.count("unified", {"k": 2, "p": 2}) == 5
    np.testing.assert_array_equal(calib_families.start("eucm", {"k": 2}), [0.5, 1.0])
    assert calib_families.gauge("polynomial", {"a": 6, "b": 6}) == (3, 4, 5, 9, 10, 11)
    g = plumb_families.gauge("rational", 2)
    assert g.fixed == (3, 4, 5, 9, 10, 11, 15, 16, 17)
    assert g.values == (1.0, 0.0, 0.0, 0.0, 1.0, 0.0, 0.0, 0.0, 1.0)
    assert "homography" in g.why
    assert plumb_families.orders("polynomial", 3) == [2, 3]


def test_the_starts_pads_and_containments():
    fams = F.families()
    np.testing.assert_array_equal(fams["fov"].identity(4, 2.0), [0.0, 0.05, 0.0, 0.0])
    np.testing.assert_array_equal(
        fams["brown"].pad(np.array([1.0, 2.0, 3.0, 4.0]), 3), [1.0, 2.0, 0.0, 3.0, 4.0]
    )
    lifted = fams["polynomial"].pad(fams["polynomial"].identity(6), 2)
    np.testing.assert_array_equal(lifted, fams["polynomial"].identity(12))
    assert [(f, o) for f, o, _ in fams["radial"].contained(4)] == [("radial", 3), ("ma0", 0)]
    assert [(f, o) for f, o, _ in fams["rational"].contained(3)] == [("polynomial", 3)]
    assert [f for f, _, _ in fams["mallon5"].contained(0)] == [
        "mallon4",
        "mallon3",
        "mallon2",
        "fitzgibbon",
    ]


def test_a_model_with_no_python_facts_is_described_by_the_rust_table_alone():
    # Lensfun's ptlens has no entry in the Python facts: what it fits by comes from the
    # core's count rule, as it would for a model added to the registry tomorrow.
    assert "ptlens" not in F._FACTS
    assert F.families()["ptlens"] == F.from_table("ptlens")
    truth = ld.model("ptlens", [0.01, -0.03, 0.02])
    x = np.random.default_rng(1).uniform(-0.7, 0.7, (N_POINTS, 2))
    res = ld.fit("ptlens", x, truth.distort(x))
    np.testing.assert_allclose(res.model.params, truth.params, atol=1e-9)


@pytest.fixture
def alias():
    """mallon4 registered a second time under a name no module has ever seen."""
    fam = F.from_table("mallon4", name="test_only_mallon4")
    F.register(fam)
    yield fam
    F.unregister(fam.name)


def test_a_test_only_model_fits_and_converts_as_the_one_it_builds(alias):
    assert alias.name in F.families() and alias.model == "mallon4"
    truth = ld.model("mallon4", [-0.2, -0.1])
    x = np.random.default_rng(2).uniform(-0.5, 0.5, (N_POINTS, 2))
    y, d = truth.direct(x), truth.direction
    got = ld.fit(alias.name, x, y, direction=d)
    ref = ld.fit("mallon4", x, y, direction=d)
    np.testing.assert_array_equal(got.model.params, ref.model.params)
    assert got.max_error == ref.max_error and got.max_error < 1e-12
    assert got.model.registry_name == "mallon4"
    source = ld.model("mallon4", [-0.18, -0.05])
    frame = ld.Frame(1.0, 1.0, pixel_size=1e-3)
    a = ld.convert_model(source, alias.name, frame)
    b = ld.convert_model(source, "mallon4", frame)
    np.testing.assert_array_equal(a.model.params, b.model.params)
    assert a.max_px == b.max_px < 1e-6
    assert calib_families.default_layout(alias.name) == {"k": 2}


def test_register_refuses_what_it_cannot_build(alias):
    with pytest.raises(ValueError, match="'radial' is a registry model already"):
        F.register(F.from_table("radial"))
    with pytest.raises(ValueError, match="builds 'nope', which is not a registry model"):
        F.register(F.Family("test_nope", model="nope"))
    F.unregister(alias.name)
    with pytest.raises(ValueError, match="fit: unknown model 'test_only_mallon4'"):
        ld.fit(alias.name, np.zeros((4, 2)), np.zeros((4, 2)))


def test_the_old_module_paths_are_the_new_modules():
    assert importlib.import_module("lensdist.convert") is lensdist.fitting.convert
    assert importlib.import_module("lensdist.inverse_fit") is lensdist.fitting.inverse
    assert importlib.import_module("lensdist.series") is lensdist.fitting.series
    fit_module = importlib.import_module("lensdist.fit")
    assert fit_module._build is lensdist.fitting.fitter.build
    assert fit_module.fit is ld.fit is lensdist.fitting.fitter.fit
    # ld.* unchanged: the file conversion and the model constructor are functions.
    assert callable(ld.convert) and ld.convert.__module__ == "lensdist.formats._io"
    assert ld.model.__module__ == "lensdist.model.registry"
    # The model layer's old paths are its modules themselves (issue #22, one release).
    for old, new in (
        ("_model", "base"),
        ("brown", "brown"),
        ("zoo", "registry"),
        ("info", "info"),
        ("_arrays", "arrays"),
    ):
        assert importlib.import_module(f"lensdist.{old}") is importlib.import_module(
            f"lensdist.model.{new}"
        )
    # The package lensdist.model does not hide ld.model, the function, once imported.
    importlib.import_module("lensdist.model.family")
    assert callable(ld.model) and ld.model("eucm", [0.5, 1.0]).name == "eucm"
    assert ld.convert_model is lensdist.fitting.convert.convert_model


def test_the_python_facts_name_registered_models_only():
    fams = F.families()
    assert set(F._FACTS) <= set(fams)
    for fam in fams.values():
        for order in [0] if fam.default_order is None else range(1, fam.default_order + 1):
            for inner, inner_order, embed in fam.contained(order):
                # Each containment maps the inner family's parameter count into this one's.
                n_inner = fams[inner].count(inner_order)
                assert len(embed(np.zeros(n_inner))) == fam.count(order), (fam.name, inner)
