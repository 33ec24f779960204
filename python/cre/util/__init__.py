"""The bottom layer: what every other layer may use.

Workload limits (:mod:`cre.util.limits`), units of measured data
(:mod:`cre.util.units`), progress bars (:mod:`cre.util.progress`) and the lock
of a results folder (:mod:`cre.util.folder_lock`). These modules import nothing
else of ``cre``.
"""
