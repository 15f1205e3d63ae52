"""Fixed-rate timing: absolute deadlines, lateness statistics and the overrun policy.

Deadlines are absolute (t_k = t0 + k*T), so a late cycle never shifts the ones after it; the wait
sleeps until shortly before the deadline and busy-waits the last stretch, because a plain sleep on
a general-purpose kernel wakes up 50-100 us late at best.
"""

from __future__ import annotations

import time
from dataclasses import dataclass

import numpy as np


@dataclass(frozen=True)
class OverrunPolicy:
    """A cycle that starts after its deadline + ``tolerance_s`` is an overrun.

    Overruns are counted; the missed deadline is skipped (the loop re-aligns to the next slot in
    the grid rather than bursting to catch up); ``max_consecutive`` overruns in a row stop the run
    safely, because the drives' command stream has then been irregular for too long.
    """

    max_consecutive: int = 5
    tolerance_s: float | None = None  # default: one period

    def describe(self) -> str:
        return f"skip late cycles, count them, safe stop after {self.max_consecutive} in a row"


class DeadlineClock:
    """Hands out absolute deadlines on a fixed grid and waits for them precisely."""

    def __init__(self, period_s: float, spin_s: float = 0.0005, clock=time.perf_counter):
        if not period_s > 0:
            raise ValueError("period_s must be > 0")
        self.period_s = period_s
        self.spin_s = spin_s
        self.clock = clock
        self.t0 = 0.0
        self.k = 0

    def start(self) -> float:
        self.t0 = self.clock()
        self.k = 0
        return self.t0

    def deadline(self, k: int | None = None) -> float:
        return self.t0 + (self.k if k is None else k) * self.period_s

    def wait(self) -> float:
        """Wait for the current slot's deadline; return the lateness in seconds (>= 0)."""
        target = self.t0 + self.k * self.period_s
        now = self.clock()
        remaining = target - now - self.spin_s
        if remaining > 0:
            time.sleep(remaining)
        while (now := self.clock()) < target:
            pass
        return now - target

    def advance(self, skip_to_now: bool = False) -> int:
        """Move to the next slot; after an overrun jump to the first slot not yet passed.

        Returns how many slots were skipped (0 normally).
        """
        self.k += 1
        skipped = 0
        if skip_to_now:
            now_k = int((self.clock() - self.t0) / self.period_s) + 1
            if now_k > self.k:
                skipped = now_k - self.k
                self.k = now_k
        return skipped


class LatenessStats:
    """Per-cycle lateness in a preallocated array (no allocation in the loop)."""

    def __init__(self, capacity: int):
        self._buf = np.zeros(max(capacity, 1))
        self.n = 0
        self.overruns = 0
        self.max_consecutive_seen = 0
        self._consecutive = 0
        self.skipped_slots = 0

    def add(self, lateness_s: float, overrun: bool) -> int:
        """Record one cycle; return the current run of consecutive overruns."""
        if self.n < self._buf.size:
            self._buf[self.n] = lateness_s
        self.n += 1
        if overrun:
            self.overruns += 1
            self._consecutive += 1
            self.max_consecutive_seen = max(self.max_consecutive_seen, self._consecutive)
        else:
            self._consecutive = 0
        return self._consecutive

    def summary(self) -> dict[str, float | int]:
        data = self._buf[: min(self.n, self._buf.size)] * 1e3
        if data.size == 0:
            p50 = p99 = mx = 0.0
        else:
            p50, p99 = (float(x) for x in np.percentile(data, [50, 99]))
            mx = float(data.max())
        return {
            "lateness_p50_ms": round(p50, 4),
            "lateness_p99_ms": round(p99, 4),
            "lateness_max_ms": round(mx, 4),
            "overruns": self.overruns,
            "max_consecutive_overruns": self.max_consecutive_seen,
            "skipped_slots": self.skipped_slots,
            "cycles_timed": self.n,
        }
