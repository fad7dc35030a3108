"""``lensdist.series``: kept for one release (issue #22) as an alias of
``lensdist.fitting.series`` (the Drap–Lefèvre series). The alias is the module itself
(``sys.modules``), so that ``import lensdist.series`` and a test's monkeypatch of one of
its names reach the code that runs; new code imports ``lensdist.fitting.series``.
"""

from __future__ import annotations

import sys

from .fitting import series as _module
from .fitting.series import *  # noqa: F403  (the names, for type checkers)

sys.modules[__name__] = _module
