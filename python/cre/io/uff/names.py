"""Sensor and reference names of Universal Files.

UFF identifies a function by node numbers and directions. cre names a sensor
by its response node (``"12"``) and a reference by its reference node
(``"3"``), adding the direction when one node is a reference in several
directions (``"3:+Z"``, ``"3:-Z"``, ``"3:scalar"``). A file written by
:func:`cre.io.uff.write_uff` also carries the names themselves in ID lines 2
and 4 of every dataset (``sensor driver_ear``, ``reference dash``); they are
read back when every function of the file has them and they map one to one
to the nodes.
"""

from __future__ import annotations

import re
from collections.abc import Sequence

from cre.io.uff.functions import DIRECTIONS

#: Longest name that fits an 80-character ID line after its prefix.
MAX_NAME = 80 - len("reference ")
_DIRECTION_CODES = {text: code for code, text in DIRECTIONS.items()}
_REFERENCE = re.compile(r"^(\d+):(scalar|[+-][XYZ])$")
# ID lines 2 and 4 of files by cre: "sensor NAME", "reference REF"; older files had
# "sensor NAME, reference REF" in ID line 2.
_REFERENCE_LINE = re.compile(r"^reference (.+)$")
_BOTH_LINE = re.compile(r"^sensor (.+), reference (.+)$")


def reference_names(keys: Sequence[tuple[int, int]]) -> list[str]:
    """Names of the references (node, direction): the node, with the direction if needed."""
    directions: dict[int, set[int]] = {}
    for node, code in keys:
        directions.setdefault(node, set()).add(code)
    return [
        str(node) if len(directions[node]) == 1 else f"{node}:{DIRECTIONS[code]}"
        for node, code in keys
    ]


def names_in_id_lines(id2: str, id4: str) -> tuple[str, str] | None:
    """(sensor, reference) names written by cre in ID lines 2 and 4, or None."""
    line2, reference = id2.strip(), _REFERENCE_LINE.match(id4.strip())
    if line2.startswith("sensor ") and reference:
        return line2[len("sensor ") :], reference.group(1)
    both = _BOTH_LINE.match(line2)
    return (both.group(1), both.group(2)) if both else None


def one_to_one(pairs: Sequence[tuple[object, str]]) -> dict[object, str] | None:
    """Key -> name if every key has one name and no two keys share a name, else None."""
    names: dict[object, str] = {}
    for key, name in pairs:
        if names.setdefault(key, name) != name:
            return None
    return names if len(set(names.values())) == len(names) else None


def node_numbers(names: Sequence[str]) -> list[int]:
    """Node labels for sensor names: the names themselves when all are distinct integers > 0."""
    try:
        numbers = [int(n) for n in names]
    except ValueError:
        numbers = []
    if len(numbers) == len(names) and len(set(numbers)) == len(numbers) and min(numbers) > 0:
        return numbers
    return list(range(1, len(names) + 1))


def reference_dofs(names: Sequence[str]) -> list[tuple[int, int]]:
    """(node, direction) of each reference name: ``"3"`` is node 3, ``"3:+Z"`` node 3 in +Z;
    other names (and repeated DOFs) get the smallest unused node numbers, scalar."""
    dofs: list[tuple[int, int] | None] = []
    for name in names:
        match = _REFERENCE.match(str(name))
        if match:
            dof = (int(match.group(1)), _DIRECTION_CODES[match.group(2)])
        elif str(name).isdigit() and int(name) > 0:
            dof = (int(name), 0)
        else:
            dof = None
        dofs.append(dof if dof not in dofs and (dof is None or dof[0] > 0) else None)
    used = {d[0] for d in dofs if d is not None}
    free = (n for n in range(1, len(names) + len(used) + 1) if n not in used)
    return [d if d is not None else (next(free), 0) for d in dofs]


def check_name(what: str, name: str) -> None:
    """A name must survive an ID line: printable, no outer blanks, at most MAX_NAME long."""
    if not name or name != name.strip() or not name.isprintable() or len(name) > MAX_NAME:
        raise ValueError(
            f"{what} name {name!r} cannot be written to a Universal File ID line: names "
            f"must be printable, without leading or trailing blanks, 1 to {MAX_NAME} characters"
        )
