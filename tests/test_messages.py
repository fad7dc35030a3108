"""The wording of the errors every entry point shares (issue #22, point 5), against real
calls of the API and of the command line:

- a wrong parameter count: ``"eucm: expected 2 parameters, got 3"``, whoever counts (the
  core for a registered model, Brown's layout check, a COLMAP file's PARAMS);
- an unknown model name: ``"unknown model 'brwn'"`` first (after the asking function's
  name), then the close matches, then the registered names;
- no internal class names (``RegistryModel``, ``CoreModel``, the ``_core`` module):
  the messages speak of models by their registry names, of inputs by the types passed.
"""

from __future__ import annotations

import os
import re
import subprocess
import sys

import numpy as np
import pytest
from _fixtures import LEFT_YML, PACKAGE_ROOT, ROOT

import lensdist as ld

#: What no message may name: the Python classes behind ``ld.model`` and the core's.
INTERNAL = re.compile(r"\bRegistryModel\b|\bCoreModel\b|\b_core\b|\bModelSpec\b|\bErased\b")

#: The subprocesses import the lensdist under test, not an installed one.
ENV = {**os.environ, "PYTHONPATH": str(PACKAGE_ROOT)}


def _message(call) -> str:
    with pytest.raises((ValueError, TypeError)) as e:
        call()
    text = str(e.value)
    assert not INTERNAL.search(text), text
    return text


def _lensdist(*args: str) -> subprocess.CompletedProcess[str]:
    return subprocess.run(
        [sys.executable, "-m", "lensdist", *args],
        capture_output=True,
        text=True,
        env=ENV,
        cwd=ROOT,
        stdin=subprocess.DEVNULL,
        timeout=120,
        check=False,
    )


def _cli_error(r: subprocess.CompletedProcess[str], command: str) -> str:
    """The one line of a failed command, less its ``lensdist CMD: error:`` prefix."""
    assert r.returncode == 2 and "Traceback" not in r.stderr, r.stderr
    prefix = f"lensdist {command}: error: "
    assert r.stderr.startswith(prefix) and r.stderr.count("\n") == 1, r.stderr
    line = r.stderr[len(prefix) : -1]
    assert not INTERNAL.search(line), line
    return line


# --- a wrong parameter count --------------------------------------------------------------


@pytest.mark.parametrize(
    ("name", "params", "message"),
    [
        ("eucm", [0.5, 1.0, 2.0], "eucm: expected 2 parameters, got 3"),
        ("eucm", [0.5], "eucm: expected 2 parameters, got 1"),
        ("double_sphere", [0.5, 0.1, 0.2], "double_sphere: expected 2 parameters, got 3"),
        ("ptlens", [0.1, 0.2], "ptlens: expected 3 parameters, got 2"),
    ],
)
def test_a_fixed_set_of_parameters_says_expected_and_got(name, params, message):
    assert _message(lambda: ld.model(name, params)) == message


def test_brown_with_a_layout_says_expected_and_got():
    text = _message(lambda: ld.model("brown", [0.0] * 5, layout={"k": 4, "p": 4}))
    assert text == "brown: expected 8 parameters, got 5 (the layout {'k': 4, 'p': 4})"
    text = _message(lambda: ld.Brown.from_params([0.1] * 5, layout={"k": 3}))
    assert text == "brown: expected 3 parameters, got 5 (the layout {'k': 3})"


def test_a_colmap_file_says_expected_and_got(tmp_path):
    path = tmp_path / "cameras.txt"
    path.write_text("1 SIMPLE_RADIAL 800 1200 2468.36 400 600\n")
    expected = f"{path}:1: PARAMS: SIMPLE_RADIAL: expected 4 parameters (f, cx, cy, k), got 3"
    assert _message(lambda: ld.read(path)) == expected
    # The command line says the same, as its one line.
    assert _cli_error(_lensdist("info", str(path)), "info") == expected


# --- an unknown model ---------------------------------------------------------------------

#: The tail of every unknown-model message: every registered name.
REGISTERED = f"; the registered models are {ld.models()}"
POINTS = np.random.default_rng(22).uniform(-0.5, 0.5, (50, 2))


