"""Files: measurements in and results out.

- :mod:`cre.io.measurements`: measured FRFs (:class:`~cre.io.measurements.Measurements`),
  read from a Universal File (:mod:`cre.io.uff`) or a CSV pair
  (:mod:`cre.io.csv_pair`) by :func:`cre.io.measurement_files.read_measurements`;
- :mod:`cre.io.results`: a results folder, written atomically, with checkpoints;
- :mod:`cre.io.manifest`: the SHA-256 of what a command wrote;
- :mod:`cre.io.sweep`: forward sweeps and the FRF files and plots they leave;
- :mod:`cre.io.fields_vtu`: pressure fields for ParaView.

This package does not import its modules.
"""
