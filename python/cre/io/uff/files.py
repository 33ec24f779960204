"""The datasets of a Universal File, read by pyuff, with errors that name file and dataset.

pyuff finds the datasets by their ``    -1`` delimiters, including binary 58b
blocks whose closing ``-1`` follows the binary values without a newline.
What pyuff does not report is checked here: a file whose last dataset was cut
off (pyuff drops an unpaired opening delimiter without a word) and a dataset
that pyuff cannot parse.
"""

from __future__ import annotations

import re
from dataclasses import dataclass
from pathlib import Path

import pyuff

from cre.io.measurements import MeasurementError

# The end of a complete Universal File: its last closing delimiter, then blanks at most.
_CLOSED = re.compile(rb"    -1[ \t\r\n]*\Z")
_OPENER = re.compile(rb"    -1 *\r?\n *(\d+)")


@dataclass(frozen=True)
class Dataset:
    """One dataset of a file: its place (1-based, as users count) and pyuff's fields."""

    path: Path
    number: int
    type: int
    fields: dict

    @property
    def where(self) -> str:
        """``file: dataset #n (type)`` for messages."""
        return f"{self.path}: dataset #{self.number} ({self.type})"


def read_datasets(path: str | Path, role: str = "measurement") -> list[Dataset]:
    """Every dataset of a Universal File, in file order.

    Parameters
    ----------
    path : str or Path
        The file.
    role : str
        What the file is for (``"measurement"``, ``"coordinates"``), named
        when it is missing.

    Raises
    ------
    MeasurementError
        If the file is missing, holds no dataset, ends inside a dataset, or
        has a dataset pyuff cannot read.
    """
    path = Path(path)
    if not path.is_file():
        raise MeasurementError(f"{path}: {role} file not found")
    try:
        uff = pyuff.UFF(str(path))
        types = [int(t) for t in uff.get_set_types()]
    except Exception as exc:  # pyuff raises bare Exceptions
        raise MeasurementError(f"{path}: cannot read as a Universal File: {exc}") from None
    data = path.read_bytes()
    if not types and not _OPENER.match(data):
        raise MeasurementError(
            f"{path}: not a Universal File (no dataset between '    -1' delimiters found)"
        )
    _check_complete(path, data, len(types))
    sets = []
    for k, kind in enumerate(types):
        try:
            fields = uff.read_sets(k)
        except Exception:  # pyuff says only "Error when reading data-set(s)."
            raise MeasurementError(
                f"{path}: dataset #{k + 1} ({kind}) cannot be read: malformed or truncated"
            ) from None
        sets.append(Dataset(path, k + 1, kind, fields))
    return sets


def _check_complete(path: Path, data: bytes, n_sets: int) -> None:
    """A file must end with the closing delimiter of its last dataset."""
    if n_sets and _CLOSED.search(data[-4096:]):
        return
    openers = list(_OPENER.finditer(data))
    kind = f" ({int(openers[-1].group(1))})" if openers else ""
    after = f" (after {n_sets} complete ones)" if n_sets else ""
    raise MeasurementError(
        f"{path}: dataset #{n_sets + 1}{kind} has no closing '    -1': the file is truncated{after}"
    )
