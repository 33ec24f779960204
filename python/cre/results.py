"""The results folder of a run: atomic writes and per-frequency checkpoints.

Every file is written to a temporary file in the same folder, flushed to disk
and renamed over its final name (``os.replace``), so that a run killed at any
moment leaves either the old file or the new one, never half a file. Long
loops save one checkpoint per step (``checkpoints/<key>.json``) and a resumed
run reloads them instead of computing again.
"""

from __future__ import annotations

import contextlib
import json
import os
import re
import tempfile
from collections.abc import Iterable, Iterator, Mapping, Sequence
from pathlib import Path

import numpy as np

CHECKPOINTS = "checkpoints"
_KEY = re.compile(r"^[A-Za-z0-9][A-Za-z0-9._-]*$")


class ResultsError(ValueError):
    """A results folder that cannot be used (not empty, not writable, ...)."""


def _encode(value):
    """JSON for numpy values and complex numbers (exact: floats keep all digits)."""
    if isinstance(value, np.ndarray):
        return value.tolist() if not np.iscomplexobj(value) else [_encode(v) for v in value]
    if isinstance(value, complex | np.complexfloating):
        return {"__complex__": [float(value.real), float(value.imag)]}
    if isinstance(value, np.integer):
        return int(value)
    if isinstance(value, np.floating):
        return float(value)
    if isinstance(value, Path):
        return str(value)
    raise TypeError(f"cannot write {type(value).__name__} to JSON")


def _decode(obj: dict):
    if set(obj) == {"__complex__"}:
        re_, im = obj["__complex__"]
        return complex(re_, im)
    return obj


def to_json(data) -> str:
    """``data`` as indented JSON; numpy arrays become lists, complex numbers
    ``{"__complex__": [re, im]}``."""
    return json.dumps(_prepare(data), indent=2, allow_nan=False, default=_encode) + "\n"


def _prepare(value):
    # json calls ``default`` only for unknown types, never for complex inside lists
    # produced by tolist(); walk containers so complex values anywhere are encoded.
    if isinstance(value, Mapping):
        return {str(k): _prepare(v) for k, v in value.items()}
    if isinstance(value, list | tuple):
        return [_prepare(v) for v in value]
    if isinstance(value, np.ndarray):
        return _prepare(value.tolist())
    if isinstance(value, complex | np.complexfloating):
        return _encode(value)
    return value


def from_json(text: str):
    """Inverse of :func:`to_json` (complex numbers restored)."""
    return json.loads(text, object_hook=_decode)


