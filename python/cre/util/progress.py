"""Progress bars for frequency loops, quiet when the output is not a terminal."""

from __future__ import annotations

import contextlib
from collections.abc import Callable, Iterator

from rich.console import Console
from rich.progress import (
    BarColumn,
    MofNCompleteColumn,
    Progress,
    TextColumn,
    TimeElapsedColumn,
    TimeRemainingColumn,
)

#: Called with the number of steps just finished.
Advance = Callable[[int], None]


@contextlib.contextmanager
def progress_bar(description: str, total: int, enabled: bool | None = None) -> Iterator[Advance]:
    """A progress bar with steps done, elapsed and remaining time.

    Parameters
    ----------
    description : str
        What is being computed ("forward sweep", ...).
    total : int
        Number of steps (frequencies).
    enabled : bool, optional
        Show the bar; by default only when standard output is a terminal, so
        logs and pipes stay clean.

    Yields
    ------
    callable
        ``advance(n)`` to call after each ``n`` steps.
    """
    console = Console()
    show = console.is_terminal if enabled is None else enabled
    if not show:
        yield lambda n=1: None
        return
    columns = (
        TextColumn("{task.description}"),
        BarColumn(),
        MofNCompleteColumn(),
        TimeElapsedColumn(),
        TextColumn("remaining"),
        TimeRemainingColumn(),
    )
    with Progress(*columns, console=console, transient=False) as bar:
        task = bar.add_task(description, total=total)
        yield lambda n=1: bar.advance(task, n)
