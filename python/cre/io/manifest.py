"""Which files a run wrote: the SHA-256 of each, listed in its summary JSON.

A command's summary (``update.json``, ``diagnosis.json``) is written last and
lists the digest of every other file of the run, so that a reader can refuse
a folder whose files do not all come from that run (a file changed by hand,
or left by another run).
"""

from __future__ import annotations

import hashlib
from pathlib import Path

__all__ = ["check_files", "sha256_of"]


def sha256_of(path: Path) -> str:
    """The SHA-256 of a file's bytes, hex."""
    return hashlib.sha256(Path(path).read_bytes()).hexdigest()


def check_files(folder: Path, summary: dict, name: str) -> None:
    """Raise ValueError if a file that ``summary`` (the ``name`` of ``folder``) lists is
    missing or is not the one its run wrote: a folder mixing two runs."""
    digests = summary.get("sha256")
    if not isinstance(digests, dict):
        return  # written before the files were fingerprinted
    for file, digest in digests.items():
        path = Path(folder) / str(file)
        if not path.is_file():
            raise ValueError(f"{folder}: incomplete results: {file}, listed in {name}, is missing")
        if sha256_of(path) != digest:
            raise ValueError(
                f"{folder}: mixed results: {file} is not the file the run of {name} wrote "
                "(changed or written by another run); run the command again with --force"
            )
