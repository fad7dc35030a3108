"""``lensdist.inverse_fit``: kept for one release (issue #22) as an alias of
``lensdist.fitting.inverse`` (``ld.fit_inverse``, ``ld.series_inverse``,
``ld.inverse_report``). The alias is the module itself (``sys.modules``), so that
``import lensdist.inverse_fit`` and a test's monkeypatch of one of its names reach the
code that runs; new code imports ``lensdist.fitting.inverse``.
"""

from __future__ import annotations

import sys

from .fitting import inverse as _module
from .fitting.inverse import *  # noqa: F403  (the names, for type checkers)
from .fitting.inverse import _round_trip  # noqa: F401  (imported from here)

sys.modules[__name__] = _module
