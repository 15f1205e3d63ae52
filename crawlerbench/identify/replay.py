"""Play a recorded CAN trace onto a bus with python-can's player machinery (LogReader + MessageSync).

The trace is read once completely before anything is sent, so an unreadable file is reported as one
line and never half played. ``speed`` scales the recorded time base (2 = twice as fast); error
frames are not sent (a bus cannot transmit them) and are counted.
"""

from __future__ import annotations

import copy
import time
from collections.abc import Callable, Iterator
from dataclasses import dataclass
from pathlib import Path

import can

from ..errors import InputError


class TraceReadError(InputError, ValueError):
    """A trace python-can cannot read; one line naming the file and the cause."""


@dataclass
class TraceSummary:
    frames: int
    error_frames: int
    duration_s: float


@dataclass
class ReplayStats:
    sent: int
    skipped_error_frames: int
    recorded_duration_s: float
    wall_s: float


def _reader(path: Path) -> can.io.generic.MessageReader:
    try:
        return can.LogReader(str(path))
    except ValueError as exc:  # unknown suffix
        raise TraceReadError(f"{path}: {exc}: expected a python-can trace (.log candump, .asc, .blf, .csv, .trc)") \
            from None
    except OSError as exc:
        raise TraceReadError(f"{path}: cannot read: {exc.strerror or exc}") from None


def check_trace(path: str | Path) -> TraceSummary:
    """Read the whole trace once; TraceReadError when it does not parse or holds no frame."""
    p = Path(path)
    if not p.is_file():
        raise TraceReadError(f"{p}: expected a CAN trace file, found no such file")
    frames = errors = 0
    first = last = None
    try:
        with _reader(p) as reader:
            for msg in reader:
                if msg.is_error_frame:
                    errors += 1
                    continue
                frames += 1
                first = msg.timestamp if first is None else first
                last = msg.timestamp
    except TraceReadError:
        raise
    except Exception as exc:  # each reader fails its own way on garbage (ValueError, struct.error...)
        raise TraceReadError(f"{p}: unreadable trace after {frames} frame(s): {type(exc).__name__}: {exc}") from None
    if frames == 0:
        raise TraceReadError(f"{p}: expected CAN frames, found none")
    return TraceSummary(frames=frames, error_frames=errors, duration_s=float((last or 0.0) - (first or 0.0)))


def _scaled(reader: can.io.generic.MessageReader, speed: float, counter: dict[str, int]) -> Iterator[can.Message]:
    t0 = None
    for msg in reader:
        if msg.is_error_frame:
            counter["errors"] += 1
            continue
        t0 = msg.timestamp if t0 is None else t0
        out = copy.copy(msg)
        out.timestamp = t0 + (msg.timestamp - t0) / speed
        out.channel = None
        yield out


def replay_trace(path: str | Path, bus: can.BusABC, speed: float = 1.0, max_gap_s: float = 60.0,
                 on_frame: Callable[[can.Message], None] | None = None) -> ReplayStats:
    """Send every frame of the trace onto ``bus`` at its recorded relative time divided by ``speed``."""
    if not speed > 0:
        raise ValueError(f"speed must be > 0, got {speed!r}")
    summary = check_trace(path)
    counter = {"errors": 0}
    sent = 0
    started = time.perf_counter()
    with _reader(Path(path)) as reader:
        for msg in can.MessageSync(_scaled(reader, speed, counter), timestamps=True, skip=max_gap_s):
            bus.send(msg)
            sent += 1
            if on_frame is not None:
                on_frame(msg)
    return ReplayStats(sent=sent, skipped_error_frames=counter["errors"], recorded_duration_s=summary.duration_s,
                       wall_s=time.perf_counter() - started)
