"""The paper's moving average, one copy for the plots (50 samples) and the ξ sweep's pass criteria."""

from __future__ import annotations

import numpy as np

MOVING_AVERAGE_SAMPLES = 50  # the paper's plots use a 50-sample moving average


def moving_average(x: np.ndarray, n: int = MOVING_AVERAGE_SAMPLES) -> np.ndarray:
    """Trailing mean over up to n samples along axis 0 (shorter at the start, same shape as x).

    A NaN (a signal the recorder could not fill) counts as 0 rather than blanking the next n samples.
    """
    x = np.asarray(x, dtype=float)
    if x.ndim == 0 or x.shape[0] == 0:
        return x
    if np.isnan(x).any():
        x = np.nan_to_num(x)
    c = np.cumsum(x, axis=0)
    out = c.copy()
    out[n:] -= c[:-n]
    counts = np.minimum(np.arange(1, x.shape[0] + 1), n).reshape((-1,) + (1,) * (x.ndim - 1))
    return out / counts
