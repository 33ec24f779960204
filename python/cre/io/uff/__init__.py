"""Universal File Format: measured FRFs in, model FRFs out.

Reading and writing go through :mod:`pyuff`. FRFs are datasets 58 (function
at nodal DOF, ASCII or binary 58b from any writer); the microphone of a
function is its response node, the excitation its reference node and
direction. Coordinates come from datasets 15 or 2411, in the same file or in
a second one, in the length unit of the file's dataset 164, moved to global
axes through the coordinate systems of datasets 18 and 2420.

- :mod:`cre.io.uff.files`: the datasets of a file, with errors naming file and dataset;
- :mod:`cre.io.uff.functions`: what a dataset 58 holds, its units converted to SI;
- :mod:`cre.io.uff.coordinates`: node positions in metres, global axes;
- :mod:`cre.io.uff.names`: sensor and reference names;
- :mod:`cre.io.uff.reader`, :mod:`cre.io.uff.writer`: :func:`read_uff`, :func:`write_uff`.
"""

from cre.io.uff.files import Dataset, read_datasets
from cre.io.uff.reader import read_uff
from cre.io.uff.writer import write_uff

__all__ = ["Dataset", "read_datasets", "read_uff", "write_uff"]
