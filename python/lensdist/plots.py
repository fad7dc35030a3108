"""Old path of the plots, kept for one release (issue #22): the Drap & Lefèvre figures are
:mod:`lensdist.studies.drap_plots`, what every figure shares (pyplot, checking the output,
atomic saving) :mod:`lensdist._plotting`."""

# kept for one release (issue #22)
from ._plotting import _format, _pyplot, check_plot, save  # noqa: F401
from .studies.drap_plots import (  # noqa: F401
    LOG_FLOOR,
    MAP_GRID,
    _errors,
    plot_inverse_residuals,
)