class ResultsFolder:
    """A folder that receives the results of one run.

    Parameters
    ----------
    path : str or Path
        The folder; created (with its parents) if missing.
    force : bool
        Accept a folder that is not empty (earlier results are overwritten
        file by file; earlier checkpoints are removed so they cannot leak
        into this run).
    resume : bool
        Accept a folder that is not empty and keep its checkpoints, to
        continue a run that was interrupted.
    protected : iterable of path, optional
        Input files that must never be overwritten (the study, the mesh, the
        measurements), in case the folder is the one holding them.

    Raises
    ------
    ResultsError
        If the folder is not empty (without ``force`` or ``resume``), is a
        file, or cannot be created or written.
    """

    def __init__(
        self,
        path: str | Path,
        force: bool = False,
        resume: bool = False,
        protected: Iterable[str | Path] = (),
    ):
        self.path = Path(path)
        self._protected = {Path(p).resolve() for p in protected}
        if self.path.exists() and not self.path.is_dir():
            raise ResultsError(f"results folder {self.path} is a file, not a folder")
        if self.path.is_dir() and any(self.path.iterdir()) and not (force or resume):
            raise ResultsError(
                f"results folder {self.path} is not empty (results of an earlier run?); "
                "use --force to overwrite them or choose another folder with -o"
            )
        try:
            self.path.mkdir(parents=True, exist_ok=True)
            with tempfile.TemporaryFile(dir=self.path):
                pass
        except OSError as exc:
            reason = exc.strerror or type(exc).__name__
            raise ResultsError(
                f"cannot write to results folder {self.path}: {reason}"
                + (f" ({exc.filename})" if exc.filename else "")
            ) from None
        if force and not resume:
            for old in (self.path / CHECKPOINTS).glob("*.json"):
                old.unlink()

    def __repr__(self) -> str:
        return f"ResultsFolder({str(self.path)!r})"

    def file(self, name: str) -> Path:
        """Path of a file in the folder (``name`` may contain sub-folders)."""
        target = self.path / name
        if target.resolve() in self._protected:
            raise ResultsError(f"refusing to overwrite the input file {target}")
        return target

    @contextlib.contextmanager
    def atomic(self, name: str) -> Iterator[Path]:
        """Context giving a temporary path; renamed to ``name`` if the block succeeds.

        For writers that want a file name (pyuff, matplotlib): write to the
        yielded path, and the file appears under ``name`` only when complete.
        """
        target = self.file(name)
        target.parent.mkdir(parents=True, exist_ok=True)
        fd, tmp = tempfile.mkstemp(prefix=f".{target.name}.", suffix=".tmp", dir=target.parent)
        os.close(fd)
        tmp_path = Path(tmp)
        try:
            yield tmp_path
            with open(tmp_path, "rb+") as fh:
                os.fsync(fh.fileno())
            os.replace(tmp_path, target)
        finally:
            tmp_path.unlink(missing_ok=True)

    def write_bytes(self, name: str, data: bytes) -> Path:
        """Write ``data`` atomically to ``name``; returns the final path."""
        with self.atomic(name) as tmp:
            tmp.write_bytes(data)
        return self.file(name)

    def write_text(self, name: str, text: str) -> Path:
        """Write UTF-8 ``text`` atomically to ``name``; returns the final path."""
        return self.write_bytes(name, text.encode("utf-8"))

    def write_json(self, name: str, data) -> Path:
        """Write ``data`` as JSON (see :func:`to_json`) atomically to ``name``."""
        return self.write_text(name, to_json(data))

    def read_json(self, name: str):
        """Read a JSON file of the folder (see :func:`from_json`)."""
        return from_json((self.path / name).read_text(encoding="utf-8"))

    def write_csv(self, name: str, header: Sequence[str], rows: Iterable[Sequence]) -> Path:
        """Write a CSV table atomically; floats with all their digits."""
        import csv
        import io

        buffer = io.StringIO()
        out = csv.writer(buffer, lineterminator="\n")
        out.writerow(header)
        for row in rows:
            out.writerow([repr(float(v)) if isinstance(v, float | np.floating) else v for v in row])
        return self.write_text(name, buffer.getvalue())

    def save_figure(self, name: str, figure, **savefig_kwargs) -> Path:
        """Save a matplotlib figure atomically; the format follows the suffix of ``name``."""
        fmt = Path(name).suffix.lstrip(".") or "png"
        with self.atomic(name) as tmp:
            figure.savefig(tmp, format=fmt, **savefig_kwargs)
        return self.file(name)

    # -- checkpoints -------------------------------------------------------------

    def _checkpoint(self, key: str) -> str:
        if not isinstance(key, str) or not _KEY.match(key):
            raise ValueError(
                f"checkpoint key {key!r} must be letters, digits, '.', '_' or '-' "
                "(e.g. 'stage1-f0125.0')"
            )
        return f"{CHECKPOINTS}/{key}.json"

    def save_checkpoint(self, key: str, data: Mapping) -> Path:
        """Save the result of one step (e.g. one frequency) atomically under ``key``."""
        return self.write_json(self._checkpoint(key), dict(data))

    def has_checkpoint(self, key: str) -> bool:
        """Whether a checkpoint ``key`` was saved."""
        return (self.path / self._checkpoint(key)).is_file()

    def load_checkpoints(self, prefix: str = "") -> dict[str, dict]:
        """Every saved checkpoint whose key starts with ``prefix``, by key (sorted)."""
        found = {}
        for file in sorted((self.path / CHECKPOINTS).glob(f"{prefix}*.json")):
            found[file.stem] = self.read_json(f"{CHECKPOINTS}/{file.name}")
        return found
