"""Run independent pieces of work on every core (processes) or on a Dask cluster, results in order.

A piece of work is a top-level function and its argument (both picklable). Each piece is computed
exactly as in a serial run (its own seeds, its own batch), so the results do not depend on the
number of workers or where they ran; only the wall time does. Dask is optional
(``pip install crawlerbench[cluster]``).
"""

from __future__ import annotations

import os
from collections.abc import Callable, Sequence
from concurrent.futures import ProcessPoolExecutor
from typing import Any, TypeVar

from ..errors import InputError

T = TypeVar("T")
R = TypeVar("R")

DASK_MISSING = "--dask needs Dask's distributed scheduler: pip install 'crawlerbench[cluster]'"


class DaskMissing(InputError, RuntimeError):
    """``--dask`` was asked for but dask.distributed does not import."""


def default_workers() -> int:
    """All cores this process may use."""
    try:
        return max(1, len(os.sched_getaffinity(0)))
    except AttributeError:  # not Linux
        return max(1, os.cpu_count() or 1)


def run_all(
    fn: Callable[[T], R],
    items: Sequence[T],
    workers: int | None = None,
    dask_address: str | None = None,
    on_done: Callable[[int], None] | None = None,
) -> list[R]:
    """``[fn(x) for x in items]``, spread over ``workers`` processes (default: all cores; 1: in this
    process) or over the Dask scheduler at ``dask_address``. ``on_done(i)`` is called as item i finishes."""
    if dask_address is not None:
        return _run_dask(fn, items, dask_address, on_done)
    n = default_workers() if workers is None or workers <= 0 else workers
    n = min(n, len(items))
    if n <= 1:
        out = []
        for i, x in enumerate(items):
            out.append(fn(x))
            if on_done is not None:
                on_done(i)
        return out
    with ProcessPoolExecutor(max_workers=n) as pool:
        futures = [pool.submit(fn, x) for x in items]
        if on_done is not None:
            for i, f in enumerate(futures):
                f.add_done_callback(lambda _f, i=i: on_done(i))
        return [f.result() for f in futures]


def _run_dask(fn: Callable[[T], R], items: Sequence[T], address: str, on_done: Callable[[int], None] | None) -> list[R]:
    try:
        from dask.distributed import Client
    except ImportError:
        raise DaskMissing(DASK_MISSING) from None
    client: Any = Client(address, set_as_default=False)
    try:
        futures = client.map(fn, list(items), pure=False)
        if on_done is not None:
            for i, f in enumerate(futures):
                f.add_done_callback(lambda _f, i=i: on_done(i))
        return list(client.gather(futures))
    finally:
        client.close()
