"""One run per results folder: an advisory lock beside the folder, and the atomic swap
that puts a finished folder in place.

The lock is ``.<folder>.lock`` next to the folder (not inside it: the folder
itself is replaced when a run publishes its results), holding who took it
(pid, command, start time), which is what a second run shows when it is
refused. It is an ``fcntl`` lock, so the kernel releases it when the process
ends, however it ends; a run that ends normally removes the file (a killed
one leaves it, unlocked, and the next run takes it over).
"""

from __future__ import annotations

import ctypes
import ctypes.util
import json
import os
import shutil
import sys
import time
from pathlib import Path

try:
    import fcntl
except ImportError:  # pragma: no cover - not POSIX
    fcntl = None

__all__ = ["FolderBusy", "FolderLock", "exchange", "lock_path"]


class FolderBusy(ValueError):
    """Another run holds the lock of a results folder."""


def lock_path(folder: Path) -> Path:
    """The lock file of ``folder``: ``.<name>.lock`` in its parent."""
    return folder.parent / f".{folder.name}.lock"


def _holder(path: Path) -> str:
    try:
        info = json.loads(path.read_text(encoding="utf-8"))
        return f"pid {info['pid']}, `{info['command']}`, started {info['started']}"
    except (OSError, ValueError, KeyError, TypeError):
        return "a process that did not say who it is"


class FolderLock:
    """The advisory lock of one results folder, taken at once or not at all.

    Parameters
    ----------
    folder : Path
        The results folder (need not exist yet; its parent is created).

    Raises
    ------
    FolderBusy
        If another process holds it; the message names that run.
    OSError
        If the lock file cannot be created.
    """

    #: Locks this process holds, by lock file, with their holders' count: a run may
    #: open a folder it already holds (``cre demo`` writing its report).
    _held: dict[Path, list] = {}

    _key: Path | None = None

    def __init__(self, folder: Path):
        self.path = lock_path(folder)
        self.path.parent.mkdir(parents=True, exist_ok=True)
        key = self.path.resolve()
        if key in FolderLock._held:
            FolderLock._held[key][1] += 1
            self._fh, self._key = FolderLock._held[key][0], key
            return
        while True:
            self._fh = open(self.path, "a+", encoding="utf-8")  # noqa: SIM115 - held while locked
            if fcntl is None:  # pragma: no cover - not POSIX: no lock, one run at a time
                return
            try:
                fcntl.flock(self._fh.fileno(), fcntl.LOCK_EX | fcntl.LOCK_NB)
            except OSError:
                self._fh.close()
                raise FolderBusy(
                    f"results folder {folder} is being written by another run "
                    f"({_holder(self.path)}); wait for it to end or choose another folder with -o"
                ) from None
            # The holder before us removes the file as it releases it: the lock counts
            # only if it is on the file that is still there.
            try:
                if os.stat(self.path).st_ino == os.fstat(self._fh.fileno()).st_ino:
                    break
            except FileNotFoundError:
                pass
            self._fh.close()
        self._fh.seek(0)
        self._fh.truncate()
        command = " ".join(["cre", *sys.argv[1:]]) if sys.argv else "cre"
        started = time.strftime("%Y-%m-%d %H:%M:%S", time.localtime())
        self._fh.write(json.dumps({"pid": os.getpid(), "command": command, "started": started}))
        self._fh.flush()
        self._key = key
        FolderLock._held[key] = [self._fh, 1]

    def release(self) -> None:
        """Give the lock back (also done by the kernel when the process ends)."""
        key, self._key = self._key, None
        if key is None or key not in FolderLock._held:
            return
        FolderLock._held[key][1] -= 1
        if FolderLock._held[key][1] == 0:
            fh = FolderLock._held.pop(key)[0]
            self.path.unlink(missing_ok=True)  # still held: no one else can be using it
            fh.close()

    def __del__(self):
        self.release()


_RENAME_EXCHANGE = 2
_AT_FDCWD = -100


def _renameat2():
    if not sys.platform.startswith("linux"):
        return None
    libc = ctypes.CDLL(ctypes.util.find_library("c") or None, use_errno=True)
    fn = getattr(libc, "renameat2", None)
    if fn is not None:
        fn.argtypes = [ctypes.c_int, ctypes.c_char_p, ctypes.c_int, ctypes.c_char_p, ctypes.c_uint]
    return fn


def exchange(new: Path, final: Path) -> None:
    """Put the folder ``new`` in place of ``final`` in one step and remove the old one.

    On Linux the two names are swapped atomically (``renameat2`` with
    ``RENAME_EXCHANGE``): at every moment ``final`` is either the complete
    old folder or the complete new one. Elsewhere the old folder is first
    moved aside (a kill between the two renames leaves it as
    ``.<name>.old``, complete).
    """
    if not final.exists():
        os.rename(new, final)
        _sync_dir(final.parent)
        return
    swap = _renameat2()
    if swap is not None:
        if swap(_AT_FDCWD, os.fsencode(new), _AT_FDCWD, os.fsencode(final), _RENAME_EXCHANGE) == 0:
            _sync_dir(final.parent)
            shutil.rmtree(new, ignore_errors=True)
            return
        errno = ctypes.get_errno()
        if errno not in (22, 38, 95):  # EINVAL, ENOSYS, EOPNOTSUPP: no exchange here
            raise OSError(errno, os.strerror(errno), str(final))
    old = final.parent / f".{final.name}.old"
    shutil.rmtree(old, ignore_errors=True)
    os.rename(final, old)
    os.rename(new, final)
    _sync_dir(final.parent)
    shutil.rmtree(old, ignore_errors=True)


def _sync_dir(folder: Path) -> None:
    """Make a rename in ``folder`` durable (where directories can be opened)."""
    try:
        fd = os.open(folder, os.O_RDONLY)
    except OSError:  # pragma: no cover - not POSIX
        return
    try:
        os.fsync(fd)
    except OSError:  # pragma: no cover - some file systems refuse
        pass
    finally:
        os.close(fd)
