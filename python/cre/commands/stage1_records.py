"""A stage-1 point as JSON and back: the ``stage1`` list of ``update.json`` and the
checkpoints of ``cre update``."""

from __future__ import annotations

from cre.update import Stage1Point

__all__ = ["point_from_record", "point_record"]


def point_record(p: Stage1Point) -> dict:
    """A stage-1 point as JSON (unknown, non-finite values as null; floats exact)."""
    return p.to_dict()


def point_from_record(d: dict) -> Stage1Point:
    """Inverse of :func:`point_record`."""
    return Stage1Point.from_dict(d)
