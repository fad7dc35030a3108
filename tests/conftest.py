"""Session settings. The facts many test files share — the data paths and OpenCV's sample
camera — are plain constants in ``_fixtures.py`` (its docstring says why not fixtures)."""

import os

from hypothesis import settings

# Deterministic, bounded property tests: CI runs the same examples every time.
settings.register_profile("ci", max_examples=60, deadline=None, derandomize=True)
settings.register_profile("dev", max_examples=200, deadline=None)
settings.load_profile(os.environ.get("HYPOTHESIS_PROFILE", "ci"))
