"""The results folder of a run: written as a whole, one run at a time, with checkpoints.

A command's run writes into a staging folder beside its results folder
(``.<name>.staging``) and swaps it into place when everything is written
(:func:`cre.util.folder_lock.exchange`), so that the folder always holds the
complete results of one run; an advisory lock (``.<name>.lock``) makes a
second run into the same folder fail at once. Every file is written to a
temporary file, flushed to disk and renamed over its final name
(``os.replace``), never half a file. Long loops save one checkpoint per step
(``checkpoints/<key>.json``, in the staging folder while the run lasts); a
run killed at any moment leaves them there, and ``--resume`` reloads them
instead of computing again.
"""

from __future__ import annotations

import contextlib
import json
import os
import re
import shutil
import tempfile
from collections.abc import Iterable, Iterator, Mapping, Sequence
from pathlib import Path

import numpy as np

from cre.util.folder_lock import FolderBusy, FolderLock, exchange

CHECKPOINTS = "checkpoints"
_KEY = re.compile(r"^[A-Za-z0-9][A-Za-z0-9._-]*$")


class ResultsError(ValueError):
    """A results folder that cannot be used (not empty, not writable, ...)."""


def _umask() -> int:
    mask = os.umask(0o022)
    os.umask(mask)
    return mask


#: Mode of every result file: what ``open`` would give under the user's umask.
FILE_MODE = 0o666 & ~_umask()


def _not_empty(folder: Path) -> ResultsError:
    return ResultsError(
        f"results folder {folder} is not empty (results of an earlier run?); "
        "use --force to overwrite them or choose another folder with -o"
    )


def _not_writable(folder: Path, exc: OSError) -> ResultsError:
    reason = exc.strerror or type(exc).__name__
    return ResultsError(
        f"cannot write to results folder {folder}: {reason}"
        + (f" ({exc.filename})" if exc.filename else "")
    )


def check_outside(folder: str | Path, inputs: Iterable[str | Path]) -> None:
    """Refuse a results folder that holds one of the run's input files.

    Raises
    ------
    ResultsError
        Naming the input and the folder.
    """
    root = Path(folder).resolve()
    for p in inputs:
        p = Path(p).resolve()
        if p == root or root in p.parents:
            raise ResultsError(
                f"results folder {folder} holds the input file {p}; a run replaces its "
                "results folder as a whole: choose another folder with -o"
            )


def _cell(value):
    if isinstance(value, float | np.floating):
        return repr(float(value)) if np.isfinite(value) else ""
    return value


def hold(folder: str | Path) -> FolderLock:
    """Take the lock of a results folder at once, before the work that precedes making
    it: a second run is refused before it reads anything. Release it once the
    :class:`ResultsFolder` (which takes the same lock again) exists.

    Raises
    ------
    ResultsError
        If another run holds it, naming that run.
    """
    try:
        return FolderLock(Path(folder))
    except FolderBusy as exc:
        raise ResultsError(str(exc)) from None
    except OSError as exc:
        raise _not_writable(Path(folder), exc) from None


def _link_or_copy(src: str, dst: str) -> str:
    try:
        os.link(src, dst)
    except OSError:
        shutil.copy2(src, dst)
    return dst


