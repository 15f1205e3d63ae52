"""Per-cycle signals: a preallocated ring the loop writes into, and a thread that writes signals.csv.

The loop only copies floats into a numpy row (no allocation, no I/O); the writer thread drains the
ring and flushes the file at least every ``flush_s`` seconds, so a killed run keeps all but its
last second of data. A write that fails (full disk, file-size limit) stops the file, never the loop:
``error`` says why and ``bytes_written`` what the file should hold, so the record can name it.
"""

from __future__ import annotations

import csv
import io
import os
import threading
from pathlib import Path

import numpy as np

WHEEL_FIELDS = ("speed_rad_s", "slip", "torque_cmd_nm", "torque_meas_nm", "supervisor")
SIGNAL_COLUMNS: tuple[str, ...] = (
    "cycle",
    "t_s",
    "reference_rad_s",
    "crawler_rate_rad_s",
    "crawler_angle_rad",
    *(f"wheel{i}_{f}" for i in (1, 2, 3) for f in WHEEL_FIELDS),
    "lateness_ms",
)
COL = {name: i for i, name in enumerate(SIGNAL_COLUMNS)}


def wheel_col(wheel: int, field: str) -> int:
    """Column index of a per-wheel field; wheel is 1..3."""
    return COL[f"wheel{wheel}_{field}"]


class SignalRecorder:
    """Ring buffer + background CSV writer. ``row()`` returns the row to fill for the next cycle."""

    def __init__(self, path: Path, capacity: int = 4096, flush_s: float = 0.5):
        self.path = Path(path)
        self.capacity = capacity
        self.flush_s = flush_s
        self._ring = np.zeros((capacity, len(SIGNAL_COLUMNS)))
        self._written = 0  # rows handed to the file
        self._filled = 0  # rows committed by the loop
        self._lock = threading.Lock()
        self._stop = threading.Event()
        self._overflow = 0
        self.error: str | None = None
        self.bytes_written = 0  # what the file holds when every write succeeded
        self._text = io.StringIO()
        self._csv = csv.writer(self._text)
        self._file: io.BufferedWriter | None = None
        try:
            self._file = self.path.open("wb")
        except OSError as exc:
            self.error = f"cannot open: [Errno {exc.errno}] {exc.strerror}"
        self._csv.writerow(SIGNAL_COLUMNS)
        self._write_out()
        self._thread = threading.Thread(target=self._run, name="signals-writer", daemon=True)
        self._thread.start()

    @property
    def rows(self) -> int:
        return self._filled

    def row(self) -> np.ndarray:
        """The row for the next cycle (a view into the ring); call ``commit()`` once it is filled."""
        return self._ring[self._filled % self.capacity]

    def commit(self) -> None:
        if self._filled - self._written >= self.capacity - 1:
            self._overflow += 1  # writer fell behind a whole ring: the oldest rows are lost
        self._filled += 1

    def _drain(self) -> None:
        with self._lock:
            end = self._filled
            start = max(self._written, end - (self.capacity - 1))
            if end <= start:
                return
            idx = np.arange(start, end) % self.capacity
            block = self._ring[idx].copy()
            self._written = end
        for r in block:
            self._csv.writerow([int(r[0]), *(f"{x:.9g}" for x in r[1:])])
        self._write_out()

    def _write_out(self) -> None:
        """Hand the rows formatted so far to the file (whole rows only) and flush them to the kernel."""
        raw = self._text.getvalue().encode("utf-8")
        self._text.seek(0)
        self._text.truncate()
        if self._file is None or self.error is not None:
            return
        try:
            self._file.write(raw)
            self._file.flush()
            self.bytes_written += len(raw)
        except OSError as exc:  # ENOSPC, EFBIG: the file stops here; the loop goes on to its safe stop
            self.error = f"[Errno {exc.errno}] {exc.strerror}"

    def _run(self) -> None:
        while not self._stop.wait(self.flush_s):
            self._drain()

    def close(self) -> int:
        """Stop the writer, write what is left; return the number of rows lost to overflow."""
        self._stop.set()
        self._thread.join(timeout=5)
        self._drain()
        if self._file is not None:
            try:
                if self.error is None:
                    os.fsync(self._file.fileno())
                self._file.close()
            except OSError as exc:
                self.error = self.error or f"[Errno {exc.errno}] {exc.strerror} at close"
            self._file = None
        return self._overflow


def read_signals(path: Path) -> dict[str, np.ndarray]:
    """signals.csv back into one float array per column."""
    data = np.genfromtxt(path, delimiter=",", names=True, dtype=float)
    data = np.atleast_1d(data)
    return {name: np.asarray(data[name], dtype=float) for name in data.dtype.names or ()}
