"""Bursts the transmit queue can take: paced sends, and retries with backoff on a full queue.

SocketCAN's default ``txqueuelen`` for a CAN interface is 10. A burst of more frames than that (a
bus scan of 127 SDO requests) makes python-can raise ``CanOperationError`` errno 105, "No buffer space
available" (python-can issue 2004); some adapters say "Transmit buffer full" instead. A scan therefore
sends one frame per ``2 × worst-case frame time`` at the bus's bit rate, and a send that still finds the
queue full waits (1 ms, doubling, at most 50 ms a step) and tries again for up to ``retry_s`` seconds.
Any other bus error, or a queue still full after that, is a ``BusSendError`` with one line.
"""

from __future__ import annotations

import errno
import time
from collections.abc import Callable, Iterable
from typing import TypeVar

import can

from .open import BusOpenError

WORST_FRAME_BITS = 135  # an 8-byte CAN 2.0A frame (111 bits) with worst-case bit stuffing, plus IFS
MIN_GAP_S = 0.0002  # even on a bus of unknown bit rate (virtual, udp_multicast)
DEFAULT_BITRATE = 1_000_000
FIRST_BACKOFF_S = 0.001
MAX_BACKOFF_S = 0.05
DEFAULT_RETRY_S = 2.0

T = TypeVar("T")


class BusSendError(BusOpenError):
    """A frame could not be sent: a bus error other than a full queue, or a queue that stayed full.

    A ``BusOpenError``: for a command, a bus that refuses frames is as unusable as one that does not
    open (exit 3, one line)."""


def queue_full(exc: BaseException) -> bool:
    """Is this python-can error a full transmit queue (worth waiting for) rather than a broken bus?"""
    if not isinstance(exc, can.CanError):
        return False
    if getattr(exc, "error_code", None) == errno.ENOBUFS:
        return True
    text = str(exc).lower()
    return "no buffer space" in text or "transmit buffer full" in text


def retry_on_full_queue(
    fn: Callable[[], T], what: str, *, retry_s: float | None = None,
    sleep: Callable[[float], None] = time.sleep, clock: Callable[[], float] = time.monotonic,
) -> tuple[T, int]:
    """``fn()``, retried with backoff while the transmit queue is full; returns (result, retries).

    ``retry_s`` defaults to DEFAULT_RETRY_S (read at call time)."""
    retry_s = DEFAULT_RETRY_S if retry_s is None else retry_s
    deadline = clock() + retry_s
    backoff = FIRST_BACKOFF_S
    retries = 0
    while True:
        try:
            return fn(), retries
        except can.CanError as exc:
            if not queue_full(exc):
                raise BusSendError(f"{what}: {exc}") from None
            if clock() + backoff > deadline:
                raise BusSendError(f"{what}: transmit queue still full after {retry_s:g} s ({exc})") from None
        sleep(backoff)
        retries += 1
        backoff = min(MAX_BACKOFF_S, backoff * 2)


def frame_gap_s(bitrate: int | None) -> float:
    """Time between paced frames: twice a worst-case frame at ``bitrate``, so the queue drains between them."""
    rate = bitrate if bitrate and bitrate > 0 else DEFAULT_BITRATE
    return max(MIN_GAP_S, 2.0 * WORST_FRAME_BITS / rate)


def send_paced(
    sends: Iterable[tuple[str, Callable[[], None]]], bitrate: int | None, *, retry_s: float | None = None,
    sleep: Callable[[float], None] = time.sleep, clock: Callable[[], float] = time.monotonic,
) -> int:
    """Run each (description, send) at most once per ``frame_gap_s``; returns the retries a full queue cost."""
    gap = frame_gap_s(bitrate)
    next_at = clock()
    retries = 0  # spacing is measured from the end of one send to the start of the next
    for what, send in sends:
        wait = next_at - clock()
        if wait > 0:
            sleep(wait)
        _, n = retry_on_full_queue(send, what, retry_s=retry_s, sleep=sleep, clock=clock)
        retries += n
        next_at = clock() + gap
    return retries
