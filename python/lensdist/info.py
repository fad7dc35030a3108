"""Kept for one release (issue #22): ``lensdist.info`` is ``lensdist.model.info``
(the model layer's package), the same module object, so every name and monkeypatch of the
old path reaches the code."""

import sys

from .model import info as _moved

sys.modules[__name__] = _moved
