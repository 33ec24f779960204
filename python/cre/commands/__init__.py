"""The ``cre update``, ``cre diagnose`` and ``cre report`` commands.

- :mod:`cre.commands.context`: what a study gives an update (model, CRE, data,
  unknowns), built once per process;
- :mod:`cre.commands.executor`: frequency loops, serial, on local processes or
  on a Dask cluster, with identical results;
- :mod:`cre.commands.update`, :mod:`cre.commands.report`,
  :mod:`cre.commands.diagnose`: the commands themselves.
"""

#: Above this many unknowns ``cre update`` and ``cre diagnose`` run on a
#: certified reduced basis: each of their many CRE evaluations then costs
#: milliseconds instead of seconds.
REDUCED_ABOVE = 20_000
