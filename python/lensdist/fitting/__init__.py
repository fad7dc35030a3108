"""Fitting models to points (docs/fitting.md): the layer above the model table
(``lensdist.model.family``) and below the formats, calibration and studies (issue #22).

- ``linear``: linear least squares — ``solve`` (column-equilibrated corrected
  semi-normal equations, QR where they do not settle), the monomials' Vandermonde matrix,
  the exact fit of a family linear in its parameters, the linear starts (the rational
  model's lifted solution, a family's algebraic system), Lawson's minimax solve,
  ``one_blas_thread`` and ``threads``.
- ``lm``: Levenberg–Marquardt — MINPACK's on the geometric residual with the engine's
  Jacobians (``lm``), Marquardt's on assembled normal equations for the rational model
  (``rational_normalized``), the homography after a model.
- ``fitter``: ``ld.fit`` — each family and the families it contains, the family table's
  ``build``, ``identity``, ``pad``, ``n_params``, ``orders`` and ``contained``, ``FitResult``.
- ``minimax``: the max-error criterion of conversions (``refine_max``, ``CRITERIA``).
- ``convert``: ``ld.convert_model`` (one model to another family over a frame);
  ``inverse``: the inverse of a Brown model in Brown's form (``ld.fit_inverse``,
  ``ld.series_inverse``, ``ld.inverse_report``); ``series``: the Drap–Lefèvre series.

The old modules ``lensdist.fit``, ``lensdist.convert``, ``lensdist.inverse_fit`` and
``lensdist.series`` stay for one release as aliases of these. ``fitter`` is not named
``fit``: the package would then have a module and a function of the same name, as the
package root has today (``lensdist.fit`` the attribute is the function).
"""
