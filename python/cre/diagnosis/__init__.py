"""Diagnosis: compare the model with measurements, see where it fails, learn which
physical effect is missing, add it and watch the error fall.

The workflow: build a :class:`~cre.diagnosis.problem.Problem` (a CRE functional,
the diagnosis frequencies, the measurements) and the user's
:class:`~cre.diagnosis.problem.ModelState`; look at
:func:`~cre.diagnosis.compare.compare` and :func:`~cre.diagnosis.localize.localize`;
call :func:`~cre.diagnosis.suggest.suggest`, which screens every effect on every
plausible target cheaply, fits the best and ranks them by what remains of ``e²``
relative to the noise floor; add the winner to a
:class:`~cre.diagnosis.revisions.RevisionHistory` and plot the error falling.

This package does not import its modules: the study file's readers use its
settings (:mod:`cre.diagnosis.settings`) and forms (:mod:`cre.diagnosis.forms`)
without loading the diagnosis itself.
"""
