"""Session settings and the shared fixtures (issue #22): the data folders and OpenCV's
sample camera, as pytest fixtures for a test's arguments. The same facts are plain
constants in ``_fixtures.py`` for the places a fixture cannot reach — ``parametrize``
lists, module constants, subprocess arguments — where most of their uses are; the
fixtures here are those constants, not a second copy of them."""

import os
from pathlib import Path

import _fixtures
import pytest
from hypothesis import settings

import lensdist as ld

# Deterministic, bounded property tests: CI runs the same examples every time.
settings.register_profile("ci", max_examples=60, deadline=None, derandomize=True)
settings.register_profile("dev", max_examples=200, deadline=None)
settings.load_profile(os.environ.get("HYPOTHESIS_PROFILE", "ci"))


@pytest.fixture
def data_dir() -> Path:
    """``tests/data``: the third-party files and fixtures beside the tests."""
    return _fixtures.DATA


@pytest.fixture
def formats_data() -> Path:
    """``tests/data/formats``: one folder of camera files per tool."""
    return _fixtures.DATA_FORMATS


@pytest.fixture
def left_camera() -> ld.Camera:
    """OpenCV's calibration of its sample chessboard images (``left_intrinsics.yml``), at
    the file's full precision."""
    return _fixtures.left_camera()
