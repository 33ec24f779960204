"""The ``cre update``, ``cre diagnose`` and ``cre report`` commands.

- :mod:`cre.commands.context`: what a study gives an update (model, CRE, data,
  unknowns), built once per process;
- :mod:`cre.commands.executor`: frequency loops, serial, on local processes or
  on a Dask cluster, with identical results;
- :mod:`cre.commands.update`, :mod:`cre.commands.report`,
  :mod:`cre.commands.diagnose`: the commands themselves.

``cre update`` and ``cre diagnose`` run on the full-order model or on a
certified reduced basis, whichever :mod:`cre.diagnosis.basis_choice` estimates
cheaper for the model and its frequencies (``--full-order``/``--reduced``
decide otherwise).
"""