def _clean_for_resume(staging: Path) -> None:
    """Keep only the checkpoints of a killed run's staging folder (its other files and
    half-written temporaries are made again)."""
    for item in staging.iterdir():
        if item.name == CHECKPOINTS and item.is_dir():
            for left in item.iterdir():
                if left.suffix != ".json" or left.name.startswith("."):
                    left.unlink()
        elif item.is_dir():
            shutil.rmtree(item)
        else:
            item.unlink()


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
        Accept a folder that is not empty (its earlier results are replaced;
        its earlier checkpoints cannot leak into this run).
    resume : bool
        Accept a folder that is not empty and keep its checkpoints, to
        continue a run that was interrupted.
    protected : iterable of path, optional
        Input files that must never be overwritten (the study, the mesh, the
        measurements), in case the folder is the one holding them.
    staged : bool
        Write the run into a staging folder beside ``path``
        (``.<name>.staging``) and put it in place of ``path`` in one step
        when :meth:`publish` is called: until then ``path`` keeps its earlier
        results intact, and a run killed at any moment never leaves a mix.
        The staging folder keeps the checkpoints of a killed run for
        ``resume``. Inputs inside ``path`` are then refused, since the
        folder is replaced as a whole.
    keep : bool
        With ``staged``: the new folder starts with the files of the existing
        one (hard links), to add results beside them (``cre diagnose`` beside
        an update).

    Raises
    ------
    ResultsError
        If the folder is not empty (without ``force`` or ``resume``), is a
        file, holds an input of a staged run, is being written by another
        run, has nothing to resume, or cannot be created or written.

    Notes
    -----
    While the object lives it holds the folder's lock (:mod:`cre.util.folder_lock`),
    so a second run into the same folder fails at once, naming this one.
    """

    def __init__(
        self,
        path: str | Path,
        force: bool = False,
        resume: bool = False,
        protected: Iterable[str | Path] = (),
        *,
        staged: bool = False,
        keep: bool = False,
    ):
        self.final = Path(path)
        self.path = self.final
        self.staged = staged
        self._protected = {Path(p).resolve() for p in protected}
        self._lock = None
        # Checkpoints carried over from the existing folder (``keep``): not this run's.
        self._carried: frozenset[str] = frozenset()
        if self.final.exists() and not self.final.is_dir():
            raise ResultsError(f"results folder {self.final} is a file, not a folder")
        if staged:
            check_outside(self.final, self._protected)
        try:
            self._lock = FolderLock(self.final)
        except FolderBusy as exc:
            raise ResultsError(str(exc)) from None
        except OSError as exc:
            raise _not_writable(self.final, exc) from None
        try:
            self._open(force, resume, keep)
        except BaseException:
            self._lock.release()
            raise

    def _open(self, force: bool, resume: bool, keep: bool) -> None:
        final = self.final
        if not self.staged:
            if final.is_dir() and any(final.iterdir()) and not (force or resume):
                raise _not_empty(final)
            self._make(final)
            if force and not resume:
                for old in (final / CHECKPOINTS).glob("*.json"):
                    old.unlink()
            return
        staging = final.parent / f".{final.name}.staging"
        old = final.parent / f".{final.name}.old"
        if old.is_dir() and not final.exists():  # a swap cut between its two renames
            os.rename(old, final)
        if final.is_dir() and any(final.iterdir()) and not (force or resume or keep):
            raise _not_empty(final)
        saved = sorted((staging / CHECKPOINTS).glob("*.json")) if staging.is_dir() else []
        if resume:
            if saved:
                _clean_for_resume(staging)
            else:
                finished = sorted((final / CHECKPOINTS).glob("*.json"))
                if not finished:
                    where = "does not exist" if not final.exists() else "holds no checkpoints"
                    raise ResultsError(
                        f"nothing to resume in {final}: it {where} and no interrupted run "
                        "left checkpoints beside it; run without --resume"
                    )
                shutil.rmtree(staging, ignore_errors=True)
                self._make(staging / CHECKPOINTS)
                for file in finished:
                    shutil.copy2(file, staging / CHECKPOINTS / file.name)
        else:
            if saved and not force:
                raise ResultsError(
                    f"an interrupted run left its checkpoints in {staging}; use --resume to "
                    "continue it or --force to start again"
                )
            shutil.rmtree(staging, ignore_errors=True)
            if keep and final.is_dir():
                shutil.copytree(final, staging, copy_function=_link_or_copy)
                for left in staging.rglob(".*.tmp"):
                    left.unlink()
                self._carried = frozenset(p.name for p in (staging / CHECKPOINTS).glob("*.json"))
            self._make(staging)
        self.path = staging

    @staticmethod
    def _make(folder: Path) -> None:
        try:
            folder.mkdir(parents=True, exist_ok=True)
            with tempfile.TemporaryFile(dir=folder):
                pass
        except OSError as exc:
            raise _not_writable(folder, exc) from None

    def publish(self) -> Path:
        """Put the staged folder in place of the final one (nothing to do when not
        staged) and release the lock; returns the final folder."""
        if self.staged and self.path != self.final:
            exchange(self.path, self.final)
            self.path = self.final
        self.close()
        return self.final

    def close(self, keep_staging: bool = True) -> None:
        """Release the lock without publishing; the staging folder is removed unless
        ``keep_staging`` and it holds checkpoints of this run (for ``--resume``):
        those carried over from the existing folder (``keep``) are still there."""
        if self.staged and self.path != self.final:
            saved = any(
                p.name not in self._carried for p in (self.path / CHECKPOINTS).glob("*.json")
            )
            if not (keep_staging and saved):
                shutil.rmtree(self.path, ignore_errors=True)
        if self._lock is not None:
            self._lock.release()

    def __enter__(self) -> ResultsFolder:
        return self

    def __exit__(self, kind, value, tb) -> None:
        if kind is None:
            self.publish()
        else:
            self.close()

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
        # mkstemp makes the file private (0600); results are ordinary files.
        os.chmod(tmp, FILE_MODE)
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
        """Read a JSON file of the folder (see :func:`from_json`).

        Raises
        ------
        ResultsError
            If the file cannot be read or is not valid JSON (a damaged checkpoint).
        """
        path = self.path / name
        try:
            return from_json(path.read_text(encoding="utf-8"))
        except (OSError, UnicodeDecodeError, ValueError) as exc:
            what = "checkpoint" if name.startswith(f"{CHECKPOINTS}/") else "file"
            hint = (
                "; delete it to compute that step again, or use --force to start again"
                if what == "checkpoint"
                else ""
            )
            raise ResultsError(f"{path}: damaged {what} ({exc}){hint}") from None

    def write_csv(self, name: str, header: Sequence[str], rows: Iterable[Sequence]) -> Path:
        """Write a CSV table atomically; floats with all their digits, an unknown
        (non-finite) value as an empty cell."""
        import csv
        import io

        buffer = io.StringIO()
        out = csv.writer(buffer, lineterminator="\n")
        out.writerow(header)
        for row in rows:
            out.writerow([_cell(v) for v in row])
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
