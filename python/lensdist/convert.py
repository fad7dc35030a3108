"""``lensdist.convert``: kept for one release (issue #22) as an alias of
``lensdist.fitting.convert`` (``ld.convert_model``). The alias is the module itself
(``sys.modules``), so that ``import lensdist.convert`` and a test's monkeypatch of one of
its names reach the code that runs; new code imports ``lensdist.fitting.convert``.
"""

from __future__ import annotations

import sys

from .fitting import convert as _module
from .fitting.convert import *  # noqa: F403  (the names, for type checkers)

sys.modules[__name__] = _module
