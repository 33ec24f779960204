"""The ``cre`` commands, one module each, and what they share.

- :mod:`cre.commands.demo` (with :mod:`~cre.commands.demo_story` and
  :mod:`~cre.commands.demo_run`), :mod:`cre.commands.forward`,
  :mod:`cre.commands.update`, :mod:`cre.commands.diagnose`,
  :mod:`cre.commands.plan`, :mod:`cre.commands.report`: the commands themselves
  (:mod:`cre.cli` parses their arguments);
- :mod:`cre.commands.context`: what a study gives an update (model, CRE, data,
  unknowns), built once per process;
- :mod:`cre.commands.executor`: frequency loops, serial, on local processes or
  on a Dask cluster, with identical results; :mod:`cre.commands.workers`: what
  each worker process keeps and runs;
- :mod:`cre.commands.diagnose_study`: the diagnosis of a study, which
  ``cre diagnose`` writes to its results folder.

``cre update`` and ``cre diagnose`` run on the full-order model or on a
certified reduced basis, whichever :mod:`cre.diagnosis.basis_choice` estimates
cheaper for the model and its frequencies (``--full-order``/``--reduced``
decide otherwise).
"""
