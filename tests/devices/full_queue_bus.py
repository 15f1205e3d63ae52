"""A python-can bus wrapper with a SocketCAN-like transmit queue: errno 105 when it is full.

The queue holds ``depth`` frames (SocketCAN's default txqueuelen is 10) and drains one frame per
``frame_s`` seconds, like a wire at a bit rate; a frame is forwarded to the inner bus when accepted.
"""

from __future__ import annotations

import errno
import threading
import time
from collections import deque

import can


class FullQueueBus(can.BusABC):
    def __init__(self, inner: can.BusABC, depth: int = 10, frame_s: float = 135e-6, *,
                 error_code: int = errno.ENOBUFS) -> None:
        super().__init__(channel="full-queue")
        self.inner = inner
        self.depth = depth
        self.frame_s = frame_s
        self.error_code = error_code
        self.refused = 0
        self.sent: list[can.Message] = []
        self._departures: deque[float] = deque()
        self._lock = threading.Lock()

    def send(self, msg: can.Message, timeout: float | None = None) -> None:
        with self._lock:
            now = time.monotonic()
            while self._departures and self._departures[0] <= now:
                self._departures.popleft()
            if len(self._departures) >= self.depth:
                self.refused += 1
                text = "No buffer space available" if self.error_code == errno.ENOBUFS else "Network is down"
                raise can.CanOperationError(f"Failed to transmit: {text}", self.error_code)
            start = self._departures[-1] if self._departures else now
            self._departures.append(max(start, now) + self.frame_s)
            self.sent.append(msg)
        self.inner.send(msg)

    def _recv_internal(self, timeout: float | None) -> tuple[can.Message | None, bool]:
        return self.inner.recv(timeout), False

    def shutdown(self) -> None:
        self.inner.shutdown()
        super().shutdown()


def virtual(channel: str, **kwargs: object) -> FullQueueBus:
    return FullQueueBus(can.Bus(interface="virtual", channel=channel, receive_own_messages=False), **kwargs)
