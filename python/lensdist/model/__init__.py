"""The model layer (issue #22): what a distortion model is, apart from any file or image.

* ``base`` — :class:`Model`, the base every model shares (evaluation, exact inversion,
  Jacobians, the invertible domain, all run by the Rust core from the model's registry name,
  layout and parameters) and :class:`RegistryModel`, any registered model by name;
* ``brown`` — :class:`Brown`, Brown–Conrady in OpenCV's term order;
* ``registry`` — ``ld.model(name, params)``, the lookups, :func:`describe`; ``names`` — the
  registry's names and the one error for an unknown one (a leaf: the family table asks it);
* ``family`` — the table of what each family needs beyond its formula (parameter counts,
  starts, containments, the fitters' and calibration's flags);
* ``info`` — :class:`PointInfo` and :class:`Status`, what an inversion says about each
  point; ``arrays`` — the checks every NumPy ``(..., 2)`` input and coefficient list passes.

The old paths (``lensdist._model``, ``lensdist.brown``, ``lensdist.zoo``, ``lensdist.info``,
``lensdist._arrays``) are these modules themselves, kept for one release.

``lensdist.model`` the package is not ``ld.model`` the function (``lensdist.model.registry
.model``): ``lensdist/__init__`` imports this package first and binds the function after
it, so ``ld.model`` is the function; import the package's modules by their full names
(``from lensdist.model import family``).
"""