def test_an_unknown_model_is_quoted_first_with_its_close_matches():
    assert _message(lambda: ld.model("brwn", [0.1])) == (
        f"unknown model 'brwn' (did you mean 'brown'?){REGISTERED}"
    )
    # Two close names, the closer first; a name like none has no suggestion.
    assert _message(lambda: ld.model("ma10", [0.1])).startswith(
        "unknown model 'ma10' (did you mean 'ma1' or 'ma0'?)"
    )
    assert _message(lambda: ld.model("spline", [0.1])) == f"unknown model 'spline'{REGISTERED}"


@pytest.mark.parametrize(
    ("what", "call"),
    [
        ("fit", lambda: ld.fit("brwn", POINTS, POINTS)),
        (
            "convert_model",
            lambda: ld.convert_model(ld.Brown(k=[-0.1]), "brwn", ld.Frame(1.0, 0.75)),
        ),
        ("fit_plumb_line", lambda: ld.fit_plumb_line([POINTS] * 3, "brwn")),
        ("calibrate", lambda: ld.calib.parse_model("brwn:k3")),
    ],
)
def test_every_entry_point_words_an_unknown_model_alike(what, call):
    assert _message(call) == f"{what}: unknown model 'brwn' (did you mean 'brown'?){REGISTERED}"


def test_the_core_quotes_an_unknown_model_the_same_way():
    # ld.RegistryModel builds straight from the core's registry.
    text = _message(lambda: ld.RegistryModel("brwn", {"k": 1}, [0.1]))
    assert text.startswith("unknown model 'brwn'; the registered models are ")


def test_the_command_line_words_an_unknown_model_alike():
    r = _lensdist("calibrate", "examples/left/left01.jpg", "--chessboard", "9x6", "--model", "brwn")
    line = _cli_error(r, "calibrate")
    assert line.startswith("argument --model: calibrate: unknown model 'brwn' (did you mean")


# --- no internal class names --------------------------------------------------------------


def test_a_bad_layout_names_the_model_not_its_class():
    assert _message(lambda: ld.RegistryModel("eucm", {"alpha": 1}, [1.0])) == (
        'eucm: unknown layout group "alpha"; the groups are ["k"]'
    )
    # Once, not "Brown: brown: …".
    assert _message(lambda: ld.Brown(k=[0.1], p=[0.1])) == (
        "brown: p must have 0, 2 (p1, p2) or 4 (p1..p4) values, got 1"
    )


def test_a_model_of_the_wrong_family_is_named_by_its_registry_name():
    eucm = ld.model("eucm", [0.5, 1.0])
    frame = ld.Frame(1.0, 0.75)
    assert _message(lambda: ld.fit_inverse(eucm, frame, 3)) == (
        "fit_inverse: expected an ld.Brown model, got a eucm model"
    )
    # A model where a camera belongs: the same words.
    assert _message(lambda: ld.undistort_map(eucm)) == (
        "undistort_map: expected an ld.Camera, got a eucm model"
    )
    assert _message(lambda: ld.new_camera(ld.Brown(k=[-0.1]))) == (
        "new_camera: expected an ld.Camera, got a brown model"
    )
    # A value that is no model at all is named by its own type, which is the caller's.
    assert _message(lambda: ld.fit_inverse([0.1], frame, 3)) == (
        "fit_inverse: expected an ld.Brown model, got list"
    )


def test_a_camera_file_error_is_one_line_without_class_names(tmp_path):
    # The sample camera with one coefficient too many for OpenCV's counts.
    text = LEFT_YML.read_text()
    bad = text.replace("rows: 5\n   cols: 1", "rows: 6\n   cols: 1").replace(
        "2.3839153080878486e-01 ]", "2.3839153080878486e-01, 0. ]"
    )
    assert bad != text
    path = tmp_path / "camera.yml"
    path.write_text(bad)
    line = _cli_error(_lensdist("info", str(path)), "info")
    assert line.startswith(f"{path}:") and "got 6" in line, line
