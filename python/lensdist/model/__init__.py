"""The model layer (issue #22): ``family`` is the table of what each registered family
needs beyond its formula (parameter counts, starts, containments, the fitters' and
calibration's flags). The base class, Brown and the registry lookups move here in a later
step; until then they stay at ``lensdist._model``, ``lensdist.brown`` and ``lensdist.zoo``.

``lensdist.model`` the package is not ``ld.model`` the function (``lensdist.zoo.model``):
the package's ``__init__`` binds the function after its first import of this package.
"""
