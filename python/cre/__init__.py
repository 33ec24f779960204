"""cre: updating acoustic finite-element models of cavities with the
constitutive relation error (CRE).

The numerical core (finite elements, sparse LU, CRE) lives in the compiled
extension ``cre._core``; this package is the thin Python layer on top.
Sub-packages that are pure physics (``cre.fem.fluid``, ``cre.admittance``) import
without the extension.
"""

__version__ = "0.1.0"
