"""One decorator for the compiled kernels: numba's ``njit(cache=True)`` when numba imports, else nothing.

The kernels (model/kernels.py, control/kernels.py) are plain Python loops over the batch on float
scalars, the one definition of the model and the controllers for a batch of one and a batch of
thousands. numba compiles them on first use and caches the machine code next to the source (or in
numba's user cache when the package directory is read-only), so an installed package compiles once,
not on every start. Without numba (no wheel for the platform, or ``CRAWLERBENCH_NO_JIT=1``) the same
functions run as Python: identical results, about a hundred times slower.
"""

from __future__ import annotations

import os
from collections.abc import Callable
from typing import Any, TypeVar

F = TypeVar("F", bound=Callable[..., Any])

JIT_ENABLED = False
if os.environ.get("CRAWLERBENCH_NO_JIT", "") in ("", "0"):
    try:
        import numba

        JIT_ENABLED = True
    except Exception:  # no wheel for this platform or a broken install: run the kernels as Python
        JIT_ENABLED = False


def kernel(fn: F) -> F:
    """Compile ``fn`` with numba (nopython, on-disk cache, GIL released) when numba is available.

    ``error_model="numpy"``: a division by zero gives inf / NaN as numpy's arrays do (and the
    kernels then need no zero checks), not a ZeroDivisionError.
    """
    if not JIT_ENABLED:
        return fn
    return numba.njit(cache=True, nogil=True, error_model="numpy")(fn)  # type: ignore[no-any-return]
