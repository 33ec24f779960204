"""cre: updating acoustic finite-element models of cavities with the
constitutive relation error (CRE).

The numerical core (finite elements, sparse LU, CRE) lives in the compiled
extension ``cre._core``; this package is the thin Python layer on top.
Sub-packages that are pure physics (``cre.fem.fluid``, ``cre.admittance``) import
without the extension.

The package is layered; each layer imports only from those below it
(``[tool.importlinter]`` in pyproject.toml), top to bottom: ``cre.cli``,
``cre.commands`` (one module per command), ``cre.plan``, ``cre.study`` (the
study file), ``cre.io`` (measurements and results files), ``cre.diagnosis``,
``cre.update`` (stages 1 and 2, certified updating), ``cre.reduced`` (the
reduced basis), ``cre.functional`` (the CRE), ``cre.admittance`` (wall models,
openings), ``cre.fem`` (mesh, fluid, model, sources, forward) and ``cre.util``.
"""

__version__ = "0.1.0"
