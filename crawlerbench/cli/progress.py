"""A Rich progress bar for long batch commands: shown after one second, only on a terminal."""

from __future__ import annotations

import threading
from collections.abc import Callable, Iterator
from contextlib import contextmanager

from .common import console

SHOW_AFTER_S = 1.0


@contextmanager
def progress_bar(total: int, label: str, enabled: bool = True) -> Iterator[Callable[[int], None]]:
    """Yields ``advance(i)``, to be called once per finished item (from any thread).

    Nothing is drawn when stderr/stdout is not a terminal, when ``enabled`` is False, or when the
    work is done within ``SHOW_AFTER_S``; the bar disappears when the work ends.
    """
    if not enabled or not console.is_terminal or total <= 0:
        yield lambda _i: None
        return
    from rich.progress import BarColumn, MofNCompleteColumn, Progress, TextColumn, TimeElapsedColumn

    progress = Progress(TextColumn(label), BarColumn(), MofNCompleteColumn(), TimeElapsedColumn(),
                        console=console, transient=True)
    task = progress.add_task(label, total=total)
    lock = threading.Lock()
    state = {"started": False, "done": False}

    def start() -> None:
        with lock:
            if not state["done"]:
                progress.start()
                state["started"] = True

    timer = threading.Timer(SHOW_AFTER_S, start)
    timer.daemon = True
    timer.start()
    try:
        yield lambda _i: progress.advance(task)
    finally:
        timer.cancel()
        with lock:
            state["done"] = True
            if state["started"]:
                progress.stop()
