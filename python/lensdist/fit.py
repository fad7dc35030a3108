"""``lensdist.fit``: kept for one release (issue #22) as an alias of ``lensdist.fitting``
(``fitter``: ``ld.fit``; ``linear`` and ``lm``: its two solvers; ``minimax``: the max-error
criterion). ``lensdist.fit`` the attribute of the package is the function ``ld.fit``; this
module is ``sys.modules["lensdist.fit"]``. The private names are the ones other modules
and tests imported from here; new code imports the public names from ``lensdist.fitting``.
"""

from __future__ import annotations

from .fitting.fitter import FitResult, build, contained, fit, identity, n_params, orders, pad
from .fitting.linear import (
    CSNE_ACCEPT,
    CSNE_MAX_STEPS,
    CSNE_MIN_CONTRACTION,
    LAWSON_PASSES,
    SINGLE_THREAD_BELOW,
    lawson,
    one_blas_thread,
    solve,
    threads,
    vandermonde,
)
from .fitting.lm import LM_EVALS_PER_PARAM, LM_TOL, RATIONAL_MAX_ITERATIONS
from .fitting.minimax import (
    CRITERIA,
    MINIMAX_HALVINGS,
    MINIMAX_LINEAR,
    MINIMAX_LINEARIZATIONS,
    MINIMAX_MIN_GAIN,
    check_criterion,
    refine_max,
)
from .model.family import Embed, exponents, families, lift_monomials

__all__ = ["FitResult", "fit", "n_params"]

# The family table's facts under their old names (kept for one release, issue #22).
#: Families whose direct map is linear in the parameters (for given source points).
LINEAR = frozenset(n for n, f in families().items() if f.linear)
#: Families a shift of the centre maps into themselves (Sec. 3.2).
TRANSLATION_INVARIANT = frozenset(n for n, f in families().items() if f.translation_invariant)
#: Default order when none is given.
DEFAULT_ORDER = {n: f.default_order for n, f in families().items() if f.default_order is not None}

# Private names others imported from here (kept for one release, issue #22).
_build = build
_contained = contained
_exponents = exponents
_identity = identity
_lift_poly = lift_monomials
_orders = orders
_pad = pad
_solve = solve
_threads = threads
_vandermonde = vandermonde

__all__ += [
    "CRITERIA",
    "CSNE_ACCEPT",
    "CSNE_MAX_STEPS",
    "CSNE_MIN_CONTRACTION",
    "DEFAULT_ORDER",
    "LAWSON_PASSES",
    "LINEAR",
    "LM_EVALS_PER_PARAM",
    "LM_TOL",
    "MINIMAX_HALVINGS",
    "MINIMAX_LINEAR",
    "MINIMAX_LINEARIZATIONS",
    "MINIMAX_MIN_GAIN",
    "RATIONAL_MAX_ITERATIONS",
    "SINGLE_THREAD_BELOW",
    "TRANSLATION_INVARIANT",
    "Embed",
    "check_criterion",
    "lawson",
    "one_blas_thread",
    "refine_max",
]
